"""The browser teleoperation app: a viser server around a teleoperation session.

The session is normally a :class:`RemoteSession` (the simulation in its own process,
so the 1 kHz loop does not share the GIL with the viewer); tests pass an in-process
:class:`TeleopSession` and step it themselves.

Threads:
* the session's control loop (1 kHz, real time) owns the simulation;
* viser's threads run the GUI and handle callbacks: they only send commands or move
  the master mapping. Every callback is wrapped (:meth:`TelemanipApp._safely`): nothing
  a page does can raise into viser's task runner; a refused or failed request is told to
  that page (a notification and the note line) and logged once;
* :meth:`TelemanipApp._display_loop` (30 Hz) reads the session's published state,
  updates the scene, the status, the plots and the endoscope cameras, and supervises the
  engine process: if it dies, every page is told why, control is released, and a new
  engine starts with the last settings (the arm at home, at rest).

One surgeon at a time: a client takes control with *Take control* (beyond loopback, with
the token the server printed); only its panel is editable, and anything else a page sends
is refused (a watcher's handle drag is snapped back). Nothing names a server path: the
recorder ends in a browser download and a replay starts from an upload parsed in memory.
"""

import gc
import html
import math
import sys
import threading
import time
import traceback
from collections.abc import Callable

import numpy as np
import viser

from telemanip.controllers import CONTROLLERS, DEFAULT_CONTROLLER
from telemanip.errors import ConfigurationError, TelemanipError
from telemanip.sim import DEFAULT_AMPLITUDE, LinkSettings
from telemanip.teleop import (
    AccessToken,
    PatientSession,
    RemoteSession,
    TeleopSession,
    default_patient,
    parse_path_csv,
)
from telemanip_app.anatomy_view import AnatomyView
from telemanip_app.console_panel import ConsolePanel
from telemanip_app.control_lock import ControlLock
from telemanip_app.event_log import EVENT_BOX_LINES, coalesce
from telemanip_app.fixed_box import fixed_box
from telemanip_app.follow_measures import FollowMeasures
from telemanip_app.handle_arrows import HandleArrows
from telemanip_app.heap import configure_heap, release_free_heap
from telemanip_app.instrument_drags import InstrumentDrags
from telemanip_app.instrument_view import InstrumentView
from telemanip_app.live_plots import LivePlots
from telemanip_app.picture_resolution import set_picture_scale
from telemanip_app.picture_steering import PictureSteering
from telemanip_app.scene import ArmScene
from telemanip_app.scope_overlay import ScopeOverlay
from telemanip_app.session_log_download import send_session_log, size_text
from telemanip_app.software_webgl_notice import close_software_webgl_notice
from telemanip_app.target_labels import ROOM_CAMERA
from telemanip_app.task_panel import TaskPanel
from telemanip_app.telesurgery_display import DelayedDisplay
from telemanip_app.typed_text_flush import install_typed_text_flush
from telemanip_app.viser_wakeups import install as install_viser_wakeup_fix

#: Display update rate [Hz]; plots, trail and event log every third frame.
DISPLAY_HZ = 30.0

#: GIL switch interval while the app runs [s] (see :meth:`TelemanipApp.start`).
SWITCH_INTERVAL_S = 2e-4

#: How often the display loop hands freed heap back to the OS [s] (see :mod:`telemanip_app.heap`).
HEAP_TRIM_PERIOD_S = 10.0

#: Largest upload the app reads [bytes]; larger files are refused before any parsing.
MAX_UPLOAD_BYTES = 2_000_000

#: Keys whose widgets apply a plant setting, and how the widget value maps to it.
PLANT_KEYS: dict[str, Callable[[object], dict]] = {
    "uncertainty": lambda v: {"uncertainty": float(v)},
    "disturbance": lambda v: {"disturbance": str(v)},
    "amplitude": lambda v: {"disturbance_amplitude": tuple(float(v) * a for a in DEFAULT_AMPLITUDE)},
    "friction": lambda v: {"friction": bool(v)},
    "noise": lambda v: {"sensor_noise": bool(v)},
    "servo": lambda v: {"servo": str(v)},
}

#: Smallest change of the tip pose that moves the scope's light and cameras (entries of the 4x4
#: pose, [m] and rotation-matrix units): 20 um is a quarter of a pixel of the endoscope view at
#: 50 mm (70 deg over 800 px), 2e-5 rad a hundredth of one.
SCOPE_DEADBAND = 2e-5

#: Display frames between chart updates (about 6 Hz: the display draws each engine state, 36 a
#: second). Every update redraws all five charts in every page; with the realistic loop's noisy
#: signals a software-rendered page spent its whole main thread on them at 12 Hz (2-3 frames/s,
#: 0.5 s to answer a click).
PLOT_EVERY_FRAMES = 6

#: What the picture does, said on the page's note line when it starts looking through the scope.
SCOPE_HINT = (
    "**In the picture**: click a point to centre it; drag to pan, shift-drag to zoom, ctrl-drag around "
    "the centre to roll, alt-drag a tool's tip to move it."
)
#: The same in trainer mode, where a click does not aim (telemanip_app.trainer_mode).
SCOPE_HINT_TRAINER = (
    "**In the picture** (trainer mode: a click does not aim): drag to pan, shift-drag to zoom, "
    "ctrl-drag around the centre to roll, alt-drag a tool's tip to move it."
)

#: One press of a roll button [deg].
ROLL_STEP_DEG = 15.0

#: The telesurgery link's fields by direction: master-to-robot ("m_") and robot-to-display ("d_").
LINK_KEYS = ("latency", "jitter", "loss")

#: What a refused request tried to do, for its message.
WHAT = {
    "clutch": "use the clutch",
    "scale": "change the motion scale",
    "tremor": "change the tremor filter",
    "cutoff": "change the tremor filter",
    "law": "switch the law",
    "scenario": "change the scenario",
    "to_tip": "move the handle",
    "reset_adaptation": "reset the adaptation",
    "redraw": "re-draw the robot",
    "pause": "pause",
    "resume": "resume",
    "reset": "reset",
    "fault": "resume after a fault",
    "record": "record",
    "upload": "load a path",
    "session_log": "download the session log",
    "camera_frame": "change the handle's frame",
    "roll_left": "roll the scope",
    "roll_right": "roll the scope",
    "fixture": "switch the virtual fixture",
    "margin": "change the fixture margin",
    "task": "start the task",
    "trainer": "switch the trainer mode",
    "camera_mode": "change the camera mode",
    **{f"{d}_{k}": "change the telesurgery link" for d in "md" for k in LINK_KEYS},
    **{key: "change the plant" for key in PLANT_KEYS},
}


class TelemanipApp:
    """The app: scene, per-page panels, shared status and plots, control lock, display loop, engine supervision.

    Args:
        session: the simulation session (a new :class:`RemoteSession` if None; in process, a
            :class:`PatientSession`: the app uses its fixture, link, roll, camera-frame and log commands).
        host: address to bind (loopback by default; beyond it *Take control* needs a token).
        port: TCP port; 0 picks a free one (see :attr:`port`).
        token: the control token beyond loopback (random if None).
        api_endpoint: where a new engine's API listens (None: no API); unused with ``session``.
        controller: the law a new engine starts with; unused with ``session``.
    """

    def __init__(
        self,
        session: PatientSession | RemoteSession | None = None,
        host: str = "127.0.0.1",
        port: int = 8080,
        token: str | None = None,
        api_endpoint: str | None = None,
        controller: str = DEFAULT_CONTROLLER,
    ) -> None:
        configure_heap()  # before this process starts its server threads (app/heap.py)
        if session is None:
            session = RemoteSession(controller, api_endpoint=api_endpoint)
        self.session = session
        if self.session.latest is None:
            self.session.start()  # a remote engine: its first state tells us how to draw the arm
        self.access = AccessToken(host, token)
        install_viser_wakeup_fix()  # before the server makes its message buffers
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.lock = ControlLock(self.session)
        self._program_holder: str | None = None  # the API holder the pages last showed
        self.arrows = HandleArrows()
        self._stop = threading.Event()
        self._display_thread: threading.Thread | None = None
        self._client_left = False
        self.panels: dict[int, ConsolePanel] = {}
        self._panels_lock = threading.Lock()
        self._values_lock = threading.RLock()
        self._endoscope_view: dict[int, float | None] = {}
        self._view_lock = threading.Lock()  # a page leaving the scope vs the display loop moving its camera
        self._scope_drawn: tuple | None = None  # (tip pose, optics) the light and scope cameras were last put at
        self.frames_drawn = 0
        self.last_frame_time = 0.0
        self._motion_probe: tuple[float, np.ndarray] | None = None
        self._probe_armed = False
        self._recording = False
        self._engine_note: str | None = None
        self._restarting = False
        #: per drag: wall time from its first handle message to the first drawn frame with the arm moved [s]
        self.drag_latencies: list[float] = []
        self.engine_restarts = 0
        session = self.session
        plant = session.plant_settings
        #: the values in use, as every panel shows them
        self.values: dict[str, object] = {
            "clutch": False,
            "scale": float(session.motion_scale),
            "tremor": True,
            "cutoff": 2.0,
            "law": session.controller_name,
            "uncertainty": float(plant.uncertainty),
            "disturbance": plant.disturbance,
            "amplitude": float(plant.disturbance_amplitude[0] / DEFAULT_AMPLITUDE[0]),
            "friction": bool(plant.friction),
            "noise": bool(plant.sensor_noise),
            "servo": str(plant.servo),
            "scenario": "teleoperation",
            "camera_frame": False,
            "fixture": True,
            "margin": 5.0,
            "trainer": False,  # telemanip_app.trainer_mode
            "camera_mode": "manual",  # telemanip.teleop.camera_modes
            **{f"{d}_{k}": 0.0 for d in "md" for k in LINK_KEYS},
        }
        #: gains set per law [their units]; defaults for the others
        self.gains: dict[str, dict[str, np.ndarray]] = {}
        self.server.gui.configure_theme(control_width="large")
        # the panel docked beside the picture, not over it: the scope's round picture is centred in
        # what the page shows, and the page draws no pixels under the panel (in software WebGL the
        # picture is bound by its pixels: 892 x 800 drawn instead of 1280 x 800)
        self.server.gui.main_panel.dock_right()
        self.scene = ArmScene(self.server, session.nominal, session.trocar, session.handle_position)
        self.scene.set_robot(session.latest.snapshot.q)
        self.scene.handle.on_update(self._safely("move the handle", self._on_handle))
        # the viewer's own copy of the patient (meshes and targets; the engine has the fixture's)
        patient = getattr(session, "patient", None) or default_patient()
        self.anatomy = AnatomyView(self.server, patient, session.trocar, session.nominal.tool.field_of_view_deg)
        self.task = TaskPanel(patient, session.nominal, session.trocar, self.anatomy)
        self._task_text = self.task.text
        self.instrument_drags = InstrumentDrags(self)
        self.instruments = InstrumentView(self.server, session.trocar.pose, self.instrument_drags.on_drag)
        self.follow = FollowMeasures(session.nominal, session.trocar)
        self._follow_text = self.follow.text
        #: the robot-to-display link (the master-to-robot one runs in the session)
        self.display = DelayedDisplay()
        self.status = self.server.gui.add_html("", order=1.0)
        self.plots = LivePlots(self.server, session.nominal.drive.torque_limit, order=2.0)
        self.events_html = self.server.gui.add_html("", order=9.0)
        #: per page in the scope view: its lighting, field stop and steering backdrop, and its click callback
        self._overlays: dict[int, tuple[ScopeOverlay, Callable]] = {}
        self.steering = PictureSteering(self)
        self.server.on_client_connect(self._safely("connect", self._on_connect))
        self.server.on_client_disconnect(self._safely("disconnect", self._on_disconnect))

    # --- life cycle -------------------------------------------------------------------------
    @property
    def port(self) -> int:
        """The TCP port actually bound."""
        return self.server.get_port()

    @property
    def url(self) -> str:
        """Where to point the browser."""
        return f"http://{self.server.get_host()}:{self.port}"

    def start(self) -> None:
        """Start the control loop and the display loop.

        Python hands the GIL between threads every 5 ms by default, longer than four
        control periods: a display update or a websocket message would make the 1 kHz
        loop late. A 0.2 ms switch interval bounds that wait (process-wide setting).
        """
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        if isinstance(self.session, TeleopSession):
            self.session.start()
        self._display_thread = threading.Thread(target=self._display_loop, name="telemanip-display", daemon=True)
        self._display_thread.start()

    def stop(self) -> None:
        """Stop both loops, then the server."""
        self._stop.set()
        if self._display_thread is not None:
            self._display_thread.join(2.0)
        self.session.stop()
        self.server.stop()

    # --- safety net and permission -----------------------------------------------------------
    def _safely(self, what: str, callback: Callable) -> Callable:
        """``callback`` that never raises: a failure is logged and told to the page that caused it."""

        def wrapped(event) -> None:
            try:
                callback(event)
            except Exception as error:  # noqa: BLE001 - nothing may raise into viser's task runner
                client_id = getattr(event, "client_id", None)
                reason = str(error) if isinstance(error, TelemanipError) else f"{type(error).__name__}: {error}"
                self._tell(client_id, f"Could not {what}", reason, "red")
                self._log("warning", "refused", f"{what} failed: {reason}")

        return wrapped

    def _log(self, severity: str, kind: str, message: str) -> None:
        try:
            self.session.log(severity, kind, message)
        except Exception:  # noqa: BLE001 - the engine may be gone: the log must never raise
            pass

    def _tell(self, client_id: int | None, title: str, body: str, color: str = "yellow") -> None:
        """A notification to one page, and the reason on its note line."""
        if client_id is None:
            return
        panel = self.panels.get(client_id)
        if panel is not None:
            panel.say(f"**{title}**: {body}")  # the message line escapes what it shows
            panel.client.add_notification(title, body, auto_close_seconds=5.0, color=color)

    def _allowed(self, client_id: int | None, what: str) -> bool:
        """Whether ``client_id`` holds control; if not, the page is told and one event logged."""
        if self.lock.is_holder(client_id) and not self._restarting:
            return True
        if client_id is not None:
            holder = self.lock.describe_holder()
            if self._restarting:
                who = "the simulation engine is restarting; take control again when it is back"
            elif holder is None:
                who = "nobody holds control: press Take control"
            else:
                who = f"{holder} holds control"
            self._log("info", "refused", f"client {client_id} tried to {what}; {who}")
            self._tell(client_id, "Not in control", f"{who}.")
        return False

    # --- the panel's events ------------------------------------------------------------------
    def _on_connect(self, client: viser.ClientHandle) -> None:
        install_typed_text_flush(client)  # what the page types reaches us before the Enter that commits it
        close_software_webgl_notice(client)
        trocar = self.session.trocar.origin
        client.camera.position = tuple(trocar + ROOM_CAMERA.offset)  # the camera the targets' callouts are laid for
        client.camera.look_at = (trocar[0], trocar[1], trocar[2])
        with self._values_lock:  # a law switch meanwhile would miss this panel's gain fields
            panel = ConsolePanel(
                self,
                client,
                self.values,
                self._gains_in_use(str(self.values["law"])),
                self.access.required,
                self.task.text,
            )
            with self._panels_lock:
                self.panels[client.client_id] = panel
            panel.buttons["task"].label = self.task.button_label  # after it is listed: a start meanwhile relabels it
        self._refresh_control()

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        with self._panels_lock:
            self.panels.pop(client.client_id, None)
        with self._view_lock:
            self._endoscope_view.pop(client.client_id, None)
            self._overlays.pop(client.client_id, None)  # its client-scoped nodes went with the page
            self.steering.forget(client.client_id)
            self.anatomy.forget(client.client_id)
            self.arrows.forget(client.client_id)
        self._client_left = True  # the display loop collects the page's connection (see _display_loop)
        if self.lock.client_left(client.client_id):
            self._log("info", "control", f"client {client.client_id} left; control is free")
            if getattr(self.session, "alive", True):
                self.session.master_lost(f"client {client.client_id} disconnected")
        self._refresh_control()

    def on_take(self, panel: ConsolePanel, event: viser.GuiEvent) -> None:
        """*Take control*: free control goes to this page (with the token beyond loopback)."""

        def take(event) -> None:
            if self._restarting:
                self._tell(panel.client_id, "Not yet", "the simulation engine is restarting")
                return
            if not self.access.accepts(panel.token.value):
                self._log("warning", "refused", f"client {panel.client_id} gave a wrong control token")
                self._tell(panel.client_id, "Wrong token", "Take control needs the token telemanip serve printed")
                return
            if self.lock.take(panel.client_id):
                self._log("info", "control", f"client {panel.client_id} took control")
                panel.say("")
                self.scene.handle.position = self.session.handle_to_tip()  # a program may have moved the arm
            else:
                self._tell(
                    panel.client_id, "Not in control", f"{self.lock.describe_holder() or 'another'} holds control"
                )
            self._refresh_control()

        self._safely("take control", take)(event)

    def on_release(self, panel: ConsolePanel, event: viser.GuiEvent) -> None:
        """*Release control*."""

        def release(event) -> None:
            if self.lock.release(panel.client_id):
                self._log("info", "control", f"client {panel.client_id} released control")
                self.session.end_drag()
            self._refresh_control()

        self._safely("release control", release)(event)

    def on_input(self, panel: ConsolePanel, key: str, event: viser.GuiEvent) -> None:
        """A value widget changed in ``panel``'s page: apply it (holder only) or snap it back."""
        if event.client_id is None:
            return  # the server showed a value: not a request

        def apply(event) -> None:
            panel.commit_pending(event)
            value = event.target.value
            if value == self.values.get(key):
                return
            if not self._allowed(event.client_id, WHAT[key]):
                panel.show(key, self.values[key])
                return
            try:
                self._apply(key, value)
            except Exception:
                panel.show(key, self.values[key])  # snap back; _safely tells why
                raise
            self._show_everywhere(key, value)
            panel.say("")

        self._safely(WHAT[key], apply)(event)

    def on_number(self, panel: ConsolePanel, key: str, event: viser.GuiEvent, values: np.ndarray) -> None:
        """A number field was committed: apply it, or raise ConfigurationError (the field shows why; one event)."""
        what = "change a gain" if key.startswith("gain:") else WHAT[key]
        if not self._allowed(event.client_id, what):
            raise ConfigurationError("you do not hold control")
        try:
            self._commit_number(panel, key, values)
        except Exception as error:
            reason = str(error) if isinstance(error, TelemanipError) else f"{type(error).__name__}: {error}"
            self._log("warning", "refused", f"client {event.client_id} tried to {what}: {reason}")
            raise

    def _commit_number(self, panel: ConsolePanel, key: str, values: np.ndarray) -> None:
        if not key.startswith("gain:"):
            value = float(values[0])
            if key == "cutoff":
                self.session.set_tremor_filter(bool(self.values["tremor"]), value)
            else:
                self._apply(key, value)
            self.values[key] = value
            self._show_everywhere(key, value, but=panel)
            return
        with self._values_lock:
            self._set_gain(panel, key, values)

    def _set_gain(self, panel: ConsolePanel, key: str, values: np.ndarray) -> None:
        name = key[5:]
        law = str(self.values["law"])
        value = values[0] if len(values) == 1 else values
        self.session.set_gain(name, value)
        full = np.broadcast_to(np.asarray(value, float), (6,)).copy()
        self.gains.setdefault(law, {})[name] = full
        self._show_everywhere(key, full, but=panel)

    def on_button(self, panel: ConsolePanel, key: str, event: viser.GuiEvent) -> None:
        """A button of ``panel``'s page was pressed."""

        def press(event) -> None:
            panel.commit_pending(event)
            if not self._allowed(event.client_id, WHAT[key]):
                return
            self._press(key, panel)
            panel.say("")

        self._safely(WHAT[key], press)(event)

    def on_upload(self, panel: ConsolePanel, event: viser.GuiEvent) -> None:
        """A path CSV arrived from the page: check it in memory, then replay it (holder only)."""

        def load(event) -> None:
            upload = event.target.value
            name = repr(str(upload.name)[:60])
            content = upload.content
            if not self._allowed(event.client_id, WHAT["upload"]):
                return
            if len(content) > MAX_UPLOAD_BYTES:
                raise TelemanipError(
                    f"file {name} is {len(content) / 1e6:.1f} MB; a path CSV may hold at most "
                    f"{MAX_UPLOAD_BYTES / 1e6:.0f} MB"
                )
            parse_path_csv(content, f"file {name}")  # the CLI's checks, before the engine sees it
            self.session.set_scenario("path", content.decode("utf-8"), f"file {name}")
            self.values["scenario"] = "path"
            self._show_everywhere("scenario", "path")
            self._log("info", "scenario", f"replaying the uploaded path {name}")
            panel.say("")

        self._safely("load the path", load)(event)

    def on_view(self, panel: ConsolePanel, event: viser.GuiEvent) -> None:
        """Endoscope view on/off and its optics, for this page only; off restores the camera the page had.

        For the control holder the handle follows: camera-frame mapping with the view on, the
        room's axes with it off, and the task is scored with the holder's optics.
        """

        def view(event) -> None:
            on = bool(panel.endoscope.value)
            angle = self._optics(panel)
            with self._view_lock:
                was_on = self._endoscope_view.get(panel.client_id) is not None
                self._endoscope_view[panel.client_id] = angle if on else None
                if on and not was_on:  # keeps the room camera now, before the display loop moves it
                    tip_pose = self.session.nominal.frame_pose(self.session.latest.snapshot.q, "tip")
                    self.anatomy.look_through_scope(panel.client, tip_pose, angle)
                    self._enter_scope(panel.client, tip_pose, angle)
                if not on and was_on:
                    self._leave_scope(panel.client)
                    self.anatomy.leave_scope(panel.client)
                if on and was_on:  # the resolution (or the optics) changed
                    set_picture_scale(panel.client, panel.resolution.value)
            if self.lock.is_holder(panel.client_id) and not self._restarting:
                if self.task.optics_deg != angle:
                    self.task.set_optics(angle)
                if on != was_on and on != self.values["camera_frame"]:
                    self._apply("camera_frame", on)
                    self._show_everywhere("camera_frame", on)
                elif on and self.values["camera_frame"]:
                    self.session.set_camera_frame(angle)  # the optics changed

        self._safely("change the view", view)(event)

    def _enter_scope(self, client: viser.ClientHandle, tip_pose: np.ndarray, optics: float) -> None:
        """The page's scope view: lamp light, field stop, steering backdrop and clicks."""
        overlay = ScopeOverlay(
            client,
            self.anatomy.field_of_view_deg,
            self._safely_async("steer the scope", self.steering.on_drag),
            self.session.trocar,
        )
        overlay.follow(self.anatomy.camera_pose(tip_pose, optics), self.task.progress())
        q = self.session.latest.snapshot.q
        overlay.miniature.update(
            self._link_origins(q),
            tip_pose[:3, 3],
            np.array(self.scene.handle.position, float),
            self.instruments.shafts_world(),
        )
        on_click = self._safely("steer the scope", self.steering.on_click)
        client.scene.on_click()(on_click)
        self._overlays[client.client_id] = (overlay, on_click)
        panel = self.panels[client.client_id]
        set_picture_scale(client, panel.resolution.value)
        self.arrows.update(client, False)  # the handle's arrows would float inside the picture
        # in place of the room's hint (the orange ball is not this view's)
        panel.say(SCOPE_HINT_TRAINER if self.values["trainer"] else SCOPE_HINT)

    def _leave_scope(self, client: viser.ClientHandle) -> None:
        entry = self._overlays.pop(client.client_id, None)
        self.steering.forget(client.client_id)
        if entry is not None:
            overlay, on_click = entry
            client.scene.remove_click_callback(on_click)
            overlay.remove()
            set_picture_scale(client, None)  # the room at the page's own resolution again
        self.arrows.update(client, self._may_drag(client.client_id))

    def _link_origins(self, q: np.ndarray) -> np.ndarray:
        """World origins of the arm's drawn links [m], base first (the room miniature's skeleton)."""
        return np.array([pose[:3, 3] for pose in self.scene.visuals.poses(q)])

    def _safely_async(self, what: str, callback: Callable) -> Callable:
        """:meth:`_safely` as a coroutine: viser awaits it on its event loop, so a drag's phases stay in order."""
        wrapped = self._safely(what, callback)

        async def run(event) -> None:
            wrapped(event)

        return run

    def _arm_probe(self) -> None:
        """A drag moved the master: time it to the first frame that shows the arm moved."""
        if self._probe_armed and self.session.latest is not None:
            self._probe_armed = False
            self._motion_probe = (time.perf_counter(), self.session.latest.snapshot.q.copy())

    @staticmethod
    def _optics(panel: ConsolePanel) -> float:
        """The page's optics angle [deg]."""
        return 30.0 if panel.optics.value.startswith("30") else 0.0

    def _holder_optics(self) -> float:
        panel = self.panels.get(self.lock.holder) if self.lock.holder is not None else None
        return self._optics(panel) if panel is not None else 0.0

    # --- applying -----------------------------------------------------------------------
    def _apply(self, key: str, value) -> None:
        # one change at a time: a page's request and the display loop's sync (a law switch seen in
        # the state) would otherwise rebuild the same gain fields from two threads at once
        with self._values_lock:
            self._apply_now(key, value)

    def _apply_now(self, key: str, value) -> None:
        session = self.session
        if key in PLANT_KEYS:
            session.set_plant(**PLANT_KEYS[key](value))
        elif key == "clutch":
            session.set_clutch(bool(value))
        elif key == "scale":
            session.set_scale(float(value))
        elif key == "tremor":
            session.set_tremor_filter(bool(value), float(self.values["cutoff"]))
        elif key == "law":
            session.set_controller(str(value))
            self.values["law"] = str(value)
            gains = self._gains_in_use(str(value))
            for other in list(self.panels.values()):
                other.build_gain_fields(str(value), gains)
        elif key == "camera_frame":
            self.session.set_camera_frame(self._holder_optics() if value else None)
            self._log("info", "mapping", "handle in the picture's frame" if value else "handle in the room's axes")
        elif key == "fixture":
            self.session.set_fixture(bool(value), float(self.values["margin"]) / 1e3)
        elif key == "margin":
            self.session.set_fixture(bool(self.values["fixture"]), float(value) / 1e3)
        elif key[:2] in ("m_", "d_") and key[2:] in LINK_KEYS:
            self._set_link(key, float(value))
        elif key == "camera_mode":
            session.set_camera_mode(str(value))
        elif key == "scenario":
            if value == "path":
                raise TelemanipError("to replay a path, upload its CSV with Replay a path CSV... (Run tab)")
            session.set_scenario(str(value))
            self._log("info", "scenario", f"scenario {value}")
        self.values[key] = value

    def _set_link(self, key: str, value: float) -> None:
        """One field of a telesurgery link [ms or %]: the whole direction is checked and set."""
        direction = key[:2]
        numbers = {k: float(self.values[direction + k]) for k in LINK_KEYS}
        numbers[key[2:]] = value
        if not 0.0 <= numbers["loss"] < 100.0:  # said in the field's unit, before LinkSettings says it as a fraction
            raise ConfigurationError(f"packet loss {numbers['loss']:g} % must lie in [0, 100) %")
        latency, jitter, loss = numbers["latency"] / 1e3, numbers["jitter"] / 1e3, numbers["loss"] / 100.0
        if direction == "m_":
            self.session.set_master_link(latency, jitter, loss)
        else:
            self.display.set_link(LinkSettings(latency, jitter, loss))  # checks the ranges
            self._log(
                "info",
                "link",
                f"robot-to-display link {numbers['latency']:g} ms +- {numbers['jitter']:g} ms, "
                f"loss {numbers['loss']:g} %",
            )

    def _press(self, key: str, panel: ConsolePanel) -> None:
        session = self.session
        if key == "to_tip":
            self.scene.handle.position = session.handle_to_tip()
        elif key == "reset_adaptation":
            session.reset_adaptation()
        elif key == "redraw":
            session.set_plant(seed=session.plant_settings.seed + 1)
        elif key == "pause":
            session.pause()
        elif key == "resume":
            session.resume()
        elif key == "reset":
            session.reset()
            self.scene.clear_trail()
            self.values["clutch"] = False
            self.values["scenario"] = "teleoperation"
            self._show_everywhere("clutch", False)
            self._show_everywhere("scenario", "teleoperation")
            self.scene.handle.position = session.home_handle_position()
        elif key == "fault":
            session.resume_from_fault()
        elif key == "record":
            self._toggle_recording(panel)
        elif key in ("roll_left", "roll_right"):
            session.add_roll(np.radians(ROLL_STEP_DEG if key == "roll_right" else -ROLL_STEP_DEG))
        elif key == "task":
            self.task.set_optics(self._holder_optics())
            self.task.start()
            self._log("info", "task", "camera-navigation task started")
            for other in list(self.panels.values()):
                other.buttons["task"].label = self.task.button_label
        elif key == "session_log":
            # a long session takes seconds to write (0.4 s of CPU a minute of session here): say so at once
            writing = panel.client.add_notification("Session log", "writing the session as MCAP...", loading=True)
            try:
                data = session.session_log()
            finally:
                writing.remove()
            name = send_session_log(panel.client, data)
            self._log("info", "session_log", f"{size_text(len(data))} sent to client {panel.client_id} as {name}")

    def _toggle_recording(self, panel: ConsolePanel) -> None:
        labels = ("Start recording the master path", "Stop and download the master path")
        if not self._recording:
            self.session.start_recording()
            self._recording = True
            for other in list(self.panels.values()):
                other.buttons["record"].label = labels[1]
            return
        self._recording = False
        for other in list(self.panels.values()):
            other.buttons["record"].label = labels[0]
        text = self.session.stop_recording()
        rows = text.count("\n") - 1
        name = time.strftime("master_path_%Y%m%d-%H%M%S.csv")
        panel.client.send_file_download(name, text.encode(), save_immediately=True)
        self._log("info", "recorded", f"{rows} samples sent to client {panel.client_id} as {name}")

    def _gains_in_use(self, law: str) -> dict[str, np.ndarray]:
        set_here = self.gains.get(law, {})
        return {gain.name: set_here.get(gain.name, gain.validate(gain.default)) for gain in CONTROLLERS[law].gains_spec}

    def _show_everywhere(self, key: str, value, but: ConsolePanel | None = None) -> None:
        for panel in list(self.panels.values()):
            if panel is not but:
                panel.show(key, value)

    def _refresh_control(self) -> None:
        self._program_holder = self.lock.program_holder()
        holder = self.lock.holder if self.lock.holder is not None else self._program_holder
        for panel in list(self.panels.values()):
            panel.set_control(holder, self._engine_note)
            with self._view_lock:
                self.arrows.update(panel.client, self._may_drag(panel.client_id))

    def _may_drag(self, client_id: int) -> bool:
        """The page draws the handle's arrows: it holds control and looks at the room (not through the scope)."""
        in_scope = self._endoscope_view.get(client_id) is not None
        return self.lock.is_holder(client_id) and not self._restarting and not in_scope

    # --- handle -----------------------------------------------------------------------------
    def _on_handle(self, event: viser.TransformControlsEvent) -> None:
        handle = event.target
        if not self.lock.is_holder(event.client_id) or self._restarting:
            if event.phase == "end" or event.phase == "start":
                self._allowed(event.client_id, "move the handle")
            handle.position = self.session.handle_position  # snap back: only the holder moves the arm
            return
        panel = self.panels.get(event.client_id)
        if panel is not None and event.phase == "start":
            panel.commit_pending(event)
            panel.found_the_handle()
        if event.phase == "start":
            self._probe_armed = True
            if self.values["camera_frame"]:  # the picture's axes as they are now, frozen for this drag
                self.session.set_camera_frame(self._holder_optics())
        elif event.phase == "update" and self._probe_armed and self.session.latest is not None:
            self._probe_armed = False  # from the first position of a drag to the first frame that shows it
            self._motion_probe = (time.perf_counter(), self.session.latest.snapshot.q.copy())
        if event.phase == "end":
            self.session.move_handle(np.array(handle.position, float), dragging=False)
            self.session.end_drag()
        else:
            self.session.move_handle(np.array(handle.position, float), dragging=True)

    # --- engine supervision -----------------------------------------------------------------
    def _check_engine(self) -> None:
        """If the engine process died: tell every page, release control, and restart it with the last settings."""
        session = self.session
        if getattr(session, "alive", True) or self._restarting:
            return
        self._restarting = True
        cause = getattr(session, "death_cause", None) or "the engine stopped"
        holder = self.lock.holder
        if holder is not None:
            self.lock.release(holder)
        self._recording = False
        self._engine_note = f"The simulation engine stopped ({cause}); restarting it..."
        self._log("fault", "engine", f"{cause}; restarting with the last settings, control released")
        self._refresh_control()  # the status says so before any page is notified
        for panel in list(self.panels.values()):
            panel.client.add_notification("Simulation engine stopped", f"{cause}; restarting it.", color="red")
        threading.Thread(
            target=self._restart_engine, args=(cause,), name="telemanip-engine-restart", daemon=True
        ).start()

    def _restart_engine(self, cause: str) -> None:
        started = time.perf_counter()
        try:
            self.session.restart()
        except Exception as error:  # noqa: BLE001 - say so in the pages, and try again on the next frame
            self._engine_note = f"The simulation engine could not be restarted ({error}); retrying..."
            self._refresh_control()
            time.sleep(2.0)
            self._restarting = False
            return
        elapsed = time.perf_counter() - started
        self.scene.handle.position = self.session.home_handle_position()
        self.scene.clear_trail()
        for key, value in (("clutch", False), ("scenario", "teleoperation"), ("camera_frame", False)):
            self.values[key] = value
            self._show_everywhere(key, value)
        for panel in list(self.panels.values()):
            panel.buttons["record"].label = "Start recording the master path"
        self._log(
            "warning",
            "engine",
            f"engine restarted in {elapsed:.1f} s after: {cause}; the arm holds at the home pose with the last "
            "settings; take control again",
        )
        self._engine_note = None
        self._restarting = False
        for panel in list(self.panels.values()):
            panel.client.add_notification(
                "Simulation engine restarted", "The arm holds at home. Take control again to move it.", color="green"
            )
        self._refresh_control()
        self.engine_restarts += 1  # counted once the restart is complete: every page told, control open

    # --- display ----------------------------------------------------------------------------
    def _display_loop(self) -> None:
        """Draw each new state as it arrives from a remote engine (or at DISPLAY_HZ from a local one)."""
        period = 1.0 / DISPLAY_HZ
        wait_for_state = getattr(self.session, "wait_for_state", None)
        frame = 0
        next_trim = time.monotonic() + HEAP_TRIM_PERIOD_S
        while not self._stop.is_set():
            if self._client_left:
                # A closed page's websocket connection, its zlib streams and its panel sit in
                # reference cycles: freed only at a full collection, which may come much later,
                # after new pages have allocated around them. Collect them now, then trim.
                self._client_left = False
                gc.collect()
                release_free_heap()
            if time.monotonic() > next_trim:
                release_free_heap()
                next_trim += HEAP_TRIM_PERIOD_S
            if wait_for_state is not None:
                wait_for_state(2.0 * period)
            else:
                self._stop.wait(period)
            try:
                self._check_engine()
                self.draw(slow=frame % 3 == 0, plots=frame % PLOT_EVERY_FRAMES == 0)
            except Exception as error:  # noqa: BLE001 - the display must never take the control loop down
                self._log("warning", "display", f"{type(error).__name__}: {error}")
                traceback.print_exc()  # where, on the server's console (the page's event line names no file)
            frame += 1

    def draw(self, slow: bool = True, plots: bool | None = None) -> None:
        """Update the scene (and, if ``slow``, the trail, status and event log) from the session.

        ``plots`` (default: ``slow``) also pushes the charts' new window.
        """
        latest = self.session.latest
        if self.lock.program_holder() != self._program_holder:
            self._refresh_control()  # a program took or gave back control over the API
        if self._program_holder is not None:
            # a program drives the arm: the orange ball rides on the tip
            self.scene.handle.position = self.session.trocar.to_world(latest.snapshot.tip_reference)
        self.task.update(latest)  # scored on the robot as it is; the page sees it through the display link
        self.follow.update(latest)
        state = self.display.delayed(latest)
        snap = state.snapshot
        tip_world = self.session.trocar.to_world(snap.tip)
        tip_pose = self.session.nominal.frame_pose(snap.q, "tip")
        with self.server.atomic():
            self.scene.set_robot(snap.q)
            self.scene.set_tip_command(state.tip_command)
            self.scene.set_rcm_error(1e3 * snap.rcm_error)
            self.scene.add_trail_point(tip_world)
            self.scene.set_link(np.array(self.scene.handle.position, float), tip_world)
            self.scene.set_clutch(bool(self.values["clutch"]))
            tools_moved = self.instruments.update(state.instruments)
            # the light and the scope cameras move only when the tip or the optics did: at rest, nothing is sent
            progress = self.task.progress()  # a target done at rest redraws the scope view's marks
            optics_key = (self._holder_optics(), tuple(sorted(self._endoscope_view.items())), progress.key)
            moved = self._scope_drawn is None or optics_key != self._scope_drawn[1]
            moved = moved or tools_moved or np.abs(tip_pose - self._scope_drawn[0]).max() >= SCOPE_DEADBAND
            if moved:
                self._scope_drawn = (tip_pose, optics_key)
                self.anatomy.follow_scope(tip_pose, optics_key[0])
                with self._view_lock:
                    origins = None
                    clients = self.server.get_clients()
                    for client_id, optics in self._endoscope_view.items():
                        client = clients.get(client_id)
                        if optics is not None and client is not None:
                            self.anatomy.look_through_scope(client, tip_pose, optics)
                            entry = self._overlays.get(client_id)
                            if entry is not None:
                                entry[0].follow(self.anatomy.camera_pose(tip_pose, optics), progress)
                                if origins is None:
                                    origins = self._link_origins(snap.q)
                                entry[0].miniature.update(
                                    origins,
                                    tip_pose[:3, 3],
                                    np.array(self.scene.handle.position),
                                    self.instruments.shafts_world(),
                                )
        self.frames_drawn += 1
        self.last_frame_time = time.perf_counter()
        probe = self._motion_probe
        if probe is not None and np.abs(snap.q - probe[1]).max() > 1e-6:
            self.drag_latencies.append(self.last_frame_time - probe[0])
            del self.drag_latencies[:-10_000]
            self._motion_probe = None
        if slow:
            self.scene.draw_trail()
            if slow if plots is None else plots:
                self.plots.update(self.session.history)
            self.status.content = self._status_html(state)
            self._sync_from_state(state)
            for panel in list(self.panels.values()):
                panel.expire_refusals()
            if self.task.text != self._task_text:
                self._task_text = self.task.text
                for panel in list(self.panels.values()):
                    panel.task_text.content = self._task_text
            if self.follow.text != self._follow_text:
                self._follow_text = self.follow.text
                for panel in list(self.panels.values()):
                    panel.follow_text.content = self._follow_text
            lines = coalesce(self.session.events)
            # each event whole (a refusal's reason must be readable): long ones wrap, older ones scroll
            self.events_html.content = fixed_box(
                "<b>Events</b> (newest first)<br>"
                + ("<br>".join(html.escape(line) for line in lines) if lines else "none"),
                lines=EVENT_BOX_LINES,
                monospace=True,
                wrap=True,
                scroll=True,
            )

    def _sync_from_state(self, state) -> None:
        """What the engine changed on its own (a fault drops to teleoperation) shows in every panel."""
        with self._values_lock:
            self._sync_now(state)

    def _sync_now(self, state) -> None:
        for key, value in (
            ("law", state.snapshot.controller),
            ("scenario", state.scenario),
            ("camera_mode", state.camera_mode),  # a program's autocamera, or a release, changes it
        ):
            if self.values.get(key) != value and not self._restarting:
                self.values[key] = value
                if key == "law":
                    gains = self._gains_in_use(value)
                    for panel in list(self.panels.values()):
                        panel.build_gain_fields(value, gains)
                self._show_everywhere(key, value)
        for panel in list(self.panels.values()):
            fault = panel.buttons["fault"]
            if fault.visible != (state.fault is not None):
                fault.visible = state.fault is not None

    def _status_html(self, state) -> str:
        snap, stats = state.snapshot, state.stats
        # the states that change what the arm does, short, so the line fits with all of them on
        flags = [
            name
            for name, on in (
                ("HOLD", state.held),
                ("PAUSED", not stats.running),
                ("REC", state.recording),
                ("CLUTCH", self.values["clutch"]),
            )
            if on
        ]
        alarm = " · <b style='color:#c00'>RCM alarm</b>" if state.rcm_alarm else ""
        lines = [
            f"<b>{html.escape(snap.controller)}</b> · {html.escape(state.scenario)} · "
            f"{html.escape(str(self.values['servo']))}" + (f" · <b>{' '.join(flags)}</b>" if flags else ""),
            f"tip error <b>{1e3 * snap.tip_error:.3f} mm</b> · RCM error <b>{1e3 * snap.rcm_error:.3f} mm</b>{alarm}",
            f"sim time {snap.t:.2f} s · real-time factor {stats.real_time_factor:.2f} · "
            f"{stats.control_rate_hz:.0f} Hz · resyncs {stats.resyncs}",
            f"late {100 * stats.late_fraction:.2f} % · "
            f"lag p50/p99/p99.9 {_lags(stats.lag_percentiles_ms)} ms · max {stats.max_lag_ms:.1f} ms",
        ]
        camera = "<b>camera on auto</b> · " if state.camera_mode == "auto" else ""
        if state.fault:
            lines.append(f"<b style='color:#c00'>FAULT</b> {html.escape(state.fault)}")
        elif state.limits_acted:
            lines.append(camera + "limits acting: " + html.escape(", ".join(sorted(set(state.limits_acted)))))
        else:
            lines.append(camera.removesuffix(" · ") or "&nbsp;")
        if self._engine_note:  # the last state's numbers would be stale: say so instead of showing them
            lines = [
                f"<b style='color:#c00'>{html.escape(self._engine_note)}</b>",
                "no simulation is running: the figures come back with the new engine",
                "&nbsp;",
                "&nbsp;",
                "&nbsp;",
            ]
        return fixed_box("<br>".join(lines), lines=5)


def _lags(percentiles: tuple[float, ...]) -> str:
    """Start-lag percentiles [ms] as ``a/b/c``, a dash for one not measured yet (headless steps have no lag).

    Two decimals below 10 ms, none above (the histogram's bins are 12 % wide), so the line
    fits the panel's width whatever the lags.
    """
    return "/".join("-" if math.isnan(lag) else f"{lag:.2f}" if lag < 10.0 else f"{lag:.0f}" for lag in percentiles)
