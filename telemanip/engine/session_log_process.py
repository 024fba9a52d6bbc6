"""The engine's session log, built beside the viewer as the session goes.

The viewer's process serves the pages (viser's event loop) and runs the display loop at 30 Hz.
Built there at the click, a 10-minute log (about 4 s of CPU) shared the GIL with both and, with
two pages in the endoscope view on this 2-core machine, took 21-35 s from the click to the file.
Here a child process of the viewer's (spawned once, then kept) holds a
:class:`~telemanip.loop.growing_session_log.GrowingSessionLog` of the engine's session:
:meth:`SessionLogProcess.update` hands it the rows it lacks (read from the engine's spool by
offset), and :meth:`SessionLogProcess.build` updates it once more and asks it for the file,
which costs the last chunk and the rows since the last update, not the session.

If the engine's spool is not the one the child has been following (a new engine, a cleared
recorder), the child starts over from the first row. If the child cannot be started or dies,
the log is built in the caller's process from the whole record, so a download never fails for
the helper's sake.
"""

import multiprocessing as mp
import threading
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

import numpy as np

from telemanip.loop.growing_session_log import GrowingSessionLog
from telemanip.loop.row_spool import read_rows
from telemanip.loop.session_log import session_mcap_bytes
from telemanip.loop.session_record import SpooledRecord
from telemanip.model.trocar_kinematics import TrocarKinematics

# --- in the child process ----------------------------------------------------------------
_KINEMATICS: TrocarKinematics | None = None  # set once when the child starts
_LOG: GrowingSessionLog | None = None


def _remember(kinematics: TrocarKinematics) -> None:
    global _KINEMATICS
    _KINEMATICS = kinematics


def _add_rows(rows: np.ndarray, nq: int, from_start: bool) -> int:
    global _LOG
    assert _KINEMATICS is not None, "the builder process started without its kinematics"
    if from_start or _LOG is None:
        if _LOG is not None:
            _LOG.close()
        _LOG = GrowingSessionLog(_KINEMATICS)
    _LOG.add_rows(rows, nq)
    return _LOG.rows


def _file(spooled: SpooledRecord) -> bytes:
    assert _LOG is not None, "a file asked of a builder that was given no rows"
    return _LOG.file(spooled.controllers, spooled.events, spooled.configuration, spooled.attachments)


# --- in the viewer's process ---------------------------------------------------------------
class SessionLogProcess:
    """Follows one engine's session log in a child process and builds its MCAP file on request.

    Args:
        kinematics: the robot and trocar the sessions run (sent to the child once).
    """

    def __init__(self, kinematics: TrocarKinematics) -> None:
        self.kinematics = kinematics
        self._pool: ProcessPoolExecutor | None = None
        self._lock = threading.Lock()  # one request at a time: the child follows one spool
        self._rows_given = 0  # rows of the spool the child has
        self._last_row_given: np.ndarray | None = None  # to tell the same spool from a new one
        #: where the last log was built: "child process" or "this process" (after a failure)
        self.last_built_in: str | None = None

    def update(self, spooled: SpooledRecord, fd: int) -> int:
        """Hand the child the rows of ``spooled`` it lacks; returns the rows it has.

        Args:
            spooled: the engine's session (what ``RemoteSession.spooled_session_record`` returns).
            fd: a descriptor of the engine's spool file (only read; the caller closes it).

        Raises:
            BrokenProcessPool, OSError: the child could not be started or died (the next call starts one).
        """
        with self._lock:
            return self._update(spooled, fd)

    def build(self, spooled: SpooledRecord, fd: int) -> bytes:
        """The session log of ``spooled`` as an MCAP file [bytes] (the arguments as :meth:`update`)."""
        with self._lock:
            try:
                self._update(spooled, fd)
                data = self._submit(_file, spooled)
                self.last_built_in = "child process"
                return data
            except (BrokenProcessPool, OSError):
                self._close_pool()  # a new child next time, following the spool from its start
            self.last_built_in = "this process"
            return session_mcap_bytes(spooled.read(fd), self.kinematics)

    def close(self) -> None:
        """End the child process (if one was started)."""
        with self._lock:
            self._close_pool()

    def _update(self, spooled: SpooledRecord, fd: int) -> int:
        extent = spooled.rows
        total = len(extent)
        given = self._rows_given
        if given and (total < given or not np.array_equal(read_rows(fd, extent, given - 1)[0], self._last_row_given)):
            given = 0  # not the spool the child has followed (a new engine, a cleared recorder)
        rows = read_rows(fd, extent, given)
        if given == 0 or len(rows):
            self._rows_given = self._submit(_add_rows, rows, spooled.nq, given == 0)
            if len(rows):
                self._last_row_given = rows[-1].copy()
        return self._rows_given

    def _submit(self, function, *args):
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                max_workers=1,
                mp_context=mp.get_context("spawn"),  # a clean interpreter: none of the viewer's threads
                initializer=_remember,
                initargs=(self.kinematics,),
            )
        try:
            return self._pool.submit(function, *args).result()
        except BrokenProcessPool:
            self._close_pool()
            raise

    def _close_pool(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        self._rows_given, self._last_row_given = 0, None
