"""``run_comparison``'s robustness grid says how far it is after each of its batches."""

import re

from telemanip.studies.compare import ENTRIES, ROBUSTNESS_CIRCLES, ROBUSTNESS_SEEDS, run_comparison
from telemanip.studies.experiment import ExperimentConfig


def test_the_robustness_grid_reports_each_batch_as_it_finishes():
    lines = []
    afsmc = [entry for entry in ENTRIES if entry.label == "afsmc_ctc"]
    run_comparison(ExperimentConfig(duration=0.05), entries=afsmc, progress=lines.append, profiles=("realistic",))
    grid = len(ROBUSTNESS_CIRCLES) * len(ROBUSTNESS_SEEDS)
    done = [int(m.group(1)) for m in map(re.compile(rf"^robustness: (\d+)/{grid} runs, \d+ s$").match, lines) if m]
    # one batch per seed (its true robot), the circles inside it: a line after each, before the results
    assert done == [len(ROBUSTNESS_CIRCLES) * (k + 1) for k in range(len(ROBUSTNESS_SEEDS))]
    last_batch = max(i for i, line in enumerate(lines) if line.startswith("robustness: "))
    first_result = min(i for i, line in enumerate(lines) if line.startswith("robustness R "))
    assert last_batch < first_result
