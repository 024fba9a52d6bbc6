"""The teleoperation session in its own process, and a proxy that looks like it.

In one Python process the 1 kHz control loop shares the GIL with the viewer's
websocket and display threads. Measured with one browser connected, that alone
made 9-12 % of the control steps late. In a child process the loop has a core to
itself, and the viewer talks to it through a pipe:

* parent -> child: ``(request_id, method, args, kwargs)``, one session method per message;
  ``request_id`` is None for fire-and-forget calls;
* child -> parent: ``("state", SessionState, history rows, new events)`` for each state the
  loop publishes (36 a second), and ``("reply", request_id, result_or_error)`` for calls that return.

:class:`RemoteSession` offers the subset of :class:`TeleopSession` the app uses.
"""

import gc
import multiprocessing as mp
import sys
import threading
import time
from dataclasses import replace
from typing import Any

import numpy as np

from telemanip.errors import ConfigurationError, TelemanipError
from telemanip.model.robot import puma560
from telemanip.model.trocar import default_trocar
from telemanip.sim.history import History
from telemanip.teleop.safety import SafetyLimits
from telemanip.teleop.session import HISTORY_RATE_HZ, HISTORY_SECONDS, PlantSettings, SessionState, TeleopSession

#: Methods of the session the proxy may call.
ALLOWED = frozenset(
    {
        "set_controller",
        "set_gain",
        "reset_adaptation",
        "set_plant",
        "set_scenario",
        "pause",
        "resume",
        "reset",
        "resume_from_fault",
        "move_handle",
        "end_drag",
        "set_clutch",
        "set_scale",
        "handle_to_tip",
        "set_tremor_filter",
        "start_recording",
        "stop_recording",
        "log",
    }
)


def _engine_main(connection, controller: str, plant: PlantSettings, safety_limits: SafetyLimits | None) -> None:
    """The child process: run the session in real time, serve calls, publish state."""
    # hand the GIL to the control loop within 0.2 ms instead of Python's default 5 ms
    sys.setswitchinterval(2e-4)
    session = TeleopSession(controller=controller, plant=plant, safety_limits=safety_limits)
    session.runner.realtime_priority = True  # granted only with the rights for it; logged either way
    # this thread too: if the OS parked it while it holds the GIL (the browser keeps the cores
    # busy), the control loop would wait for the GIL however high its own priority
    session.runner.request_realtime_priority(priority=5)
    # what exists now lives for the whole session: keep it out of the collector's sweeps, and
    # collect the young generation less often, so a collection never stalls the loop for long
    gc.collect()
    gc.freeze()
    gc.set_threshold(50_000, 20, 100)
    session.start()
    time.sleep(0.05)
    session.log("info", "scheduling", session.runner.priority_note)
    send_lock = threading.Lock()  # replies (this thread) and states (the forwarder) share the pipe
    stop = threading.Event()

    def forward_states() -> None:
        """Send each state the loop publishes, once, as soon as it is published."""
        history_count, events_sent, last_sent = 0, 0, None
        while not stop.is_set():
            if not session.published.wait(0.5):
                continue
            session.published.clear()
            state = session.latest
            if state is last_sent:
                continue
            last_sent = state
            history_count, t, channels = session.history.since(history_count)
            logged = session.safety.events_logged
            events = list(session.safety.events)[-(logged - events_sent) :] if logged > events_sent else []
            events_sent = logged
            try:
                with send_lock:
                    connection.send(("state", state, t, channels, events))
            except (BrokenPipeError, OSError):
                return

    forwarder = threading.Thread(target=forward_states, name="telemanip-engine-forwarder", daemon=True)
    forwarder.start()
    try:
        while True:
            message = connection.recv()  # blocks without waking the interpreter
            if message is None:
                break
            request_id, method, args, kwargs = message
            try:
                if method not in ALLOWED:
                    raise ConfigurationError(f"the engine has no command {method!r}")
                result: Any = getattr(session, method)(*args, **kwargs)
                error = None
            except TelemanipError as exc:
                result, error = None, exc
            if request_id is not None:
                with send_lock:
                    connection.send(("reply", request_id, result, error))
            elif error is not None:
                session.log("warning", "bad_input", str(error))
    except (EOFError, BrokenPipeError, KeyboardInterrupt):
        pass
    finally:
        stop.set()
        session.stop()


class RemoteSession:
    """A :class:`TeleopSession` running in a child process, seen through a pipe.

    Args:
        controller: initial law.
        plant: initial plant settings.
        safety_limits: thresholds of the safety supervisor (defaults if None).
    """

    def __init__(
        self,
        controller: str = "afsmc_ctc",
        plant: PlantSettings | None = None,
        safety_limits: SafetyLimits | None = None,
    ) -> None:
        self.nominal = puma560()
        self.trocar = default_trocar()
        self.plant_settings = plant or PlantSettings()
        self.plant_settings.validate()
        self.history = History(int(HISTORY_SECONDS * HISTORY_RATE_HZ), TeleopSession.HISTORY_CHANNELS)
        self.events: list = []
        self._events_lock = threading.Lock()
        self._controller_name = controller
        self._scale = 0.2
        self.handle_position = self.home_handle_position()
        context = mp.get_context("spawn")  # a clean interpreter: no threads inherited
        self._connection, child = context.Pipe()
        self._send_lock = threading.Lock()
        self._replies: dict[int, tuple] = {}
        self._reply_ready = threading.Condition()
        self._next_request = 0
        self._process = context.Process(
            target=_engine_main,
            args=(child, controller, self.plant_settings, safety_limits),
            name="telemanip-engine",
            daemon=True,
        )
        self.latest: SessionState | None = None
        self._new_state = threading.Event()
        self._receiver: threading.Thread | None = None
        self._started = False
        #: False once the engine process has gone away
        self.alive = True

    # --- life cycle -------------------------------------------------------------------------
    def start(self, timeout: float = 60.0) -> None:
        """Start the engine process and wait for its first state."""
        self._process.start()
        self._receiver = threading.Thread(target=self._receive, name="telemanip-engine-receiver", daemon=True)
        self._receiver.start()
        deadline = time.monotonic() + timeout
        while self.latest is None:
            if not self._process.is_alive() or time.monotonic() > deadline:
                raise TelemanipError("the simulation engine process did not start")
            time.sleep(0.01)
        self._started = True

    def stop(self) -> None:
        """Stop the engine process."""
        try:
            with self._send_lock:
                self._connection.send(None)
        except (BrokenPipeError, OSError):
            pass
        self._process.join(5.0)
        if self._process.is_alive():
            self._process.terminate()
            self._process.join(2.0)

    def _receive(self) -> None:
        while True:
            try:
                message = self._connection.recv()
            except (EOFError, OSError):
                self.alive = False  # the engine process ended (or was killed)
                return
            if message[0] == "state":
                _, state, t, channels, events = message
                if len(t):
                    if len(self.history) and t[0] < self.history.snapshot()[0][-1]:
                        self.history.clear()  # a reset restarted the clock
                    self.history.extend(t, channels)
                with self._events_lock:
                    self.events.extend(events)
                    del self.events[:-500]
                self._controller_name = state.snapshot.controller
                self.latest = state
                self._new_state.set()
            else:
                _, request_id, result, error = message
                with self._reply_ready:
                    self._replies[request_id] = (result, error)
                    self._reply_ready.notify_all()

    def _cast(self, method: str, *args, **kwargs) -> None:
        with self._send_lock:
            self._connection.send((None, method, args, kwargs))

    def _call(self, method: str, *args, timeout: float = 5.0, **kwargs):
        with self._send_lock:
            request_id = self._next_request
            self._next_request += 1
            self._connection.send((request_id, method, args, kwargs))
        with self._reply_ready:
            if not self._reply_ready.wait_for(lambda: request_id in self._replies, timeout):
                raise TelemanipError(f"the simulation engine did not answer {method} within {timeout:g} s")
            result, error = self._replies.pop(request_id)
        if error is not None:
            raise error
        return result

    def wait_for_state(self, timeout: float) -> bool:
        """Block until a new state arrives (or ``timeout`` [s]); True if one did."""
        arrived = self._new_state.wait(timeout)
        self._new_state.clear()
        return arrived

    # --- the TeleopSession interface the app uses -----------------------------------------
    @property
    def controller_name(self) -> str:
        return self._controller_name

    @property
    def motion_scale(self) -> float:
        return self._scale

    def home_handle_position(self) -> np.ndarray:
        return self.trocar.to_world(self.trocar.home_target)

    def log(self, severity: str, kind: str, message: str) -> None:
        self._cast("log", severity, kind, message)

    def set_controller(self, name: str) -> None:
        self._call("set_controller", name)
        self._controller_name = name

    def set_gain(self, name: str, value) -> None:
        self._call("set_gain", name, np.asarray(value, float))

    def reset_adaptation(self) -> None:
        self._cast("reset_adaptation")

    def set_plant(self, **changes) -> None:
        self._call("set_plant", **changes)
        self.plant_settings = replace(self.plant_settings, **changes)

    def set_scenario(self, name: str, path: str | None = None) -> None:
        self._call("set_scenario", name, path)

    def pause(self) -> None:
        self._cast("pause")

    def resume(self) -> None:
        self._cast("resume")

    def reset(self) -> None:
        self.handle_position = self.home_handle_position()
        self._cast("reset")

    def resume_from_fault(self) -> None:
        self._cast("resume_from_fault")

    def move_handle(self, position, dragging: bool = True) -> None:
        self.handle_position = np.asarray(position, float).copy()
        self._cast("move_handle", self.handle_position, dragging)

    def end_drag(self) -> None:
        self._cast("end_drag")

    def set_clutch(self, engaged: bool) -> None:
        self._cast("set_clutch", bool(engaged))

    def set_scale(self, scale: float) -> None:
        self._call("set_scale", float(scale))
        self._scale = float(scale)

    def handle_to_tip(self) -> np.ndarray:
        self.handle_position = np.asarray(self._call("handle_to_tip"), float)
        return self.handle_position.copy()

    def set_tremor_filter(self, enabled: bool, cutoff_hz: float | None = None) -> None:
        self._call("set_tremor_filter", bool(enabled), cutoff_hz)

    def start_recording(self) -> None:
        self._cast("start_recording")

    def stop_recording(self, path) -> int:
        return self._call("stop_recording", str(path))
