"""The bandwidth rule every law's default gains come from (README "How the default gains were chosen").

All laws share one closed-loop shape so that the comparison measures the laws, not
their tuning:

* s-loop bandwidth ``OMEGA = 0.15 / dt`` = 150 rad/s at the 1 kHz control rate: the
  discrete loop still behaves like the continuous one (omega dt = 0.15), and with the
  realistic sensor noise the torque ripple stays a few N m (``tools/tune_gains.py``).
* sliding-surface slope ``LAMBDA = OMEGA / 2`` = 75 rad/s, so the surface is slower
  than the loop that drives s to it.
* damping ``K_D_j = 2 OMEGA M_jj`` [N m s/rad] with ``M_jj`` the diagonal of the
  nominal mass matrix at the home pose: the s-dynamics M s' = -K_D s has its pole at
  2 OMEGA on every joint.
* PD equivalents of that loop (s = e' + lambda e, M s' + K_D s = 0): poles at
  -LAMBDA and -2 OMEGA, i.e. Kv = 2 OMEGA + LAMBDA [1/s], Kp = 2 OMEGA LAMBDA [1/s^2].
* adaptation ``Gamma_j = 2 OMEGA^2 M_jj``: with the adaptive term as an integral on s,
  M s'' + K_D s' + Gamma |xi|^2 s = 0 is critically damped at OMEGA for |xi|^2 = 1/2
  (the typical value for a normalised basis with two or three active sets).
* switching gain ``K_j`` = the largest unmodelled torque we expect: the largest
  catalogue Coulomb friction of the joint (drive data), 20 % of the nominal gravity
  torque at home, and the default disturbance amplitude; boundary layer
  ``phi_j = K_j / K_D_j`` so that inside it the switching term adds at most K_D again.

``tools/tune_gains.py`` is the seed sweep that checks the rule: it runs the
adaptive law over omega on three circles and three seeds and prints the worst tip
error and the chattering with and without sensor noise.
"""

import numpy as np

#: Control period the rule is stated for [s].
DT = 1e-3

#: s-loop bandwidth [rad/s].
OMEGA = 0.15 / DT

#: Sliding-surface slope [1/s].
LAMBDA = OMEGA / 2.0

#: Diagonal of the nominal mass matrix at the default trocar's home pose [kg m^2],
#: armature included; a test recomputes it from the model.
NOMINAL_INERTIA_AT_HOME = np.array([3.587, 4.499, 1.044, 0.199, 0.182, 0.194])

#: Largest catalogue Coulomb friction per joint [N m] (drive.json, |G| Tc); a test recomputes it.
COULOMB_BOUND = np.array([27.24, 13.58, 7.09, 1.29, 1.04, 0.81])

#: Nominal gravity torque at home [N m]; a test recomputes it.
GRAVITY_AT_HOME = np.array([0.0, 30.53, 7.56, 0.0, 0.0, 0.0])

#: Default disturbance amplitude the switching gain is sized for [N m] (disturbance.DEFAULT_AMPLITUDE).
DISTURBANCE_BOUND = np.array([5.0, 5.0, 2.0, 0.5, 0.5, 0.2])


def _rounded(values: np.ndarray, digits: int = 3) -> tuple[float, ...]:
    """Per-joint gains rounded to ``digits`` significant figures (readable defaults)."""
    return tuple(float(f"{v:.{digits}g}") for v in values)


def damping_gain(omega: float = OMEGA) -> tuple[float, ...]:
    """K_D per joint [N m s/rad]: the s-dynamics pole at 2 omega."""
    return _rounded(2.0 * omega * NOMINAL_INERTIA_AT_HOME)


def adaptation_gain(omega: float = OMEGA) -> tuple[float, ...]:
    """Gamma per joint [N m/rad] of the fuzzy adaptation: critically damped integral action on s."""
    return _rounded(2.0 * omega**2 * NOMINAL_INERTIA_AT_HOME)


def pd_gains(omega: float = OMEGA, lam: float = LAMBDA) -> tuple[float, float]:
    """(Kp [1/s^2], Kv [1/s]) of the PD law with poles at -lam and -2 omega."""
    return 2.0 * omega * lam, 2.0 * omega + lam


def switching_gain() -> tuple[float, ...]:
    """K per joint [N m]: the bound on the unmodelled torque the switching term must dominate."""
    return _rounded(COULOMB_BOUND + 0.2 * np.abs(GRAVITY_AT_HOME) + DISTURBANCE_BOUND, 2)


def boundary_layer(gain: tuple[float, ...], omega: float = OMEGA) -> tuple[float, ...]:
    """phi per joint [rad/s] so that ``gain / phi`` equals K_D: the layer at most doubles the linear gain."""
    return _rounded(np.asarray(gain) / np.asarray(damping_gain(omega)), 2)
