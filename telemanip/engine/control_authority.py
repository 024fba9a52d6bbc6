"""One surgeon at a time: the engine's record of who holds control of the arm, page or program.

The engine is the one authority: the viewer asks it for control on behalf of a page
(``page client 3``), a program asks it over the API (``API client crtk_circle``). Whoever is
granted control gets a *lease*, a random string that every command of theirs carries; a command
whose lease is not the holder's is refused and moves nothing. Control is free again when the
holder releases it, or (a program) when its liveliness token has been gone for the API's
watchdog time (:mod:`telemanip.server.api_server`).

Beside the surgeon's control there is one narrower grant, the *camera*: a program (an autocamera)
may move the endoscope arm alone, whoever holds control. The surgeon always wins: their scope
input suspends the camera's commands (:mod:`telemanip.engine.camera_modes`), and their Release
control, or the camera mode set to *manual*, ends the camera's grant.
"""

import secrets
import threading
import time
from dataclasses import dataclass

#: Who may hold control.
KINDS = ("page", "api")


@dataclass(frozen=True)
class Holder:
    """The holder of control.

    Attributes:
        name: how the page and the logs name it (``page client 3``, ``API client crtk_circle``).
        kind: ``page`` or ``api``.
        lease: the string its commands carry.
        since: when it was granted control (monotonic clock) [s].
        role: ``control`` (the surgeon's: every arm) or ``camera`` (the endoscope arm's motion alone).
    """

    name: str
    kind: str
    lease: str
    since: float
    role: str = "control"


@dataclass(frozen=True)
class Grant:
    """The answer to a request for control.

    Attributes:
        granted: whether the requester holds control now.
        lease: its lease if granted, else None.
        holder: the name of whoever holds control now (None: free).
        reason: why not, if refused.
    """

    granted: bool
    lease: str | None
    holder: str | None
    reason: str = ""


class ControlAuthority:
    """Who holds control; thread safe."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._holder: Holder | None = None
        self._camera: Holder | None = None

    @property
    def camera(self) -> Holder | None:
        """The camera's grant (a program moving the endoscope alone), or None."""
        return self._camera

    def take_camera(self, name: str) -> Grant:
        """Grant a program the endoscope arm's motion commands, if no other program has them."""
        with self._lock:
            camera = self._camera
            if camera is not None:
                return Grant(False, None, camera.name, f"{camera.name} moves the camera")
            self._camera = Holder(name, "api", secrets.token_urlsafe(12), time.monotonic(), "camera")
            return Grant(True, self._camera.lease, name)

    def revoke_camera(self) -> Holder | None:
        """End the camera's grant (the surgeon's Release control, or *manual*); returns it, or None."""
        with self._lock:
            camera, self._camera = self._camera, None
            return camera

    @property
    def holder(self) -> Holder | None:
        """The holder, or None when control is free."""
        return self._holder

    def take(self, name: str, kind: str) -> Grant:
        """Take control if it is free; a page that holds it already is given its lease again.

        Args:
            name: the requester's name (a page's is unique: the viewer numbers its pages; two
                programs may give the same name, so a program never gets another's lease).
            kind: ``page`` or ``api``.
        """
        if kind not in KINDS:
            raise ValueError(f"control kind {kind!r} must be one of {KINDS}")
        with self._lock:
            holder = self._holder
            if holder is not None and (holder.name != name or kind == "api"):
                return Grant(False, None, holder.name, f"{holder.name} holds control")
            if holder is None:
                holder = Holder(name, kind, secrets.token_urlsafe(12), time.monotonic())
                self._holder = holder
            return Grant(True, holder.lease, holder.name)

    def release(self, lease: str | None) -> Holder | None:
        """Give control back; returns the holder that released, or None if ``lease`` is not the holder's."""
        with self._lock:
            camera = self._camera
            if camera is not None and lease is not None and lease == camera.lease:
                self._camera = None
                return camera
            holder = self._holder
            if holder is None or lease is None or lease != holder.lease:
                return None
            self._holder = None
            return holder

    def refusal(self, lease: str | None, camera_command: bool = False) -> str | None:
        """None if ``lease`` is the holder's (or, for a camera command, the camera's), else why a command
        carrying it is refused.

        Args:
            lease: the lease the command carries.
            camera_command: the command moves the endoscope arm only (``ECM`` servo, move, hold).
        """
        holder = self._holder
        if holder is not None and lease == holder.lease:
            return None
        camera = self._camera
        if camera is not None and lease == camera.lease:
            return None if camera_command else f"{camera.name} has the camera alone: this command needs control"
        if holder is None:
            return "control is free: take control first (telemanip/control/take)"
        return f"{holder.name} holds control: this lease is not the holder's"
