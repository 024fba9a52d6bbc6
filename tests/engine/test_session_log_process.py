"""The session log followed in a child process: at every update and download the file of the record so far,
byte for byte; a new spool is followed from its start; a dead child costs no download."""

import os
import signal

from telemanip.engine.session_log_process import SessionLogProcess
from telemanip.loop.row_spool import RowSpool
from telemanip.loop.session_log import SessionRecorder, session_mcap_bytes
from telemanip.studies.experiment import ExperimentConfig, build_simulation


def _recorder(seconds: float, controller: str = "pd_ctc"):
    config = ExperimentConfig(scenario="circle", duration=seconds, controller=controller)
    simulation = build_simulation(config)
    recorder = SessionRecorder(simulation, rate_hz=100.0, configuration=config.to_dict()).attach()
    recorder.spool = RowSpool(recorder.spool.width, block_rows=32)  # small blocks: rows on file and in memory
    return simulation, recorder


def _download(builder, recorder):
    """What the app's download does with an engine's spool: the spooled record and a descriptor of its own."""
    spooled, fd = recorder.spooled(), os.dup(recorder.spool.fileno())
    try:
        return builder.build(spooled, fd)
    finally:
        os.close(fd)


def _update(builder, recorder) -> int:
    spooled, fd = recorder.spooled(), os.dup(recorder.spool.fileno())
    try:
        return builder.update(spooled, fd)
    finally:
        os.close(fd)


def test_the_followed_log_is_the_log_of_the_record_so_far_and_a_killed_child_is_replaced():
    simulation, recorder = _recorder(1.5)
    kinematics = simulation.kinematics
    builder = SessionLogProcess(kinematics)
    try:
        simulation.run(0.5)
        assert _update(builder, recorder) == 50
        recorder.event(0.6, "warning", "fixture", "virtual fixture acted")
        simulation.run(0.5)  # rows since the update: the download adds them
        assert _download(builder, recorder) == session_mcap_bytes(recorder.record(), kinematics)
        assert builder.last_built_in == "child process"
        assert _update(builder, recorder) == 100  # nothing new since the download's own update
        (pid,) = list(builder._pool._processes)
        assert pid != os.getpid()
        os.kill(pid, signal.SIGKILL)
        simulation.run(0.5)
        # the dead child's download is built here from the whole record, the next in a new child from row 0
        assert _download(builder, recorder) == session_mcap_bytes(recorder.record(), kinematics)
        assert builder.last_built_in == "this process"
        assert _download(builder, recorder) == session_mcap_bytes(recorder.record(), kinematics)
        assert builder.last_built_in == "child process" and list(builder._pool._processes) != [pid]

        # another engine's spool (as after a restart): longer than the rows followed, another first row
        other_simulation, other = _recorder(2.0, controller="smc_ctc")
        other_simulation.run(2.0)
        assert _download(builder, other) == session_mcap_bytes(other.record(), kinematics)
        # and one shorter than the rows followed
        simulation, recorder = _recorder(0.3)
        simulation.run(0.3)
        assert _download(builder, recorder) == session_mcap_bytes(recorder.record(), kinematics)
    finally:
        builder.close()
