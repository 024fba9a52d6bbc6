"""Robot-to-display latency in the viewer: the surgeon sees each state ``latency`` late.

A :class:`telemanip.sim.DelayLine` at a video frame rate (60 packets a second) between
the session's published state and what the display loop draws. It runs on the wall
clock, as the picture does; the master-to-robot direction runs inside the session, on
the simulation clock (:func:`telemanip.engine.attach_patient`).

Hook-up (for the lead): in the display loop, ``state = display.delayed(session.latest)``
before drawing; ``set_link`` when the user changes the latency in the panel.
"""

import time

from telemanip.sim import DelayLine, LinkSettings

#: Frames per second of the simulated video link.
VIDEO_RATE_HZ = 60.0


class DelayedDisplay:
    """Delays the published states by the robot-to-display link.

    Args:
        settings: the link's delay, jitter and loss (its packet rate is replaced by the video rate).
    """

    def __init__(self, settings: LinkSettings | None = None) -> None:
        self._start = time.perf_counter()
        self.set_link(settings or LinkSettings())

    def set_link(self, settings: LinkSettings) -> None:
        """Change the link (what is in flight is dropped)."""
        self.settings = LinkSettings(settings.latency, settings.jitter, settings.loss, VIDEO_RATE_HZ, settings.seed)
        self._line = DelayLine(self.settings, initial=None)
        self._first = None
        self._start = time.perf_counter()

    def delayed(self, state):
        """The newest state that has arrived at the display (the first state given, until one has)."""
        if self.settings.ideal:
            return state
        if self._first is None:
            self._first = state
        now = time.perf_counter() - self._start
        self._line.send(now, state)
        arrived = self._line.receive(now)
        return self._first if arrived is None else arrived
