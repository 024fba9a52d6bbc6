"""Session logs that robotics tools open: MCAP with JSON messages and Foxglove's well-known schemas.

A :class:`SessionRecorder` is a supervisor hook of the :class:`Simulation` (it returns
the torque unchanged), so it sees exactly what the law saw: the measurement, the
reference and the commanded torque. Every ``decimation``-th control step it keeps one
row in memory (numpy arrays); :meth:`SessionRecorder.to_mcap` writes the whole session
as MCAP into any binary stream (a file, or a ``BytesIO`` for a browser download).

Topics (JSON messages, times are simulated time since the start [ns], positions [m],
angles [rad], torques [N m]):

* ``/joint_states`` (``telemanip.JointState``): ``q``, ``qd_true``, ``qd_estimated``
  (what the law saw), ``tau`` (commanded, before the plant's saturation), ``q_reference``;
* ``/tip`` (``telemanip.Tip``): tip and desired tip in the trocar frame, tip and RCM error [mm];
* ``/master`` (``telemanip.MasterInput``): the master's tip target in the trocar frame;
* ``/controller`` (``telemanip.Controller``): law and gains, at the start and on every change;
* ``/events`` (``foxglove.Log``): the session's events, for Foxglove's Log panel;
* ``/tf`` (``foxglove.FrameTransform``): base -> link1 ... link6 -> tip, and base -> trocar,
  for Foxglove's 3D panel.

Metadata ``telemanip`` holds the run's configuration (JSON); an attachment
``master_path.csv`` may hold the master path itself, for an exact replay.
"""

import io
import json
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import BinaryIO

import numpy as np
import pinocchio as pin
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from telemanip.errors import ConfigurationError
from telemanip.model.signals import JointReference, Measurement

#: Foxglove Log levels by our event severities.
LOG_LEVELS = {"debug": 1, "info": 2, "warning": 3, "fault": 4, "error": 4, "fatal": 5}

_TIME = {
    "type": "object",
    "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0}},
}
_VECTOR3 = {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"}}
_ARRAY = {"type": "array", "items": {"type": "number"}}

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
    "foxglove.FrameTransform": {
        "type": "object",
        "properties": {
            "timestamp": _TIME,
            "parent_frame_id": {"type": "string"},
            "child_frame_id": {"type": "string"},
            "translation": _VECTOR3,
            "rotation": {"type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}},
        },
    },
}

#: Topic -> schema name.
TOPICS = {
    "/joint_states": "telemanip.JointState",
    "/tip": "telemanip.Tip",
    "/master": "telemanip.MasterInput",
    "/controller": "telemanip.Controller",
    "/events": "foxglove.Log",
    "/tf": "foxglove.FrameTransform",
}


def _stamp(t: float) -> dict:
    ns = int(round(t * 1e9))
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _vector(v: np.ndarray) -> dict:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


@dataclass
class _Rows:
    """Columns of the recorded samples."""

    t: list = field(default_factory=list)
    q: list = field(default_factory=list)
    qd_true: list = field(default_factory=list)
    qd_estimated: list = field(default_factory=list)
    tau: list = field(default_factory=list)
    q_reference: list = field(default_factory=list)
    tip_desired: list = field(default_factory=list)
    master: list = field(default_factory=list)


class SessionRecorder:
    """Records a running simulation for an MCAP session log (install with :meth:`attach`).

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
        self.simulation = simulation
        self.decimation = max(1, int(round(1.0 / (rate_hz * dt))))
        self.master = master
        self.configuration = dict(configuration or {})
        self.max_rows = int(max_seconds * rate_hz)
        self.rows = _Rows()
        self.events: list[tuple[float, str, str, str]] = []
        self.controllers: list[tuple[float, str, dict]] = []
        self.attachments: dict[str, bytes] = {}
        self._model = simulation.plant.robot.model
        self._data = self._model.createData()  # our own workspace: the plant's is in use
        self._tip_frame = self._model.getFrameId("tip")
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
        if plant.steps % self.decimation or len(self.rows.t) >= self.max_rows:
            return tau
        controller = self.simulation.controller
        law = (controller.name, tuple((k, tuple(np.atleast_1d(v))) for k, v in controller.gains.items()))
        if law != self._last_law:
            self._last_law = law
            self.controllers.append((plant.t, controller.name, {k: np.atleast_1d(v).tolist() for k, v in law[1]}))
        rows = self.rows
        rows.t.append(plant.t)
        rows.q.append(plant.q.copy())
        rows.qd_true.append(plant.v.copy())
        rows.qd_estimated.append(np.array(measurement.qd, float))
        rows.tau.append(np.array(tau, float))
        rows.q_reference.append(reference.q.copy())
        rows.tip_desired.append(reference.tip.copy())
        rows.master.append(reference.tip.copy() if self.master is None else np.array(self.master(plant.t), float))
        return tau

    # ---- writing ------------------------------------------------------------------------

    def _transforms(self, q: np.ndarray) -> list[tuple[str, str, pin.SE3]]:
        model, data = self._model, self._data
        pin.forwardKinematics(model, data, q)
        transforms = [("base" if i == 1 else f"link{i - 1}", f"link{i}", data.liMi[i]) for i in range(1, model.njoints)]
        tip = model.frames[self._tip_frame]
        transforms.append((f"link{tip.parentJoint}", "tip", tip.placement))
        return transforms

    def to_mcap(self, stream: BinaryIO, trocar_pose: np.ndarray | None = None) -> None:
        """Write the session to ``stream`` as MCAP (zstd-compressed chunks)."""
        kinematics = self.simulation.kinematics
        writer = Writer(stream, compression=CompressionType.ZSTD)
        writer.start(profile="", library="telemanip")
        channels = {}
        for topic, schema_name in TOPICS.items():
            schema = writer.register_schema(schema_name, "jsonschema", json.dumps(SCHEMAS[schema_name]).encode())
            channels[topic] = writer.register_channel(topic, "json", schema)

        def put(topic: str, t: float, message: dict) -> None:
            ns = int(round(t * 1e9))
            writer.add_message(channels[topic], log_time=ns, publish_time=ns, data=json.dumps(message).encode())

        trocar = kinematics.trocar.pose if trocar_pose is None else trocar_pose
        rotation = pin.Quaternion(trocar[:3, :3])
        put(
            "/tf",
            0.0,
            {
                "timestamp": _stamp(0.0),
                "parent_frame_id": "base",
                "child_frame_id": "trocar",
                "translation": _vector(trocar[:3, 3]),
                "rotation": {"x": rotation.x, "y": rotation.y, "z": rotation.z, "w": rotation.w},
            },
        )
        for t, law, gains in self.controllers:
            put("/controller", t, {"timestamp": _stamp(t), "law": law, "gains": gains})
        rows = self.rows
        for i, t in enumerate(rows.t):
            stamp = _stamp(t)
            put(
                "/joint_states",
                t,
                {
                    "timestamp": stamp,
                    "q": rows.q[i].tolist(),
                    "qd_true": rows.qd_true[i].tolist(),
                    "qd_estimated": rows.qd_estimated[i].tolist(),
                    "tau": rows.tau[i].tolist(),
                    "q_reference": rows.q_reference[i].tolist(),
                },
            )
            tip, rcm = kinematics.tip_and_rcm(rows.q[i], self._data)
            put(
                "/tip",
                t,
                {
                    "timestamp": stamp,
                    "tip": _vector(tip),
                    "tip_desired": _vector(rows.tip_desired[i]),
                    "tip_error_mm": 1e3 * float(np.linalg.norm(tip - rows.tip_desired[i])),
                    "rcm_error_mm": 1e3 * rcm,
                },
            )
            put("/master", t, {"timestamp": stamp, "target": _vector(rows.master[i])})
            for parent, child, placement in self._transforms(rows.q[i]):
                quaternion = pin.Quaternion(placement.rotation)
                put(
                    "/tf",
                    t,
                    {
                        "timestamp": stamp,
                        "parent_frame_id": parent,
                        "child_frame_id": child,
                        "translation": _vector(placement.translation),
                        "rotation": {"x": quaternion.x, "y": quaternion.y, "z": quaternion.z, "w": quaternion.w},
                    },
                )
        for t, severity, kind, message in self.events:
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
        writer.add_metadata("telemanip", {"configuration": json.dumps(self.configuration)})
        for name, data in self.attachments.items():
            writer.add_attachment(0, 0, name, "text/csv", data)
        writer.finish()

    def to_bytes(self) -> bytes:
        """The MCAP file in memory (for a download from the browser app)."""
        buffer = io.BytesIO()
        self.to_mcap(buffer)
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


def read_session_log(source: str | bytes | BinaryIO) -> SessionLog:
    """Read an MCAP session log (a path, the bytes, or a binary stream).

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
        for _, channel, message in reader.iter_messages(log_time_order=True):
            messages.setdefault(channel.topic, []).append((message.log_time * 1e-9, json.loads(message.data)))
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
