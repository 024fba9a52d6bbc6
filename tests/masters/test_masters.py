"""The masters, tested with recorded device readings (no device can be attached on these machines).

The readings are in the shapes the device libraries return: pyspacemouse's state tuple
(``t, x, y, z, roll, pitch, yaw, buttons``) and pygame's axis and button lists; they go through
the library's own objects, from the device mapping to the setpoints sent over the API.
"""

import sys
import types
from collections import namedtuple

import numpy as np
import pytest

from telemanip.masters import DeviceReading, MasterLoop, RateControl
from telemanip.masters.gamepad import open_gamepad
from telemanip.masters.gamepad import reading_of as gamepad_reading
from telemanip.masters.master_loop import MAX_LEAD_M
from telemanip.masters.rate_control import MAX_SPEED, dead_zone
from telemanip.masters.spacemouse import DeviceMissingError
from telemanip.masters.spacemouse import reading_of as spacemouse_reading

#: pyspacemouse's state, as its read() returns it.
SpaceMouseState = namedtuple("SpaceMouseState", "t x y z roll pitch yaw buttons")

#: A recording: at rest (sensor noise inside the dead zone), a push right, a push right and up
#: (diagonal), forward (insert) with the clutch held, then a twist with the roll button.
RECORDED = [
    SpaceMouseState(0.00, 0.04, -0.03, 0.02, 0.0, 0.01, -0.05, [0, 0]),
    SpaceMouseState(0.01, 1.00, 0.00, 0.00, 0.0, 0.00, 0.00, [0, 0]),
    SpaceMouseState(0.02, 1.00, 0.00, 1.00, 0.0, 0.00, 0.00, [0, 0]),
    SpaceMouseState(0.03, 0.00, 0.80, 0.00, 0.0, 0.00, 0.00, [1, 0]),
    SpaceMouseState(0.04, 0.00, 0.00, 0.00, 0.0, 0.00, 0.55, [0, 1]),
]


def test_the_dead_zone_reads_zero_and_full_deflection_reads_one():
    assert dead_zone(0.09, 0.1) == 0.0 and dead_zone(-0.1, 0.1) == 0.0
    assert dead_zone(1.0, 0.1) == 1.0 and dead_zone(-1.0, 0.1) == -1.0
    assert dead_zone(0.55, 0.1) == pytest.approx(0.5) and dead_zone(3.0, 0.1) == 1.0


def test_a_recorded_spacemouse_session_maps_to_picture_velocities():
    control = RateControl(dead_zone=0.1)
    commands = [control.command(spacemouse_reading(state)) for state in RECORDED]
    velocity, roll = commands[0]
    assert not velocity.any() and roll == 0.0  # at rest inside the dead zone
    velocity, _ = commands[1]
    assert velocity == pytest.approx([MAX_SPEED, 0.0, 0.0])  # right in the picture, at the cap
    velocity, _ = commands[2]
    assert np.linalg.norm(velocity) == pytest.approx(MAX_SPEED)  # a diagonal is no faster
    assert velocity[0] > 0 and velocity[1] < 0  # right and up (the picture's y points down)
    velocity, roll = commands[3]
    assert not velocity.any() and roll == 0.0  # the clutch holds the tip
    velocity, roll = commands[4]
    assert not velocity.any() and roll == pytest.approx(0.8 * 0.5)  # the roll button: twist rolls


def test_a_recorded_gamepad_maps_as_the_spacemouse_does():
    control = RateControl()
    # pygame: left stick pushed up-left (y is down), right stick pushed up (insert), no button
    velocity, _ = control.command(gamepad_reading([-0.7, -0.7, 0.0, 0.0, 0.0, 0.0], [0] * 8))
    assert velocity[0] < 0 and velocity[1] < 0 and velocity[2] == 0.0
    velocity, _ = control.command(gamepad_reading([0.0, 0.0, 0.0, 0.0, -1.0, 0.0], [0] * 8))
    assert velocity == pytest.approx([0.0, 0.0, MAX_SPEED])
    held = gamepad_reading([1.0, 0.0, 0.0, 0.0, 0.0, 0.0], [0, 0, 0, 0, 1, 0])
    assert held.clutch and not control.command(held)[0].any()


class RecordingArm:
    """An API client's stand-in that records what a master sends (the engine is the setpoint's source)."""

    name = "ECM"

    def __init__(self, setpoint, orientation):
        self.setpoint, self.orientation = np.array(setpoint, float), list(orientation)
        self.sent: list[tuple[np.ndarray, list]] = []
        self.events: list[str] = []

    def take_control(self):
        self.events.append("take")

    def setpoint_cp(self):
        return self.setpoint.copy(), np.array(self.orientation)

    def servo_cp(self, position, orientation=None):
        self.sent.append((np.array(position, float), orientation))

    def hold(self):
        self.events.append("hold")

    def release_control(self):
        self.events.append("release")


def test_the_master_loop_integrates_in_the_scopes_frame_and_never_winds_up():
    # the scope turned 90 deg about the trocar's z: the picture's right is the trocar's +y
    c = s = np.sqrt(0.5)
    arm = RecordingArm([0.0, 0.0, 0.1], [0.0, 0.0, s, c])
    readings = iter([DeviceReading(right=1.0)] * 10)
    loop = MasterLoop(arm, lambda: next(readings), RateControl(), rate_hz=100.0)
    loop.start()
    for _ in range(10):
        loop.step()
    moved = arm.sent[-1][0] - [0.0, 0.0, 0.1]
    assert moved == pytest.approx([0.0, MAX_SPEED * 0.1, 0.0], abs=1e-12)  # 50 mm/s for 0.1 s along the picture's right
    # the engine holds the tip back (a limit): the target stays within MAX_LEAD_M of the setpoint
    readings = iter([DeviceReading(right=1.0)] * 100)
    for _ in range(100):
        loop.step()
    assert np.linalg.norm(arm.sent[-1][0] - arm.setpoint) == pytest.approx(MAX_LEAD_M)


def test_a_master_run_takes_and_gives_back_control():
    arm = RecordingArm([0.0, 0.0, 0.1], [0.0, 0.0, 0.0, 1.0])
    sent = MasterLoop(arm, lambda: DeviceReading(), rate_hz=200.0).run(seconds=0.05)
    assert sent > 0 and arm.events == ["take", "hold", "release"]


def test_no_gamepad_attached_is_one_message_naming_what_was_looked_for(monkeypatch):
    fake = types.ModuleType("pygame")
    fake.init = lambda: None
    fake.joystick = types.SimpleNamespace(init=lambda: None, get_count=lambda: 0)
    monkeypatch.setitem(sys.modules, "pygame", fake)
    with pytest.raises(
        DeviceMissingError, match=r"looked for a gamepad or joystick \(through pygame\): none is attached"
    ):
        open_gamepad()
