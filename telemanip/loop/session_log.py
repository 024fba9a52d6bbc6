"""Session logs that robotics tools open: MCAP with JSON messages and Foxglove's well-known schemas.

A :class:`SessionRecorder` is a supervisor hook of the :class:`Simulation` (it returns
the torque unchanged), so it sees exactly what the law saw: the measurement, the
reference and the commanded torque. Every ``decimation``-th control step it keeps one
row in a :class:`~telemanip.loop.row_spool.RowSpool` (flat memory). :meth:`SessionRecorder.record`
returns the session as a :class:`SessionRecord` (plain arrays), :meth:`SessionRecorder.spooled`
as a :class:`SpooledRecord` (the same but the rows on the spool's file, which another process
reads itself: what the app's engine hands its viewer), and :func:`write_session_mcap` writes a
record as MCAP into any binary stream (a file, or a ``BytesIO`` for a browser download), in
whichever process holds the record: the app builds its downloads in the viewer's process, so
that building a long log never takes the control loop's time.

The topics, their schemas and how the messages are encoded are in
:mod:`telemanip.loop.session_messages`; the file is written a chunk at a time by
:mod:`telemanip.loop.mcap_bulk`. Metadata ``telemanip`` holds the run's configuration (JSON);
an attachment ``master_path.csv`` may hold the master path itself, for an exact replay.

Written one message at a time (a dict each, ``json.dumps``, pinocchio a row, ``mcap``'s
``Writer``), a 10-minute session took 17 s of CPU on this machine; what each part costs now,
and the download's other stages, are in docs/app.md (``tools/bench_session_log.py``).
"""

import io
import json
import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import BinaryIO

import numpy as np
from mcap.reader import make_reader
from mcap.writer import MCAP0_MAGIC

from telemanip.errors import ConfigurationError
from telemanip.loop.mcap_bulk import write_mcap
from telemanip.loop.row_spool import RowSpool
from telemanip.loop.session_messages import attachment_records, channels, metadata_records, session_messages
from telemanip.loop.session_record import SessionRecord, SpooledRecord
from telemanip.model.signals import JointReference, Measurement
from telemanip.model.trocar_kinematics import TrocarKinematics

__all__ = [
    "SessionLog",
    "SessionRecord",
    "SessionRecorder",
    "SpooledRecord",
    "check_session_log",
    "read_session_log",
    "write_session_mcap",
]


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

    def spooled(self) -> SpooledRecord:
        """The session so far with its rows left in the spool (bounded: at most one block of rows is copied)."""
        return SpooledRecord(
            nq=self.simulation.plant.robot.nq,
            rows=self.spool.extent(),
            controllers=list(self.controllers),
            events=list(self.events),
            configuration=dict(self.configuration),
            attachments=dict(self.attachments),
        )

    def record(self) -> SessionRecord:
        """The session so far (a copy: the recorder goes on)."""
        return self.spooled().read(self.spool.fileno())

    def to_mcap(self, stream: BinaryIO) -> None:
        """Write the session to ``stream`` as MCAP (zstd-compressed chunks)."""
        write_session_mcap(self.record(), stream, self.simulation.kinematics)

    def to_bytes(self) -> bytes:
        """The MCAP file in memory (for a download from the browser app)."""
        return session_mcap_bytes(self.record(), self.simulation.kinematics)


def write_session_mcap(record: SessionRecord, stream: BinaryIO, kinematics: TrocarKinematics) -> None:
    """Write ``record`` to ``stream`` as MCAP (zstd-compressed chunks).

    Args:
        record: the session.
        stream: a seekable binary stream open for writing, at the file's start.
        kinematics: the robot and trocar the session ran (the tip, the RCM error and the frame
            transforms are computed from the logged joint angles).
    """
    write_mcap(
        stream,
        channels(),
        session_messages(record, kinematics),
        metadata=metadata_records(record.configuration),
        attachments=attachment_records(record.attachments),
    )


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


def _named(source: str | bytes | BinaryIO) -> str:
    """How an error names a session log: its path, or its size when it came as bytes or a nameless stream."""
    if isinstance(source, str):
        return f"session log {source!r}"
    if isinstance(source, bytes):
        return f"session log of {len(source)} bytes"
    name = getattr(source, "name", None)
    return f"session log {name!r}" if isinstance(name, str) else "session log stream"


def _framing_problem(stream: BinaryIO) -> str | None:
    """What is wrong with a seekable stream's MCAP framing (None if it opens and closes as MCAP does).

    An MCAP file begins and ends with the same 8 magic bytes (the specification's); checking both
    ends first turns the reader's own words on a foreign or cut file ("unpack requires a buffer
    of 8 bytes", "record has length 7155168460791945642") into what the user can act on.
    The stream is left where it was.
    """
    where = stream.tell()
    try:
        size = stream.seek(0, os.SEEK_END) - where
        stream.seek(where)
        head = stream.read(len(MCAP0_MAGIC))
        if size <= 0:
            return "is empty (0 bytes): not an MCAP session log"
        if not (MCAP0_MAGIC.startswith(head) if size < len(MCAP0_MAGIC) else head == MCAP0_MAGIC):
            return f"is not an MCAP session log (it begins {head!r}, not with MCAP's magic bytes {MCAP0_MAGIC!r})"
        stream.seek(where + max(size - len(MCAP0_MAGIC), 0))
        if size < 2 * len(MCAP0_MAGIC) or stream.read(len(MCAP0_MAGIC)) != MCAP0_MAGIC:
            return f"is not a whole MCAP session log (it ends {size} bytes in, before MCAP's closing bytes: truncated?)"
        return None
    finally:
        stream.seek(where)


def check_session_log(source: str | os.PathLike | bytes | BinaryIO) -> None:
    """Refuse, in one line naming it, a session log that cannot be opened or is not framed as MCAP.

    Cheap (it reads 16 bytes): a command calls it before saying that it reads the log, so that a
    bad file gives the refusal and nothing else. :func:`read_session_log` calls it too.

    Args:
        source: a path, the log's bytes, or a binary stream (a stream that cannot seek is left
            to the reader).

    Raises:
        ConfigurationError: the file is missing, unreadable, empty, not MCAP, or cut short.
    """
    if isinstance(source, os.PathLike):
        source = os.fspath(source)
    if isinstance(source, str):
        try:
            with open(source, "rb") as stream:
                problem = _framing_problem(stream)
        except OSError as error:
            raise ConfigurationError(f"{_named(source)} cannot be opened: {error.strerror}") from None
    elif isinstance(source, bytes):
        problem = _framing_problem(io.BytesIO(source))
    else:
        problem = _framing_problem(source) if source.seekable() else None
    if problem is not None:
        raise ConfigurationError(f"{_named(source)} {problem}")


def read_session_log(source: str | os.PathLike | bytes | BinaryIO, topics: Iterable[str] | None = None) -> SessionLog:
    """Read an MCAP session log (a path, the bytes, or a binary stream).

    Args:
        source: the log.
        topics: only these topics' messages (all if None): decoding the rest takes time for nothing.

    Raises:
        ConfigurationError: the file is missing or not an MCAP session log (one line that names it).
    """
    if isinstance(source, os.PathLike):
        source = os.fspath(source)
    check_session_log(source)
    if isinstance(source, bytes):
        stream: BinaryIO = io.BytesIO(source)
    elif isinstance(source, str):
        try:
            stream = open(source, "rb")  # noqa: SIM115 - closed below
        except OSError as error:
            raise ConfigurationError(f"{_named(source)} cannot be opened: {error.strerror}") from None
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
    except Exception as error:  # framed as MCAP but damaged inside: the mcap reader raises several kinds
        reason = " ".join(f"{type(error).__name__}: {error}".split())  # one line, whatever the reader said
        raise ConfigurationError(f"{_named(source)} is a damaged MCAP session log ({reason})") from None
    finally:
        if isinstance(source, str):
            stream.close()
    return SessionLog(messages, configuration, attachments)
