"""The camera's modes: *manual* (the surgeon steers the scope) and *auto* (the scope follows the instruments).

On *auto* the engine runs the autocamera's rule (:mod:`telemanip.autocamera.rule`, the same object a
program runs over the API) in its loop, every :data:`CAMERA_EVERY` steps, on what the API would
give it: the scope's measured tip (from the encoder angles) and the instruments' tips. Its commands
go where a program's ``servo_cp`` goes (:meth:`ProgramArm.servo_cp`): the master's depth and angle
limits, the 20 mm jump check, the fixture, the 50 mm/s speed cap and the trocar solve; a refusal is
logged (coalesced) and the rule starts afresh. So it moves the camera at most as fast as the master
may.

*Auto* may also be a program's: an autocamera that runs as its own process
(``telemanip camera auto``) asks the API for the camera's grant
(:meth:`~telemanip.engine.control_authority.ControlAuthority.take_camera`); the camera is then on
*auto* with that program named (:attr:`CameraModes.external`), and the engine's rule stays idle.

The surgeon always wins: a scope handle input suspends the rule, or the program's camera commands,
for :data:`SURGEON_OVERRIDE_S` after the last one (and the handle's mapping re-anchors where the
camera went, so nothing jumps); giving control back (*Release control*) or choosing *manual* turns
*auto* off, and ends a program's camera grant. The rule assumes 0 deg optics (the view along the
shaft): with angled optics *auto* is refused.
"""

import numpy as np

from telemanip.autocamera.rule import AutoCamera, AutoCameraSettings
from telemanip.errors import ConfigurationError, TelemanipError

#: The camera's modes.
CAMERA_MODES = ("manual", "auto")
#: Control steps between two updates of the rule (100 Hz at 1 kHz: the master's rate).
CAMERA_EVERY = 10
#: How long after a surgeon's last scope input the rule stays suspended [s].
SURGEON_OVERRIDE_S = 2.0


class CameraModes:
    """The camera mode of one session, and the autocamera it runs on *auto*.

    Args:
        session: the live session (its ``instruments`` set).
        settings: the autocamera's parameters.
    """

    def __init__(self, session, settings: AutoCameraSettings | None = None) -> None:
        self.session = session
        self.rule = AutoCamera(settings)
        self.mode = "manual"
        self._data = session.nominal.model.createData()  # the loop's own workspace for the measured pose
        self._suspended_until = -np.inf
        #: the rule moved the scope since the surgeon's last input (the handle re-anchors on the next one)
        self.moved_by_rule = False
        self._refused = False
        #: the program that has the camera's grant (``API client autocamera``), or None
        self.external: str | None = None

    def suspended(self) -> bool:
        """The surgeon moved the scope less than :data:`SURGEON_OVERRIDE_S` ago."""
        return self.yielding_for() > 0.0

    def yielding_for(self) -> float:
        """How long the rule still yields to the surgeon [s of simulated time] (0 when it does not)."""
        return max(0.0, float(self._suspended_until - self.session.simulation.plant.t))

    def external_taken(self, name: str) -> None:
        """A program has the camera's grant: *auto* is its."""
        self.external = name
        self.rule.reset()
        self.mode = "auto"
        self.session.safety.log("info", "camera", f"camera on auto: {name} follows the instruments")

    def external_released(self, why: str) -> None:
        """The program's camera grant ended (it released it, it went, or the surgeon took the camera back)."""
        if self.external is None:
            return
        self.external = None
        self.mode = "manual"
        self.session.safety.log("info", "camera", f"camera on manual: {why}")

    def set_mode(self, mode: str, why: str = "") -> None:
        """``manual`` or ``auto`` (refused for an unknown mode or angled optics, naming it)."""
        if mode not in CAMERA_MODES:
            raise ConfigurationError(f"unknown camera mode {mode!r}; known: {', '.join(CAMERA_MODES)}")
        optics = getattr(self.session, "camera_frame_optics", None)
        if mode == "auto" and optics not in (None, 0.0):
            raise ConfigurationError(f"the autocamera aims 0 deg optics; the scope has {optics:g} deg")
        if mode == self.mode:
            return
        if self.external is not None:  # manual: the surgeon takes the camera back from the program
            program = self.session.control.revoke_camera()
            self.external_released(f"{program.name if program else self.external} lost the camera: {why or 'manual'}")
            return
        self.rule.reset()
        self.mode = mode
        text = "camera on auto: it follows the instruments" if mode == "auto" else "camera on manual"
        self.session.safety.log("info", "camera", f"{text}{f' ({why})' if why else ''}")

    def surgeon_input(self) -> None:
        """The surgeon moved the scope: the rule yields for :data:`SURGEON_OVERRIDE_S`."""
        if self.mode == "auto":
            self._suspended_until = self.session.simulation.plant.t + SURGEON_OVERRIDE_S
            self.rule.reset()

    def tick(self) -> None:
        """One update of the rule (the loop's thread; never raises into it)."""
        session = self.session
        t = session.simulation.plant.t
        if self.mode != "auto":
            return
        if session.safety.fault is not None:
            # autonomy ends with a fault: after Resume the surgeon decides (a session saw auto fault again at once)
            self.set_mode("manual", f"a fault held the arm: {session.safety.fault}")
            return
        if self.external is not None or t < self._suspended_until or session.instruments is None:
            return
        if session.safety.drag_active:
            self._suspended_until = t + SURGEON_OVERRIDE_S  # a slow page's drag: its input may be seconds apart
            return
        program = session.program
        if session.scenario != "teleoperation" or program.operating_state() != "ENABLED":
            return
        holder = session.control.holder
        if holder is not None and holder.kind == "api":
            return  # a program drives the arm
        tip, rotation, _, _ = session.kinematics.tip_frame(session.simulation.last_measurement.q, data=self._data)
        left, right = session.instruments["PSM2"].tip, session.instruments["PSM1"].tip
        command = self.rule.update(t, tip, rotation, left, right)
        if command is None:
            return
        try:
            program.servo_cp(command.position, command.orientation)
            self.moved_by_rule = True
            self._refused = False
        except TelemanipError as error:
            self.rule.reset()
            if not self._refused:  # said once until a command is accepted again
                session.safety.log("warning", "camera", f"autocamera: {error}")
            self._refused = True
