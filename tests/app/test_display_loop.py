"""The display loop: no chart updates while a drag on the picture is held (issue 40), the charts again after it."""

import threading
import time

import pytest

from telemanip_app import display_loop


class FakeApp:
    """What the display loop touches: the session, the supervisor, the steering's drags, ``draw`` and ``log``."""

    def __init__(self) -> None:
        self.session = object()  # no ``wait_for_state``: the loop paces itself at DISPLAY_HZ
        self.supervisor = type("Supervisor", (), {"check": lambda self: None})()
        self.steering = type("Steering", (), {"dragging": property(lambda self: bool(self._drags))})()
        self.steering._drags = {}  # as PictureSteering keeps them, from a drag's start to its end
        self.client_left = False
        self.draws: list[tuple[float, bool]] = []  # (time [s, monotonic], charts updated)

    def draw(self, slow: bool = True, plots: bool | None = None) -> None:
        self.draws.append((time.monotonic(), bool(plots)))

    def log(self, *args) -> None:
        raise AssertionError(f"the loop logged {args}")


def test_the_charts_wait_while_a_picture_drag_is_held_and_catch_up_after_it(monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setattr(display_loop, "PLOTS_QUIET_AFTER_DRAG_S", 0.2, raising=False)
    app, stop = FakeApp(), threading.Event()
    app.steering._drags[7] = {"mode": "pan"}  # page 7 holds a drag
    loop = threading.Thread(target=display_loop.run_display_loop, args=(app, stop), daemon=True)
    loop.start()
    try:
        time.sleep(0.6)  # about 18 frames at 30 Hz: three chart updates before
        held = list(app.draws)
        released = time.monotonic()
        app.steering._drags.clear()
        time.sleep(0.8)
    finally:
        stop.set()
        loop.join(2.0)
    assert len(held) >= 6 and not any(plots for _, plots in held), held
    after = [t - released for t, plots in app.draws if plots]
    assert after and after[0] >= 0.2 - 0.05, after  # not before the quiet time after the release
