"""MCAP session logs: topics, counts and values read back with the mcap reader; replay."""

import io
import re

import numpy as np
import pinocchio as pin
import pytest
from mcap.reader import make_reader
from mcap.records import Message

from telemanip.cli import main
from telemanip.errors import ConfigurationError
from telemanip.loop.row_spool import RowSpool
from telemanip.loop.session_log import SessionRecorder, read_session_log, write_session_mcap
from telemanip.loop.session_messages import TOPICS
from telemanip.studies.experiment import ExperimentConfig, build_simulation

PATH_CSV = "t,x,y,z\n0,0,0,0.1\n0.4,0.008,0,0.1\n0.8,0.008,0.006,0.105\n1.2,0,0.006,0.1\n"


@pytest.fixture
def path_file(tmp_path):
    path = tmp_path / "path.csv"
    path.write_text(PATH_CSV)
    return str(path)


def test_a_recorded_run_reads_back_with_the_expected_topics_counts_and_values(path_file):
    config = ExperimentConfig(scenario="path", path=path_file, duration=1.0, controller="afsmc_ctc")
    simulation = build_simulation(config)
    recorder = SessionRecorder(simulation, rate_hz=100.0, configuration=config.to_dict()).attach()
    recorder.event(0.5, "warning", "fixture", "virtual fixture acted")
    states = []
    simulation.run(1.0, observer=lambda s: states.append((s.plant.t, s.plant.q.copy())), observe_every=10)
    data = recorder.to_bytes()

    # the plain mcap reader: topics, schemas, encodings and counts
    reader = make_reader(__import__("io").BytesIO(data))
    summary = reader.get_summary()
    topics = {channel.topic: channel for channel in summary.channels.values()}
    assert set(topics) == {"/joint_states", "/tip", "/master", "/controller", "/events", "/tf"}
    assert summary.schemas[topics["/tf"].schema_id].name == "foxglove.FrameTransforms"
    assert summary.schemas[topics["/events"].schema_id].name == "foxglove.Log"
    assert all(channel.message_encoding == "json" for channel in topics.values())
    counts = {topics[name].id: 0 for name in topics}
    counts.update(summary.statistics.channel_message_counts)
    by_topic = {name: counts[channel.id] for name, channel in topics.items()}
    assert by_topic == {
        "/joint_states": 100,
        "/tip": 100,
        "/master": 100,
        "/controller": 1,
        "/events": 1,
        "/tf": 1 + 100,  # the trocar once, then the seven link transforms in one message a sample
    }

    log = read_session_log(data)
    # joint angles: the observer saw the plant before step 10 k + 10, the log at step 10 k
    logged_q = log.column("/joint_states", "q")
    observed = {round(t, 6): q for t, q in states}
    compared = 0
    for t, q in zip(log.times("/joint_states"), logged_q, strict=True):
        if round(t, 6) in observed:
            assert np.array_equal(q, observed[round(t, 6)])
            compared += 1
    assert compared == 100
    np.testing.assert_allclose(log.times("/joint_states"), np.arange(100) * 0.01, atol=1e-12)
    # the frame transforms, chained, are pinocchio's tip pose at the logged joints
    robot = simulation.plant.robot
    for k in (0, 57, 99):
        t = log.times("/joint_states")[k]
        pose = np.eye(4)
        (sample,) = [
            m
            for time_, m in log.messages["/tf"]
            if abs(time_ - t) < 1e-12 and m["transforms"][0]["child_frame_id"] != "trocar"
        ]
        assert [m["child_frame_id"] for m in sample["transforms"]] == [f"link{i}" for i in range(1, 7)] + ["tip"]
        for message in sample["transforms"]:
            r, p = message["rotation"], message["translation"]
            step = pin.SE3(pin.Quaternion(r["w"], r["x"], r["y"], r["z"]).matrix(), np.array([p["x"], p["y"], p["z"]]))
            pose = pose @ step.homogeneous
        np.testing.assert_allclose(pose, robot.frame_pose(logged_q[k], "tip"), atol=1e-12)
    # tip and RCM error agree with the simulation's own kinematics
    tip = log.column("/tip", "tip")
    np.testing.assert_allclose(tip[57], simulation.kinematics.tip_position(logged_q[57]), atol=1e-15)
    assert log.column("/tip", "rcm_error_mm").max() < 1.0
    law = log.messages["/controller"][0][1]
    assert law["law"] == "afsmc_ctc" and set(law["gains"]) == set(simulation.controller.gains)
    event = log.messages["/events"][0][1]
    assert event["level"] == 3 and event["name"] == "fixture"
    assert log.configuration["controller"] == "afsmc_ctc"


def test_cli_log_then_replay_matches_exactly(tmp_path, path_file, capsys):
    out = tmp_path / "run.mcap"
    arguments = ["run", "--scenario", "path", "--path", path_file, "--duration", "1.5", "--quiet"]
    assert main(arguments + ["--latency-ms", "50", "--log", str(out)]) == 0
    log = read_session_log(str(out))
    assert log.attachments["master_path.csv"].decode() == PATH_CSV
    assert log.configuration["latency_ms"] == 50.0
    # the master topic is what the master sent, 50 ms ahead of the desired tip the arm received
    master, desired = log.column("/master", "target"), log.column("/tip", "tip_desired")
    np.testing.assert_allclose(master[:-5], desired[5:], atol=1e-15)
    assert main(["replay", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "largest joint difference 0.000e+00 rad" in printed and "attachment" in printed


def test_bad_log_paths_exit_2(tmp_path, path_file, capsys):
    assert main(["run", "--duration", "0.1", "--quiet", "--log", str(tmp_path / "missing" / "x.mcap")]) == 2
    assert main(["run", "--duration", "0.1", "--quiet", "--log", str(tmp_path / "x.json")]) == 2
    assert main(["replay", str(tmp_path / "none.mcap")]) == 2
    (tmp_path / "junk.mcap").write_bytes(b"not an mcap")
    assert main(["replay", str(tmp_path / "junk.mcap")]) == 2
    assert not list(tmp_path.glob("*.tmp")) and not (tmp_path / "x.json").exists()
    errors = capsys.readouterr().err.strip().splitlines()
    assert len(errors) == 4  # one line each
    assert "does not exist" in errors[0] and "x.json" in errors[1] and "none.mcap" in errors[2]
    with pytest.raises(ConfigurationError, match="MCAP"):
        read_session_log(b"junk")


@pytest.fixture(scope="module")
def run_log_bytes(tmp_path_factory) -> bytes:
    """A real ``telemanip run --log`` session log (0.1 s), as bytes."""
    log = tmp_path_factory.mktemp("log") / "run.mcap"
    assert main(["run", "--duration", "0.1", "--quiet", "--log", str(log)]) == 0
    return log.read_bytes()


#: Bad session logs: what the file holds (from the real log's bytes), and what the refusal says of it.
CUT = "is not a whole MCAP session log (it ends {size} bytes in, before MCAP's closing bytes: truncated?)"
BAD_LOGS = {
    "empty": (lambda log: b"", "is empty (0 bytes): not an MCAP session log"),
    "random": (
        lambda log: b"\x00" + np.random.default_rng(7).bytes(299),
        "is not an MCAP session log (it begins b'\\x00",
    ),
    "text": (lambda log: b"t,x,y,z\n0,0,0,0.1\n", "is not an MCAP session log (it begins b't,x,y,z\\n', not with"),
    "cut in its magic": (lambda log: log[:1], CUT),
    "cut after 12 bytes": (lambda log: log[:12], CUT),
    "cut in half": (lambda log: log[: len(log) // 2], CUT),
    "last byte missing": (lambda log: log[:-1], CUT),
}


@pytest.mark.parametrize("kind", list(BAD_LOGS))
def test_a_bad_session_log_is_refused_in_one_line_naming_the_file_and_what_is_wrong(
    kind, run_log_bytes, tmp_path, capsys
):
    """Empty, foreign or cut short: ``replay`` exits 2 with one line (not the reader's "unpack requires a buffer")."""
    content, says = BAD_LOGS[kind]
    path = tmp_path / "bad.mcap"
    path.write_bytes(content(run_log_bytes))
    says = says.format(size=path.stat().st_size)
    assert main(["replay", str(path)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.count("\n") == 1  # one line: no "replay: reading" before it
    assert captured.err.startswith(f"telemanip: error: session log {str(path)!r} {says}")
    for source in (str(path), path):  # a path of either kind
        with pytest.raises(ConfigurationError, match=f"session log {re.escape(repr(str(path)))} is "):
            read_session_log(source)
    with pytest.raises(ConfigurationError, match=f"session log of {path.stat().st_size} bytes is "):
        read_session_log(path.read_bytes())


def test_a_whole_session_log_passes_the_framing_check_and_the_stream_stays_where_it_was(run_log_bytes):
    """The check reads both ends of a stream and puts it back, so the reader then reads the whole log."""
    from telemanip.loop.session_log import check_session_log

    stream = io.BytesIO(run_log_bytes)
    check_session_log(stream)
    assert stream.tell() == 0
    assert len(read_session_log(stream, ["/joint_states"]).times("/joint_states")) > 0


def reference_messages(record, kinematics) -> list[tuple[str, int, bytes]]:
    """The log's messages as the build before issue 30 made them: a dict a message, json.dumps, pinocchio a row."""
    import json

    from telemanip.model.rotations import quaternion_xyzw

    def stamp(t):
        ns = int(round(t * 1e9))
        return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}

    def vector(v):
        return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}

    def transform(s, parent, child, placement):
        x, y, z, w = quaternion_xyzw(placement.rotation).tolist()
        return {
            "timestamp": s,
            "parent_frame_id": parent,
            "child_frame_id": child,
            "translation": vector(placement.translation),
            "rotation": {"x": x, "y": y, "z": z, "w": w},
        }

    model = kinematics.robot.model
    data = model.createData()
    tip_frame = model.frames[model.getFrameId("tip")]
    out = [("/tf", 0.0, {"transforms": [transform(stamp(0.0), "base", "trocar", pin.SE3(kinematics.trocar.pose))]})]
    for i, t in enumerate(record.t.tolist()):
        s = stamp(t)
        fields = ("q", "qd_true", "qd_estimated", "tau", "q_reference")
        out.append(("/joint_states", t, {"timestamp": s, **{f: getattr(record, f)[i].tolist() for f in fields}}))
        tip, rcm = kinematics.tip_and_rcm(record.q[i], data)
        error = 1e3 * float(np.linalg.norm(tip - record.tip_desired[i]))
        tip_message = {"tip": vector(tip), "tip_desired": vector(record.tip_desired[i]), "tip_error_mm": error}
        out.append(("/tip", t, {"timestamp": s, **tip_message, "rcm_error_mm": 1e3 * rcm}))
        out.append(("/master", t, {"timestamp": s, "target": vector(record.master[i])}))
        links = [("base" if j == 1 else f"link{j - 1}", f"link{j}", data.liMi[j]) for j in range(1, model.njoints)]
        links.append((f"link{tip_frame.parentJoint}", "tip", tip_frame.placement))
        out.append(("/tf", t, {"transforms": [transform(s, parent, child, m) for parent, child, m in links]}))
    # since issue 30 the laws come after the rows (the file's first chunks never change as the session goes)
    out += [
        ("/controller", t, {"timestamp": stamp(t), "law": law, "gains": gains}) for t, law, gains in record.controllers
    ]
    for t, severity, kind, message in record.events:
        level = {"info": 2, "warning": 3, "fault": 4}[severity]
        event = {"timestamp": stamp(t), "level": level, "message": message, "name": kind, "file": "", "line": 0}
        out.append(("/events", t, event))
    return [(topic, int(round(t * 1e9)), json.dumps(message).encode()) for topic, t, message in out]


def test_the_log_holds_the_messages_the_build_before_wrote(path_file):
    """Every message as the per-row build made it: the same bytes, except on /tip, whose tip and errors come
    from dot products numpy hands to BLAS (fused multiply-adds) and the batch sums plainly: within 8 roundings
    of 2^-53 of the 1.6 m reach, 1.4e-15 m (1.4e-12 mm). A non-finite torque is written as json.dumps writes it."""
    import io
    import json

    from mcap.stream_reader import StreamReader

    config = ExperimentConfig(scenario="path", path=path_file, duration=0.6, controller="afsmc_ctc")
    simulation = build_simulation(config)
    recorder = SessionRecorder(simulation, rate_hz=100.0, configuration=config.to_dict()).attach()
    recorder.event(0.25, "warning", "fixture", "virtual fixture acted")
    recorder.event(0.1, "info", "note", "out of time order, unicode: \u00b5m")
    simulation.run(0.6)
    record = recorder.record()
    record.tau[7, 2], record.qd_true[9, 0], record.qd_true[9, 1] = np.nan, np.inf, -np.inf
    reference = reference_messages(record, simulation.kinematics)

    stream = io.BytesIO()
    write_session_mcap(record, stream, simulation.kinematics)
    messages = [r for r in StreamReader(io.BytesIO(stream.getvalue())).records if isinstance(r, Message)]
    topics = {channel_id: topic for channel_id, topic in enumerate(TOPICS, start=1)}
    assert [(topics[m.channel_id], m.log_time) for m in messages] == [(topic, ns) for topic, ns, _ in reference]
    bound = 8 * 2.0**-53 * 1.6
    for message, (topic, _, expected) in zip(messages, reference, strict=True):
        if topic != "/tip":
            assert message.data == expected, topic
            continue
        ours, theirs = json.loads(message.data), json.loads(expected)
        assert ours["timestamp"] == theirs["timestamp"] and ours["tip_desired"] == theirs["tip_desired"]
        for key in ("tip_error_mm", "rcm_error_mm"):
            assert abs(ours[key] - theirs[key]) <= 1e3 * bound, (key, ours[key], theirs[key])
        for axis in "xyz":
            assert abs(ours["tip"][axis] - theirs["tip"][axis]) <= bound
    first_row = 1  # after the trocar's transform
    assert b"NaN" in messages[first_row + 4 * 7].data and b"-Infinity" in messages[first_row + 4 * 9].data


def test_a_spooled_record_is_bounded_and_reads_back_as_the_record(path_file):
    import os
    import pickle

    config = ExperimentConfig(scenario="path", path=path_file, duration=1.2, controller="pd_ctc")
    simulation = build_simulation(config)
    recorder = SessionRecorder(simulation, rate_hz=100.0).attach()
    recorder.spool = RowSpool(recorder.spool.width, block_rows=32)  # small blocks: several on file
    simulation.run(1.2)
    spooled = recorder.spooled()
    assert spooled.rows.rows_on_file == 96 and len(spooled.rows.recent) == 24  # 120 rows: 3 blocks on file
    assert len(pickle.dumps(spooled)) < 32 * recorder.spool.width * 8 + 4000  # a block at most, and the laws
    reader = os.dup(recorder.spool.fileno())
    try:
        whole, again = recorder.record(), spooled.read(reader)
    finally:
        os.close(reader)
    for name in ("t", "q", "qd_true", "qd_estimated", "tau", "q_reference", "tip_desired", "master"):
        np.testing.assert_array_equal(getattr(again, name), getattr(whole, name))
    assert again.controllers == whole.controllers and again.configuration == whole.configuration
