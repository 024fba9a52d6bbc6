"""What the engine changed on its own shows in every page: a fault drops to teleoperation, a program switches
the camera to auto, a law switched elsewhere; *Resume after fault* shows while the arm holds after a fault."""

from telemanip_app.tabs import law_tab


def show_engine_changes(app, state) -> None:
    """Every panel shows the law, scenario and camera mode of ``state`` (the session's published state).

    Args:
        app: the app (its values in use, its panels, its values' lock).
        state: the session's latest published state.
    """
    with app.values_lock:
        for key, value in (
            ("law", state.snapshot.controller),
            ("scenario", state.scenario),
            ("camera_mode", state.camera_mode),  # a program's autocamera, or a release, changes it
        ):
            if app.values.get(key) != value and not app.restarting:
                app.values[key] = value
                if key == "law":
                    law_tab.show_gains_everywhere(app, value)
                app.show_everywhere(key, value)
        for panel in list(app.panels.values()):
            fault = panel.buttons["fault"]
            if fault.visible != (state.fault is not None):
                fault.visible = state.fault is not None
