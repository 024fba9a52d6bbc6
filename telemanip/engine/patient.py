"""The patient in a teleoperation session: anatomy, virtual fixture, task targets and the telesurgery link.

:func:`default_patient` builds the default abdomen (seed 0), loads its distance grid from
the cache, makes the fixture and places the camera-navigation targets.
:func:`attach_patient` switches the stages on in a :class:`TeleopSession`'s live
reference; call it before the session starts, or through ``session.submit`` (the
reference belongs to the loop's thread). ``telemanip task`` scores a recorded master path in
this patient (:func:`telemanip.tasks.path_score.score_path`).
"""

from dataclasses import dataclass

from telemanip.engine.fixture import DEFAULT_MARGIN, VirtualFixture
from telemanip.engine.session import TeleopSession
from telemanip.model.anatomy import Anatomy, build_anatomy
from telemanip.model.distance_grid import DistanceGrid, load_grid
from telemanip.model.task_targets import TaskTarget, place_targets
from telemanip.sim.latency import DelayLine, LinkSettings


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
