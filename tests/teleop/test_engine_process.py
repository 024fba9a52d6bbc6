"""The session in its own process: calls and errors cross the pipe, state comes back, a dead engine is noticed."""

import time

import numpy as np
import pytest
from waiting import wait_until

from telemanip.errors import ConfigurationError
from telemanip.teleop.engine_process import RemoteSession


def test_remote_session_round_trip_and_engine_death():
    session = RemoteSession()
    session.start()
    try:
        assert wait_until(lambda: session.latest.stats.steps > 200)  # it runs in real time over there
        session.set_controller("smc_ctc")
        assert wait_until(lambda: session.latest.snapshot.controller == "smc_ctc")
        with pytest.raises(ConfigurationError, match="nope"):
            session.set_controller("nope")  # the engine's error, raised here
        with pytest.raises(ConfigurationError, match="1.5"):
            session.set_scale(1.5)
        tip0 = session.trocar.to_world(session.latest.snapshot.tip)
        start = session.handle_position.copy()
        for i in range(1, 11):
            session.move_handle(start + [0.0, 0.004 * i, 0.0])
            time.sleep(0.01)
        session.end_drag()
        moved = lambda: session.trocar.to_world(session.latest.snapshot.tip) - tip0  # noqa: E731
        assert wait_until(lambda: np.linalg.norm(moved() - [0.0, 0.008, 0.0]) < 3e-4), moved()
        assert wait_until(lambda: len(session.history) > 50)
        assert any(e.kind == "scheduling" for e in session.events)
        session._process.kill()
        assert wait_until(lambda: not session.alive)
    finally:
        session.stop()
