"""The safety supervisor: NaN guard, tracking fault and hold, watchdog, RCM alarm, saturation, joint limits."""

import pickle

import numpy as np
import pytest

from telemanip.engine.safety import SafetyEvent, SafetyLimits, SafetySupervisor
from telemanip.errors import ConfigurationError
from telemanip.model.signals import JointReference, Measurement


class FakeClock:
    def __init__(self):
        self.now = 1000.0

    def __call__(self):
        return self.now


@pytest.fixture
def supervisor(robot):
    holds = []
    clock = FakeClock()
    rcm = {"value": 0.0}
    s = SafetySupervisor(robot, rcm_error=lambda: rcm["value"], on_hold=holds.append, clock=clock)
    return s, holds, clock, rcm


def _state(robot, kinematics, error=0.0):
    q = kinematics.home()
    reference = JointReference(q + error, np.zeros(6), np.zeros(6), np.zeros(3))
    return Measurement(0.5, q, np.zeros(6)), reference


def test_nan_torque_never_passes_and_drops_to_hold(supervisor, robot, kinematics):
    s, holds, _, _ = supervisor
    m, r = _state(robot, kinematics)
    good = s(m, r, np.ones(6))
    bad = np.ones(6)
    bad[2] = np.nan
    out = s(m, r, bad)
    assert np.all(np.isfinite(out)) and np.array_equal(out, good)
    assert holds and "nan_guard" in holds[0] and "joint 3" in holds[0]
    assert s.events[-1].severity == "fault"


def test_tracking_error_fault_holds_until_resumed(supervisor, robot, kinematics):
    s, holds, _, _ = supervisor
    m, r = _state(robot, kinematics, error=0.05)
    s(m, r, np.zeros(6))
    assert s.fault is not None and "tracking_fault" in s.fault and "0.0500 rad" in s.fault
    s(m, r, np.zeros(6))
    assert len(holds) == 1  # one fault, one hold
    s.resume()
    assert s.fault is None and s.events[-1].kind == "resume"


def test_saturation_and_joint_limit_are_flagged_once_when_they_start(supervisor, robot, kinematics):
    s, _, _, _ = supervisor
    m, r = _state(robot, kinematics)
    tau = np.zeros(6)
    tau[1] = 1.5 * robot.drive.torque_limit[1]
    for _ in range(5):
        s(m, r, tau)
    saturation = [e for e in s.events if e.kind == "saturation"]
    assert len(saturation) == 1 and "joint 2" in saturation[0].message and "N m" in saturation[0].message
    q = m.q.copy()
    q[0] = robot.joint_upper[0] - np.radians(1.0)
    s(Measurement(0.6, q, np.zeros(6)), JointReference(q, np.zeros(6), np.zeros(6), np.zeros(3)), np.zeros(6))
    assert [e for e in s.events if e.kind == "joint_limit"][0].message.startswith("joint 1")


def test_saturation_and_joint_limit_flags_rearm_once_they_end(supervisor, robot, kinematics):
    """A flag that ended and starts again is logged again: once per episode, not once per run."""
    s, _, _, _ = supervisor
    m, r = _state(robot, kinematics)
    over = np.zeros(6)
    over[1] = 1.5 * robot.drive.torque_limit[1]
    near = m.q.copy()
    near[0] = robot.joint_upper[0] - np.radians(1.0)  # within the 3 deg margin
    at_near = (Measurement(0.6, near, np.zeros(6)), JointReference(near, np.zeros(6), np.zeros(6), np.zeros(3)))
    for _ in range(3):  # three episodes: each starts, lasts two steps, ends
        s(m, r, over)
        s(m, r, over)
        s(m, r, np.zeros(6))
        s(*at_near, np.zeros(6))
        s(*at_near, np.zeros(6))
        s(m, r, np.zeros(6))
    assert sum(e.kind == "saturation" for e in s.events) == 3
    assert sum(e.kind == "joint_limit" for e in s.events) == 3


def test_a_tripped_watchdog_is_cleared_by_the_next_input_and_says_so(supervisor):
    s, _, clock, _ = supervisor
    s.master_input(dragging=True)
    s.master_lost("client 3 disconnected")
    assert s.watchdog_tripped
    assert s.master_input(dragging=True) is False  # the caller re-anchors
    assert not s.watchdog_tripped and s.drag_active
    assert s.events[-1].kind == "watchdog_clear" and "re-anchors" in s.events[-1].message
    assert s.master_input(dragging=True) is True  # nothing to clear the second time: not logged again
    assert sum(e.kind == "watchdog_clear" for e in s.events) == 1
    s.master_lost("client 3 disconnected")  # and the cleared watchdog trips again
    assert s.watchdog_tripped and sum(e.kind == "watchdog" for e in s.events) == 2


def test_rcm_alarm_has_hysteresis(supervisor, robot, kinematics):
    s, _, _, rcm = supervisor
    m, r = _state(robot, kinematics)
    for value, alarm in ((0.0015, False), (0.0025, True), (0.0015, True), (0.0005, False)):
        rcm["value"] = value
        s(m, r, np.zeros(6))
        assert s.rcm_alarm is alarm


def test_watchdog_trips_on_a_frozen_or_lost_master_not_on_a_resting_hand(supervisor):
    s, _, clock, _ = supervisor
    s.master_input(dragging=False)
    clock.now += 60.0
    assert not s.master_stale()  # no drag: stale input is fine
    s.master_input(dragging=True)
    clock.now += 5.0
    assert not s.master_stale()  # a hand resting 5 s mid-drag sends nothing, and is no fault
    clock.now += 5.5
    assert s.master_stale() and s.events[-1].kind == "watchdog"  # 10.5 s of silence: a frozen page
    assert s.master_stale() and sum(e.kind == "watchdog" for e in s.events) == 1  # logged once
    assert s.master_input(dragging=True) is False  # the caller must re-anchor
    assert not s.master_stale()
    s.master_lost("client 3 disconnected")  # the page went away mid-drag: at once
    assert s.watchdog_tripped and "client 3 disconnected" in s.events[-1].message
    assert not s.drag_active


def test_bad_limits_are_refused():
    with pytest.raises(ConfigurationError, match="-1"):
        SafetyLimits(tracking_error_rad=-1.0)


def test_an_event_crosses_the_pipe_intact_and_shares_its_names():
    # The server keeps the last 500 events it unpickles from the engine: each must arrive
    # equal to what was sent, and its severity and kind must be the interned names rather
    # than one copy per event.
    sent = [SafetyEvent(0.1 * i, 1.7e9 + i, "warn" + "ing", "watch" + "dog", f"trip {i}") for i in range(3)]
    received = pickle.loads(pickle.dumps(sent))
    assert received == sent
    assert received[0].kind is received[2].kind is "watchdog"  # noqa: F632 (identity is the point)
    assert received[1].severity is "warning"  # noqa: F632
    assert not hasattr(received[0], "__dict__")


def test_an_event_takes_names_that_are_strings_of_another_type():
    event = SafetyEvent(0.0, 0.0, np.str_("info"), np.str_("control"), "took")
    assert event.severity is "info" and event.kind is "control"  # noqa: F632


def test_the_log_is_copied_whole_while_the_loop_thread_logs(supervisor):
    """A reader's copy and the loop's append never interleave: the count and the events come
    together, and an append waits while a copy holds the log (a deque appended to while it is
    copied raises "deque mutated during iteration", seen in the app's event log)."""
    import threading

    supervisor, _, _, _ = supervisor
    for i in range(3):
        supervisor.log("info", "test", f"event {i}")
    logged, events = supervisor.logged_events()
    assert logged == 3 and [e.message for e in events] == ["event 0", "event 1", "event 2"]
    events.clear()  # a copy: the log keeps its events
    assert len(supervisor.logged_events()[1]) == 3
    with supervisor.events_lock:  # a reader is copying
        writer = threading.Thread(target=supervisor.log, args=("info", "test", "event 3"))
        writer.start()
        writer.join(timeout=0.2)
        assert writer.is_alive() and supervisor.events_logged == 3  # the append waits for the copy
    writer.join(timeout=5.0)
    assert not writer.is_alive() and supervisor.logged_events()[0] == 4
