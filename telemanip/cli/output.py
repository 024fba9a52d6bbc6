"""Where the commands' results and progress go: JSON without inf/NaN, files written whole or not at all,
progress on stderr.
"""

import json
import math
import os
import sys
import tempfile
from pathlib import Path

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


def progress_printer(quiet: bool):
    """Where a command's progress lines go: stderr (the results go to stdout), or nowhere with ``--quiet``."""
    if quiet:
        return None
    return lambda line: print(line, file=sys.stderr, flush=True)


def finite_json(value: object) -> object:
    """JSON has no inf/NaN: map them to None."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, list):
        return [finite_json(v) for v in value]
    if isinstance(value, dict):
        return {k: finite_json(v) for k, v in value.items()}
    return value
