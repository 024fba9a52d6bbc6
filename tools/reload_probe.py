"""How much of the server's memory a page reload leaves behind: N reloads of one page, RSS after each.

    python tools/reload_probe.py [--reloads 12] [--settle 10] [--tracemalloc]

Starts the app as the soak does (engine in its own process, the pages in a third), opens
the soak's two chromium pages (1280 x 800; the holder takes control, the other watches),
then reloads the holder ``--reloads`` times, waiting ``--settle`` seconds after each load.
It prints the server's resident memory after each reload, the least-squares growth per
reload after the first two, and how many connection, client and panel objects are alive
at the end (after a full collection: one per open page is right). ``--tracemalloc`` also
prints where Python's allocations grew between reload 2 and the last;
``RELOAD_PROBE_REFERRERS=1`` prints what holds a closed page's panel, if anything does.
"""

import argparse
import os
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from soak_app import print_allocation_growth, rss_mib, start_app_and_pages  # noqa: E402


def live_objects() -> dict[str, int]:
    """How many connection-, client- and compressor-like objects are alive (a reload should not add any)."""
    import gc
    import zlib

    gc.collect()
    counts: dict[str, int] = {}
    compressor_types = (type(zlib.compressobj()), type(zlib.decompressobj()))
    for obj in gc.get_objects():
        name = type(obj).__name__
        if isinstance(obj, compressor_types) or any(k in name for k in ("Connection", "ClientHandle", "Panel")):
            counts[name] = counts.get(name, 0) + 1
    return dict(sorted(counts.items()))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reloads", type=int, default=12, help="page reloads (12)")
    parser.add_argument("--settle", type=float, default=10.0, help="seconds to wait after each load (10)")
    parser.add_argument("--tracemalloc", action="store_true", help="also show where Python allocations grew")
    args = parser.parse_args()
    app, pages = start_app_and_pages(10 if args.tracemalloc else None)
    ask = pages.ask
    rss, snapshot = [], None
    try:
        ask("take")
        time.sleep(args.settle)
        for n in range(args.reloads + 1):
            if n:
                ask("reload")
                time.sleep(args.settle)
            rss.append(rss_mib(os.getpid()))
            print(f"reload {n:3d}: server {rss[-1]:7.1f} MiB", flush=True)
            if args.tracemalloc and n == 2:
                snapshot = tracemalloc.take_snapshot()
        end = tracemalloc.take_snapshot() if args.tracemalloc else None
        print("live objects after the reloads:", live_objects())
        if os.environ.get("RELOAD_PROBE_REFERRERS"):
            import gc

            from telemanip_app.console_panel import ConsolePanel

            panels = [o for o in gc.get_objects() if isinstance(o, ConsolePanel)]
            live = set(app.panels.values())
            for panel in panels:
                if panel not in live:
                    for ref in gc.get_referrers(panel):
                        if ref is not panels:
                            print("  old panel held by", type(ref).__name__, str(ref)[:160])
                    break
        pages.close()
    finally:
        app.stop()
    if len(rss) > 3:
        slope = float(np.polyfit(np.arange(2, len(rss)), rss[2:], 1)[0])
        print(f"growth after reload 2: {slope:+.3f} MiB per reload ({rss[2]:.1f} -> {rss[-1]:.1f} MiB)")
    if end is not None and snapshot is not None:
        print_allocation_growth(end, snapshot, "reload 2", top=6)


if __name__ == "__main__":
    main()
