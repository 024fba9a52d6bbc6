"""The instruments in a session: checked targets, the port's limits and the fixture, a hand's speed."""

import math

import numpy as np
import pytest

from telemanip.engine.instruments import MAX_HAND_SPEED, START_SPREAD, Instruments
from telemanip.engine.patient import default_patient
from telemanip.errors import ConfigurationError
from telemanip.model.distance_grid import GRID_ERROR
from telemanip.model.instruments import MAX_JAW_ANGLE, PORT_AIM


@pytest.fixture(scope="module")
def patient():
    return default_patient()


@pytest.fixture
def instruments(patient):
    return Instruments.of_patient(patient)


def test_the_tools_start_apart_about_the_ports_aim_clear_of_tissue(instruments, patient):
    right, left = instruments.tips()
    assert np.linalg.norm(right - left) == pytest.approx(START_SPREAD)
    assert np.allclose(0.5 * (right + left), PORT_AIM)
    assert min(patient.fixture.distance(p) for p in (right, left)) > patient.fixture.margin


def test_a_bad_target_is_refused_and_nothing_moves(instruments):
    arm = instruments["PSM1"]
    before = arm.target.copy()
    for bad in ([np.nan, 0.0, 0.1], [0.0, 0.1], "here"):
        with pytest.raises(ConfigurationError, match="PSM1 target"):
            arm.set_target(bad)
    with pytest.raises(ConfigurationError, match="PSM1 roll"):
        arm.set_target(before, roll=math.inf)
    with pytest.raises(ConfigurationError, match="no instrument 'PSM3'; known: PSM1, PSM2"):
        instruments["PSM3"]
    assert np.array_equal(arm.target, before)


def test_a_target_inside_tissue_is_kept_the_margin_away_and_the_tip_never_enters_on_its_way(instruments, patient):
    arm = instruments["PSM2"]
    grid, margin = patient.grid, patient.fixture.margin
    floor = np.array([0.0, 0.0, 0.17])  # 10 mm inside a bowel loop
    assert grid.sample(floor)[0] < 0.0
    arm.set_target(floor)
    assert arm.fixture_acting
    # the fixture's guarantee (docs/patient.md): the margin less the grid's stated error
    assert patient.fixture.distance(arm.target) >= margin - GRID_ERROR
    nearest = np.inf
    for _ in range(400):  # 4 s at 100 Hz: far more than the way takes at the hand's speed
        before = arm.tip.copy()
        instruments.step(0.01)
        assert np.linalg.norm(arm.tip - before) <= MAX_HAND_SPEED * 0.01 + 1e-12
        nearest = min(nearest, grid.sample(arm.tip)[0])
    assert np.array_equal(arm.tip, arm.target)
    assert nearest >= margin - GRID_ERROR


def test_limits_are_named_per_instrument(instruments):
    arm = instruments["PSM1"]
    acted = arm.set_target(arm.port.pivot + 0.5 * arm.port.axis, jaw=2.0)
    assert "insertion" in acted and "jaw" in acted
    assert arm.jaw == MAX_JAW_ANGLE
    assert any(name.startswith("PSM1 ") for name in instruments.limits_acted())
    arm.set_target(PORT_AIM, jaw=0.2)
    assert arm.limits_acted == () and arm.jaw == 0.2
