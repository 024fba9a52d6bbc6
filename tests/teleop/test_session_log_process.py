"""Session logs built in a child process: the same file as built in this one, and a dead child costs no download."""

import os
import signal

import numpy as np

from telemanip.loop.session_log import SessionRecorder, read_session_log, session_mcap_bytes
from telemanip.studies.experiment import ExperimentConfig, build_simulation
from telemanip.teleop.session_log_process import SessionLogProcess


def _record(seconds: float = 0.5):
    config = ExperimentConfig(scenario="circle", duration=seconds, controller="pd_ctc")
    simulation = build_simulation(config)
    recorder = SessionRecorder(simulation, rate_hz=100.0, configuration=config.to_dict()).attach()
    recorder.event(0.2, "warning", "fixture", "virtual fixture acted")
    simulation.run(seconds)
    return recorder.record(), simulation.kinematics


def test_the_child_builds_the_same_bytes_and_a_killed_child_is_replaced():
    record, kinematics = _record()
    expected = session_mcap_bytes(record, kinematics)
    builder = SessionLogProcess(kinematics)
    try:
        # same code, same machine: the child's file is this process's to the byte
        assert builder.build(record) == expected and builder.last_built_in == "child process"
        child = builder._pool._processes
        (pid,) = list(child)
        assert pid != os.getpid()
        os.kill(pid, signal.SIGKILL)
        # the dead child's download is built here instead, and the next one in a new child
        assert builder.build(record) == expected and builder.last_built_in == "this process"
        assert builder.build(record) == expected and builder.last_built_in == "child process"
        assert list(builder._pool._processes) != [pid]
    finally:
        builder.close()
    log = read_session_log(expected)
    np.testing.assert_allclose(log.times("/joint_states"), record.t, atol=1e-9)  # [s], ns stamps
