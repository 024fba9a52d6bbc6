"""Run a headless run's session log (``telemanip run --log``) again and compare with what was logged.

The log's metadata holds the run's :class:`ExperimentConfig`. A circle run is replayed from
it; a path run from the attached master path (``master_path.csv``, which ``run --log``
writes), or, for a log without it, from the ``/master`` topic splined as a path. A headless
run is deterministic, so its replay from the configuration or the attachment equals it to the
last bit; the comparison says whether it does (:mod:`telemanip.loop.replay_comparison`).

An app session's log (*Download session log*, configuration scenario ``teleoperation``) is
not a headless run: :mod:`telemanip.engine.session_replay` replays it (``telemanip replay``
picks the right one).
"""

import csv
import io
import tempfile
from collections.abc import Callable
from dataclasses import fields, replace
from pathlib import Path

import numpy as np

from telemanip.errors import ConfigurationError
from telemanip.loop.replay_comparison import ReplayComparison, ReplayRun, compare_with_log
from telemanip.loop.session_log import SessionLog, SessionRecorder, read_session_log
from telemanip.sim.servo import ServoConfig
from telemanip.studies.experiment import ExperimentConfig, build_simulation

#: Name of the attachment that carries the master path of a headless run.
MASTER_PATH_ATTACHMENT = "master_path.csv"

#: The configuration's scenario in an app session's log (:mod:`telemanip.engine.session_logging`).
APP_SCENARIO = "teleoperation"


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


def _config(log: SessionLog, path: str | None) -> ExperimentConfig:
    """The logged run's configuration; a path run's path replaced by ``path``, the duration the log's."""
    known = {f.name for f in fields(ExperimentConfig)}
    values = {k: v for k, v in log.configuration.items() if k in known}
    if "disturbance_amplitude" in values:
        values["disturbance_amplitude"] = tuple(values["disturbance_amplitude"])
    if "servo" in values:
        values["servo"] = ServoConfig.from_dict(values["servo"])
    if path is not None:
        values.update(scenario="path", path=path)
    times = log.times("/joint_states")
    if len(times):
        values["duration"] = float(times[-1]) + 1e-3
    return ExperimentConfig(**values)


def as_log(source: str | bytes | SessionLog) -> SessionLog:
    """``source`` read as a session log (a path, the bytes, or a log already read)."""
    return source if isinstance(source, SessionLog) else read_session_log(source)


def replay_run(
    source: str | bytes | SessionLog, progress: Callable[[str], None] | None = None, **overrides
) -> ReplayRun:
    """Replay a headless run's log, with ``overrides`` of its run (e.g. ``controller="smc_ctc"``).

    Args:
        source: the log (path, bytes, or read).
        progress: called with a line every 2 s of wall time (simulated time, share done).
        **overrides: :class:`ExperimentConfig` fields to change from the logged run's.

    Raises:
        ConfigurationError: not a headless run's log (an app session's, or no joint states).
    """
    log = as_log(source)
    if log.configuration.get("scenario") == APP_SCENARIO:
        raise ConfigurationError(
            "this is an app session's log (scenario teleoperation): telemanip replay replays it "
            "(telemanip.engine.session_replay.replay_session), not a headless run's replay"
        )
    if len(log.times("/joint_states")) == 0:
        raise ConfigurationError("the session log has no /joint_states to compare with")
    not_reproduced: tuple[str, ...] = ()
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "master_path.csv"
        if log.configuration.get("scenario") == "circle":
            origin, path = "configuration", None
        elif MASTER_PATH_ATTACHMENT in log.attachments:
            origin = "attachment"
            path.write_bytes(log.attachments[MASTER_PATH_ATTACHMENT])
        else:
            origin = "master topic"
            path.write_text(master_path_csv(log))
            not_reproduced = (
                "the master path: the log has no attachment, and its /master topic holds the path only at its "
                "samples; the replay runs a spline through them",
            )
        config = replace(_config(log, None if path is None else str(path)), **overrides)
        simulation = build_simulation(config)
        logged_t = log.times("/joint_states")
        rate = 1.0 / float(np.median(np.diff(logged_t))) if len(logged_t) > 1 else 100.0
        recorder = SessionRecorder(simulation, rate_hz=min(rate, 1.0 / config.dt)).attach()
        simulation.run(config.duration, progress=progress)
    exact = origin != "master topic" and not overrides
    return compare_with_log(
        log,
        recorder.record(),
        simulation.kinematics,
        origin,
        exact=exact,
        not_reproduced=not_reproduced,
        configuration=config.to_dict(),
    )


def replay(source: str | bytes | SessionLog) -> ReplayComparison:
    """Replay a headless run's log and compare (see the module docstring)."""
    return replay_run(source).comparison()
