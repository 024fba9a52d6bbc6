"""Telesurgery latency: delay, jitter and packet loss between the master, the robot and the display.

A :class:`DelayLine` models one direction of a link as a packet stream: the sender
emits one packet per period; packet ``i``, sent at ``t_i``, arrives at
``t_i + latency + jitter_i`` with ``jitter_i`` drawn from a normal distribution of
standard deviation ``jitter`` (truncated so that no packet arrives before it was
sent), or never, with probability ``loss``. The receiver keeps the newest packet
*by send time* that has arrived: a packet overtaken by a later one is discarded, as a
UDP teleoperation link does, and after a loss the receiver holds the last packet.

The draws come from the packet index and the seed only (one generator, drawn in
packet order), so the same seed gives the same delays whatever the receiver does.
With ``jitter = loss = 0`` a value sent at ``t`` is received exactly ``latency``
later, to the control step when both are on the 1 ms grid.

:class:`TelesurgeryLink` holds the two directions (master to robot, robot to
display), each 0-500 ms. :class:`DelayedTrajectory` applies a master-to-robot line to
a recorded tip path for headless replays.
"""

import heapq
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from telemanip.errors import ConfigurationError
from telemanip.sim.trajectory import TipTrajectory

#: Largest latency accepted per direction [s].
MAX_LATENCY_S = 0.5


@dataclass(frozen=True)
class LinkSettings:
    """One direction of a telesurgery link.

    Attributes:
        latency: mean one-way delay [s], 0-0.5.
        jitter: standard deviation of the delay [s], 0-0.5.
        loss: probability that a packet is lost, 0-1 (exclusive).
        packet_rate_hz: packets per second the sender emits [Hz].
        seed: seed of the jitter and loss draws.
    """

    latency: float = 0.0
    jitter: float = 0.0
    loss: float = 0.0
    packet_rate_hz: float = 1000.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("latency", "jitter"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 <= value <= MAX_LATENCY_S):
                raise ConfigurationError(f"link {name} {1e3 * value!r} ms must lie in [0, {1e3 * MAX_LATENCY_S:g}] ms")
        if not (math.isfinite(self.loss) and 0.0 <= self.loss < 1.0):
            raise ConfigurationError(f"packet loss {self.loss!r} must lie in [0, 1)")
        if not (math.isfinite(self.packet_rate_hz) and 1.0 <= self.packet_rate_hz <= 10000.0):
            raise ConfigurationError(f"packet rate {self.packet_rate_hz!r} Hz must lie in [1, 10000]")

    @property
    def ideal(self) -> bool:
        """No delay, jitter or loss: the line passes values straight through."""
        return self.latency == 0.0 and self.jitter == 0.0 and self.loss == 0.0


class PacketSchedule:
    """Arrival times of packets 0, 1, 2, ... of one link, drawn lazily in packet order.

    Args:
        settings: the link.
    """

    def __init__(self, settings: LinkSettings) -> None:
        self.settings = settings
        self.period = 1.0 / settings.packet_rate_hz
        self._rng = np.random.default_rng(settings.seed)
        self._arrivals: list[float] = []

    def arrival(self, index: int) -> float:
        """Arrival time of packet ``index`` [s]; ``inf`` if it is lost."""
        settings = self.settings
        while len(self._arrivals) <= index:
            i = len(self._arrivals)
            sent = i * self.period
            lost = settings.loss > 0.0 and self._rng.random() < settings.loss
            jitter = self._rng.normal(0.0, settings.jitter) if settings.jitter > 0.0 else 0.0
            delay = max(0.0, settings.latency + jitter)
            self._arrivals.append(math.inf if lost else sent + delay)
        return self._arrivals[index]

    def lost_count(self, packets: int) -> int:
        """How many of the first ``packets`` packets were lost."""
        self.arrival(packets - 1)
        return sum(1 for a in self._arrivals[:packets] if a == math.inf)


class DelayLine:
    """One direction of the link, streamed: :meth:`send` values, :meth:`receive` what has arrived.

    Values are sent at the link's packet times: a value offered with :meth:`send` at
    time ``t`` goes out in the packet of index ``floor(t * rate)`` (the sender
    samples what it has). :meth:`receive` returns the newest-sent value that has
    arrived by ``t``, or the initial value before any has.

    Args:
        settings: the link.
        initial: what the receiver holds before the first packet arrives.
    """

    def __init__(self, settings: LinkSettings, initial: Any = None) -> None:
        self.settings = settings
        self.schedule = PacketSchedule(settings)
        self._next_packet = 0
        self._in_flight: list[tuple[float, int, Any]] = []  # a heap by arrival time
        self._held = initial
        self._held_index = -1
        self.sent = 0
        self.lost = 0
        self.discarded = 0  # arrived after a newer packet: out of order

    def send(self, t: float, value: Any) -> None:
        """Offer ``value`` at time ``t`` [s]; every packet due by ``t`` carries it."""
        if self.settings.ideal:
            self._held = value
            return
        epsilon = 1e-9 * self.schedule.period  # t on the packet grid counts as due
        while self._next_packet * self.schedule.period <= t + epsilon:
            index = self._next_packet
            arrival = self.schedule.arrival(index)
            self._next_packet += 1
            self.sent += 1
            if arrival == math.inf:
                self.lost += 1
                continue
            heapq.heappush(self._in_flight, (arrival, index, value))

    def receive(self, t: float) -> Any:
        """The newest-sent value that has arrived by time ``t`` [s]."""
        if self.settings.ideal:
            return self._held
        epsilon = 1e-9 * self.schedule.period
        in_flight = self._in_flight
        while in_flight and in_flight[0][0] <= t + epsilon:
            _, index, value = heapq.heappop(in_flight)
            if index > self._held_index:
                self._held, self._held_index = value, index
            else:
                self.discarded += 1
        return self._held

    def reset(self, value: Any) -> None:
        """Drop everything in flight and hold ``value`` (after a reset of the arm)."""
        self._in_flight.clear()
        self._held = value


@dataclass(frozen=True)
class TelesurgeryLink:
    """Both directions of a telesurgery link.

    Attributes:
        master_to_robot: the surgeon's commands travelling to the robot.
        robot_to_display: the robot's state (and picture) travelling back to the surgeon.
    """

    master_to_robot: LinkSettings = LinkSettings()
    robot_to_display: LinkSettings = LinkSettings()

    @classmethod
    def symmetric(
        cls, latency_ms: float = 0.0, jitter_ms: float = 0.0, loss: float = 0.0, seed: int = 0
    ) -> "TelesurgeryLink":
        """The same delay, jitter [ms] and loss both ways (independent draws)."""
        forward = LinkSettings(latency_ms * 1e-3, jitter_ms * 1e-3, loss, seed=seed)
        back = LinkSettings(latency_ms * 1e-3, jitter_ms * 1e-3, loss, seed=seed + 1)
        return cls(forward, back)

    def describe(self) -> dict:
        """The settings, for run records [ms]."""
        return {
            name: {
                "latency_ms": 1e3 * s.latency,
                "jitter_ms": 1e3 * s.jitter,
                "loss": s.loss,
                "packet_rate_hz": s.packet_rate_hz,
            }
            for name, s in (("master_to_robot", self.master_to_robot), ("robot_to_display", self.robot_to_display))
        }


class DelayedTrajectory(TipTrajectory):
    """A recorded tip path as the robot receives it over a delayed, lossy link.

    At time ``t`` the robot holds the newest packet that has arrived; the packet carries
    the path's position, velocity and acceleration at its send time, so with constant
    latency the result is the path shifted by exactly the latency, and with jitter or
    loss the reference steps where packets are late or missing (the law must absorb it).

    Args:
        trajectory: the master's path (sent).
        settings: the master-to-robot direction.
    """

    def __init__(self, trajectory: TipTrajectory, settings: LinkSettings) -> None:
        self.trajectory = trajectory
        self.settings = settings
        self.period = 1.0 / settings.packet_rate_hz
        end = trajectory.duration if math.isfinite(trajectory.duration) else 60.0
        # every packet that can matter: those sent until the path's end plus the largest delay
        count = int(math.ceil((end + MAX_LATENCY_S + 6.0 * settings.jitter) * settings.packet_rate_hz)) + 1
        schedule = PacketSchedule(settings)
        arrivals = np.array([schedule.arrival(i) for i in range(count)])
        self.lost = int(np.isinf(arrivals).sum())
        self.packets = count
        order = np.argsort(arrivals, kind="stable")
        self._arrival_sorted = arrivals[order]
        # newest send index among the packets arrived so far, in arrival order
        self._newest = np.maximum.accumulate(order)

    @property
    def duration(self) -> float:
        return self.trajectory.duration + self.settings.latency

    def received_index(self, t: float) -> int:
        """Index of the packet the robot holds at ``t`` [s], or -1 before the first arrives."""
        k = int(np.searchsorted(self._arrival_sorted, t + 1e-9 * self.period, side="right")) - 1
        return -1 if k < 0 else int(self._newest[k])

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        index = self.received_index(t)
        if index < 0:
            p, _, _ = self.trajectory.sample(0.0)
            return p, np.zeros(3), np.zeros(3)
        return self.trajectory.sample(index * self.period)

    def describe(self) -> dict:
        return {
            "kind": "delayed",
            "path": self.trajectory.describe(),
            "latency_ms": 1e3 * self.settings.latency,
            "jitter_ms": 1e3 * self.settings.jitter,
            "loss": self.settings.loss,
            "packets_lost": self.lost,
            "packets": self.packets,
        }
