"""One surgeon at a time: which browser client may move the arm."""

import threading


class ControlLock:
    """Who holds control. A client takes it when it is free and keeps it until it releases or leaves."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.holder: int | None = None

    def take(self, client_id: int) -> bool:
        """Take control if it is free (or already ours); returns whether ``client_id`` holds it."""
        with self._lock:
            if self.holder is None:
                self.holder = client_id
            return self.holder == client_id

    def release(self, client_id: int) -> bool:
        """Release control if ``client_id`` holds it; returns whether it was released."""
        with self._lock:
            if self.holder == client_id:
                self.holder = None
                return True
            return False

    def client_left(self, client_id: int) -> bool:
        """A client disconnected: its control is released. Returns whether it held it."""
        return self.release(client_id)

    def is_holder(self, client_id: int | None) -> bool:
        """Whether ``client_id`` may move the arm."""
        return client_id is not None and client_id == self.holder
