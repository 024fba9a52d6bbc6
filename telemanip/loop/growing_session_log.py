"""A session's MCAP log built as the session goes, so handing it out costs its last chunk, not the session.

A 10-minute log takes about 4 s of CPU to build (docs/app.md), and on a machine busy with
two software-rendered pages the building thread got a fifth of a core: 21-35 s from the
click to the file. Each row's messages depend on that row alone and the file's chunks close
at sizes fixed by the messages before them (:class:`~telemanip.loop.mcap_bulk.BulkMcapWriter`),
so the rows can be written as they come: :meth:`GrowingSessionLog.add_rows` turns new rows
into messages and writes every chunk they fill; :meth:`GrowingSessionLog.file` adds the laws
and events, the metadata, the attachments and the last chunk to a copy. The file is the
file :func:`~telemanip.loop.session_log.write_session_mcap` writes of the whole record, byte
for byte (``tests/loop/test_growing_session_log.py``).

The chunks so far wait in an anonymous temporary file (as the recorder's rows do,
:mod:`telemanip.loop.row_spool`): about 4.5 MB a minute of session, gone with the process.
"""

import tempfile

import numpy as np

from telemanip.loop.mcap_bulk import BulkMcapWriter
from telemanip.loop.session_messages import (
    attachment_records,
    channels,
    closing_messages,
    metadata_records,
    opening_messages,
    row_messages,
)
from telemanip.loop.session_record import SessionRecord
from telemanip.model.trocar_kinematics import TrocarKinematics


class GrowingSessionLog:
    """One session's log, its rows added a part at a time.

    Args:
        kinematics: the robot and trocar the session runs.
    """

    def __init__(self, kinematics: TrocarKinematics) -> None:
        self.kinematics = kinematics
        self._file = tempfile.TemporaryFile()  # noqa: SIM115 - held open for the log's life, closed in close()
        self._writer = BulkMcapWriter(self._file, channels())
        self._writer.add(opening_messages(kinematics))
        #: rows added so far
        self.rows = 0

    def add_rows(self, rows: np.ndarray, nq: int) -> None:
        """Add the session's next rows (as the recorder holds them, ``(n, 1 + 5 nq + 6)``)."""
        if len(rows):
            self._writer.add(row_messages(SessionRecord.from_rows(np.asarray(rows, float), nq), self.kinematics))
            self.rows += len(rows)

    def file(
        self,
        controllers: list[tuple[float, str, dict]],
        events: list[tuple[float, str, str, str]],
        configuration: dict,
        attachments: dict[str, bytes],
    ) -> bytes:
        """The log of the rows added so far with these laws, events, configuration and attachments [bytes]."""
        return self._writer.finished_copy(
            closing_messages(controllers, events),
            metadata=metadata_records(configuration),
            attachments=attachment_records(attachments),
        )

    def close(self) -> None:
        """Let the temporary file go."""
        self._file.close()
