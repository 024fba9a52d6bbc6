"""A fix for viser 1.1.1: a message queued from a thread of ours must not touch the event loop's waiters.

viser's ``AsyncMessageBuffer.push`` (every GUI or scene update, from whatever thread makes it)
calls ``message_event.set()`` on an ``asyncio.Event`` directly, then once more through
``loop.call_soon_threadsafe``. The direct call is not thread-safe: it walks the event's
waiters while the loop's thread adds and removes them. Seen here as ``RuntimeError: deque
mutated during iteration`` in the display loop (a chart update, while a session log was being
queued for a page), the issue 30 user's ``WARNING display`` events; and when it raises, the
thread-safe wake-up after it is skipped and the waiters it had not reached are never woken,
so a page's sender can wait for good: twice in the 10-minute scope-view benchmark the page
never received its session log.

:func:`install` gives every message buffer an event whose ``set()`` from another thread does
nothing: ``push`` (or ``atomic_end``) always wakes the loop with ``call_soon_threadsafe``
after it, and on the loop's own thread ``set()`` is asyncio's.
"""

import asyncio

from viser.infra._async_message_buffer import AsyncMessageBuffer


class LoopThreadEvent(asyncio.Event):
    """An ``asyncio.Event`` whose ``set()`` acts only on the thread running its buffer's own event loop.

    Args:
        loop: the loop the buffer's waiters wait in (another thread may run a loop of its own: a test's
            Playwright does, in the main thread; its ``set()`` must not walk these waiters either).
    """

    def __init__(self, loop: asyncio.AbstractEventLoop | None = None) -> None:
        super().__init__()
        self._owner = loop

    def set(self) -> None:
        try:
            running = asyncio.get_running_loop()
        except RuntimeError:
            return  # another thread: the loop is woken by the call_soon_threadsafe(set) that follows
        if self._owner is not None and running is not self._owner:
            return  # a thread running another loop: the same
        super().set()


_original_init = AsyncMessageBuffer.__init__


def _init_with_loop_thread_event(self, *args, **kwargs) -> None:
    _original_init(self, *args, **kwargs)
    self.message_event = LoopThreadEvent(self.event_loop)


def install() -> None:
    """Make every message buffer viser creates from now on use :class:`LoopThreadEvent` (idempotent)."""
    AsyncMessageBuffer.__init__ = _init_with_loop_thread_event  # type: ignore[method-assign]
