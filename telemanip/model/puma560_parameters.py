"""Kinematic and inertial parameters of the PUMA 560 (standard DH).

The numbers are the published ones of Corke & Armstrong-Helouvry (1994), as used by
Peter Corke's Robotics Toolbox ``Puma560``. They are the single source from which
``telemanip.model.urdf_builder`` writes ``assets/puma560/puma560.urdf``; at run time the
robot is loaded from that URDF, not from this module.

All lengths [m], angles [rad], masses [kg], inertias [kg m^2]. Link ``i`` (1-based)
quantities are expressed in the standard-DH frame ``i``.
"""

import math

#: Standard DH parameters, joint i: T = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i).
#: d1 is 26.45 in = 0.67183 m as in Corke's toolbox (DESIGN.md rounds it to 0.6718).
DH_D = (0.67183, 0.0, 0.15005, 0.4318, 0.0, 0.0)
DH_A = (0.0, 0.4318, 0.0203, 0.0, 0.0, 0.0)
DH_ALPHA = (math.pi / 2, 0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, 0.0)

#: Link masses [kg].
LINK_MASS = (0.0, 17.4, 4.8, 0.82, 0.34, 0.09)

#: Centre of mass of link i in DH frame i [m].
LINK_COM = (
    (0.0, 0.0, 0.0),
    (-0.3638, 0.006, 0.2275),
    (-0.0203, -0.0141, 0.070),
    (0.0, 0.019, 0.0),
    (0.0, 0.0, 0.0),
    (0.0, 0.0, 0.032),
)

#: Principal inertias (Ixx, Iyy, Izz) about the centre of mass, DH-frame axes [kg m^2].
LINK_INERTIA = (
    (0.0, 0.35, 0.0),
    (0.13, 0.524, 0.539),
    (0.066, 0.086, 0.0125),
    (1.8e-3, 1.3e-3, 1.8e-3),
    (0.3e-3, 0.4e-3, 0.3e-3),
    (0.15e-3, 0.15e-3, 0.04e-3),
)

#: Joint limits [deg].
JOINT_LIMITS_DEG = ((-160, 160), (-45, 225), (-225, 45), (-110, 170), (-100, 100), (-266, 266))

#: Named configurations [rad] (Corke's names).
NAMED_CONFIGURATIONS = {
    "qz": (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),  # zero angles
    "qr": (0.0, math.pi / 2, -math.pi / 2, 0.0, 0.0, 0.0),  # ready: arm straight up
    "qs": (0.0, 0.0, -math.pi / 2, 0.0, 0.0, 0.0),  # stretched: arm horizontal
    "qn": (0.0, math.pi / 4, -math.pi, 0.0, math.pi / 4, 0.0),  # nominal: dexterous working pose
}

#: Distance from the wrist centre (DH frame 6) to the tool flange along z6 [m].
FLANGE_OFFSET = 0.05625
