"""Telesurgery link: exact delays, the right loss fraction, determinism, newest-packet-wins."""

import math

import numpy as np
import pytest

from telemanip.errors import ConfigurationError
from telemanip.sim.latency import DelayedTrajectory, DelayLine, LinkSettings, PacketSchedule
from telemanip.sim.trajectory import PathTrajectory


def test_constant_latency_delays_every_value_exactly():
    line = DelayLine(LinkSettings(latency=0.150), initial=-1)
    dt = 1e-3
    received = []
    for k in range(1000):
        line.send(k * dt, k)
        received.append(line.receive(k * dt))
    assert received[:150] == [-1] * 150
    assert received[150:] == list(range(0, 850))


@pytest.mark.parametrize("loss", [0.01, 0.2])
def test_loss_drops_the_right_fraction(loss):
    """Over 200 000 packets the lost count lies within 4.5 binomial standard deviations of n p."""
    n = 200_000
    lost = PacketSchedule(LinkSettings(loss=loss, seed=3)).lost_count(n)
    sigma = math.sqrt(n * loss * (1.0 - loss))
    assert abs(lost - n * loss) < 4.5 * sigma


def test_same_seed_same_draws_other_seed_differs():
    a = PacketSchedule(LinkSettings(latency=0.1, jitter=0.02, loss=0.05, seed=1))
    b = PacketSchedule(LinkSettings(latency=0.1, jitter=0.02, loss=0.05, seed=1))
    c = PacketSchedule(LinkSettings(latency=0.1, jitter=0.02, loss=0.05, seed=2))
    first = [a.arrival(i) for i in range(2000)]
    assert first == [b.arrival(i) for i in range(2000)]
    assert first != [c.arrival(i) for i in range(2000)]
    finite = np.array([t - i * 1e-3 for i, t in enumerate(first) if math.isfinite(t)])
    assert finite.min() >= 0.0  # no packet arrives before it was sent
    assert abs(finite.mean() - 0.1) < 0.002 and abs(finite.std() - 0.02) < 0.002


def test_the_receiver_never_goes_back_to_an_older_packet():
    line = DelayLine(LinkSettings(latency=0.05, jitter=0.03, seed=4), initial=-1)
    last = -1
    for k in range(3000):
        line.send(k * 1e-3, k)
        value = line.receive(k * 1e-3)
        assert value >= last
        last = value
    assert line.discarded > 0  # with 30 ms jitter on 1 ms packets some arrive overtaken


def test_lost_packets_hold_the_last_value():
    line = DelayLine(LinkSettings(loss=0.5, seed=5, latency=0.002), initial=-1)
    values = []
    for k in range(400):
        line.send(k * 1e-3, k)
        values.append(line.receive(k * 1e-3))
    schedule = PacketSchedule(LinkSettings(loss=0.5, seed=5, latency=0.002))
    for k in range(2, 400):
        # the value held is the newest packet index sent at least 2 ms ago that was not lost
        expected = max((i for i in range(k - 1) if math.isfinite(schedule.arrival(i))), default=-1)
        assert values[k] == expected


def test_delayed_path_is_the_path_shifted_by_the_latency():
    times = np.linspace(0.0, 2.0, 41)
    points = np.column_stack([0.01 * np.sin(times), 0.01 * np.cos(times), 0.1 + 0.0 * times])
    path = PathTrajectory(times, points)
    delayed = DelayedTrajectory(path, LinkSettings(latency=0.150))
    for k in range(150, 2500, 7):  # on the 1 ms packet grid, as the control loop samples it
        for got, want in zip(delayed.sample(k * 1e-3), path.sample((k - 150) * 1e-3), strict=True):
            assert np.array_equal(got, want)
    p, v, _ = delayed.sample(0.1)
    assert np.array_equal(p, path.sample(0.0)[0]) and not v.any()


def test_bad_settings_name_the_value():
    with pytest.raises(ConfigurationError, match="600"):
        LinkSettings(latency=0.6)
    with pytest.raises(ConfigurationError, match="1.5"):
        LinkSettings(loss=1.5)
