"""The batch benchmark runs and reports every figure under the keys ``telemanip bench --json`` will carry."""

from telemanip.studies.batch_bench import format_batch_bench, main, run_batch_bench


def test_the_bench_reports_single_and_batched_figures():
    result = run_batch_bench(laws=("pd_ctc",), sizes=(1, 3), single_steps=20, repeats=1, trial_steps=30)
    single = result["single"]["pd_ctc"]
    assert single["us_per_step"] > 0.0 and single["cpu_median_us"] > 0.0
    for size in (1, 3):
        figures = result["batched"]["pd_ctc"][size]
        assert figures["us_per_trial_step"] > 0.0 and 0.0 < figures["pinocchio_cpu_us"]
    table = format_batch_bench(result)
    assert "N=3" in table and "[us/t-s]" in table and "pd_ctc" in table


def test_bad_sizes_exit_2(capsys):
    assert main(["--sizes", "1,x"]) == 2
    assert "--sizes '1,x'" in capsys.readouterr().err
