"""MCAP session logs: topics, counts and values read back with the mcap reader; replay."""

import numpy as np
import pinocchio as pin
import pytest
from mcap.reader import make_reader

from telemanip.cli import main
from telemanip.errors import ConfigurationError
from telemanip.loop.session_log import SessionRecorder, read_session_log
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
