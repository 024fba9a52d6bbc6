"""Headless path replays over a delayed link: the reference is the plain one shifted by the latency."""

import json

import numpy as np
import pytest

from telemanip.cli import main
from telemanip.studies.experiment import ExperimentConfig, build_simulation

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
