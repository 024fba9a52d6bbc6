"""Replay an app session's log (*Download session log*) headless, through the session's own pipeline.

What a live session does that a master-path replay did not, and what its log holds
(:mod:`telemanip.engine.session_logging`, :mod:`telemanip.loop.session_log`):

* **The live reference pipeline**: the master mapping (scale, clutch, camera frame, *Handle to
  tip*), the telesurgery link (delay, jitter, loss), the virtual fixture, the tremor filter and
  the 50 mm/s speed limit, the master's and the trocar's limits, the scope's roll, the holds
  after a fault and the resumes, the circle and path scenarios. The log holds its output, the
  joint reference and the desired tip, every 10 ms (``/joint_states`` ``q_reference``,
  ``/tip``). The replay drives that reference (:class:`LoggedReference`) through a
  :class:`TeleopSession` built with the logged law, plant settings, servo loop and control
  period: the session's own law, servo loop, estimator and plant. Replaying ``/master`` (the
  handle's target before all of that) as a path, as this command did before, drove another
  reference: the tremor filter's lag and the speed limit left out (5.0 mm of tip on a 6-s
  session of drags), another trocar solve (0.087 rad of joint angle), and a scenario or a reset
  not done at all (80.7 mm on a 21-s session with the circle and a reset).
* **Law and gain changes** (``/controller``, logged at the first sample after each): redone at
  that sample, up to one log period after the session made them, with its bumpless transfer.
* **Resets and scenario starts** (``/events`` ``reset``, ``scenario``): the arm put at rest at
  the home pose (a reset also clears every law's learned state) or at the scenario's first
  point, redone one control period after the event, when the session carries them out.
* **Adaptation resets** (``/events`` ``adaptation``): redone the same way.
* **Plant changes** (``/events`` ``plant``: uncertainty, disturbance, friction, sensor noise,
  servo loop, *Re-draw the robot*): not reproduced; the log holds the session's first plant
  only, so from such a change on the replay runs another robot. The replay names each one.
* **Pauses** stop simulated time: nothing to replay.

Not in the log at all: plant changes and adaptation resets of logs written before those events
existed, and any event older than the app's last 500 (the safety supervisor keeps no more).

How close the replay comes: at every logged instant its reference is the session's, so the two
arms differ by at most the sum of their tip errors (the tolerance,
:mod:`telemanip.loop.replay_comparison`); between instants the reference is a spline, not the
session's own, and the encoder's counts and the friction make a path of their own out of that
difference: 0.07-0.14 mm of tip at most (RMS 0.01-0.03 mm, at most 2.1 encoder counts a joint) on
generated 6-30 s sessions of drags on the realistic loop, 0.14 mm on a 21-s one with a roll, the
circle and a reset, 0.004 mm on the ideal loop. A session whose whole reference the log holds (a
spline through its samples already) replays to the last bit.
"""

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from telemanip.controllers import CONTROLLERS
from telemanip.engine.logged_reference import LoggedReference
from telemanip.engine.plant_settings import PlantSettings
from telemanip.engine.session import TeleopSession
from telemanip.errors import ConfigurationError
from telemanip.loop.progress import SimulatedTimeProgress
from telemanip.loop.replay_comparison import ReplayRun, compare_with_log
from telemanip.loop.session_log import SessionLog, SessionRecorder
from telemanip.loop.session_messages import LOG_LEVELS
from telemanip.sim.disturbance import DEFAULT_AMPLITUDE
from telemanip.sim.servo import ServoConfig

#: Events after which the session's reference starts again, at rest (``kind`` names; and every fault,
#: which drops the arm to a hold).
RESTART_KINDS = frozenset({"reset", "scenario", "resume"})

#: Steps between two progress checks of the replay loop (a clock read each).
_PROGRESS_EVERY = 256


@dataclass(frozen=True)
class _Action:
    """Something the session did, to do again before control step ``step``."""

    step: int
    order: int  # laws before gains before the rest, within one step
    run: Callable[[], None]
    note: str | None  # for the report's "redone" lines


def plant_settings(configuration: dict) -> PlantSettings:
    """The plant settings an app session's log records (its metadata, :func:`attach_session_recorder`)."""
    servo = configuration.get("servo", {})
    return PlantSettings(
        uncertainty=configuration.get("uncertainty", 0.2),
        seed=configuration.get("seed", 0),
        disturbance=configuration.get("disturbance", "none"),
        disturbance_amplitude=tuple(configuration.get("disturbance_amplitude", DEFAULT_AMPLITUDE)),
        friction=configuration.get("friction", True),
        sensor_noise=configuration.get("sensor_noise", False),
        servo=ServoConfig.from_dict(servo).profile if servo else "realistic",
    )


def _restarts(log: SessionLog, dt: float) -> list[tuple[int, float, dict]]:
    """(control step the session acted at, event time [s], event) of every reference restart."""
    found = []
    for t, event in log.messages.get("/events", []):
        if event.get("name") in RESTART_KINDS or event.get("level") == LOG_LEVELS["fault"]:
            found.append((int(round(t / dt)) + 1, t, event))  # the session acts before the next step
    return found


def replay_session(log: SessionLog, progress: Callable[[str], None] | None = None) -> ReplayRun:
    """Replay an app session's log through the session's law, servo loop and plant, and compare.

    Args:
        log: the session log (``read_session_log``).
        progress: called with a line every 2 s of wall time (simulated time, share done).

    Raises:
        ConfigurationError: not an app session's log, or one without joint states.
    """
    configuration = log.configuration
    if configuration.get("scenario") != "teleoperation":
        raise ConfigurationError(
            f"this log's scenario is {configuration.get('scenario')!r}, not an app session's 'teleoperation'"
        )
    times = log.times("/joint_states")
    if len(times) < 2:
        raise ConfigurationError("the session log has fewer than 2 /joint_states samples: nothing to replay")
    dt = float(configuration.get("dt", 1e-3))
    first_law = log.messages.get("/controller", [(0.0, {"law": configuration.get("controller")})])[0][1]["law"]
    session = TeleopSession(controller=first_law, plant=plant_settings(configuration), dt=dt)
    simulation = session.simulation
    simulation.hooks.remove(session.safety)  # the session's holds are in its logged reference
    restarts = _restarts(log, dt)
    reference = LoggedReference(
        times,
        log.column("/joint_states", "q_reference"),
        log.column("/tip", "tip_desired"),
        dt,
        tuple(step for step, _, _ in restarts),
    )
    period = float(np.median(np.diff(times)))
    actions, not_reproduced = _actions(log, session, reference, restarts, dt, period)
    not_reproduced = [*_start(log, session, times), *not_reproduced]
    simulation.reference = reference
    recorder = SessionRecorder(simulation, rate_hz=1.0 / period).attach()
    end = int(round(times[-1] / dt)) + 1
    report = SimulatedTimeProgress(progress, end * dt, simulation.plant.t, label="replay: ")
    pending = sorted(actions, key=lambda a: (a.step, a.order))
    while simulation.plant.steps < end:
        step = simulation.plant.steps
        while pending and pending[0].step <= step:
            pending.pop(0).run()
        stop = min(end, step + _PROGRESS_EVERY, pending[0].step if pending else end)
        for _ in range(stop - step):
            simulation.step()
        report(simulation.plant.t)
    return compare_with_log(
        log,
        recorder.record(),
        session.kinematics,
        "joint reference",
        exact=False,
        kind="app session",
        redone=tuple(a.note for a in sorted(actions, key=lambda a: (a.step, a.order)) if a.note),
        not_reproduced=tuple(not_reproduced),
        configuration=dict(configuration),
    )


def _start(log: SessionLog, session: TeleopSession, times: np.ndarray) -> list[str]:
    """Put the replay's arm where the log starts; a log that starts late says so."""
    plant = session.simulation.plant
    q, v = log.column("/joint_states", "q")[0], log.column("/joint_states", "qd_true")[0]
    if np.array_equal(q, plant.q) and not v.any() and times[0] == 0.0:
        return []  # the session starts at the home pose, at rest, at t = 0
    step = int(round(times[0] / session.dt))
    plant.reset(q, v)
    plant.t, plant.steps = step * session.dt, step
    session.simulation.restart()
    return [
        f"t = {times[0]:.3f} s: the log starts here, the arm at {np.round(q, 4).tolist()} rad: the replay starts "
        "it there, its law, servo loop and estimator fresh (the session's had run before)"
    ]


def _actions(
    log: SessionLog,
    session: TeleopSession,
    reference: LoggedReference,
    restarts: list[tuple[int, float, dict]],
    dt: float,
    period: float,
) -> tuple[list[_Action], list[str]]:
    """What the session did that the replay does again, and the lines for what it cannot."""
    actions: list[_Action] = []
    not_reproduced: list[str] = []
    gains_of: dict[str, dict] = {}  # each law's gains as last logged (its defaults before)
    active = session.controller_name
    for t, message in log.messages.get("/controller", []):
        law, gains, step = message["law"], message["gains"], int(round(t / dt))
        late = "" if step == 0 else f", made within the {1e3 * period:g} ms before this logged sample"
        if law != active:
            actions.append(_Action(step, 0, _switcher(session, law), f"t = {t:.3f} s: law {law}{late}"))
            active = law
        known = gains_of.setdefault(law, _default_gains(law))
        changed = {name: value for name, value in gains.items() if not _same(known.get(name), value)}
        if changed:
            text = ", ".join(f"{name} = {','.join(f'{v:g}' for v in value)}" for name, value in changed.items())
            actions.append(_Action(step, 1, _gain_setter(session, changed), f"t = {t:.3f} s: {law} {text}{late}"))
            known.update(changed)
    for step, _, event in restarts:
        kind, message, t = event.get("name"), event.get("message", ""), step * dt  # when the session acted
        if kind == "reset":
            note = f"t = {t:.3f} s: {message} (arm at rest, every law's learned state cleared)"
            actions.append(_Action(step, 2, _reset(session, reference), note))
        elif kind == "scenario" and not message.endswith("teleoperation"):
            note = f"t = {t:.3f} s: {message} (the arm put at the scenario's first logged point, at rest)"
            actions.append(_Action(step, 2, _restart_at(session, reference, step), note))
        # a hold, a resume, back to teleoperation: only the reference restarts, and it is logged
    for logged, event in log.messages.get("/events", []):
        kind, message = event.get("name"), event.get("message", "")
        step = int(round(logged / dt)) + 1  # the event is stamped at the last step before the session acted
        t = step * dt
        if kind == "adaptation":
            actions.append(_Action(step, 2, _adaptation_reset(session), f"t = {t:.3f} s: {message}"))
        elif kind == "plant":
            not_reproduced.append(
                f"t = {t:.3f} s: {message}: the log holds the session's first plant only, so from here on the "
                "replay runs another robot than the session did"
            )
    return actions, not_reproduced


def _default_gains(law: str) -> dict[str, list[float]]:
    """A law's default gains (one number or one per joint)."""
    return {gain.name: np.atleast_1d(gain.default).astype(float).tolist() for gain in CONTROLLERS[law].gains_spec}


def _same(known: list[float] | None, logged: list[float]) -> bool:
    """The logged gain is the one known (a single number stands for every joint's)."""
    if known is None:
        return False
    known_values, logged_values = np.atleast_1d(known), np.atleast_1d(logged)
    size = max(known_values.size, logged_values.size)
    return bool(np.array_equal(np.resize(known_values, size), np.resize(logged_values, size)))


def _switcher(session: TeleopSession, law: str) -> Callable[[], None]:
    def switch() -> None:
        session.set_controller(law)  # the session's own switch: bumpless, queued ...
        session.runner.drain()  # ... and applied before the next step, as the live loop does

    return switch


def _gain_setter(session: TeleopSession, gains: dict[str, list[float]]) -> Callable[[], None]:
    def set_gains() -> None:
        for name, value in gains.items():
            session.set_gain(name, value[0] if len(value) == 1 else np.asarray(value, float))
        session.runner.drain()

    return set_gains


def _adaptation_reset(session: TeleopSession) -> Callable[[], None]:
    def reset() -> None:
        session.reset_adaptation()
        session.runner.drain()

    return reset


def _reset(session: TeleopSession, reference: LoggedReference) -> Callable[[], None]:
    def reset() -> None:
        session.reset()  # the session's own: home at rest, learned state cleared, servo and estimator fresh
        session.runner.drain()
        session.simulation.reference = reference  # which the reset replaced by the live one

    return reset


def _restart_at(session: TeleopSession, reference: LoggedReference, step: int) -> Callable[[], None]:
    def restart() -> None:
        # the session's own scenario start (set_scenario's), at the scenario's first logged point
        session._restart_plant_at(reference.at(step).q)

    return restart
