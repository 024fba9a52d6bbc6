"""A recorded session as data: whole (:class:`SessionRecord`), or its rows left in the spool (:class:`SpooledRecord`).

A :class:`~telemanip.loop.session_log.SessionRecorder` keeps one row of ``1 + 5 nq + 6``
numbers a sample in a :class:`~telemanip.loop.row_spool.RowSpool` (the columns are
:meth:`SessionRecord.columns`). A :class:`SpooledRecord` is everything of the session but the
rows already on the spool's file: its size is bounded whatever the session's length (at most
one block of rows, the laws, the events, the configuration), so it is what the engine process
hands the viewer, with a descriptor of the spool's file; :meth:`SpooledRecord.read` reads the
rest from that file and returns the whole :class:`SessionRecord`.
"""

from dataclasses import dataclass, field

import numpy as np

from telemanip.loop.row_spool import SpoolExtent, read_rows


@dataclass
class SessionRecord:
    """A recorded session, ready to be written as MCAP.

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

    @staticmethod
    def from_rows(rows: np.ndarray, nq: int, **rest) -> "SessionRecord":
        """A record of recorded ``rows`` ``(n, 1 + 5 nq + 6)``; ``rest`` are the other fields."""
        spans = SessionRecord.columns(nq)
        return SessionRecord(
            t=rows[:, 0].copy(), **{name: rows[:, span].copy() for name, span in spans.items() if name != "t"}, **rest
        )


@dataclass
class SpooledRecord:
    """A session whose rows stay in the recorder's spool: what crosses the engine's pipe (picklable).

    Attributes:
        nq: joints per row.
        rows: the spool's rows at the time it was taken: how many are on the file, and a copy
            of the few in memory.
        controllers: (time [s], law, gains) at the start and on every change.
        events: (time [s], severity, kind, message).
        configuration: the run's configuration (the log's metadata).
        attachments: file name -> bytes.
    """

    nq: int
    rows: SpoolExtent
    controllers: list[tuple[float, str, dict]] = field(default_factory=list)
    events: list[tuple[float, str, str, str]] = field(default_factory=list)
    configuration: dict = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)

    def read(self, fd: int) -> SessionRecord:
        """The whole record, the older rows read from ``fd``, a descriptor of the spool's file (only read).

        Raises:
            OSError: the file holds fewer rows than this record says (the spool was cleared).
        """
        return SessionRecord.from_rows(
            read_rows(fd, self.rows),
            self.nq,
            controllers=list(self.controllers),
            events=list(self.events),
            configuration=dict(self.configuration),
            attachments=dict(self.attachments),
        )
