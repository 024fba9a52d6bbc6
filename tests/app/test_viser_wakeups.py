"""viser's message event set from another thread: it must leave the loop's waiters to the loop."""

import asyncio
import threading

from viser.infra._async_message_buffer import AsyncMessageBuffer

from telemanip_app import viser_wakeups


def test_a_set_from_another_thread_leaves_the_waiters_to_the_loop_and_the_threadsafe_wake_up_wakes_them():
    viser_wakeups.install()
    loop = asyncio.new_event_loop()
    buffer = AsyncMessageBuffer(loop, persistent_messages=False)
    assert isinstance(buffer.message_event, viser_wakeups.LoopThreadEvent)
    waiting, woken = threading.Event(), threading.Event()

    async def waiter():
        task = asyncio.ensure_future(buffer.message_event.wait())
        await asyncio.sleep(0)  # the wait has registered its future
        waiting.set()
        await task
        woken.set()

    thread = threading.Thread(target=lambda: loop.run_until_complete(waiter()), daemon=True)
    thread.start()
    try:
        assert waiting.wait(10.0)
        # what push() does first, from the display thread: asyncio's Event.set walks the waiters here
        # and resolves their futures from this thread (unpatched, the future is done at once)
        buffer.message_event.set()
        assert not woken.wait(0.3) and all(not f.done() for f in buffer.message_event._waiters)

        # and from a thread that runs an event loop of its own (a test's Playwright runs one in the main thread:
        # here one of ours, in a thread of its own, since the main thread may be running Playwright's)
        async def set_from_another_loop():
            buffer.message_event.set()

        other = threading.Thread(target=lambda: asyncio.run(set_from_another_loop()), daemon=True)
        other.start()
        other.join(10.0)
        assert not woken.wait(0.3) and all(not f.done() for f in buffer.message_event._waiters)
        loop.call_soon_threadsafe(buffer.message_event.set)  # what push() does next
        assert woken.wait(10.0)
    finally:
        loop.call_soon_threadsafe(buffer.message_event.set)  # a failed check above leaves the waiter waiting
        thread.join(10.0)
        loop.close()
