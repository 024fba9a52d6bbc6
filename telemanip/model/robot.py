"""The PUMA 560 robot model: pinocchio dynamics plus drive armature and friction.

``puma560()`` loads ``puma560/puma560.urdf`` of the package data (:mod:`telemanip.model.asset_files`)
with pinocchio, adds the reflected motor inertia (as pinocchio armature, so ``crba``, ``rnea`` and ``aba`` all see it),
and optionally the endoscope. Friction is not a pinocchio concept and is added here.

Example:
    >>> from telemanip.model.robot import puma560
    >>> robot = puma560()
    >>> robot.gravity(robot.q_named["qn"])  # doctest: +SKIP
"""

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import pinocchio as pin

from telemanip.errors import ConfigurationError
from telemanip.model import puma560_parameters as P
from telemanip.model.asset_files import ASSET_ROOT
from telemanip.model.drive import DriveData
from telemanip.model.endoscope import Endoscope

ASSET_DIR = ASSET_ROOT / "puma560"
URDF_PATH = ASSET_DIR / "puma560.urdf"
DRIVE_PATH = ASSET_DIR / "drive.json"

#: The frame convention of every forward-dynamics call (pinocchio's ABA): WORLD, the one
#: ``abaInParallel`` runs, so a single run and its trial in a batch agree to the last bit
#: (in LOCAL, ``pin.aba``'s default, they differ by about 1e-15 relative a step, and a
#: 4-s adaptive run on the realistic loop amplified that to 7e-9 in its mean joint errors).
ABA_CONVENTION = pin.Convention.WORLD

_DEFAULT_TOOL = object()  # sentinel: puma560() without arguments carries the default endoscope


@dataclass(frozen=True)
class Payload:
    """A point load at the endoscope tip, unknown to the controller.

    Attributes:
        mass: payload mass [kg].
        radius: radius of the solid sphere that gives it a small inertia [m].
    """

    mass: float
    radius: float = 0.01


@lru_cache(maxsize=1)
def _arm_model() -> pin.Model:
    """The bare arm as loaded from the URDF (cached; callers copy it)."""
    if not URDF_PATH.exists():
        raise ConfigurationError(
            f"robot description {URDF_PATH} is missing; run python -m telemanip.model.urdf_builder"
        )
    return pin.buildModelFromUrdf(str(URDF_PATH))


def _scaled(inertia: pin.Inertia, mass_factor: float, inertia_factor: float) -> pin.Inertia:
    """An inertia with its mass and its rotational inertia about the CoM scaled; CoM kept."""
    return pin.Inertia(inertia.mass * mass_factor, inertia.lever.copy(), inertia.inertia * inertia_factor)


class Robot:
    """A PUMA 560, optionally carrying an endoscope, with its drives.

    Build one with :func:`puma560`. All joint quantities are 6-vectors; torques [N m],
    angles [rad], speeds [rad/s], accelerations [rad/s^2].

    Attributes:
        model: the pinocchio model (armature included).
        data: pinocchio workspace for ``model``; not thread-safe, one robot per thread.
        drive: the drive data (friction, limits).
        tool: the endoscope, or None for the bare arm.
        payload: the tip payload, or None.
    """

    def __init__(
        self,
        tool: Endoscope | None,
        drive: DriveData,
        link_factors: np.ndarray | None = None,
        tool_factors: tuple[float, float] = (1.0, 1.0),
        payload: Payload | None = None,
    ) -> None:
        """Assemble the pinocchio model.

        Args:
            tool: endoscope on the flange, or None.
            drive: drive data.
            link_factors: (6, 2) mass and inertia scale factors per link, or None for 1.
            tool_factors: mass and inertia scale factors of the endoscope.
            payload: point load at the tip (needs a tool).
        """
        if payload is not None and tool is None:
            raise ConfigurationError("a payload sits at the endoscope tip: it needs tool=Endoscope()")
        self.tool = tool
        self.drive = drive
        self.payload = payload
        self._link_factors = np.ones((6, 2)) if link_factors is None else np.asarray(link_factors, float)
        self._tool_factors = tuple(tool_factors)
        model = pin.Model(_arm_model())
        for i in range(6):
            model.inertias[i + 1] = _scaled(model.inertias[i + 1], *self._link_factors[i])
        model.armature = drive.armature.copy()
        wrist_id = model.getFrameId("wrist")
        joint6 = model.getJointId("joint6")
        wrist_in_joint6 = model.frames[wrist_id].placement
        if tool is not None:
            for mass, com, principal in tool.bodies():
                body = pin.Inertia(mass, com, np.diag(principal))
                model.appendBodyToJoint(joint6, _scaled(body, *self._tool_factors), wrist_in_joint6)
            for name, z in (("flange", tool.flange_z), ("tip", tool.tip_z)):
                placement = wrist_in_joint6 * pin.SE3(np.eye(3), np.array([0.0, 0.0, z]))
                model.addFrame(pin.Frame(name, joint6, wrist_id, placement, pin.FrameType.OP_FRAME))
            if payload is not None:
                sphere = 0.4 * payload.mass * payload.radius**2
                load = pin.Inertia(payload.mass, np.array([0.0, 0.0, tool.tip_z]), np.eye(3) * sphere)
                model.appendBodyToJoint(joint6, load, wrist_in_joint6)
        self.model = model
        self.data = model.createData()
        self._frame_ids = {f.name: i for i, f in enumerate(model.frames)}

    # ---- description -------------------------------------------------------------------

    @property
    def nq(self) -> int:
        """Number of joints (6)."""
        return self.model.nq

    @property
    def q_named(self) -> dict[str, np.ndarray]:
        """Corke's named configurations ``qz``, ``qr``, ``qs``, ``qn`` [rad]."""
        return {name: np.array(q) for name, q in P.NAMED_CONFIGURATIONS.items()}

    @property
    def joint_lower(self) -> np.ndarray:
        """Lower joint limits [rad]."""
        return self.model.lowerPositionLimit.copy()

    @property
    def joint_upper(self) -> np.ndarray:
        """Upper joint limits [rad]."""
        return self.model.upperPositionLimit.copy()

    @property
    def frame_names(self) -> list[str]:
        """Names of the frames :meth:`frame_pose` accepts."""
        return list(self._frame_ids)

    def frame_id(self, name: str) -> int:
        """Pinocchio index of a frame, with a clear error for an unknown name."""
        try:
            return self._frame_ids[name]
        except KeyError:
            known = ", ".join(n for n in self._frame_ids if n in ("wrist", "flange", "tip") or n.startswith("link"))
            raise ConfigurationError(f"unknown frame {name!r}; known frames include {known}") from None

    # ---- dynamics ----------------------------------------------------------------------

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia matrix, reflected motor inertia Jm G^2 on its diagonal [kg m^2]."""
        M = pin.crba(self.model, self.data, np.asarray(q, float))
        return np.triu(M) + np.triu(M, 1).T

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Joint torque that holds the arm still against gravity [N m]."""
        return pin.computeGeneralizedGravity(self.model, self.data, np.asarray(q, float)).copy()

    def rigid_body_torque(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Rigid-body inverse dynamics M(q) a + N(q, v), armature included, no friction [N m]."""
        return pin.rnea(self.model, self.data, np.asarray(q, float), np.asarray(v, float), np.asarray(a, float)).copy()

    def friction_torque(self, v: np.ndarray, smoothing: np.ndarray | float | None = None) -> np.ndarray:
        """Viscous plus Coulomb friction torque to overcome at speed ``v`` [N m]; see :class:`DriveData`."""
        return self.drive.friction_torque(v, smoothing)

    def inverse_dynamics(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Joint torque for acceleration ``a``: rigid body + armature + viscous and Coulomb friction [N m]."""
        return self.rigid_body_torque(q, v, a) + self.drive.friction_torque(v)

    def forward_dynamics(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Joint acceleration under torque ``tau``, the inverse of :meth:`inverse_dynamics` [rad/s^2]."""
        tau_net = np.asarray(tau, float) - self.drive.friction_torque(v)
        q, v = np.asarray(q, float), np.asarray(v, float)
        return pin.aba(self.model, self.data, q, v, tau_net, convention=ABA_CONVENTION).copy()

    # ---- kinematics --------------------------------------------------------------------

    def frame_pose(self, q: np.ndarray, frame: str) -> np.ndarray:
        """4x4 homogeneous transform of a frame in the base frame [m]."""
        fid = self.frame_id(frame)
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, float))
        return self.data.oMf[fid].homogeneous.copy()

    def frame_jacobian(self, q: np.ndarray, frame: str) -> np.ndarray:
        """(6, 6) Jacobian of a frame, linear rows first, in the base-aligned frame at the frame origin."""
        fid = self.frame_id(frame)
        return pin.computeFrameJacobian(
            self.model, self.data, np.asarray(q, float), fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        ).copy()

    # ---- variants ----------------------------------------------------------------------

    def perturbed(self, uncertainty: float = 0.2, seed: int = 0, payload_mass: float = 0.0) -> "Robot":
        """A "true" robot whose link and tool masses and inertias differ from this nominal one.

        Each link's mass and rotational inertia, and the endoscope's, are scaled by
        independent factors drawn uniformly from [1 - uncertainty, 1 + uncertainty].

        Args:
            uncertainty: relative spread of the factors, in [0, 1).
            seed: seed of the random draw (the same seed gives the same robot).
            payload_mass: an unknown point load at the tip [kg] (needs the endoscope).

        Returns:
            A new Robot with the same drive data.
        """
        if not (np.isfinite(uncertainty) and 0.0 <= uncertainty < 1.0):
            raise ConfigurationError(f"uncertainty {uncertainty!r} must lie in [0, 1)")
        if not (np.isfinite(payload_mass) and payload_mass >= 0.0):
            raise ConfigurationError(f"payload_mass {payload_mass!r} kg must be non-negative")
        rng = np.random.default_rng(seed)
        factors = rng.uniform(1.0 - uncertainty, 1.0 + uncertainty, size=(7, 2))
        return Robot(
            self.tool,
            self.drive,
            link_factors=self._link_factors * factors[:6],
            tool_factors=(self._tool_factors[0] * factors[6, 0], self._tool_factors[1] * factors[6, 1]),
            payload=Payload(payload_mass) if payload_mass > 0.0 else None,
        )


def puma560(tool: Endoscope | None | object = _DEFAULT_TOOL) -> Robot:
    """The PUMA 560 model.

    Args:
        tool: an :class:`Endoscope`, None for the bare arm; the default endoscope if omitted.

    Returns:
        The nominal robot.
    """
    if tool is _DEFAULT_TOOL:
        tool = Endoscope()
    if tool is not None and not isinstance(tool, Endoscope):
        raise ConfigurationError(f"tool must be an Endoscope or None, got {tool!r}")
    return Robot(tool, DriveData.from_json(DRIVE_PATH))
