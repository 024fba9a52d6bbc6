"""The session log's topics, their JSON schemas, and its messages, encoded for every row at once.

Topics (JSON messages, times are simulated time since the start [ns], positions [m],
angles [rad], torques [N m]):

* ``/joint_states`` (``telemanip.JointState``): ``q``, ``qd_true``, ``qd_estimated``
  (what the law saw), ``tau`` (commanded, before the plant's saturation), ``q_reference``;
* ``/tip`` (``telemanip.Tip``): tip and desired tip in the trocar frame, tip and RCM error [mm];
* ``/master`` (``telemanip.MasterInput``): the master's tip target in the trocar frame;
* ``/controller`` (``telemanip.Controller``): law and gains, at the start and on every change;
* ``/events`` (``foxglove.Log``): the session's events, for Foxglove's Log panel;
* ``/tf`` (``foxglove.FrameTransforms``): base -> link1 ... link6 -> tip in one message a
  sample, and base -> trocar at the start, for Foxglove's 3D panel (one message for the seven
  transforms, not seven: 10 000 rows were written in 2.1-2.3 s instead of 2.6-3.3 s, and took
  4.7 MB instead of 5.5 MB).

Each message's text is what ``json.dumps`` makes of the message as a dict (same keys, same
order, same separators, floats as ``repr``, non-finite ones as ``NaN``/``Infinity``), byte
for byte. Built as dicts and encoded one at a time, a row's four messages cost 0.2-1.9 ms on
this machine; here the numbers of all rows come from numpy at once
(:mod:`telemanip.loop.session_poses`) and each message's text from one ``%``-format of a fixed
template, which leaves the floats' ``repr`` as the main cost (about 1 us each, 65 a row).
"""

import json
import re

import numpy as np

from telemanip.loop.json_numbers import json_numbers
from telemanip.loop.mcap_bulk import Messages
from telemanip.loop.session_poses import quaternions_xyzw, session_poses
from telemanip.loop.session_record import SessionRecord
from telemanip.model.rotations import quaternion_xyzw
from telemanip.model.trocar_kinematics import TrocarKinematics

#: Foxglove Log levels by our event severities.
LOG_LEVELS = {"debug": 1, "info": 2, "warning": 3, "fault": 4, "error": 4, "fatal": 5}

_TIME = {
    "type": "object",
    "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0}},
}
_VECTOR3 = {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"}}
_ARRAY = {"type": "array", "items": {"type": "number"}}

_FRAME_TRANSFORM = {
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "parent_frame_id": {"type": "string"},
        "child_frame_id": {"type": "string"},
        "translation": _VECTOR3,
        "rotation": {"type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}},
    },
}

#: JSON schemas of the topics (Foxglove's names for its own message types).
SCHEMAS = {
    "telemanip.JointState": {
        "type": "object",
        "properties": {
            "timestamp": _TIME,
            **{k: _ARRAY for k in ("q", "qd_true", "qd_estimated", "tau", "q_reference")},
        },
    },
    "telemanip.Tip": {
        "type": "object",
        "properties": {
            "timestamp": _TIME,
            "tip": _VECTOR3,
            "tip_desired": _VECTOR3,
            "tip_error_mm": {"type": "number"},
            "rcm_error_mm": {"type": "number"},
        },
    },
    "telemanip.MasterInput": {"type": "object", "properties": {"timestamp": _TIME, "target": _VECTOR3}},
    "telemanip.Controller": {
        "type": "object",
        "properties": {"timestamp": _TIME, "law": {"type": "string"}, "gains": {"type": "object"}},
    },
    "foxglove.Log": {
        "type": "object",
        "properties": {
            "timestamp": _TIME,
            "level": {"type": "integer"},
            "message": {"type": "string"},
            "name": {"type": "string"},
            "file": {"type": "string"},
            "line": {"type": "integer"},
        },
    },
    "foxglove.FrameTransforms": {
        "type": "object",
        "properties": {"transforms": {"type": "array", "items": _FRAME_TRANSFORM}},
    },
}

#: Topic -> schema name; channel ids count from 1 in this order.
TOPICS = {
    "/joint_states": "telemanip.JointState",
    "/tip": "telemanip.Tip",
    "/master": "telemanip.MasterInput",
    "/controller": "telemanip.Controller",
    "/events": "foxglove.Log",
    "/tf": "foxglove.FrameTransforms",
}
_CHANNEL = {topic: index for index, topic in enumerate(TOPICS, start=1)}


def channels() -> list[tuple[str, str, str, bytes]]:
    """(topic, message encoding, schema name, schema) of each channel, as ``write_mcap`` takes them."""
    return [(topic, "json", name, json.dumps(SCHEMAS[name]).encode()) for topic, name in TOPICS.items()]


def metadata_records(configuration: dict) -> list[tuple[str, dict[str, str]]]:
    """The log's metadata: the run's configuration, as ``write_mcap`` takes it."""
    return [("telemanip", {"configuration": json.dumps(configuration)})]


def attachment_records(attachments: dict[str, bytes]) -> list[tuple[str, str, bytes]]:
    """The log's attachments (CSV files by name), as ``write_mcap`` takes them."""
    return [(name, "text/csv", content) for name, content in attachments.items()]


def nanoseconds(t) -> np.ndarray:
    """Times [s] as whole nanoseconds, rounded half to even as ``int(round(t * 1e9))`` rounds."""
    return np.rint(np.asarray(t, float) * 1e9).astype(np.int64)


def _stamp(t: float) -> dict:
    ns = int(round(t * 1e9))
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _fill(text: str, stamps: list[bytes], numbers: np.ndarray) -> list[bytes]:
    """Each row's message: ``text`` with the row's stamp for ``$`` and its ``numbers`` ``(n, k)`` for the ``#``.

    The pieces of every message go in one list, column by column (list slices, no loop over
    rows), and one join and one split on a newline (which no message holds) cut them apart.
    """
    n, k = numbers.shape
    texts = json_numbers(numbers)
    pieces = re.split(r"([$#])", text)
    pieces[-1] += "\n"
    width = len(pieces)
    flat: list[bytes] = [b""] * (n * width)
    column = 0
    for j, piece in enumerate(pieces):
        if piece == "$":
            flat[j::width] = stamps
        elif piece == "#":
            flat[j::width] = texts[column::k]
            column += 1
        else:
            flat[j::width] = [piece.encode()] * n
    return b"".join(flat).split(b"\n")[:-1]


_VECTOR = '{"x": #, "y": #, "z": #}'
_QUATERNION = '{"x": #, "y": #, "z": #, "w": #}'


def _transform_text(stamp: str, parent: str, child: str, translation: str, rotation: str) -> str:
    """One ``foxglove.FrameTransform``'s text: ``child``'s pose in ``parent``."""
    return (
        f'{{"timestamp": {stamp}, "parent_frame_id": {json.dumps(parent)}, "child_frame_id": {json.dumps(child)}, '
        f'"translation": {translation}, "rotation": {rotation}}}'
    )


def _fixed_transform(stamp: str, parent: str, child: str, rotation: np.ndarray, translation: np.ndarray) -> str:
    """A transform whose pose never changes, its numbers written in."""
    x, y, z, w = quaternion_xyzw(rotation).tolist()
    position = dict(zip("xyz", np.asarray(translation, float).tolist(), strict=True))
    return _transform_text(stamp, parent, child, json.dumps(position), json.dumps({"x": x, "y": y, "z": z, "w": w}))


def session_messages(record: SessionRecord, kinematics: TrocarKinematics) -> Messages:
    """Every message of ``record``'s log, in the order the file holds them.

    The trocar's transform at 0 (:func:`opening_messages`), then for each row its joint
    states, tip, master input and link transforms (:func:`row_messages`), then the laws and
    the events (:func:`closing_messages`). The laws come after the rows so that a law switched
    late in a session leaves the file's first chunks as they were: a long session's file is
    built as it goes (:mod:`telemanip.loop.growing_session_log`); readers order each topic
    by time.

    Args:
        record: the session.
        kinematics: the robot and trocar the session ran (the tip, the RCM error and the frame
            transforms are computed from the logged joint angles).
    """
    return Messages.join(
        [
            opening_messages(kinematics),
            row_messages(record, kinematics),
            closing_messages(record.controllers, record.events),
        ]
    )


def opening_messages(kinematics: TrocarKinematics) -> Messages:
    """The message before the rows: the trocar's transform at 0."""
    trocar = kinematics.trocar.pose
    first = _fixed_transform(json.dumps(_stamp(0.0)), "base", "trocar", trocar[:3, :3], trocar[:3, 3])
    return _listed([("/tf", 0.0, f'{{"transforms": [{first}]}}'.encode())])


def closing_messages(controllers: list[tuple[float, str, dict]], events: list[tuple[float, str, str, str]]) -> Messages:
    """The messages after the rows: every law (time [s], law, gains), then every event.

    Args:
        controllers: (time [s], law, gains) at the start and on every change.
        events: (time [s], severity, kind, message).
    """
    after = []
    for t, law, gains in controllers:
        after.append(("/controller", t, json.dumps({"timestamp": _stamp(t), "law": law, "gains": gains}).encode()))
    for t, severity, kind, message in events:
        level = LOG_LEVELS.get(severity, 2)
        event = {"timestamp": _stamp(t), "level": level, "message": message, "name": kind, "file": "", "line": 0}
        after.append(("/events", t, json.dumps(event).encode()))
    return _listed(after)


def _listed(messages: list[tuple[str, float, bytes]]) -> Messages:
    """(topic, time [s], data) as :class:`Messages`."""
    return Messages(
        np.array([_CHANNEL[topic] for topic, _, _ in messages], np.uint16),
        nanoseconds([t for _, t, _ in messages]).astype(np.uint64),
        [data for _, _, data in messages],
    )


def row_messages(record: SessionRecord, kinematics: TrocarKinematics) -> Messages:
    """The four messages of each of ``record``'s rows, row after row.

    A row's messages depend on that row alone, so the rows of a session can be turned into
    messages a part at a time (:mod:`telemanip.loop.session_log_builder`).
    """
    model = kinematics.robot.model
    n, nq = record.q.shape
    if n == 0:
        return Messages(np.zeros(0, np.uint16), np.zeros(0, np.uint64), [])
    ns = nanoseconds(record.t)
    seconds, rest = (ns // 10**9).tolist(), (ns % 10**9).tolist()
    stamps = [b'{"sec": %d, "nsec": %d}' % pair for pair in zip(seconds, rest, strict=True)]
    poses = session_poses(kinematics, record.q)

    array = "[" + ", ".join(["#"] * nq) + "]"
    fields = ("q", "qd_true", "qd_estimated", "tau", "q_reference")
    joint_states = _fill(
        '{"timestamp": $, ' + ", ".join(f'"{name}": {array}' for name in fields) + "}",
        stamps,
        np.hstack([getattr(record, name) for name in fields]),
    )
    error = poses.tip - record.tip_desired
    tip_error_mm = 1e3 * np.sqrt(error[:, 0] ** 2 + error[:, 1] ** 2 + error[:, 2] ** 2)
    tips = _fill(
        f'{{"timestamp": $, "tip": {_VECTOR}, "tip_desired": {_VECTOR}, "tip_error_mm": #, "rcm_error_mm": #}}',
        stamps,
        np.column_stack([poses.tip, record.tip_desired, tip_error_mm, 1e3 * poses.rcm_error]),
    )
    masters = _fill(f'{{"timestamp": $, "target": {_VECTOR}}}', stamps, record.master)
    # the links' translations are their joints' fixed placements (written in); their rotations vary
    links = []
    for i in range(1, model.njoints):
        translation = json.dumps(dict(zip("xyz", model.jointPlacements[i].translation.tolist(), strict=True)))
        links.append(_transform_text("$", "base" if i == 1 else f"link{i - 1}", f"link{i}", translation, _QUATERNION))
    tip = model.frames[model.getFrameId("tip")]
    links.append(
        _fixed_transform("$", f"link{tip.parentJoint}", "tip", tip.placement.rotation, tip.placement.translation)
    )
    quaternions = np.hstack([quaternions_xyzw(rotations) for rotations in poses.link_rotations])
    transforms = _fill('{"transforms": [' + ", ".join(links) + "]}", stamps, quaternions.reshape(n, -1))

    rows = [b""] * (4 * n)
    rows[0::4], rows[1::4], rows[2::4], rows[3::4] = joint_states, tips, masters, transforms
    row_channels = np.tile([_CHANNEL[topic] for topic in ("/joint_states", "/tip", "/master", "/tf")], n)
    return Messages(row_channels.astype(np.uint16), np.repeat(ns, 4).astype(np.uint64), rows)
