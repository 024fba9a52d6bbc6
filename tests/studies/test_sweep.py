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
from telemanip.studies.experiment import ExperimentConfig
from telemanip.studies.sweep import COLUMNS, RESULTS, ResultsFile, batches_of, make_grid, run_sweep, summarise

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


def _sweep_killed_after_a_few_rows(command, out):
    """Start ``command``, kill its process group once ``out/trials.csv`` holds a few rows; the rows then done."""
    process = subprocess.Popen(command, start_new_session=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:  # wait for a few rows, then kill the whole process group
        if (out / "trials.csv").exists() and len((out / "trials.csv").read_text().splitlines()) > 4:
            break
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    return len(ResultsFile(out / "trials.csv").done) if (out / "trials.csv").exists() else 0


def test_a_sweep_killed_midway_and_rerun_has_every_trial_exactly_once(tmp_path):
    # The whole sweep takes about 0.8 s: a loaded machine can stall this process past its end
    # before the kill lands, which is no test of resuming, so that case is tried again (3 at most).
    for attempt in range(3):
        out = tmp_path / f"killed{attempt}"
        command = [sys.executable, "-m", "telemanip.cli", "sweep", "--laws", "pd_ctc,smc_ctc"]
        command += ["--uncertainty", "0,0.1,0.2", "--robots", "1", "--seeds", "3", "--duration", "0.5"]
        command += ["--workers", "2", "--out", str(out), "--quiet"]
        done_before = _sweep_killed_after_a_few_rows(command, out)
        if done_before < 18:
            break
    assert 0 < done_before < 18
    with open(out / "trials.csv", "a") as stream:
        stream.write("pd_ctc|u=0|a=1|s=0|d=0.5,pd_ctc,0")  # a row the kill cut short
    assert len(ResultsFile(out / "trials.csv").done) == done_before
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


def test_robots_and_seeds_make_the_grid_and_batches_share_a_law_and_a_robot():
    trials = make_grid(["pd_ctc", "afsmc_ctc"], [0.0, 0.2], [1.0], seeds=3, duration=0.5, robots=2)
    # per law: one robot at uncertainty 0, two at 0.2; three seeds (sine phases) each
    assert len(trials) == 2 * (1 + 2) * 3
    assert len({t.key for t in trials}) == len(trials)
    assert [t.phase for t in trials[:3]] == [0.0, trials[1].phase, trials[2].phase]
    assert 0.0 < trials[1].phase < 2 * 3.141592653589793 and trials[1].phase != trials[2].phase
    batches = batches_of(trials, batch_size=64)
    assert [len(b) for b in batches] == [3] * 6
    for batch in batches:
        assert len({(t.law, t.uncertainty, t.robot) for t in batch}) == 1
    # fewer batches than workers: the largest are halved so that every worker has one
    assert sorted(len(b) for b in batches_of(trials[:3], 64, workers=2)) == [1, 2]


def test_a_batched_sweep_writes_the_rows_of_a_sweep_run_one_trial_at_a_time(tmp_path):
    trials = make_grid(["afsmc_ctc"], [0.2], [1.0], seeds=3, duration=0.4, robots=1)
    run_sweep(trials, tmp_path / "one", workers=1, batch_size=1)
    report = run_sweep(trials, tmp_path / "batched", workers=1, batch_size=64)
    assert report["batches"] == 1
    one, _ = _rows(tmp_path / "one")
    batched, _ = _rows(tmp_path / "batched")
    assert one.keys() == batched.keys()
    for key, row in one.items():
        for column in RESULTS:
            if column != "wall_time_s":
                assert float(batched[key][column]) == pytest.approx(float(row[column]), rel=1e-9, abs=0.0), column
    assert len({row["tip_max_mm"] for row in one.values()}) == 3  # the seeds' phases really differ


def test_a_diverged_trial_is_a_row_of_infinite_errors(monkeypatch, tmp_path):
    """The sweep records a diverged trial instead of stopping (here forced: every run 'diverges')."""
    from telemanip.studies import sweep as sweep_module

    monkeypatch.setattr(sweep_module, "run_batch", lambda configs, tolerate_divergence: [None] * len(configs))
    trials = make_grid(["pd_ctc"], [0.2], [1.0], seeds=2, duration=0.1)
    run_sweep(trials, tmp_path, workers=1)
    rows, count = _rows(tmp_path)
    assert count == 2
    for row in rows.values():
        assert float(row["tip_max_mm"]) == float("inf") and float(row["saturated_fraction"]) == 1.0


def test_bad_counts_and_phases_are_refused_before_anything_is_written(tmp_path):
    with pytest.raises(ConfigurationError, match="--robots 1.5"):
        make_grid(["pd_ctc"], [0.2], [1.0], 1, 1.0, robots=1.5)
    with pytest.raises(ConfigurationError, match="--batch-size 0"):
        run_sweep(make_grid(["pd_ctc"], [0.2], [1.0], 1, 0.1), tmp_path / "out", workers=1, batch_size=0)
    assert not (tmp_path / "out").exists()
    with pytest.raises(ConfigurationError, match="sine disturbance only"):
        ExperimentConfig(disturbance="step", disturbance_phase=1.0).validate()
    with pytest.raises(ConfigurationError, match="'x' rad must be a finite number"):
        ExperimentConfig(disturbance_phase="x").validate()
    # without a sine every seed would be the same run: one seed
    assert len(make_grid(["pd_ctc"], [0.0], [0.0], 4, 1.0)) == 1


def test_a_batch_that_runs_long_is_not_silent(monkeypatch, tmp_path):
    """While a batch runs the bar is said again every few seconds (here at once), its elapsed time in it."""
    import threading

    import telemanip.loop.progress as progress
    import telemanip.studies.sweep as sweep
    from telemanip.sim.servo import ServoConfig

    monkeypatch.setattr(progress, "PROGRESS_EVERY_S", 0.01)
    heard = threading.Event()
    real = sweep.run_trials

    def slow(batch):
        assert heard.wait(60.0), "no progress line came while the batch ran"  # a guard, not a timing
        return real(batch)

    monkeypatch.setattr(sweep, "run_trials", slow)
    lines = []

    def say(line: str) -> None:
        lines.append(line)
        heard.set()

    trials = make_grid(["pd_ctc"], [0.0], [1.0], 1, 0.05, ServoConfig(), robots=1)
    run_sweep(trials, tmp_path / "sweep", workers=1, progress=say)
    assert "   0/1 trials" in lines[0] and lines[0].endswith("s so far")  # said while the only batch ran
    assert "   1/1 trials" in lines[-1]
