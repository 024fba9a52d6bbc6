"""The live reference with the patient's stages: master-to-robot latency, scope roll, virtual fixture."""

import numpy as np
import pytest
import trimesh

from telemanip.engine.fixture import VirtualFixture
from telemanip.engine.live_reference import TeleopReference
from telemanip.model.anatomy import build_anatomy
from telemanip.model.distance_grid import GRID_ERROR, default_grid
from telemanip.sim.latency import DelayLine, LinkSettings

DT = 1e-3


def run(reference, steps, events=None):
    out = []
    for k in range(1, steps + 1):
        if events and k in events:
            events[k](reference)
        out.append(reference.at(k))
    return out


@pytest.mark.parametrize(("cycle", "latency_ms"), [(1, 0), (1, 37), (1, 150), (4, 0), (4, 36), (4, 148)])
def test_latency_delays_a_master_step_by_exactly_that_in_the_reference(kinematics, cycle, latency_ms):
    """A step of the master target at step 20 shows in the arm's reference exactly L ms later (with an
    interpolation cycle, L a whole number of cycles: the knots fall on the same steps of the motion)."""
    plain = TeleopReference(kinematics, DT, interpolation_steps=cycle)
    delayed = TeleopReference(kinematics, DT, interpolation_steps=cycle)
    delayed.link = DelayLine(LinkSettings(latency=latency_ms * 1e-3), initial=(delayed.target, 0.0))
    goal = plain.target + np.array([0.004, -0.003, 0.002])
    step = {20: lambda r: r.set_target(goal)}
    a = run(plain, 600, dict(step))
    b = run(delayed, 600 + latency_ms, dict(step))
    shift = latency_ms
    for k in range(600):
        assert np.array_equal(b[k + shift].q, a[k].q)
        assert np.array_equal(b[k + shift].qd, a[k].qd)
    for k in range(shift + 19):
        assert np.array_equal(b[k].q, b[0].q)  # nothing moves before the delayed step arrives


def test_roll_moves_only_the_roll(kinematics):
    q = kinematics.home()
    tip, rcm = kinematics.tip_and_rcm(q)
    for angle in (0.4, -0.9, 1.5):
        q_rolled, refused = kinematics.roll_about_shaft(q, angle)
        assert refused is None
        tip_rolled, rcm_rolled = kinematics.tip_and_rcm(q_rolled)
        assert np.abs(tip_rolled - tip).max() < 1e-9
        assert rcm_rolled < 1e-9 and rcm < 1e-9
        turned = kinematics.roll_angle(q_rolled) - kinematics.roll_angle(q)
        assert np.angle(np.exp(1j * (turned - angle))) == pytest.approx(0.0, abs=1e-9)


def test_spin_direction_rolls_at_unit_rate_without_moving_the_tip(kinematics):
    q = kinematics.home()
    n = kinematics.spin_direction(q)
    h = 1e-6
    tip_plus, _ = kinematics.tip_and_rcm(q + h * n)
    tip_minus, _ = kinematics.tip_and_rcm(q - h * n)
    rate = (kinematics.roll_angle(q + h * n) - kinematics.roll_angle(q - h * n)) / (2 * h)
    assert rate == pytest.approx(1.0, abs=1e-6)
    assert np.abs(tip_plus - tip_minus).max() / (2 * h) < 1e-6


def test_roll_refused_at_a_joint_limit_names_it(kinematics):
    q = kinematics.home()
    for _ in range(40):  # keep rolling one way: joint 6 (+-266 deg) runs out first
        q_new, refused = kinematics.roll_about_shaft(q, 0.5)
        if refused is not None:
            break
        q = q_new
    assert refused == "joint_limit" and np.array_equal(q_new, q)
    assert np.all(q <= kinematics.robot.joint_upper) and np.all(q >= kinematics.robot.joint_lower)


@pytest.mark.parametrize("cycle", [1, 4])
def test_live_roll_turns_the_scope_and_keeps_the_tip(kinematics, cycle):
    reference = TeleopReference(kinematics, DT, interpolation_steps=cycle)
    start = reference.at(0)
    roll0 = kinematics.roll_angle(start.q)
    samples = run(reference, 3000, {10: lambda r: r.add_roll(0.5)})
    end = samples[-1]
    assert reference.roll == 0.5 and reference.roll_filter.velocity[0] == 0.0  # settled, and the roll stops
    assert kinematics.roll_angle(end.q) - roll0 == pytest.approx(0.5, abs=1e-6)
    for sample in samples[::50]:
        tip, rcm = kinematics.tip_and_rcm(sample.q)
        assert np.abs(tip - start.tip).max() < 1e-9 and rcm < 1e-9
    # the velocity reference is the rate of the position reference. Solved every step, the filter steps its
    # position by dt times its new velocity (semi-implicit Euler), so the backward difference matches it; the
    # interpolation cycle's quintic matches the mean of the two steps' velocities (trapezoid rule, to
    # dt^2 / 12 |d3q/dt3|, bounded by twice the largest rate of qdd over the window: the speed clip makes it large)
    for k in range(200, 800, 100):
        fd = (samples[k].q - samples[k - 1].q) / DT
        if cycle == 1:
            assert np.abs(fd - samples[k].qd).max() < 1e-5 * np.abs(samples[k].qd).max()
        else:
            jerk = np.abs(np.diff([s.qdd for s in samples[k - 5 : k + 5]], axis=0)).max() / DT
            assert np.abs(fd - 0.5 * (samples[k].qd + samples[k - 1].qd)).max() <= DT**2 / 6 * jerk + 1e-12


@pytest.mark.parametrize("cycle", [1, 4])
def test_live_fixture_keeps_the_reference_tip_off_the_tissue(kinematics, cycle):
    anatomy = build_anatomy(0)
    reference = TeleopReference(kinematics, DT, interpolation_steps=cycle)
    reference.fixture = VirtualFixture(default_grid())
    events = []
    reference.on_event = lambda kind, message: events.append(kind)
    # the handle sends the tip 60 mm straight down, into the bowel
    samples = run(reference, 4000, {5: lambda r: r.set_target(r.target + np.array([0.0, 0.0, 0.06]))})
    tips = np.array([s.tip for s in samples[::3]])  # knots and the samples between them
    _, distance, _ = trimesh.proximity.closest_point(anatomy.combined_mesh(), tips)
    assert not anatomy.in_tissue(tips).any()
    assert distance.min() >= 0.005 - GRID_ERROR
    assert events == ["fixture"] and reference.fixture_hits == 1
    assert "fixture" in reference.limits_acted


def test_a_live_roll_the_wrist_cannot_make_is_named_and_does_not_wind_up(kinematics, monkeypatch):
    """The roll refused for "workspace": the reference says roll_workspace, keeps its joints, forgets the command."""
    reference = TeleopReference(kinematics, DT)
    start = reference.at(0)
    monkeypatch.setattr(reference.kinematics, "roll_about_shaft", lambda q, angle: (q.copy(), "workspace"))
    samples = run(reference, 20, {1: lambda r: r.add_roll(0.5)})
    assert "roll_workspace" in reference.limits_acted
    assert reference.roll == 0.0 and reference._roll_command == 0.0  # the command waits at the limit
    np.testing.assert_allclose(samples[-1].q, start.q, atol=1e-12)
    monkeypatch.undo()
    later = run(reference, 200)  # the refused 0.5 rad does not come back once the roll could be made
    assert reference.roll == 0.0 and kinematics.roll_angle(later[-1].q) == pytest.approx(
        kinematics.roll_angle(start.q), abs=1e-9
    )


def test_the_fixture_queries_the_grid_skips_change_nothing(kinematics, monkeypatch):
    """The grid is asked only where the command may be within the margin (GRID_LIPSCHITZ's bound): the
    reference is bit for bit the one of a fixture asked at every step, down into the bowel and along it."""
    import telemanip.engine.live_reference as live_reference

    def samples(lipschitz):
        monkeypatch.setattr(live_reference, "GRID_LIPSCHITZ", lipschitz)
        reference = TeleopReference(kinematics, DT)
        reference.fixture = VirtualFixture(default_grid())
        asked = []
        project = reference.fixture.project
        reference.fixture.project = lambda p: asked.append(1) or project(p)
        down = {5: lambda r: r.set_target(r.target + np.array([0.0, 0.0, 0.06]))}
        along = {
            1500 + 40 * i: (lambda r, i=i: r.set_target(r.target + np.array([0.002, 0.001, 0.0]))) for i in range(20)
        }
        return run(reference, 3000, {**down, **along}), len(asked), reference.fixture_hits

    skipping, asked_skipping, hits = samples(live_reference.GRID_LIPSCHITZ)
    every, asked_every, hits_every = samples(float("inf"))  # room 0: the grid asked at every control step
    for a, b in zip(skipping, every, strict=True):
        assert np.array_equal(a.q, b.q) and np.array_equal(a.qd, b.qd) and np.array_equal(a.tip, b.tip)
    assert hits == hits_every >= 1
    assert asked_every >= 3000 and asked_skipping < asked_every - 300  # queries were skipped in the free space
