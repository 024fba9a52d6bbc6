"""Where the commands' results and progress go: JSON without inf/NaN, files written whole or not at all,
progress on stderr (one line rewritten in place on a terminal, whole lines elsewhere).
"""

import json
import math
import os
import sys
import tempfile
import threading
from pathlib import Path
from typing import TextIO

from telemanip.errors import TelemanipError


def write_json_atomically(path: Path, payload: dict) -> None:
    """JSON to ``path`` through :func:`write_atomically`."""
    write_atomically(path, (json.dumps(payload, indent=2) + "\n").encode(), option="--json")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_atomically(path: Path, data: bytes, option: str = "--log") -> None:
    """Bytes to a temporary file beside ``path``, then renamed: a failed run leaves nothing behind.

    The file gets the mode ``open()`` would give it (mkstemp makes it 0600).
    """
    directory = path.resolve().parent
    if not directory.is_dir():
        raise TelemanipError(f"{option} {str(path)!r}: folder {str(directory)!r} does not exist")
    handle, temporary = tempfile.mkstemp(dir=directory, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.chmod(temporary, 0o666 & ~_umask())
        with os.fdopen(handle, "wb") as stream:
            stream.write(data)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


#: Back to the line's start, and erase the whole line (ECMA-48 EL 2): what rewrites a live progress line.
CLEAR_LINE = "\r\x1b[2K"


class ProgressLine:
    """A command's progress on stderr (its results go to stdout): one line rewritten in place on a
    terminal, whole lines anywhere else (a pipe, CI, a log file keep every line).

    On a terminal each line replaces the last (carriage return and erase-line) and :meth:`done`
    erases it, so that once a command has finished the screen shows its results alone, not the
    last progress line above them. A context manager: ``with progress_printer(quiet) as say:``
    gives the callable a study takes (None with ``--quiet``: the studies then skip their progress
    work), and erases the line on leaving, an error's included, before anything else is printed.

    Args:
        stream: where the lines go (``sys.stderr`` as it is when constructed, if None).
        quiet: print nothing (``--quiet``).
    """

    def __init__(self, stream: TextIO | None = None, quiet: bool = False) -> None:
        self.stream = sys.stderr if stream is None else stream
        self.quiet = quiet
        isatty = getattr(self.stream, "isatty", None)
        #: On a terminal: one line, rewritten (else whole lines).
        self.live = bool(isatty and isatty())
        self._shown = False  # a live line is on the screen
        self._lock = threading.Lock()  # the sweep's heartbeat thread says lines too

    def _width(self) -> int:
        """Columns of the terminal [characters] (80 if it does not say)."""
        try:
            columns = os.get_terminal_size(self.stream.fileno()).columns
        except (AttributeError, OSError, ValueError):
            return 80
        return columns if columns > 0 else 80  # a pseudo-terminal nobody sized (script, CI runners) says 0

    def __call__(self, line: str) -> None:
        """Show ``line``: in place of the last one on a terminal, else as a line of its own."""
        if self.quiet:
            return
        with self._lock:
            if self.live:
                # cut to the width: a line that wrapped would leave its first rows behind the erase
                self.stream.write(CLEAR_LINE + line[: max(self._width() - 1, 1)])
                self._shown = True
            else:
                self.stream.write(line + "\n")
            self.stream.flush()

    def done(self) -> None:
        """Erase the live line (nothing to do off a terminal, or if none is shown): results come next."""
        with self._lock:
            if self._shown:
                self.stream.write(CLEAR_LINE)
                self.stream.flush()
                self._shown = False

    def __enter__(self) -> "ProgressLine | None":
        return None if self.quiet else self

    def __exit__(self, *exc_info: object) -> None:
        self.done()


def progress_printer(quiet: bool, stream: TextIO | None = None) -> ProgressLine:
    """The one printer of every command's progress: see :class:`ProgressLine`.

    Args:
        quiet: print nothing (``--quiet``).
        stream: where the lines go (stderr if None).
    """
    return ProgressLine(stream, quiet)


def finite_json(value: object) -> object:
    """JSON has no inf/NaN: map them to None."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, list):
        return [finite_json(v) for v in value]
    if isinstance(value, dict):
        return {k: finite_json(v) for k, v in value.items()}
    return value
