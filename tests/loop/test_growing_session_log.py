"""A session log grown a part at a time is, at every point, the log of the whole record so far, byte for byte."""

import numpy as np

from telemanip.loop.growing_session_log import GrowingSessionLog
from telemanip.loop.session_log import SessionRecorder, read_session_log, session_mcap_bytes
from telemanip.loop.session_record import SessionRecord
from telemanip.studies.experiment import ExperimentConfig, build_simulation


def _rows(record: SessionRecord) -> np.ndarray:
    """The recorder's rows of ``record``, in its columns' order."""
    nq = record.q.shape[1]
    spans = SessionRecord.columns(nq)
    rows = np.empty((len(record.t), 1 + 5 * nq + 6))
    for name, span in spans.items():
        rows[:, span] = getattr(record, name).reshape(len(record.t), -1)
    return rows


def _prefix(record: SessionRecord, n: int) -> SessionRecord:
    nq = record.q.shape[1]
    return SessionRecord.from_rows(
        _rows(record)[:n],
        nq,
        controllers=record.controllers,
        events=record.events,
        configuration=record.configuration,
        attachments=record.attachments,
    )


def test_a_log_grown_in_parts_is_the_log_of_the_record_so_far():
    # 4 s at 100 Hz: 400 rows, over 1 MiB of messages, so the parts close a chunk (1 MiB) on the way
    config = ExperimentConfig(scenario="circle", duration=4.0, controller="pd_ctc")
    simulation = build_simulation(config)
    recorder = SessionRecorder(simulation, rate_hz=100.0, configuration=config.to_dict()).attach()
    recorder.event(0.2, "warning", "fixture", "virtual fixture acted")
    recorder.event(0.1, "info", "note", "out of time order, unicode: \u00b5m")
    simulation.run(4.0)
    record = recorder.record()
    record.controllers.append((2.5, "smc_ctc", {"lambda": 40.0}))  # a law switched late: after the rows it is written
    record.attachments["path.csv"] = b"t,x,y,z\n0,0,0,0.1\n"
    rows, nq = _rows(record), record.q.shape[1]
    kinematics = simulation.kinematics

    log = GrowingSessionLog(kinematics)
    try:
        cuts = [0, 1, 1, 57, 300, 301, len(rows)]  # one row, none, many, the last
        for start, stop in zip(cuts[:-1], cuts[1:], strict=True):
            log.add_rows(rows[start:stop], nq)
            assert log.rows == stop
            expected = session_mcap_bytes(_prefix(record, stop), kinematics)
            got = log.file(record.controllers, record.events, record.configuration, record.attachments)
            assert got == expected, stop
        assert len(log._writer.chunk_indexes) >= 1  # chunks were closed as the rows came, not only at the end
    finally:
        log.close()
    read = read_session_log(got)
    assert [m["law"] for _, m in read.messages["/controller"]] == [c[1] for c in record.controllers]
    assert len(read.messages["/joint_states"]) == len(rows) and len(read.messages["/events"]) == 2
