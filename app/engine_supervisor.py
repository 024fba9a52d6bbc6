"""The engine process watched from the viewer: if it dies, every page is told why and a new one starts.

Control is released (the holder's page says so), the recorder stops, the status says the engine is
restarting; a new engine starts with the last settings (law, gains, plant, motion scale, tremor
filter), the arm at rest at home, and every page is told when it is back: take control again.
While it restarts every request is refused with that reason (:attr:`EngineSupervisor.restarting`).
"""

import threading
import time

from telemanip_app.tabs.run_tab import RECORD_LABELS


class EngineSupervisor:
    """Watches the app's session and restarts a dead engine.

    Args:
        app: the app (its session, control lock, pages, scene and values in use).
    """

    def __init__(self, app) -> None:
        self.app = app
        #: a dead engine is being replaced: every request is refused meanwhile
        self.restarting = False
        #: what the status and the control strip say instead of the figures, or None
        self.note: str | None = None
        #: engines started after a death, counted once each restart is complete
        self.restarts = 0

    def check(self) -> None:
        """If the engine process died: tell every page, release control, and restart it with the last settings."""
        app = self.app
        session = app.session
        if getattr(session, "alive", True) or self.restarting:
            return
        self.restarting = True
        cause = getattr(session, "death_cause", None) or "the engine stopped"
        holder = app.lock.holder
        if holder is not None:
            app.lock.release(holder)
        app.recording = False
        self.note = f"The simulation engine stopped ({cause}); restarting it..."
        app.log("fault", "engine", f"{cause}; restarting with the last settings, control released")
        app.refresh_control()  # the status says so before any page is notified
        for panel in list(app.panels.values()):
            panel.client.add_notification("Simulation engine stopped", f"{cause}; restarting it.", color="red")
        threading.Thread(target=self._restart, args=(cause,), name="telemanip-engine-restart", daemon=True).start()

    def _restart(self, cause: str) -> None:
        app = self.app
        started = time.perf_counter()
        try:
            app.session.restart()
        except Exception as error:  # noqa: BLE001 - say so in the pages, and try again on the next frame
            self.note = f"The simulation engine could not be restarted ({error}); retrying..."
            app.refresh_control()
            time.sleep(2.0)
            self.restarting = False
            return
        elapsed = time.perf_counter() - started
        app.scene.handle.position = app.session.home_handle_position()
        app.scene.clear_trail()
        for key, value in (("clutch", False), ("scenario", "teleoperation"), ("camera_frame", False)):
            app.values[key] = value
            app.show_everywhere(key, value)
        for panel in list(app.panels.values()):
            panel.buttons["record"].label = RECORD_LABELS[0]
        app.log(
            "warning",
            "engine",
            f"engine restarted in {elapsed:.1f} s after: {cause}; the arm holds at the home pose with the last "
            "settings; take control again",
        )
        self.note = None
        self.restarting = False
        for panel in list(app.panels.values()):
            panel.client.add_notification(
                "Simulation engine restarted", "The arm holds at home. Take control again to move it.", color="green"
            )
            # what the page said before (a refusal, a click's note) was about the engine that died
            panel.say(f"**The simulation engine restarted** ({elapsed:.1f} s): the arm holds at home.")
        app.refresh_control()
        self.restarts += 1  # counted once the restart is complete: every page told, control open
