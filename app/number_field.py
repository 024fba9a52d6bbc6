"""A number box that commits on Enter, accepts scientific notation and says why a value was refused.

viser's own number input sends every keystroke (typing 0.5 sends 0 first) and its
formatter eats the ``e`` of ``1e3``. This field is a text input inside a viser form:
keystrokes only change the text, and pressing Enter submits the form, which commits the
value. Leaving the field by using any other control of the panel commits it too
(:meth:`NumberField.commit_pending`: the server cannot see a blur, but it sees the next
thing the same person does). A refused value snaps back to the value in use and the
reason stays on the line under the field.

What runs is what the box shows: the page sends the typed text before its Enter
(:mod:`telemanip_app.typed_text_flush`), and after every commit or refusal the field sends
the page the text of the value in use even where the server believes the page has it
already (a keystroke the page's throttle dropped would otherwise leave the box showing
text that never ran).
"""

import threading
import time
from collections.abc import Callable

import numpy as np
import viser

from telemanip.errors import ConfigurationError, TelemanipError

#: How long a refusal's reason stays under the field before the field's own note comes back [s].
REFUSAL_SHOWN_S = 12.0


def format_number(value: float) -> str:
    """Four significant digits, scientific notation outside [1e-3, 1e5), written as typed (``1e4``, not ``1e+04``)."""
    value = float(value)
    text = f"{value:.3e}" if value != 0.0 and not 1e-3 <= abs(value) < 1e5 else f"{value:.4g}"
    return text.replace("e+0", "e").replace("e-0", "e-").replace("e+", "e")


def format_values(values: np.ndarray) -> str:
    """One number if all six are equal, else six comma-separated ones."""
    values = np.atleast_1d(np.asarray(values, float))
    if np.all(values == values[0]):
        return format_number(values[0])
    return ", ".join(format_number(v) for v in values)


def parse_values(text: str, count: int) -> np.ndarray:
    """``"1e3"`` or ``"1, 2, 3, 4, 5, 6"`` as an array of 1 or ``count`` finite floats.

    Raises:
        ConfigurationError: not numbers, a wrong count, or NaN/inf.
    """
    pieces = [piece.strip() for piece in str(text).replace(";", ",").split(",")]
    try:
        values = np.array([float(piece) for piece in pieces], float)
    except ValueError:
        raise ConfigurationError(f"{text.strip()[:40]!r} is not a number (1e3 and 0.5 are)") from None
    if len(values) not in (1, count):
        raise ConfigurationError(f"give one number or {count}, not {len(values)}")
    if not np.all(np.isfinite(values)):
        raise ConfigurationError("the value must be finite")
    return values


class NumberField:
    """A labelled number (or per-joint numbers) box with a note line, committed on Enter.

    Args:
        gui: the client's GUI API.
        label: label, with the unit, e.g. ``K_D [N m s/rad]``.
        value: the value in use.
        commit: called with the parsed value when the user commits; raises
            ConfigurationError (or returns normally) to refuse (or accept).
        count: how many numbers may be given at once (6 for per-joint gains).
        default: the default, marked on the note line (None: no default to show).
        accepts: the values accepted, as the note line says them (``"0.1-1"``, ``"(0, 1e4]"``). A note, not
            a tooltip: a tooltip opens where the pointer rests after one clicks the box, over what is above it.
    """

    def __init__(
        self,
        gui: viser.GuiApi,
        label: str,
        value: float | np.ndarray,
        commit: Callable[[viser.GuiEvent, np.ndarray], None],
        count: int = 1,
        default: float | np.ndarray | None = None,
        accepts: str | None = None,
    ) -> None:
        self._commit = commit
        self._count = count
        self.default = None if default is None else np.atleast_1d(np.asarray(default, float))
        self.accepts = accepts
        self._refused_at: float | None = None  # monotonic time of the refusal the note shows
        self.value = np.atleast_1d(np.asarray(value, float))
        self._pending = False
        self._programmatic = False
        # viser runs the keystroke and the submit callbacks in a thread pool, possibly at once
        self._lock = threading.RLock()
        self.form = gui.add_form(None)
        with self.form:
            self.text = gui.add_text(label, format_values(self.value))
            self.note = gui.add_markdown(self._note())
        self.text.on_update(self._on_keystroke)
        self.form.on_submit(self._on_submit)

    # --- what the page does -------------------------------------------------------------
    def _on_keystroke(self, event: viser.GuiEvent) -> None:
        if event.client_id is None or self._programmatic:
            return
        with self._lock:
            if self.text.value == format_values(self.value):
                return  # the text of the value in use (a late copy of a committed keystroke): nothing to apply
            self._pending = True
            self.note.content = "_press Enter to apply_"

    def _on_submit(self, event: viser.GuiEvent) -> None:
        self.commit_pending(event)

    def commit_pending(self, event: viser.GuiEvent) -> None:
        """Commit the typed text if it was edited (on Enter, or when the user goes on to another control)."""
        with self._lock:
            if not self._pending:
                return
            self._pending = False
            try:
                values = parse_values(self.text.value, self._count)
                self._commit(event, values)
            except Exception as error:  # noqa: BLE001 - refused, whatever the reason: shown here, never raised
                self.refuse(str(error) if isinstance(error, TelemanipError) else f"{type(error).__name__}: {error}")
                return
            self.show(values)

    # --- what the server does -----------------------------------------------------------
    def show(self, value: float | np.ndarray) -> None:
        """Display the value in use (after a commit, or a change made by someone else)."""
        with self._lock:
            self.value = np.atleast_1d(np.asarray(value, float))
            self._pending = False
            self._refused_at = None
            self._set_text(format_values(self.value))
            self.note.content = self._note()

    def refuse(self, reason: str) -> None:
        """Snap back to the value in use and keep the reason under the field."""
        with self._lock:
            self._pending = False
            self._refused_at = time.monotonic()
            self._set_text(format_values(self.value))
            self.note.content = f"**refused**: {reason}; {format_values(self.value)} is in use"

    def expire_refusal(self, now: float | None = None) -> None:
        """After :data:`REFUSAL_SHOWN_S`, the field's own note in place of a refusal's reason (the display calls it).

        Args:
            now: the monotonic clock [s] (now if None).
        """
        with self._lock:
            now = time.monotonic() if now is None else now
            if self._refused_at is not None and now - self._refused_at >= REFUSAL_SHOWN_S and not self._pending:
                self._refused_at = None
                self.note.content = self._note()

    def configure(
        self,
        label: str,
        value: float | np.ndarray,
        commit: Callable[[viser.GuiEvent, np.ndarray], None],
        default: float | np.ndarray | None = None,
        accepts: str | None = None,
    ) -> None:
        """Reuse the field for another quantity (a law switch): new label, value, default and target."""
        self._commit = commit
        self.default = None if default is None else np.atleast_1d(np.asarray(default, float))
        self.accepts = accepts
        self.text.label = label
        self.show(value)
        self.form.visible = True

    def hide(self) -> None:
        """Take the field off the page until it is configured again."""
        self._pending = False
        self.form.visible = False

    def set_disabled(self, disabled: bool) -> None:
        """Read-only (a watcher's panel) or editable (the holder's)."""
        self.text.disabled = disabled

    def remove(self) -> None:
        """Take the field off the panel."""
        self.form.remove()

    def _set_text(self, text: str) -> None:
        """Send ``text`` to the page, even if the server's copy already equals it.

        viser sends a value only when it differs from the server's copy, and that copy is what
        the page last *sent*: after a dropped keystroke the page shows other text. A blank first
        makes the real text a change, so the page always receives it.
        """
        self._programmatic = True
        try:
            if self.text.value == text:
                self.text.value = ""
            self.text.value = text
        finally:
            self._programmatic = False

    def _note(self) -> str:
        accepts = f" · {self.accepts}" if self.accepts else ""
        if self.default is None:
            return f"_{self.accepts}_" if self.accepts else "&nbsp;"
        same = np.allclose(self.value, self.default, rtol=1e-9, atol=0.0)
        return f"_default {format_values(self.default)}" + (" (in use)" if same else "") + f"{accepts}_"
