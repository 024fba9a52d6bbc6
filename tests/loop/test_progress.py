"""Progress lines: the share done and the simulated time, no more often than asked."""

import re

from telemanip.loop.progress import SimulatedTimeProgress

LINE = re.compile(r"^replay: t = +(\d+\.\d\d) / (\d+\.\d\d) s simulated \( *(\d+) %\)$")


def test_a_line_names_the_simulated_time_its_end_and_the_share_done():
    lines = []
    report = SimulatedTimeProgress(lines.append, end_s=40.0, start_s=10.0, label="replay: ", every_s=0.0)
    report(17.5)
    (line,) = lines
    t, end, share = LINE.match(line).groups()
    assert (float(t), float(end), int(share)) == (17.5, 40.0, 25)  # (17.5 - 10) / (40 - 10)


def test_no_line_before_the_interval_has_passed_and_none_without_a_sink():
    lines = []
    report = SimulatedTimeProgress(lines.append, end_s=1.0, every_s=3600.0)
    for k in range(1000):
        report(k * 1e-3)
    assert lines == []  # a run shorter than the interval prints nothing
    SimulatedTimeProgress(None, end_s=1.0, every_s=0.0)(0.5)  # and --quiet's None is accepted
