"""Session logs built in a process of their own, beside the viewer rather than inside it.

The viewer's process serves the pages (viser's event loop) and runs the display loop at 30 Hz;
a 10-minute log takes about 4 s of CPU to build (docs/app.md). Built on a thread of that
process, the build shared its GIL with both: with two pages in the endoscope view on this
2-core machine the same 4 s of CPU took 21 s from the click to the file, and the pages'
updates waited meanwhile. A child process of its own (spawned once, on the first download,
then kept) takes no GIL from the viewer and gets whatever CPU the machine has left.

If a child cannot be started or dies, the log is built in the caller's process instead, so a
download never fails for the helper's sake.
"""

import multiprocessing as mp
import threading
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

from telemanip.loop.session_log import session_mcap_bytes
from telemanip.loop.session_record import SessionRecord
from telemanip.model.trocar import TrocarKinematics

_KINEMATICS: TrocarKinematics | None = None  # the child's, set once when it starts


def _remember(kinematics: TrocarKinematics) -> None:
    global _KINEMATICS
    _KINEMATICS = kinematics


def _build(record: SessionRecord) -> bytes:
    assert _KINEMATICS is not None, "the builder process started without its kinematics"
    return session_mcap_bytes(record, _KINEMATICS)


class SessionLogProcess:
    """Builds session logs (MCAP bytes) in one child process, kept for the next download.

    Args:
        kinematics: the robot and trocar the sessions run (sent to the child once).
    """

    def __init__(self, kinematics: TrocarKinematics) -> None:
        self.kinematics = kinematics
        self._pool: ProcessPoolExecutor | None = None
        self._lock = threading.Lock()  # one build at a time: two would share the child anyway
        #: where the last log was built: "child process" or "this process" (after a failure)
        self.last_built_in: str | None = None

    def build(self, record: SessionRecord) -> bytes:
        """``record`` as an MCAP file [bytes], built in the child process."""
        with self._lock:
            try:
                if self._pool is None:
                    self._pool = ProcessPoolExecutor(
                        max_workers=1,
                        mp_context=mp.get_context("spawn"),  # a clean interpreter: none of the viewer's threads
                        initializer=_remember,
                        initargs=(self.kinematics,),
                    )
                data = self._pool.submit(_build, record).result()
                self.last_built_in = "child process"
                return data
            except (BrokenProcessPool, OSError):
                self._close_pool()  # a new child next time
            self.last_built_in = "this process"
            return session_mcap_bytes(record, self.kinematics)

    def close(self) -> None:
        """End the child process (if one was started)."""
        with self._lock:
            self._close_pool()

    def _close_pool(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
