"""Session logs that robotics tools open: MCAP with JSON messages and Foxglove's well-known schemas.

A :class:`SessionRecorder` is a supervisor hook of the :class:`Simulation` (it returns
the torque unchanged), so it sees exactly what the law saw: the measurement, the
reference and the commanded torque. Every ``decimation``-th control step it keeps one
row in a :class:`~telemanip.loop.row_spool.RowSpool` (flat memory). :meth:`SessionRecorder.record`
returns the session as a :class:`SessionRecord` (plain arrays, picklable), and
:func:`write_session_mcap` writes one as MCAP into any binary stream (a file, or a ``BytesIO``
for a browser download), in whichever process holds the record: the app builds its
downloads in the viewer's process, so that building a long log never takes the control
loop's time.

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

Metadata ``telemanip`` holds the run's configuration (JSON); an attachment
``master_path.csv`` may hold the master path itself, for an exact replay.
"""

import io
import json
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import BinaryIO

import numpy as np
import pinocchio as pin
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from telemanip.errors import ConfigurationError
from telemanip.loop.row_spool import RowSpool
from telemanip.model.rotations import quaternion_xyzw
from telemanip.model.signals import JointReference, Measurement
from telemanip.model.trocar import TrocarKinematics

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

#: Topic -> schema name.
TOPICS = {
    "/joint_states": "telemanip.JointState",
    "/tip": "telemanip.Tip",
    "/master": "telemanip.MasterInput",
    "/controller": "telemanip.Controller",
    "/events": "foxglove.Log",
    "/tf": "foxglove.FrameTransforms",
}


def _stamp(t: float) -> dict:
    ns = int(round(t * 1e9))
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _vector(v: np.ndarray) -> dict:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


@dataclass
class SessionRecord:
    """A recorded session, ready to be written as MCAP (picklable: it crosses the engine's pipe).

    Attributes:
        t: sample times, simulated [s], shape (n,).
        q: true joint angles [rad], (n, nq).
        qd_true: true joint velocities [rad/s], (n, nq).
        qd_estimated: the velocities the law saw [rad/s], (n, nq).
        tau: commanded torques, before the plant's saturation [N m], (n, nq).
        q_reference: reference joint angles [rad], (n, nq).
        tip_desired: desired tip, trocar frame [m], (n, 3).
        master: the master's tip target, trocar frame [m], (n, 3).
        controllers: (time [s], law, gains) at the start and on every change.
        events: (time [s], severity, kind, message).
        configuration: the run's configuration (the log's metadata).
        attachments: file name -> bytes.
    """

    t: np.ndarray
    q: np.ndarray
    qd_true: np.ndarray
    qd_estimated: np.ndarray
    tau: np.ndarray
    q_reference: np.ndarray
    tip_desired: np.ndarray
    master: np.ndarray
    controllers: list[tuple[float, str, dict]] = field(default_factory=list)
    events: list[tuple[float, str, str, str]] = field(default_factory=list)
    configuration: dict = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)

    @staticmethod
    def columns(nq: int) -> dict[str, slice]:
        """Where each field sits in a recorded row of ``1 + 5 nq + 6`` numbers."""
        names = ("q", "qd_true", "qd_estimated", "tau", "q_reference")
        spans = {"t": slice(0, 1)}
        spans.update({name: slice(1 + i * nq, 1 + (i + 1) * nq) for i, name in enumerate(names)})
        spans["tip_desired"] = slice(1 + 5 * nq, 4 + 5 * nq)
        spans["master"] = slice(4 + 5 * nq, 7 + 5 * nq)
        return spans


class SessionRecorder:
    """Records a running simulation for an MCAP session log (install with :meth:`attach`).

    The rows go to a :class:`~telemanip.loop.row_spool.RowSpool`: the process's memory stays
    flat however long the session runs.

    Args:
        simulation: the simulation to record (its plant, law, kinematics).
        rate_hz: samples per second of simulated time [Hz] (the control rate divided by an integer).
        master: the master's tip target at a time ``t`` [s] (trocar frame [m]); None records the
            reference's desired tip as the master input.
        configuration: the run's configuration, stored as the log's metadata.
        max_seconds: most simulated time kept; older rows are not dropped, recording stops [s].
    """

    def __init__(
        self,
        simulation,
        rate_hz: float = 100.0,
        master: Callable[[float], np.ndarray] | None = None,
        configuration: dict | None = None,
        max_seconds: float = 3600.0,
    ) -> None:
        dt = simulation.dt
        if not (np.isfinite(rate_hz) and 0.0 < rate_hz <= 1.0 / dt):
            raise ConfigurationError(f"log rate {rate_hz!r} Hz must lie in (0, {1.0 / dt:g}] Hz")
        if not (np.isfinite(max_seconds) and max_seconds > 0.0):
            raise ConfigurationError(f"longest log {max_seconds!r} s must be a positive number of seconds")
        self.simulation = simulation
        self.decimation = max(1, int(round(1.0 / (rate_hz * dt))))
        self.master = master
        self.configuration = dict(configuration or {})
        self._columns = SessionRecord.columns(simulation.plant.robot.nq)
        width = max(span.stop for span in self._columns.values())
        self._row = np.empty(width)  # filled in place each sample: no allocation in the loop
        self.spool = RowSpool(len(self._row), max_rows=int(max_seconds * rate_hz))
        self.events: list[tuple[float, str, str, str]] = []
        self.controllers: list[tuple[float, str, dict]] = []
        self.attachments: dict[str, bytes] = {}
        self._last_law: tuple | None = None

    def attach(self) -> "SessionRecorder":
        """Append this recorder to the simulation's hooks (after the supervisor: it sees the final command)."""
        self.simulation.hooks.append(self)
        return self

    def event(self, t: float, severity: str, kind: str, message: str) -> None:
        """Add an event to the log (time [s], severity as in the safety supervisor)."""
        self.events.append((float(t), severity, kind, message))

    def __call__(self, measurement: Measurement, reference: JointReference, tau: np.ndarray) -> np.ndarray:
        plant = self.simulation.plant
        if plant.steps % self.decimation or self.spool.full:
            return tau
        controller = self.simulation.controller
        law = (controller.name, tuple((k, tuple(np.atleast_1d(v))) for k, v in controller.gains.items()))
        if law != self._last_law:
            self._last_law = law
            self.controllers.append((plant.t, controller.name, {k: np.atleast_1d(v).tolist() for k, v in law[1]}))
        row, c = self._row, self._columns
        row[0] = plant.t
        row[c["q"]] = plant.q
        row[c["qd_true"]] = plant.v
        row[c["qd_estimated"]] = measurement.qd
        row[c["tau"]] = tau
        row[c["q_reference"]] = reference.q
        row[c["tip_desired"]] = reference.tip
        row[c["master"]] = reference.tip if self.master is None else self.master(plant.t)
        self.spool.append(row)
        return tau

    def record(self) -> SessionRecord:
        """The session so far (a copy: the recorder goes on)."""
        rows = self.spool.array()
        c = self._columns
        return SessionRecord(
            t=rows[:, 0].copy(),
            **{name: rows[:, span].copy() for name, span in c.items() if name != "t"},
            controllers=list(self.controllers),
            events=list(self.events),
            configuration=dict(self.configuration),
            attachments=dict(self.attachments),
        )

    def to_mcap(self, stream: BinaryIO) -> None:
        """Write the session to ``stream`` as MCAP (zstd-compressed chunks)."""
        write_session_mcap(self.record(), stream, self.simulation.kinematics)

    def to_bytes(self) -> bytes:
        """The MCAP file in memory (for a download from the browser app)."""
        return session_mcap_bytes(self.record(), self.simulation.kinematics)


def _transforms(model: pin.Model, data: pin.Data, tip_frame: int) -> list[tuple[str, str, pin.SE3]]:
    """Parent, child and placement of each link and the tip, from ``data`` after forward kinematics."""
    transforms = [("base" if i == 1 else f"link{i - 1}", f"link{i}", data.liMi[i]) for i in range(1, model.njoints)]
    tip = model.frames[tip_frame]
    transforms.append((f"link{tip.parentJoint}", "tip", tip.placement))
    return transforms


def _frame_transform(stamp: dict, parent: str, child: str, placement: pin.SE3) -> dict:
    """One ``foxglove.FrameTransform``: ``child``'s pose in ``parent`` [m]."""
    x, y, z, w = quaternion_xyzw(placement.rotation).tolist()
    return {
        "timestamp": stamp,
        "parent_frame_id": parent,
        "child_frame_id": child,
        "translation": _vector(placement.translation),
        "rotation": {"x": x, "y": y, "z": z, "w": w},
    }


def write_session_mcap(record: SessionRecord, stream: BinaryIO, kinematics: TrocarKinematics) -> None:
    """Write ``record`` to ``stream`` as MCAP (zstd-compressed chunks).

    Args:
        record: the session.
        stream: a binary stream open for writing.
        kinematics: the robot and trocar the session ran (the tip, the RCM error and the frame
            transforms are computed from the logged joint angles).
    """
    model = kinematics.robot.model
    data = model.createData()  # our own workspace: the caller's may be in use
    tip_frame = model.getFrameId("tip")
    writer = Writer(stream, compression=CompressionType.ZSTD)
    writer.start(profile="", library="telemanip")
    channels = {}
    for topic, schema_name in TOPICS.items():
        schema = writer.register_schema(schema_name, "jsonschema", json.dumps(SCHEMAS[schema_name]).encode())
        channels[topic] = writer.register_channel(topic, "json", schema)

    def put(topic: str, t: float, message: dict) -> None:
        ns = int(round(t * 1e9))
        writer.add_message(channels[topic], log_time=ns, publish_time=ns, data=json.dumps(message).encode())

    trocar = kinematics.trocar.pose
    put("/tf", 0.0, {"transforms": [_frame_transform(_stamp(0.0), "base", "trocar", pin.SE3(trocar))]})
    for t, law, gains in record.controllers:
        put("/controller", t, {"timestamp": _stamp(t), "law": law, "gains": gains})
    for i, t in enumerate(record.t.tolist()):
        stamp = _stamp(t)
        put(
            "/joint_states",
            t,
            {
                "timestamp": stamp,
                "q": record.q[i].tolist(),
                "qd_true": record.qd_true[i].tolist(),
                "qd_estimated": record.qd_estimated[i].tolist(),
                "tau": record.tau[i].tolist(),
                "q_reference": record.q_reference[i].tolist(),
            },
        )
        tip, rcm = kinematics.tip_and_rcm(record.q[i], data)  # forward kinematics into `data`
        put(
            "/tip",
            t,
            {
                "timestamp": stamp,
                "tip": _vector(tip),
                "tip_desired": _vector(record.tip_desired[i]),
                "tip_error_mm": 1e3 * float(np.linalg.norm(tip - record.tip_desired[i])),
                "rcm_error_mm": 1e3 * rcm,
            },
        )
        put("/master", t, {"timestamp": stamp, "target": _vector(record.master[i])})
        transforms = [
            _frame_transform(stamp, parent, child, placement)
            for parent, child, placement in _transforms(model, data, tip_frame)
        ]
        put("/tf", t, {"transforms": transforms})
    for t, severity, kind, message in record.events:
        put(
            "/events",
            t,
            {
                "timestamp": _stamp(t),
                "level": LOG_LEVELS.get(severity, 2),
                "message": message,
                "name": kind,
                "file": "",
                "line": 0,
            },
        )
    writer.add_metadata("telemanip", {"configuration": json.dumps(record.configuration)})
    for name, content in record.attachments.items():
        writer.add_attachment(0, 0, name, "text/csv", content)
    writer.finish()


def session_mcap_bytes(record: SessionRecord, kinematics: TrocarKinematics) -> bytes:
    """``record`` as an MCAP file in memory (for a browser download)."""
    buffer = io.BytesIO()
    write_session_mcap(record, buffer, kinematics)
    return buffer.getvalue()


@dataclass(frozen=True)
class SessionLog:
    """A session log read back.

    Attributes:
        messages: topic -> list of (log time [s], decoded JSON message).
        configuration: the run's configuration from the metadata.
        attachments: name -> bytes.
    """

    messages: dict[str, list[tuple[float, dict]]]
    configuration: dict
    attachments: dict[str, bytes]

    def column(self, topic: str, key: str) -> np.ndarray:
        """One field of every message of ``topic`` as an array (vectors {x, y, z} as 3 columns)."""
        values = [m[key] for _, m in self.messages.get(topic, [])]
        if values and isinstance(values[0], dict):
            values = [[v["x"], v["y"], v["z"]] for v in values]
        return np.array(values, float)

    def times(self, topic: str) -> np.ndarray:
        """Log times of ``topic`` [s]."""
        return np.array([t for t, _ in self.messages.get(topic, [])])


#: The topics a replay reads (not ``/tf``: seven transforms a sample, the largest share of a log's decoding).
REPLAY_TOPICS = ("/joint_states", "/tip", "/master", "/controller", "/events")


def read_session_log(source: str | bytes | BinaryIO, topics: Iterable[str] | None = None) -> SessionLog:
    """Read an MCAP session log (a path, the bytes, or a binary stream).

    Args:
        source: the log.
        topics: only these topics' messages (all if None): decoding the rest takes time for nothing.

    Raises:
        ConfigurationError: the file is missing or not an MCAP session log.
    """
    if isinstance(source, bytes):
        stream: BinaryIO = io.BytesIO(source)
    elif isinstance(source, str):
        try:
            stream = open(source, "rb")  # noqa: SIM115 - closed below
        except OSError as error:
            raise ConfigurationError(f"session log {source!r} cannot be opened: {error.strerror}") from None
    else:
        stream = source
    try:
        reader = make_reader(stream)
        messages: dict[str, list[tuple[float, dict]]] = {}
        wanted = None if topics is None else list(topics)
        for _, channel, message in reader.iter_messages(topics=wanted, log_time_order=False):
            messages.setdefault(channel.topic, []).append((message.log_time * 1e-9, json.loads(message.data)))
        for topic in messages.values():  # each topic in log-time order (a stable sort: as written, it is)
            topic.sort(key=lambda item: item[0])
        configuration: dict = {}
        for record in reader.iter_metadata():
            if record.name == "telemanip":
                configuration = json.loads(record.metadata.get("configuration", "{}"))
        attachments = {a.name: bytes(a.data) for a in reader.iter_attachments()}
    except ConfigurationError:
        raise
    except Exception as error:  # the mcap reader raises several kinds on a damaged or foreign file
        raise ConfigurationError(f"not a readable MCAP session log: {type(error).__name__}: {error}") from None
    finally:
        if isinstance(source, str):
            stream.close()
    return SessionLog(messages, configuration, attachments)
