"""``telemanip serve``: start the browser app and run until Ctrl-C."""

import signal
import threading

from telemanip_app.telemanip_app import TelemanipApp


def serve(host: str = "127.0.0.1", port: int = 8080) -> int:
    """Build and start the app, print its URL (and, beyond loopback, a warning and the control token),
    wait for Ctrl-C (or SIGTERM), then stop cleanly."""
    app = TelemanipApp(host=host, port=port)
    app.start()
    print(f"telemanip: open {app.url} in a browser (Ctrl-C stops)", flush=True)
    warning = app.access.warning(app.url)
    if warning:
        print(warning, flush=True)
    done = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: done.set())
    try:
        while not done.wait(0.5):
            pass
    finally:
        app.stop()
        print("telemanip: stopped", flush=True)
    return 0
