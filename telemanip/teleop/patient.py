"""The patient in a teleoperation session: anatomy, virtual fixture, task targets and the telesurgery link.

:func:`default_patient` builds the default abdomen (seed 0), loads its distance grid from
the cache, makes the fixture and places the camera-navigation targets.
:func:`attach_patient` switches the stages on in a :class:`TeleopSession`'s live
reference; call it before the session starts, or through ``session.submit`` (the
reference belongs to the loop's thread). :func:`score_path` is ``telemanip task``: a
recorded master path through the live pipeline, headless, scored by the task.
"""

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from telemanip.controllers import DEFAULT_CONTROLLER
from telemanip.loop.progress import SimulatedTimeProgress
from telemanip.model.anatomy import Anatomy, build_anatomy
from telemanip.model.distance_grid import DistanceGrid, load_grid
from telemanip.model.endoscope_camera import EndoscopeCamera
from telemanip.sim.latency import DelayLine, LinkSettings
from telemanip.sim.trajectory import PathTrajectory
from telemanip.teleop.fixture import DEFAULT_MARGIN, VirtualFixture
from telemanip.teleop.session import PlantSettings, TeleopSession
from telemanip.teleop.task import CameraNavigationTask, TaskCriteria, TaskScore, TaskTarget, place_targets

#: Master input rate of a scored path replay [Hz] (a master device's update rate).
MASTER_RATE_HZ = 100


@dataclass(frozen=True, eq=False)
class Patient:
    """The inside of the patient as the session uses it.

    Attributes:
        anatomy: the tissues (trocar frame).
        grid: their signed-distance grid.
        fixture: the virtual fixture on that grid.
        targets: the camera-navigation targets.
    """

    anatomy: Anatomy
    grid: DistanceGrid
    fixture: VirtualFixture
    targets: list[TaskTarget]


def default_patient(seed: int = 0, margin: float = DEFAULT_MARGIN) -> Patient:
    """The abdomen of ``seed`` (the grid comes from the cache for seed 0, else it is built, ~10 s)."""
    anatomy = build_anatomy(seed)
    grid = load_grid(anatomy)
    return Patient(anatomy, grid, VirtualFixture(grid, margin), place_targets(anatomy, grid))


def attach_patient(session: TeleopSession, patient: Patient, master_link: LinkSettings | None = None) -> None:
    """Put the fixture (and, if given, the master-to-robot link) into the session's live reference.

    The fixture's events go to the session's event log as warnings.
    """
    reference = session.teleop_reference
    reference.fixture = patient.fixture
    reference.on_event = lambda kind, message: session.safety.log("warning", kind, message)
    if master_link is not None and not master_link.ideal:
        reference.link = DelayLine(master_link, initial=(reference.target, reference.roll))


def score_path(
    path: str,
    controller: str = DEFAULT_CONTROLLER,
    plant: PlantSettings | None = None,
    master_link: LinkSettings | None = None,
    optics_deg: float = 0.0,
    criteria: TaskCriteria | None = None,
    patient: Patient | None = None,
    settle_s: float = 1.0,
    progress: Callable[[str], None] | None = None,
) -> TaskScore:
    """Run a recorded master path (CSV ``t,x,y,z``, trocar frame) through the live pipeline and score it.

    The path's samples are the master's tip target at :data:`MASTER_RATE_HZ`; they go through
    the link, the fixture, the tremor filter and the trocar IK to the law and the plant, as
    in the app. The task is scored on the true tip at the same rate.

    Args:
        path: the CSV file.
        controller: the law.
        plant: plant settings (the app's defaults if None).
        master_link: master-to-robot delay, jitter and loss (none if None).
        optics_deg: the scope's optics angle [deg].
        criteria: the task's centring, distance and hold.
        patient: the anatomy and targets (the default patient if None).
        settle_s: time run after the path's end [s].
        progress: called with a line every 2 s of wall time: the simulated time and the share
            done (:class:`~telemanip.loop.progress.SimulatedTimeProgress`).
    """
    trajectory = PathTrajectory.from_csv(path)
    patient = patient or default_patient()
    session = TeleopSession(controller=controller, plant=plant)
    attach_patient(session, patient, master_link)
    camera = EndoscopeCamera.of(session.nominal.tool, optics_deg)
    task = CameraNavigationTask(patient.targets, camera, criteria)
    reference = session.teleop_reference
    to_trocar = np.linalg.inv(session.trocar.pose)
    every = max(1, round(1.0 / (MASTER_RATE_HZ * session.dt)))
    steps = int(round((trajectory.duration + settle_s) / session.dt))
    report = SimulatedTimeProgress(progress, steps * session.dt)
    for k in range(0, steps, every):
        reference.set_target(trajectory.sample(k * session.dt)[0])
        session.advance(every)
        simulation = session.simulation
        tip_pose = to_trocar @ session.nominal.frame_pose(simulation.plant.q, "tip")
        limits = [name for name in reference.limits_acted if name != "fixture"]
        task.update(
            simulation.plant.t, tip_pose, simulation.metrics.last_rcm_error, reference.fixture_acting, bool(limits)
        )
        report(simulation.plant.t)
    return task.score()
