"""The Simulation loop: controller swap, snapshots, refusal of unreachable scenarios, NaN guard."""

import numpy as np
import pytest

from telemanip.controllers import DEFAULT_CONTROLLER, PDComputedTorque
from telemanip.errors import PlantDivergenceError, UnreachableTargetError
from telemanip.studies.experiment import ExperimentConfig, build_simulation


def test_controller_swap_keeps_the_plant_running():
    simulation = build_simulation(ExperimentConfig(duration=1.0))
    simulation.run(0.5)
    q_before, t_before = simulation.plant.q.copy(), simulation.t
    stiffer = PDComputedTorque(simulation.controller.model, Kp=3600.0, Kv=120.0)
    simulation.set_controller(stiffer)
    assert simulation.t == t_before and np.all(simulation.plant.q == q_before)
    simulation.run(0.5)
    assert simulation.plant.steps == 1000
    assert simulation.controller is stiffer


def test_snapshot_reports_state_with_units():
    simulation = build_simulation(ExperimentConfig())
    simulation.run(0.2)
    snapshot = simulation.snapshot()
    assert snapshot.t == pytest.approx(0.2)
    assert snapshot.controller == DEFAULT_CONTROLLER
    assert snapshot.tip.shape == (3,) and 0.09 < snapshot.tip[2] < 0.11  # about 100 mm deep [m]
    assert snapshot.rcm_error < 0.01
    assert snapshot.tip_error == pytest.approx(np.linalg.norm(snapshot.tip - snapshot.tip_reference))


def test_scenario_leaving_the_workspace_is_refused_before_running():
    # radius 70 mm at 100 mm depth: the start point is fine, part of the circle is not
    simulation = build_simulation(ExperimentConfig(radius=0.070, period=4.0))
    with pytest.raises(UnreachableTargetError, match=r"t = \d+\.\d+ s.*mm"):
        simulation.run(8.0)
    assert simulation.plant.steps == 0


def test_nan_from_a_controller_never_reaches_the_plant():
    simulation = build_simulation(ExperimentConfig())

    class Broken(PDComputedTorque):
        name = "broken"

        def __call__(self, measurement, reference):
            tau = super().__call__(measurement, reference)
            tau[1] = np.nan
            return tau

    simulation.set_controller(Broken(simulation.controller.model))
    with pytest.raises(PlantDivergenceError, match="broken.*joint 2"):
        simulation.step()
    assert simulation.plant.steps == 0
