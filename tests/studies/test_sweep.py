"""Robustness sweeps: the same numbers on every backend, resumable, and a killed sweep loses nothing done."""

import csv
import os
import signal
import subprocess
import sys
import time

import pytest

from telemanip.cli import main
from telemanip.errors import ConfigurationError
from telemanip.studies.sweep import COLUMNS, ResultsFile, make_grid, run_sweep, summarise

GRID = {"laws": ["pd_ctc", "afsmc_ctc"], "uncertainties": [0.0, 0.2], "amplitudes": [1.0], "seeds": 2, "duration": 0.5}


def _rows(folder):
    with open(folder / "trials.csv") as stream:
        rows = list(csv.DictReader(stream))
    return {row["trial"]: {k: v for k, v in row.items() if k != "wall_time_s"} for row in rows}, len(rows)


def test_serial_and_two_local_workers_give_identical_rows(tmp_path):
    trials = make_grid(**GRID)
    run_sweep(trials, tmp_path / "serial", workers=1)
    run_sweep(trials, tmp_path / "pool", workers=2)
    serial, n_serial = _rows(tmp_path / "serial")
    pool, n_pool = _rows(tmp_path / "pool")
    assert n_serial == n_pool == len(trials) == 8
    assert serial == pool


def test_ray_backend_gives_the_same_rows(tmp_path):
    if os.environ.get("CI", "").lower() != "true":
        pytest.importorskip("ray")
    trials = make_grid(**GRID)
    run_sweep(trials, tmp_path / "serial", workers=1)
    run_sweep(trials, tmp_path / "ray", workers=2, backend="ray")
    assert _rows(tmp_path / "serial")[0] == _rows(tmp_path / "ray")[0]


def test_a_rerun_skips_finished_trials(tmp_path):
    trials = make_grid(**GRID)
    first = run_sweep(trials, tmp_path, workers=2)
    before = (tmp_path / "trials.csv").read_bytes()
    second = run_sweep(trials, tmp_path, workers=2)
    assert (first["ran"], first["skipped"]) == (8, 0)
    assert (second["ran"], second["skipped"]) == (0, 8)
    assert (tmp_path / "trials.csv").read_bytes() == before
    summary = summarise(tmp_path)
    assert [(e["law"], e["uncertainty"], e["trials"]) for e in summary] == [
        ("afsmc_ctc", 0.0, 2),
        ("afsmc_ctc", 0.2, 2),
        ("pd_ctc", 0.0, 2),
        ("pd_ctc", 0.2, 2),
    ]
    assert all(e["tip_max_mm_median"] <= e["tip_max_mm_p95"] <= e["tip_max_mm_worst"] for e in summary)


def test_a_sweep_killed_midway_and_rerun_has_every_trial_exactly_once(tmp_path):
    out = tmp_path / "killed"
    command = [sys.executable, "-m", "telemanip.cli", "sweep", "--laws", "pd_ctc,smc_ctc", "--uncertainty", "0,0.1,0.2"]
    command += ["--seeds", "3", "--duration", "0.5", "--workers", "2", "--out", str(out), "--quiet"]
    process = subprocess.Popen(command, start_new_session=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:  # wait for a few rows, then kill the whole process group
        if (out / "trials.csv").exists() and len((out / "trials.csv").read_text().splitlines()) > 4:
            break
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    with open(out / "trials.csv", "a") as stream:
        stream.write("pd_ctc|u=0|a=1|s=0|d=0.5,pd_ctc,0")  # a row the kill cut short
    done_before = len(ResultsFile(out / "trials.csv").done)
    assert 0 < done_before < 18
    assert main(command[3:]) == 0
    rows, count = _rows(out)
    assert count == len(rows) == 18  # every trial, none twice, the cut line gone
    with open(out / "trials.csv") as stream:
        assert next(csv.reader(stream)) == list(COLUMNS)


def test_bad_grid_values_are_refused():
    with pytest.raises(ConfigurationError, match="nope"):
        make_grid(["nope"], [0.0], [1.0], 1, 1.0)
    with pytest.raises(ConfigurationError, match="1.5"):
        make_grid(["pd_ctc"], [1.5], [1.0], 1, 1.0)
