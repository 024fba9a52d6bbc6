"""An independent standard-DH model of the PUMA 560 for the tests, in plain numpy.

Recursive Newton-Euler in the standard-DH formulation (Luh, Walker & Paul 1980, as
in Corke's toolbox), with its own copy of the published parameters typed from
DESIGN.md section 2. It shares no code with telemanip, so agreement is evidence.
"""

import numpy as np

D = np.array([0.67183, 0.0, 0.15005, 0.4318, 0.0, 0.0])
A = np.array([0.0, 0.4318, 0.0203, 0.0, 0.0, 0.0])
ALPHA = np.array([np.pi / 2, 0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, 0.0])
MASS = np.array([0.0, 17.4, 4.8, 0.82, 0.34, 0.09])
COM = np.array(
    [[0, 0, 0], [-0.3638, 0.006, 0.2275], [-0.0203, -0.0141, 0.070], [0, 0.019, 0], [0, 0, 0], [0, 0, 0.032]]
)
INERTIA = [
    np.diag(v)
    for v in ([0, 0.35, 0], [0.13, 0.524, 0.539], [0.066, 0.086, 0.0125], [1.8e-3, 1.3e-3, 1.8e-3],
              [0.3e-3, 0.4e-3, 0.3e-3], [0.15e-3, 0.15e-3, 0.04e-3])
]  # fmt: skip
JM = np.array([200e-6, 200e-6, 200e-6, 33e-6, 33e-6, 33e-6])
G = np.array([-62.6111, 107.815, -53.7063, 76.0364, 71.923, 76.686])
B = np.array([1.48e-3, 0.817e-3, 1.38e-3, 71.2e-6, 82.6e-6, 36.7e-6])
TC_POS = np.array([0.395, 0.126, 0.132, 11.2e-3, 9.26e-3, 3.96e-3])
TC_NEG = np.array([-0.435, -0.071, -0.105, -16.9e-3, -14.5e-3, -10.5e-3])
GRAVITY = 9.81


def link_transform(i: int, theta: float) -> np.ndarray:
    """A_i = Rz(theta) Tz(d) Tx(a) Rx(alpha)."""
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(ALPHA[i]), np.sin(ALPHA[i])
    return np.array(
        [
            [ct, -st * ca, st * sa, A[i] * ct],
            [st, ct * ca, -ct * sa, A[i] * st],
            [0.0, sa, ca, D[i]],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def forward_kinematics(q: np.ndarray) -> np.ndarray:
    """Pose of DH frame 6 in the base frame."""
    T = np.eye(4)
    for i in range(6):
        T = T @ link_transform(i, q[i])
    return T


def friction(qd: np.ndarray) -> np.ndarray:
    """Torque to overcome friction (Corke's model: zero Coulomb term at rest)."""
    coulomb = np.where(qd > 0, TC_POS, np.where(qd < 0, TC_NEG, 0.0))
    return np.abs(G) * (B * np.abs(G) * qd + coulomb)


def rne(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, gravity: float = GRAVITY, with_friction=True) -> np.ndarray:
    """Joint torques by recursive Newton-Euler (standard DH), armature and friction included."""
    z0 = np.array([0.0, 0.0, 1.0])
    R = [link_transform(i, q[i])[:3, :3] for i in range(6)]
    pstar = [np.array([A[i], D[i] * np.sin(ALPHA[i]), D[i] * np.cos(ALPHA[i])]) for i in range(6)]
    w = np.zeros(3)
    wd = np.zeros(3)
    vd = np.array([0.0, 0.0, gravity])  # base accelerates up: gravity pulls down
    forces, moments = [], []
    for i in range(6):
        Rt = R[i].T
        wd = Rt @ (wd + z0 * qdd[i] + np.cross(w, z0 * qd[i]))
        w = Rt @ (w + z0 * qd[i])
        vd = np.cross(wd, pstar[i]) + np.cross(w, np.cross(w, pstar[i])) + Rt @ vd
        vcom = np.cross(wd, COM[i]) + np.cross(w, np.cross(w, COM[i])) + vd
        forces.append(MASS[i] * vcom)
        moments.append(INERTIA[i] @ wd + np.cross(w, INERTIA[i] @ w))
    tau = np.zeros(6)
    f = np.zeros(3)
    n = np.zeros(3)
    for i in range(5, -1, -1):
        if i < 5:
            Rn = R[i + 1]
            n = Rn @ (n + np.cross(Rn.T @ pstar[i], f))
            f = Rn @ f
        else:
            n = np.zeros(3)
            f = np.zeros(3)
        n = n + np.cross(pstar[i] + COM[i], forces[i]) + moments[i]
        f = f + forces[i]
        tau[i] = n @ (R[i].T @ z0)
    tau += G**2 * JM * qdd
    if with_friction:
        tau += friction(qd)
    return tau


def inertia_matrix(q: np.ndarray) -> np.ndarray:
    """M(q), column by column from rne with zero speed and no gravity."""
    return np.column_stack([rne(q, np.zeros(6), np.eye(6)[j], gravity=0.0, with_friction=False) for j in range(6)])


def gravity_torque(q: np.ndarray) -> np.ndarray:
    """g(q) from rne with zero speed and acceleration."""
    return rne(q, np.zeros(6), np.zeros(6), with_friction=False)
