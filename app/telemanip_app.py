"""The browser teleoperation app: a viser server around a teleoperation session.

The session is normally a :class:`RemoteSession` (the simulation in its own process,
so the 1 kHz loop does not share the GIL with the viewer); tests pass an in-process
:class:`TeleopSession` and step it themselves.

Threads:
* the session's control loop (1 kHz, real time) owns the simulation;
* viser's threads run the GUI and handle callbacks: they only queue commands or
  move the master mapping (both thread safe);
* :meth:`TelemanipApp._display_loop` (30 Hz) reads the session's published state
  and updates the scene, the status, the plots and the endoscope cameras.

One surgeon at a time: a client takes control with "Take control"; commands from
any other client are refused (and its handle drag is snapped back).
"""

import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import viser

from app.control_lock import ControlLock
from app.live_plots import LivePlots
from app.scene import ArmScene
from telemanip.controllers import CONTROLLERS
from telemanip.errors import TelemanipError
from telemanip.sim import DEFAULT_AMPLITUDE, DISTURBANCE_KINDS
from telemanip.teleop import SCENARIOS, RemoteSession, TeleopSession

#: Display update rate [Hz]; plots, trail and event log every third frame.
DISPLAY_HZ = 30.0

#: GIL switch interval while the app runs [s] (see :meth:`TelemanipApp.start`).
SWITCH_INTERVAL_S = 2e-4


class TelemanipApp:
    """The app: scene, panel, plots, control lock and the display loop.

    Args:
        session: the simulation session (a new default one if None).
        host: address to bind (loopback by default).
        port: TCP port; 0 picks a free one (see :attr:`port`).
    """

    def __init__(
        self, session: TeleopSession | RemoteSession | None = None, host: str = "127.0.0.1", port: int = 8080
    ) -> None:
        self.session = session if session is not None else RemoteSession()
        if self.session.latest is None:
            self.session.start()  # a remote engine: its first state tells us how to draw the arm
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.lock = ControlLock()
        self._refusing = False
        self._stop = threading.Event()
        self._display_thread: threading.Thread | None = None
        self._client_gui: dict[int, dict] = {}
        self._endoscope_view: dict[int, float | None] = {}
        self.frames_drawn = 0
        self.last_frame_time = 0.0
        self._motion_probe: tuple[float, np.ndarray] | None = None
        self._probe_armed = False
        self._recording = False
        #: per drag: wall time from its first handle message to the first drawn frame with the arm moved [s]
        self.drag_latencies: list[float] = []
        session = self.session
        self.scene = ArmScene(self.server, session.nominal, session.trocar, session.handle_position)
        self.scene.set_robot(session.latest.snapshot.q)
        self.scene.handle.on_update(self._on_handle)
        self._build_panel()
        self.plots = LivePlots(self.server, session.nominal.drive.torque_limit)
        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(self._on_disconnect)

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

    # --- permission -------------------------------------------------------------------------
    def _allowed(self, client_id: int | None, what: str) -> bool:
        if self.lock.is_holder(client_id):
            return True
        if client_id is not None and not self._refusing:
            holder = self.lock.holder
            who = "nobody holds control: press Take control" if holder is None else f"client {holder} holds control"
            self.session.log("info", "refused", f"client {client_id} tried to {what}; {who}")
            client = self.server.get_clients().get(client_id)
            if client is not None:
                client.add_notification("Not in control", f"{who}.", auto_close_seconds=3.0, color="yellow")
        return False

    def _guarded(self, what: str, action: Callable[[viser.GuiEvent], None]) -> Callable[[viser.GuiEvent], None]:
        """A GUI callback that runs ``action`` only for the control holder, and reverts the widget otherwise."""

        def callback(event: viser.GuiEvent) -> None:
            if self._refusing:
                return
            if not self._allowed(event.client_id, what):
                self._revert(event.target)
                return
            try:
                action(event)
            except TelemanipError as error:
                self.session.log("warning", "bad_input", str(error))
                self._revert(event.target)

        return callback

    def _revert(self, handle) -> None:
        previous = self._previous.get(id(handle))
        if previous is None or getattr(handle, "value", None) == previous:
            return
        self._refusing = True
        try:
            handle.value = previous
        finally:
            self._refusing = False

    def _remember(self, handle) -> None:
        self._previous[id(handle)] = handle.value

        @handle.on_update
        def _(event) -> None:
            if not self._refusing and self.lock.is_holder(event.client_id):
                self._previous[id(handle)] = handle.value

    # --- the panel ---------------------------------------------------------------------------
    def _build_panel(self) -> None:
        gui, session = self.server.gui, self.session
        self._previous: dict[int, object] = {}
        gui.configure_theme(control_width="large")
        self.status = gui.add_markdown("starting...")
        with gui.add_folder("Controller"):
            self.controller_dropdown = gui.add_dropdown(
                "Law", tuple(CONTROLLERS), initial_value=session.controller_name, hint="switches live, bumpless"
            )
            self.controller_dropdown.on_update(self._guarded("switch the law", self._on_controller))
            self._remember(self.controller_dropdown)
            self.reset_adaptation_button = gui.add_button("Reset adaptation", hint="forget the learned parameters")
            self.reset_adaptation_button.on_click(
                self._guarded("reset the adaptation", lambda e: session.reset_adaptation())
            )
            self._gain_folder = gui.add_folder("Gains (x default)")
            self.gain_sliders: dict[str, viser.GuiSliderHandle] = {}
            self._build_gain_sliders(session.controller_name)
        with gui.add_folder("Scenario"):
            self.scenario_dropdown = gui.add_dropdown("Scenario", SCENARIOS, initial_value="teleoperation")
            self.path_text = gui.add_text("Path CSV", "master_path.csv", hint="t,x,y,z [s, m], trocar frame")
            self.scenario_dropdown.on_update(
                self._guarded(
                    "change the scenario", lambda e: session.set_scenario(e.target.value, self.path_text.value)
                )
            )
            self._remember(self.scenario_dropdown)
        with gui.add_folder("Plant", expand_by_default=False):
            self.uncertainty_slider = gui.add_slider(
                "Uncertainty", 0.0, 0.5, 0.05, session.plant_settings.uncertainty, hint="mass/inertia spread"
            )
            self.uncertainty_slider.on_update(
                self._guarded("change the plant", lambda e: session.set_plant(uncertainty=float(e.target.value)))
            )
            self._remember(self.uncertainty_slider)
            self.redraw_button = gui.add_button("Re-draw the robot", hint="a new random true robot (next seed)")
            self.redraw_button.on_click(
                self._guarded("re-draw the robot", lambda e: session.set_plant(seed=session.plant_settings.seed + 1))
            )
            self.disturbance_dropdown = gui.add_dropdown(
                "Disturbance", DISTURBANCE_KINDS, initial_value=session.plant_settings.disturbance
            )
            self.disturbance_dropdown.on_update(
                self._guarded("change the plant", lambda e: session.set_plant(disturbance=e.target.value))
            )
            self._remember(self.disturbance_dropdown)
            self.amplitude_slider = gui.add_slider("Amplitude (x 5,5,2,.5,.5,.2 N m)", 0.0, 3.0, 0.1, 1.0)
            self.amplitude_slider.on_update(
                self._guarded(
                    "change the plant",
                    lambda e: session.set_plant(
                        disturbance_amplitude=tuple(float(e.target.value) * a for a in DEFAULT_AMPLITUDE)
                    ),
                )
            )
            self._remember(self.amplitude_slider)
            self.friction_checkbox = gui.add_checkbox("Friction", session.plant_settings.friction)
            self.friction_checkbox.on_update(
                self._guarded("change the plant", lambda e: session.set_plant(friction=bool(e.target.value)))
            )
            self._remember(self.friction_checkbox)
            self.noise_checkbox = gui.add_checkbox("Sensor noise", session.plant_settings.sensor_noise)
            self.noise_checkbox.on_update(
                self._guarded("change the plant", lambda e: session.set_plant(sensor_noise=bool(e.target.value)))
            )
            self._remember(self.noise_checkbox)
        with gui.add_folder("Master"):
            self.scale_slider = gui.add_slider("Motion scale", 0.1, 1.0, 0.05, session.motion_scale)
            self.scale_slider.on_update(
                self._guarded("change the scale", lambda e: session.set_scale(float(e.target.value)))
            )
            self._remember(self.scale_slider)
            self.clutch_checkbox = gui.add_checkbox(
                "Clutch", False, hint="while on, the handle moves and the tip holds"
            )
            self.clutch_checkbox.on_update(
                self._guarded("use the clutch", lambda e: session.set_clutch(bool(e.target.value)))
            )
            self._remember(self.clutch_checkbox)
            self.home_button = gui.add_button("Handle to tip", hint="bring the handle back onto the tip")
            self.home_button.on_click(self._guarded("move the handle", lambda e: self._handle_to_tip()))
            self.tremor_checkbox = gui.add_checkbox("Tremor filter", True)
            self.cutoff_slider = gui.add_slider("Tremor cutoff [Hz]", 0.5, 8.0, 0.5, 2.0)
            apply_filter = lambda e: session.set_tremor_filter(  # noqa: E731
                bool(self.tremor_checkbox.value), float(self.cutoff_slider.value)
            )
            self.tremor_checkbox.on_update(self._guarded("change the tremor filter", apply_filter))
            self.cutoff_slider.on_update(self._guarded("change the tremor filter", apply_filter))
            self._remember(self.tremor_checkbox)
            self._remember(self.cutoff_slider)
        with gui.add_folder("Run"):
            self.pause_button = gui.add_button("Pause")
            self.pause_button.on_click(self._guarded("pause", lambda e: session.pause()))
            self.resume_button = gui.add_button("Resume")
            self.resume_button.on_click(self._guarded("resume", lambda e: session.resume()))
            self.reset_button = gui.add_button("Reset")
            self.reset_button.on_click(self._guarded("reset", lambda e: self._reset()))
            self.fault_button = gui.add_button("Resume after fault", color="red", visible=False)
            self.fault_button.on_click(self._guarded("resume after a fault", lambda e: session.resume_from_fault()))
            self.record_button = gui.add_button("Start recording the master path")
            self.record_button.on_click(self._guarded("record", lambda e: self._toggle_recording()))
        self.events_markdown = gui.add_markdown("no events")

    def _build_gain_sliders(self, law: str) -> None:
        for slider in self.gain_sliders.values():
            slider.remove()
        self.gain_sliders = {}
        with self._gain_folder:
            for gain in CONTROLLERS[law].gains_spec:
                default = gain.validate(gain.default)
                top = min(4.0, gain.high / max(float(default.max()), 1e-12))
                slider = self.server.gui.add_slider(
                    f"{gain.name} [{gain.unit}]", 0.0, round(top, 2), 0.05, 1.0, hint=gain.description
                )
                slider.on_update(self._guarded("change a gain", self._gain_callback(gain.name, default)))
                self._remember(slider)
                self.gain_sliders[gain.name] = slider

    def _gain_callback(self, name: str, default: np.ndarray) -> Callable[[viser.GuiEvent], None]:
        def set_gain(event: viser.GuiEvent) -> None:
            self.session.set_gain(name, default * float(event.target.value))

        return set_gain

    def _on_controller(self, event: viser.GuiEvent) -> None:
        self.session.set_controller(event.target.value)
        self._build_gain_sliders(event.target.value)

    def _handle_to_tip(self) -> None:
        self.scene.handle.position = self.session.handle_to_tip()

    def _reset(self) -> None:
        self.session.reset()
        self.scene.clear_trail()
        self._refusing = True
        try:
            self.clutch_checkbox.value = False
        finally:
            self._refusing = False
        self.scene.handle.position = self.session.home_handle_position()

    def _toggle_recording(self) -> None:
        if not self._recording:
            self.session.start_recording()
            self._recording = True
            self.record_button.label = "Stop and save the master path"
            return
        self._recording = False
        self.record_button.label = "Start recording the master path"
        rows = self.session.stop_recording(Path(self.path_text.value))
        self.session.log("info", "recorded", f"{rows} samples saved to {self.path_text.value}")

    # --- handle -----------------------------------------------------------------------------
    def _on_handle(self, event: viser.TransformControlsEvent) -> None:
        handle = event.target
        if not self.lock.is_holder(event.client_id):
            if event.phase == "end" or event.phase == "start":
                self._allowed(event.client_id, "move the handle")
            handle.position = self.session.handle_position  # snap back: only the holder moves the arm
            return
        if event.phase == "start":
            self._probe_armed = True
        elif event.phase == "update" and self._probe_armed and self.session.latest is not None:
            self._probe_armed = False  # from the first position of a drag to the first frame that shows it
            self._motion_probe = (time.perf_counter(), self.session.latest.snapshot.q.copy())
        if event.phase == "end":
            self.session.move_handle(np.array(handle.position, float), dragging=False)
            self.session.end_drag()
        else:
            self.session.move_handle(np.array(handle.position, float), dragging=True)

    # --- clients ----------------------------------------------------------------------------
    def _on_connect(self, client: viser.ClientHandle) -> None:
        trocar = self.session.trocar.origin
        client.camera.position = (trocar[0] - 0.9, trocar[1] - 1.1, trocar[2] + 0.7)
        client.camera.look_at = (trocar[0], trocar[1], trocar[2])
        with client.gui.add_folder("Control", order=-10):
            status = client.gui.add_markdown("")
            take = client.gui.add_button("Take control")
            release = client.gui.add_button("Release control", visible=False)
            view = client.gui.add_checkbox("Endoscope view", False, hint="look out of the endoscope tip")
            optics = client.gui.add_dropdown("Optics", ("0 deg", "30 deg"), initial_value="0 deg")
        self._client_gui[client.client_id] = {"status": status, "take": take, "release": release}

        @take.on_click
        def _(event) -> None:
            if self.lock.take(client.client_id):
                self.session.log("info", "control", f"client {client.client_id} took control")
            self._refresh_control_widgets()

        @release.on_click
        def _(event) -> None:
            if self.lock.release(client.client_id):
                self.session.log("info", "control", f"client {client.client_id} released control")
                self.session.end_drag()
            self._refresh_control_widgets()

        def set_view(_event) -> None:
            angle = 30.0 if optics.value.startswith("30") else 0.0
            self._endoscope_view[client.client_id] = angle if view.value else None

        view.on_update(set_view)
        optics.on_update(set_view)
        self._refresh_control_widgets()

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        self._client_gui.pop(client.client_id, None)
        self._endoscope_view.pop(client.client_id, None)
        if self.lock.client_left(client.client_id):
            self.session.log("info", "control", f"client {client.client_id} left; control is free")
            self.session.end_drag()
        self._refresh_control_widgets()

    def _refresh_control_widgets(self) -> None:
        holder = self.lock.holder
        for client_id, widgets in list(self._client_gui.items()):
            mine = holder == client_id
            if holder is None:
                text = "**Control is free.** Take it to move the arm."
            elif mine:
                text = f"**You hold control** (client {client_id})."
            else:
                text = f"Client {holder} holds control; you are watching."
            widgets["status"].content = text
            widgets["take"].visible = holder is None
            widgets["release"].visible = mine

    # --- display ----------------------------------------------------------------------------
    def _display_loop(self) -> None:
        """Draw each new state as it arrives from a remote engine (or at DISPLAY_HZ from a local one)."""
        period = 1.0 / DISPLAY_HZ
        wait_for_state = getattr(self.session, "wait_for_state", None)
        frame = 0
        while not self._stop.is_set():
            if wait_for_state is not None:
                wait_for_state(2.0 * period)
            else:
                self._stop.wait(period)
            try:
                self.draw(slow=frame % 3 == 0)
            except Exception as error:  # the display must never take the control loop down
                self.session.log("warning", "display", f"{type(error).__name__}: {error}")
            frame += 1

    def draw(self, slow: bool = True) -> None:
        """Update the scene (and, if ``slow``, the plots, trail, status and event log) from the session."""
        state = self.session.latest
        snap = state.snapshot
        with self.server.atomic():
            self.scene.set_robot(snap.q)
            self.scene.set_tip_command(state.tip_command)
            self.scene.set_rcm_error(1e3 * snap.rcm_error)
            self.scene.add_trail_point(self.session.trocar.to_world(snap.tip))
            for client_id, optics in list(self._endoscope_view.items()):
                client = self.server.get_clients().get(client_id)
                if optics is None or client is None:
                    continue
                tip_pose = self.session.nominal.frame_pose(snap.q, "tip")
                wxyz, position = self.scene.endoscope_camera(tip_pose, optics)
                client.camera.wxyz = wxyz
                client.camera.position = position
        self.frames_drawn += 1
        self.last_frame_time = time.perf_counter()
        probe = self._motion_probe
        if probe is not None and np.abs(snap.q - probe[1]).max() > 1e-6:
            self.drag_latencies.append(self.last_frame_time - probe[0])
            self._motion_probe = None
        if slow:
            self.scene.draw_trail()
            self.plots.update(self.session.history)
            self.status.content = self._status_text(state)
            self.fault_button.visible = state.fault is not None
            events = self.session.events[-8:]
            self.events_markdown.content = "**Events**\n\n" + (
                "\n".join(f"- `{e.format()}`" for e in reversed(events)) if events else "none"
            )

    def _status_text(self, state) -> str:
        snap, stats = state.snapshot, state.stats
        lines = [
            f"**{snap.controller}** · {state.scenario}" + (" · **HOLD**" if state.held else ""),
            f"sim time {snap.t:.2f} s · real-time factor {stats.real_time_factor:.2f} · "
            f"control rate {stats.control_rate_hz:.0f} Hz · late steps {stats.late_steps} "
            f"({100 * stats.late_fraction:.2f} %)",
            f"tip error {1e3 * snap.tip_error:.3f} mm · RCM error {1e3 * snap.rcm_error:.3f} mm"
            + (" · **RCM alarm**" if state.rcm_alarm else ""),
        ]
        if state.limits_acted:
            lines.append("limits acting: " + ", ".join(sorted(set(state.limits_acted))))
        if state.fault:
            lines.append(f"**FAULT** {state.fault}")
        if state.recording:
            lines.append("recording the master path")
        holder = self.lock.holder
        lines.append("control: free" if holder is None else f"control: client {holder}")
        if not getattr(self.session, "alive", True):
            lines.insert(0, "**The simulation engine has stopped**: restart `telemanip serve`.")
        return "  \n".join(lines)
