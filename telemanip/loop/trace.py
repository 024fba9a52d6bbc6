"""A time series of a run, sampled from snapshots, for plots and files."""

import numpy as np

from telemanip.loop.simulation import Simulation


class Trace:
    """Records tip, target, joint error, tip and RCM error at each call.

    Pass it as ``Simulation.run(..., observer=trace)``; read the arrays afterwards.
    """

    def __init__(self) -> None:
        self._rows: list[tuple] = []

    def __call__(self, simulation: Simulation) -> None:
        snap = simulation.snapshot()
        self._rows.append(
            (snap.t, snap.tip, snap.tip_reference, snap.q_reference - snap.q, snap.tip_error, snap.rcm_error)
        )

    def __len__(self) -> int:
        return len(self._rows)

    @property
    def t(self) -> np.ndarray:
        """Sample times [s]."""
        return np.array([r[0] for r in self._rows])

    @property
    def tip(self) -> np.ndarray:
        """Actual tip position in the trocar frame, (n, 3) [m]."""
        return np.array([r[1] for r in self._rows])

    @property
    def tip_reference(self) -> np.ndarray:
        """Desired tip position in the trocar frame, (n, 3) [m]."""
        return np.array([r[2] for r in self._rows])

    @property
    def joint_error(self) -> np.ndarray:
        """q_d - q, (n, 6) [rad]."""
        return np.array([r[3] for r in self._rows])

    @property
    def tip_error(self) -> np.ndarray:
        """Tip distance from its target [m]."""
        return np.array([r[4] for r in self._rows])

    @property
    def rcm_error(self) -> np.ndarray:
        """Trocar point's distance from the shaft line [m]."""
        return np.array([r[5] for r in self._rows])
