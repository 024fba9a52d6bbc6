"""Refused API commands, reported coalesced: a flood of bad commands costs a count, not a message each.

Each (command, kind) pair is reported at once the first time, on the API's ``error`` key and in
the session's event log; repeats are counted and published as one message with their count at
most every :data:`PUBLISH_EVERY_S`, and logged as one line at most every :data:`LOG_EVERY_S`.
A reason names the field and the rule, never the payload.
"""

import time
from collections.abc import Callable
from dataclasses import dataclass

#: Shortest time between two published refusals of one (command, kind) [s].
PUBLISH_EVERY_S = 0.1
#: Shortest time between two logged refusals of one (command, kind) [s].
LOG_EVERY_S = 10.0


@dataclass
class _Tally:
    reason: str
    unpublished: int = 0
    unlogged: int = 0
    published_at: float = 0.0
    logged_at: float = 0.0


class RefusalLog:
    """Refusals counted per (command, kind), published and logged coalesced.

    Args:
        log: the session's event log, ``log(severity, kind, message)``.
        publish: sends one error message (a dict) on the API's error key.
        clock: monotonic time [s].
    """

    def __init__(
        self,
        log: Callable[[str, str, str], None],
        publish: Callable[[dict], None],
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._log = log
        self._publish = publish
        self._clock = clock
        self._tallies: dict[tuple[str, str], _Tally] = {}
        #: refusals so far, by (command, kind)
        self.counts: dict[tuple[str, str], int] = {}

    def refuse(self, command: str, kind: str, reason: str, stamp: float) -> None:
        """Report one refusal (at once if it is the first of its kind for a while, else counted)."""
        key = (command, kind)
        self.counts[key] = self.counts.get(key, 0) + 1
        now = self._clock()
        tally = self._tallies.get(key)
        if tally is None:
            tally = self._tallies[key] = _Tally(reason, published_at=now, logged_at=now)
            self._publish({"stamp": stamp, "command": command, "kind": kind, "reason": reason, "count": 1})
            self._log("warning", "api_refused", f"API refused {command} ({kind}): {reason}")
            return
        tally.reason = reason
        tally.unpublished += 1
        tally.unlogged += 1
        self._flush_one(key, tally, now, stamp)

    def flush(self, stamp: float) -> None:
        """Publish and log what is due (called now and then by the server's thread)."""
        now = self._clock()
        for key, tally in self._tallies.items():
            self._flush_one(key, tally, now, stamp)

    def _flush_one(self, key: tuple[str, str], tally: _Tally, now: float, stamp: float) -> None:
        command, kind = key
        if tally.unpublished and now - tally.published_at >= PUBLISH_EVERY_S:
            self._publish(
                {"stamp": stamp, "command": command, "kind": kind, "reason": tally.reason, "count": tally.unpublished}
            )
            tally.unpublished, tally.published_at = 0, now
        if tally.unlogged and now - tally.logged_at >= LOG_EVERY_S:
            self._log(
                "warning",
                "api_refused",
                f"API refused {command} ({kind}) {tally.unlogged} more times in {now - tally.logged_at:.0f} s: "
                f"{tally.reason}",
            )
            tally.unlogged, tally.logged_at = 0, now
