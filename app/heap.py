"""The server process's C heap: settings that keep its resident memory flat, and handing freed pages back.

The server's threads (websocket, viser's thread pool, display, pipe receiver) allocate
and free message buffers of tens to hundreds of kB many times a second. Two glibc
behaviours make the resident memory of such a process creep up while Python's own
allocations stay flat (tracemalloc):

* **Arenas per thread.** glibc gives threads their own malloc arenas (up to 8 per
  core); freed pages scattered over many arenas are rarely whole and stay resident.
  Two arenas are enough for a server whose threads mostly wait.
* **The sliding mmap threshold.** A freed mmap'ed block raises glibc's threshold, after
  which blocks of that size come from the heap instead and fragment it. A fixed
  threshold of 64 kB keeps large message buffers in mmap, returned whole on free.

:func:`configure_heap` sets both (``mallopt``), before the server starts its threads;
:func:`release_free_heap` is ``malloc_trim(0)``, called by the display loop now and then.
Elsewhere than glibc both do nothing.
"""

import ctypes
import ctypes.util

#: glibc's mallopt parameters (malloc.h).
_M_MMAP_THRESHOLD = -3
_M_ARENA_MAX = -8

#: Arenas the server's threads share.
ARENAS = 2

#: Blocks from this size up are mmap'ed, and returned to the OS when freed [bytes].
MMAP_THRESHOLD = 64 * 1024


def _libc():
    name = ctypes.util.find_library("c")
    try:
        library = ctypes.CDLL(name) if name else None
    except OSError:
        return None
    return library if library is not None and hasattr(library, "mallopt") else None


_LIBC = _libc()
_configured = False


def configure_heap() -> bool:
    """Fix the arena count and the mmap threshold (once per process); True if glibc took both."""
    global _configured
    if _LIBC is None:
        return False
    if not _configured:
        _configured = bool(_LIBC.mallopt(_M_ARENA_MAX, ARENAS)) & bool(_LIBC.mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD))
    return _configured


def release_free_heap() -> None:
    """Return freed heap pages of every arena to the OS (glibc ``malloc_trim(0)``)."""
    if _LIBC is not None and hasattr(_LIBC, "malloc_trim"):
        _LIBC.malloc_trim(0)
