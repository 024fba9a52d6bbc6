"""Bimanual instrument paths: the CSV both hands' tips are read from, and a seeded generator of task paths.

The CSV is ``t,left_x,left_y,left_z,right_x,right_y,right_z`` [s, m, the scope's trocar frame],
one row per sample, as the path CSV is ``t,x,y,z`` and with its checks (header, row length,
numbers, finite, times increasing; :func:`~telemanip.sim.trajectory.read_csv_rows`). *left* is the
surgeon's left hand (``PSM2``, the midclavicular port), *right* the right hand (``PSM1``, the
epigastric port). Between samples each tip follows a C^2 cubic spline, as a scope path does.

:func:`bimanual_task_csv` draws a task from a seed: the tools work at a few sites in the free
space under the liver's edge, one hand retracting while the other makes short strokes (then the
other way round), and carry both tips together from site to site on minimum-jerk transfers at
:data:`TRANSFER_SPEED`. Every sample keeps both tips :data:`CLEARANCE` from tissue and inside
their ports' limits (a site, or a transfer to it, that would not is drawn again). The shipped
``assets/paths/bimanual_<n>.csv`` are the seeds :data:`SHIPPED_SEEDS`; to write them again::

    python -m telemanip.tasks.bimanual_path assets/paths
"""

import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from telemanip.engine.path_csv import MAX_PATH_CSV_BYTES
from telemanip.engine.patient import Patient, default_patient
from telemanip.engine.session import RECORD_RATE_HZ
from telemanip.errors import ConfigurationError
from telemanip.model.asset_files import ASSET_ROOT
from telemanip.model.instruments import place_ports
from telemanip.sim.trajectory import PathTrajectory, minimum_jerk, read_csv_rows, read_text_file

#: The instrument CSV's columns.
HEADER = ("t", "left_x", "left_y", "left_z", "right_x", "right_y", "right_z")

#: Peak speed of a transfer between sites [m/s].
TRANSFER_SPEED = 0.03
#: Smallest distance of a generated tip from tissue [m] (the fixture's 5 mm margin and 3 mm more).
CLEARANCE = 0.008
#: Where sites are drawn (trocar frame) [m]: the free space under the liver, in the scope's reach.
SITE_LOW = np.array([-0.06, -0.045, 0.09])
SITE_HIGH = np.array([0.03, 0.045, 0.15])
#: Distance between the two tips at a site [m].
SPREAD_RANGE = (0.02, 0.045)
#: Time the tools work at a site [s], and a stroke's amplitude [m] and period [s].
DWELL_RANGE = (4.0, 7.0)
STROKE_AMPLITUDE = (0.003, 0.008)
STROKE_PERIOD = (1.2, 2.0)
#: Sites per generated task.
SITES = 4
#: Seeds of the shipped paths (``assets/paths/bimanual_<seed>.csv``).
SHIPPED_SEEDS = (1, 2, 3)


@dataclass(frozen=True, eq=False)
class BimanualPath:
    """Both hands' tip paths.

    Attributes:
        left: the left hand's (PSM2) tip path.
        right: the right hand's (PSM1) tip path.
        source: where it came from, for messages.
    """

    left: PathTrajectory
    right: PathTrajectory
    source: str = "instrument path"

    @classmethod
    def from_csv(cls, path: str | Path) -> "BimanualPath":
        """Read an instrument CSV file (at most the path CSV's 2 MB)."""
        text = read_text_file(path, "instrument file")
        return cls.from_text(text, f"instrument file {str(path)!r}")

    @classmethod
    def from_text(cls, text: str, source: str = "instrument path") -> "BimanualPath":
        """Parse an instrument CSV text.

        Raises:
            ConfigurationError: too large, malformed, too short, not increasing, or holding NaN/inf
                (the line and the problem are named, never the content).
        """
        if len(text) > MAX_PATH_CSV_BYTES:
            raise ConfigurationError(
                f"{source} is {len(text) / 1e6:.1f} MB; an instrument CSV may hold at most "
                f"{MAX_PATH_CSV_BYTES / 1e6:.0f} MB"
            )
        data = read_csv_rows(text, HEADER, source)
        times = data[:, 0] - data[0, 0] if len(data) else data[:, 0]
        return cls(PathTrajectory(times, data[:, 1:4], source), PathTrajectory(times, data[:, 4:7], source), source)

    @property
    def duration(self) -> float:
        """Length of the path [s]."""
        return max(self.left.duration, self.right.duration)

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(left, right) tip targets at ``t`` [s], trocar frame [m]."""
        return self.left.sample(t)[0], self.right.sample(t)[0]


def _work_at(rng: np.random.Generator, site: np.ndarray) -> tuple[float, Callable, tuple[np.ndarray, np.ndarray]]:
    """(duration [s], t -> (left, right), the tips at rest) of the work at one site, drawn from ``rng``."""
    spread = rng.uniform(*SPREAD_RANGE)
    heading = rng.uniform(-0.6, 0.6)  # across the patient (y), turned up to 34 deg
    across = np.array([np.sin(heading), np.cos(heading), 0.0])
    left0, right0 = site + 0.5 * spread * across, site - 0.5 * spread * across
    dwell = rng.uniform(*DWELL_RANGE)
    amplitude = rng.uniform(*STROKE_AMPLITUDE)
    half = 0.5 * dwell
    period = half / max(1, round(half / rng.uniform(*STROKE_PERIOD)))  # whole strokes: each hand ends at rest
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)

    def work(t: float) -> tuple[np.ndarray, np.ndarray]:
        # the first half the right hand strokes while the left retracts, then the other way
        stroke = amplitude * np.sin(np.pi * t / period) ** 2 * direction
        return (left0, right0 + stroke) if t < half else (left0 + stroke, right0)

    return dwell, work, (left0, right0)


def _transfer(start: tuple[np.ndarray, np.ndarray], goal: tuple[np.ndarray, np.ndarray]):
    distance = max(float(np.linalg.norm(g - s)) for s, g in zip(start, goal, strict=True))
    duration = max(0.8, 1.875 * distance / TRANSFER_SPEED)

    def move(t):
        s = minimum_jerk(t / duration)[0]
        return tuple(a + s * (b - a) for a, b in zip(start, goal, strict=True))

    return duration, move


def _allowed(patient: Patient, ports, parts: list[tuple[float, Callable]], clearance: float) -> bool:
    """Every sample of ``parts`` keeps both tips clear of tissue and inside their ports' limits."""
    samples = _sampled(parts)[:, 1:].reshape(-1, 2, 3)
    if patient.grid.sample_many(samples.reshape(-1, 3)).min() < clearance:
        return False
    left_port, right_port = ports[1], ports[0]  # the left hand holds PSM2, the right PSM1
    return not any(port.limit(p)[1] for column, port in ((0, left_port), (1, right_port)) for p in samples[::5, column])


def bimanual_task_csv(seed: int, patient: Patient | None = None, sites: int = SITES) -> str:
    """A seeded bimanual task as an instrument CSV: ``t,left_x,...,right_z`` [s, m, trocar frame] at 50 Hz.

    Args:
        seed: seed of the sites, spreads, strokes and dwells.
        patient: the patient (the default abdomen if None).
        sites: how many sites the tools work at.

    Raises:
        ConfigurationError: a bad seed, or too few allowed sites in 400 draws.
    """
    if not isinstance(seed, int | np.integer) or isinstance(seed, bool) or seed < 0:
        raise ConfigurationError(f"path seed {seed!r} must be a non-negative integer")
    patient = patient or default_patient()
    ports = place_ports(patient.anatomy)
    rng = np.random.default_rng(int(seed))
    parts: list[tuple[float, Callable]] = []
    rest: tuple[np.ndarray, np.ndarray] | None = None  # where the tips wait at the last site
    chosen = 0
    for _ in range(400):
        if chosen == sites:
            break
        site = rng.uniform(SITE_LOW, SITE_HIGH)
        dwell, work, here = _work_at(rng, site)
        if rest is not None and np.linalg.norm(sum(here) / 2 - sum(rest) / 2) < 0.025:
            continue  # a new site is a new place to look at
        new = ([_transfer(rest, here)] if rest is not None else []) + [(dwell, work)]
        if _allowed(patient, ports, new, CLEARANCE):
            parts += new
            rest, chosen = here, chosen + 1
    if chosen < sites:
        raise ConfigurationError(f"seed {seed}: only {chosen} of {sites} sites clear of tissue in 400 draws")
    samples = _sampled(parts)
    lines = [",".join(HEADER)]
    for row in samples:
        lines.append(f"{row[0]:.4f}," + ",".join(f"{v:.7f}" for v in row[1:]))
    return "\n".join(lines) + "\n"


def _sampled(parts: list[tuple[float, Callable]]) -> np.ndarray:
    """(n, 7) rows at the recorder's rate: t, left xyz, right xyz."""
    total = sum(duration for duration, _ in parts)
    rows = []
    for k in range(int(np.floor(total * RECORD_RATE_HZ)) + 1):
        t = k / RECORD_RATE_HZ
        start = 0.0
        for duration, part in parts:
            if t <= start + duration or part is parts[-1][1]:
                left, right = part(min(t - start, duration))
                break
            start += duration
        rows.append([t, *left, *right])
    return np.array(rows)


def shipped_bimanual_paths() -> dict[str, Path]:
    """The shipped instrument paths by name (``bimanual_1``, ...)."""
    return {f"bimanual_{seed}": ASSET_ROOT / "paths" / f"bimanual_{seed}.csv" for seed in SHIPPED_SEEDS}


if __name__ == "__main__":
    folder = Path(sys.argv[1])
    for seed in SHIPPED_SEEDS:
        (folder / f"bimanual_{seed}.csv").write_text(bimanual_task_csv(seed))
