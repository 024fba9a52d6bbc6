"""Run a recorded session log's master input again, headless, and compare with what was logged.

The log's metadata holds the run's :class:`ExperimentConfig`; the master input is the
attached master path (``master_path.csv``, written by ``telemanip run --log``) or, for
a log without it (a live session), the ``/master`` topic, splined as a path. The
replay records itself the same way and compares joint angles and tip positions at the
logged instants. A headless run is deterministic, so its replay matches it exactly;
a live session's replay differs by what the live path did that a path replay does not
(the tremor filter, the fixture, the operator's pauses).
"""

import csv
import io
import math
import tempfile
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np

from telemanip.errors import ConfigurationError
from telemanip.loop.session_log import SessionLog, SessionRecorder, read_session_log
from telemanip.sim.servo import ServoConfig
from telemanip.studies.experiment import ExperimentConfig, build_simulation

#: Name of the attachment that carries the master path of a headless run.
MASTER_PATH_ATTACHMENT = "master_path.csv"


@dataclass(frozen=True)
class ReplayComparison:
    """How a replay differs from its log.

    Attributes:
        samples: logged instants compared.
        joint_difference_max_rad: largest |q_replay - q_logged| over joints and instants [rad].
        tip_difference_max_mm: largest distance between replayed and logged tips [mm].
        logged_tip_error_max_mm: largest tip error in the log [mm].
        replay_tip_error_max_mm: largest tip error of the replay [mm].
        source: ``"attachment"`` (the exact master path) or ``"master topic"``.
    """

    samples: int
    joint_difference_max_rad: float
    tip_difference_max_mm: float
    logged_tip_error_max_mm: float
    replay_tip_error_max_mm: float
    source: str

    def format(self) -> str:
        """A readable summary, units on every number."""
        return (
            f"replayed {self.samples} logged samples from the {self.source}: "
            f"largest joint difference {self.joint_difference_max_rad:.3e} rad, "
            f"largest tip difference {self.tip_difference_max_mm:.4f} mm; "
            f"max tip error logged {self.logged_tip_error_max_mm:.4f} mm, "
            f"replayed {self.replay_tip_error_max_mm:.4f} mm"
        )


def master_path_csv(log: SessionLog) -> str:
    """The ``/master`` topic as a ``t,x,y,z`` CSV (times from the first sample) [s, m]."""
    times = log.times("/master")
    if len(times) < 2:
        raise ConfigurationError("the session log has no master input to replay (fewer than 2 /master messages)")
    targets = log.column("/master", "target")
    stream = io.StringIO()
    writer = csv.writer(stream)
    writer.writerow(["t", "x", "y", "z"])
    for t, (x, y, z) in zip(times - times[0], targets, strict=True):
        writer.writerow([f"{t:.6f}", f"{x:.9f}", f"{y:.9f}", f"{z:.9f}"])
    return stream.getvalue()


def _config(log: SessionLog, path: str) -> ExperimentConfig:
    known = {f.name for f in fields(ExperimentConfig)}
    values = {k: v for k, v in log.configuration.items() if k in known}
    if "disturbance_amplitude" in values:
        values["disturbance_amplitude"] = tuple(values["disturbance_amplitude"])
    if "servo" in values:
        values["servo"] = ServoConfig.from_dict(values["servo"])
    values.update(scenario="path", path=path)
    times = log.times("/joint_states")
    if len(times):
        values["duration"] = float(times[-1]) + 1e-3
    return ExperimentConfig(**values)


@dataclass(frozen=True, eq=False)
class ReplayRun:
    """A log and its replay, sample by sample at the logged instants.

    Attributes:
        t: the logged instants compared [s].
        logged_q: (n, 6) logged joint angles [rad].
        replay_q: (n, 6) replayed joint angles [rad].
        logged_tip: (n, 3) logged tip positions, trocar frame [m].
        replay_tip: (n, 3) replayed tip positions [m].
        logged_tip_error_mm: (n,) logged tip error [mm].
        replay_tip_error_mm: (n,) replayed tip error [mm].
        logged_tip_error_max_mm: largest tip error of the whole log [mm].
        source: ``"attachment"`` (the exact master path) or ``"master topic"``.
        config: the run replayed (the log's, with the overrides).
    """

    t: np.ndarray
    logged_q: np.ndarray
    replay_q: np.ndarray
    logged_tip: np.ndarray
    replay_tip: np.ndarray
    logged_tip_error_mm: np.ndarray
    replay_tip_error_mm: np.ndarray
    logged_tip_error_max_mm: float
    source: str
    config: ExperimentConfig

    def comparison(self) -> ReplayComparison:
        """The summary: largest differences and tip errors."""
        return ReplayComparison(
            samples=len(self.t),
            joint_difference_max_rad=float(np.abs(self.replay_q - self.logged_q).max()),
            tip_difference_max_mm=1e3 * float(np.linalg.norm(self.replay_tip - self.logged_tip, axis=1).max()),
            logged_tip_error_max_mm=self.logged_tip_error_max_mm,
            replay_tip_error_max_mm=float(self.replay_tip_error_mm.max()) if len(self.t) else math.nan,
            source=self.source,
        )


def replay_run(source: str | bytes, **overrides) -> ReplayRun:
    """Replay a session log's master input, with ``overrides`` of its run (e.g. ``controller="smc_ctc"``).

    Args:
        source: the log (path or bytes).
        **overrides: :class:`ExperimentConfig` fields to change from the logged run's.
    """
    log = read_session_log(source)
    logged_t = log.times("/joint_states")
    if len(logged_t) == 0:
        raise ConfigurationError("the session log has no /joint_states to compare with")
    if MASTER_PATH_ATTACHMENT in log.attachments:
        text, origin = log.attachments[MASTER_PATH_ATTACHMENT].decode(), "attachment"
    else:
        text, origin = master_path_csv(log), "master topic"
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "master_path.csv"
        path.write_text(text)
        config = replace(_config(log, str(path)), **overrides)
        simulation = build_simulation(config)
        rate = 1.0 / float(np.median(np.diff(logged_t))) if len(logged_t) > 1 else 100.0
        recorder = SessionRecorder(simulation, rate_hz=min(rate, 1.0 / config.dt)).attach()
        simulation.run(config.duration)
    replay = recorder.record()
    replay_t = replay.t
    index = np.searchsorted(replay_t, logged_t - 1e-9)
    keep = index < len(replay_t)
    matched = index[keep]
    if not np.allclose(replay_t[matched], logged_t[keep], atol=1e-9):
        raise ConfigurationError("the replay's sample times do not meet the log's (a different control period?)")
    replay_q = replay.q[matched]
    kinematics = simulation.kinematics
    replay_tip = np.array([kinematics.tip_and_rcm(q)[0] for q in replay_q]).reshape(-1, 3)
    return ReplayRun(
        t=logged_t[keep],
        logged_q=log.column("/joint_states", "q")[keep],
        replay_q=replay_q,
        logged_tip=log.column("/tip", "tip")[keep],
        replay_tip=replay_tip,
        logged_tip_error_mm=log.column("/tip", "tip_error_mm")[keep],
        replay_tip_error_mm=1e3 * np.linalg.norm(replay_tip - replay.tip_desired[matched], axis=1),
        logged_tip_error_max_mm=float(log.column("/tip", "tip_error_mm").max()),
        source=origin,
        config=config,
    )


def replay(source: str | bytes) -> ReplayComparison:
    """Replay a session log's master input and compare (see the module docstring)."""
    return replay_run(source).comparison()
