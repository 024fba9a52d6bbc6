"""Headless path replays over a delayed link: the reference is the plain one shifted by the latency."""

import json

import numpy as np
import pytest

from telemanip.cli import main
from telemanip.sim.latency import DelayedTrajectory
from telemanip.studies.experiment import ExperimentConfig, build_simulation, make_trajectory

PATH_CSV = "t,x,y,z\n0,0,0,0.1\n0.4,0.008,0,0.1\n0.8,0.008,0.006,0.105\n1.2,0,0.006,0.1\n"


@pytest.fixture
def path_file(tmp_path):
    path = tmp_path / "path.csv"
    path.write_text(PATH_CSV)
    return str(path)


def test_latency_shifts_the_arms_reference_by_exactly_the_latency(path_file):
    plain = build_simulation(ExperimentConfig(scenario="path", path=path_file, duration=1.5))
    delayed = build_simulation(ExperimentConfig(scenario="path", path=path_file, duration=1.5, latency_ms=150))
    for k in range(0, 1500, 3):
        expected = plain.reference.at(max(0, k - 150))
        got = delayed.reference.at(k)
        assert np.array_equal(got.q, expected.q)
        assert np.array_equal(got.qd, expected.qd) or k < 150


def test_cli_runs_a_jittery_lossy_replay_and_records_the_link(path_file, capsys):
    arguments = ["run", "--scenario", "path", "--path", path_file, "--duration", "1.5"]
    link = ["--latency-ms", "150", "--jitter-ms", "20", "--loss", "0.01", "--json", "-", "--quiet"]
    assert main(arguments + link) == 0
    record = json.loads(capsys.readouterr().out)
    configuration = record["configuration"]
    assert (configuration["latency_ms"], configuration["jitter_ms"], configuration["loss"]) == (150.0, 20.0, 0.01)
    assert np.isfinite(record["tip_error_max_mm"])
    # what the recorded configuration makes the arm receive: the run's own link, rebuilt from its record
    fields = ("scenario", "path", "duration", "latency_ms", "jitter_ms", "loss", "seed")
    trajectory = make_trajectory(ExperimentConfig(**{name: configuration[name] for name in fields}))
    assert isinstance(trajectory, DelayedTrajectory)
    # loss: a binomial count of the link's packets, within 4 standard deviations of loss * packets
    n, p = trajectory.packets, 0.01
    assert abs(trajectory.lost - n * p) < 4.0 * np.sqrt(n * p * (1 - p)), (trajectory.lost, n)
    # jitter: with a fixed 150 ms the arm would hold packet t - 150 ms at every instant t (loss
    # alone changes 1 % of instants: a lost packet is held over); with a 20 ms (20-packet) spread
    # the newest packet arrived is the one sent latest among those that came early, so it is
    # almost never the 150 ms one (seed 0: never; it was sent 87-143 ms before)
    steps = np.arange(150, 1500)
    fixed = steps - 150  # [packets] at 1 kHz, one per control step
    held = np.array([trajectory.received_index(1e-3 * k) for k in steps])
    assert np.mean(held != fixed) > 0.5
    # and the arm never holds a packet sent after it or one older than the largest credible delay
    assert np.all(held <= steps) and np.all(held >= steps - 150 - 6 * 20)


@pytest.mark.parametrize(
    ("extra", "named"),
    [(["--latency-ms", "600"], "600"), (["--loss", "1.2"], "1.2"), (["--jitter-ms", "-5"], "-5")],
)
def test_bad_link_values_exit_2_naming_them(path_file, capsys, extra, named):
    assert main(["run", "--scenario", "path", "--path", path_file, "--quiet"] + extra) == 2
    error = capsys.readouterr().err
    assert named in error and len(error.strip().splitlines()) == 1


def test_latency_needs_the_path_scenario(capsys):
    assert main(["run", "--latency-ms", "100", "--quiet"]) == 2
    assert "--scenario path" in capsys.readouterr().err
