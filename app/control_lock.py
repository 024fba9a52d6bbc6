"""One surgeon at a time: which page may move the arm, as the engine decides.

The engine is the one authority on control (``telemanip.engine.control_authority``): a page's
*Take control* asks it on the page's behalf (``page client 3``), and a program may hold control
over the API instead (``API client ...``), when no page can take it. This lock keeps which of
this viewer's pages holds control and the lease the engine gave it.
"""

import threading

from telemanip.errors import TelemanipError


class ControlLock:
    """Who holds control: one of this viewer's pages, a program over the API, or nobody.

    Args:
        session: the session (a ``RemoteSession`` or an in-process ``PatientSession``): its
            ``take_control``/``release_control`` ask the engine, its ``latest`` state names the holder.
    """

    def __init__(self, session) -> None:
        self._session = session
        self._lock = threading.Lock()
        #: the page (client id) that holds control, or None
        self.holder: int | None = None
        self._lease: str | None = None
        #: why the engine refused the last take, if it did
        self.refusal = ""

    def take(self, client_id: int) -> bool:
        """Ask the engine for control for this page; returns whether ``client_id`` holds it."""
        with self._lock:
            if self.holder is not None:
                return self.holder == client_id
            grant = self._session.take_control(f"page client {client_id}")
            if not grant.granted:
                self.refusal = grant.reason
                return False
            self.holder, self._lease = client_id, grant.lease
            return True

    def release(self, client_id: int) -> bool:
        """Release control if ``client_id`` holds it; returns whether it was released."""
        with self._lock:
            if self.holder != client_id:
                return False
            lease, self.holder, self._lease = self._lease, None, None
        try:
            self._session.release_control(lease)
        except TelemanipError:
            pass  # the engine is gone: its successor starts with control free
        return True

    def client_left(self, client_id: int) -> bool:
        """A client disconnected: its control is released. Returns whether it held it."""
        return self.release(client_id)

    def is_holder(self, client_id: int | None) -> bool:
        """Whether ``client_id`` may move the arm."""
        return client_id is not None and client_id == self.holder

    def program_holder(self) -> str | None:
        """The name of the program that holds control over the API (``API client ...``), or None."""
        latest = self._session.latest
        if latest is None or latest.control_kind != "api":
            return None
        return latest.control_holder

    def describe_holder(self) -> str | None:
        """Who holds control, for a page's message: ``client 3``, ``API client ...``, or None."""
        holder = self.holder
        return f"client {holder}" if holder is not None else self.program_holder()
