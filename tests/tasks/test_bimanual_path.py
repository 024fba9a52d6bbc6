"""Instrument CSVs (the path CSV's checks) and the seeded bimanual task generator."""

from pathlib import Path

import numpy as np
import pytest

from telemanip.engine.patient import default_patient
from telemanip.errors import ConfigurationError
from telemanip.model.instruments import place_ports
from telemanip.sim.trajectory import read_csv_rows
from telemanip.tasks.bimanual_path import (
    CLEARANCE,
    HEADER,
    SHIPPED_SEEDS,
    BimanualPath,
    bimanual_task_csv,
    shipped_bimanual_paths,
)

#: A shipped file and its regeneration agree to this [m]: the files print 7 decimals (0.1 um, half a
#: quantum of rounding), and another machine's libm may move a value across a rounding boundary.
PRINT_TOLERANCE = 1.5e-7


@pytest.fixture(scope="module")
def patient():
    return default_patient()


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "is empty"),
        ("t,x,y,z\n0,0,0,0.1\n", "header t,left_x"),
        (",".join(HEADER) + "\n0,0,0,0.1,0,0\n", "line 2: expected 7 values, got 6"),
        (",".join(HEADER) + "\n0,0,0,0.1,0,0,nan\n1,0,0,0.1,0,0,0.1\n", "row 1 holds NaN or inf"),
        (",".join(HEADER) + "\n0,0,0,0.1,0,0,x\n", "line 2: a value is not numeric"),
        (",".join(HEADER) + "\n0,0,0,0.1,0,0,0.1\n0,0,0,0.1,0,0,0.1\n", "times must increase"),
        (",".join(HEADER) + "\n0,0,0,0.1,0,0,0.1\n", "at least 2 samples"),
    ],
)
def test_a_bad_instrument_csv_is_refused_naming_the_line_never_the_content(text, message):
    with pytest.raises(ConfigurationError, match=message):
        BimanualPath.from_text(text, "instrument file 'a.csv'")


def test_a_missing_or_huge_file_is_refused(tmp_path):
    with pytest.raises(ConfigurationError, match="does not exist"):
        BimanualPath.from_csv(tmp_path / "none.csv")
    with pytest.raises(ConfigurationError, match="at most 2 MB"):
        BimanualPath.from_text("t" * 2_000_001)


def test_the_columns_are_the_left_then_the_right_hand_and_are_interpolated(tmp_path):
    text = ",".join(HEADER) + "\n1,0,0,0.1,0.01,0.02,0.1\n2,0,0,0.12,0.01,0.02,0.12\n"
    path = BimanualPath.from_text(text)
    left, right = path.sample(0.0)  # times are counted from the first row
    assert np.array_equal(left, [0.0, 0.0, 0.1]) and np.array_equal(right, [0.01, 0.02, 0.1])
    assert path.duration == 1.0
    assert path.sample(0.5)[0][2] == pytest.approx(0.11)  # the clamped spline's middle of a straight rest-to-rest


def test_the_shipped_paths_are_the_generators_seeds(patient):
    files = shipped_bimanual_paths()
    assert list(files) == [f"bimanual_{seed}" for seed in SHIPPED_SEEDS]
    for seed, file in zip(SHIPPED_SEEDS, files.values(), strict=True):
        shipped = read_csv_rows(Path(file).read_text(), HEADER, "shipped")
        again = read_csv_rows(bimanual_task_csv(seed, patient), HEADER, "regenerated")
        assert shipped.shape == again.shape
        assert np.max(np.abs(shipped - again)) <= PRINT_TOLERANCE


@pytest.mark.parametrize("seed", [1, 107])
def test_a_generated_path_keeps_both_tips_clear_and_inside_their_ports(patient, seed):
    path = BimanualPath.from_text(bimanual_task_csv(seed, patient))
    psm1, psm2 = place_ports(patient.anatomy)
    times = np.arange(0.0, path.duration, 0.02)
    samples = np.array([path.sample(t) for t in times])  # (n, 2, 3): left, right
    distances = patient.grid.sample_many(samples.reshape(-1, 3))
    # the spline between 50 Hz rows may overshoot a row by far less than a millimetre
    assert distances.min() >= CLEARANCE - 1e-4
    assert all(not psm2.limit(p)[1] for p in samples[::10, 0])
    assert all(not psm1.limit(p)[1] for p in samples[::10, 1])
    spread = np.linalg.norm(samples[:, 0] - samples[:, 1], axis=1)
    assert 0.015 < spread.min() and spread.max() < 0.06
    assert 20.0 < path.duration < 60.0


def test_the_generator_is_seeded_and_checks_its_seed(patient):
    assert bimanual_task_csv(5, patient) == bimanual_task_csv(5, patient)
    assert bimanual_task_csv(5, patient) != bimanual_task_csv(6, patient)
    with pytest.raises(ConfigurationError, match="seed -1"):
        bimanual_task_csv(-1, patient)
