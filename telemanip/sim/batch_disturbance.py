"""The disturbance torques of N trials at once, each trial with its own kind, amplitude, frequency and seed.

Each trial's column equals what its :class:`~telemanip.sim.disturbance.Disturbance`
gives in a single run (the noise from the same seeded generator, drawn ahead by
:class:`~telemanip.sim.normal_streams.NormalStreams`). Trials of different kinds share
a batch: every kind present is evaluated for the whole batch with the amplitudes of
the other kinds' trials set to zero, and adding zero leaves a torque unchanged.

A sine is shifted per trial by its disturbance's ``phase`` [rad] (A sin(2 pi f t + phase)),
so that trials of one batch need not all push at once.
"""

import math
from collections.abc import Sequence

import numpy as np

from telemanip.errors import ConfigurationError
from telemanip.sim.disturbance import Disturbance
from telemanip.sim.normal_streams import NormalStreams


def _column_major(columns: list[np.ndarray]) -> np.ndarray:
    return np.asfortranarray(np.column_stack(columns))


class BatchDisturbance:
    """Disturbance torque per trial, evaluated once per control period and held over it.

    Args:
        disturbances: one disturbance per trial (only their parameters are read; they are not advanced).
        dt: control period [s] (the noise filter's step).
        phases: per-trial phase of the sine [rad]; the disturbances' own if None.
    """

    def __init__(self, disturbances: Sequence[Disturbance], dt: float, phases: Sequence[float] | None = None) -> None:
        self.disturbances = list(disturbances)
        n = len(self.disturbances)
        if n == 0:
            raise ConfigurationError("a batch needs at least one trial's disturbance")
        self.phases = np.array([d.phase for d in self.disturbances]) if phases is None else np.asarray(phases, float)
        if self.phases.shape != (n,) or not np.all(np.isfinite(self.phases)):
            raise ConfigurationError(f"disturbance phases must be {n} finite numbers [rad], got {phases!r}")
        self.dt = dt
        kinds = [d.kind for d in self.disturbances]
        zero = np.zeros(6)
        self._sine = _column_major([d.amplitude if d.kind == "sine" else zero for d in self.disturbances])
        self._step = _column_major([d.amplitude if d.kind == "step" else zero for d in self.disturbances])
        self._noise = _column_major([d.amplitude if d.kind == "noise" else zero for d in self.disturbances])
        self._has = {kind: kind in kinds for kind in ("sine", "step", "noise")}
        self._angular = 2.0 * math.pi * np.array([d.frequency for d in self.disturbances])  # (2 pi) f, as the single
        sine_frequencies = {d.frequency for d in self.disturbances if d.kind == "sine"}
        self._one_frequency = len(sine_frequencies) <= 1
        self._sine_frequency = sine_frequencies.pop() if self._one_frequency and sine_frequencies else 0.0
        self._no_phase = not np.any(self.phases)
        self._step_time = np.array([d.step_time for d in self.disturbances])
        # AR(1) coefficients per trial, computed as the single run computes them every step
        a = np.array([np.exp(-2.0 * np.pi * d.frequency * dt) for d in self.disturbances])
        self._a = a
        self._b = np.array([np.sqrt(1.0 - x * x) for x in a])
        self.reset()

    def reset(self) -> None:
        """Restart every trial's noise sequence from its seed."""
        generators = [np.random.default_rng(d.seed) for d in self.disturbances]
        # the single run draws its filter state at reset, then one innovation per step
        self._state = _column_major([rng.normal(size=6) for rng in generators])
        noisy = [d.kind == "noise" for d in self.disturbances]
        self._innovations = NormalStreams(generators, [6 if x else 0 for x in noisy], 6) if any(noisy) else None

    def torque(self, t: float) -> np.ndarray | None:
        """(6, N) disturbance torques over the control period starting at ``t`` [s]; None if all are "none"."""
        total = None
        if self._has["sine"]:
            if self._no_phase and self._one_frequency:
                total = self._sine * math.sin(2.0 * math.pi * self._sine_frequency * t)  # one scalar sine
            else:
                total = self._sine * np.sin(self._angular * t + self.phases)
        if self._has["step"]:
            step = self._step * (t >= self._step_time)
            total = step if total is None else total + step
        if self._has["noise"]:
            self._state = self._a * self._state + self._b * self._innovations.next()
            noise = self._noise * self._state
            total = noise if total is None else total + noise
        return total
