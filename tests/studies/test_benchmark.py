"""archer benchmark: scenarios, seeds, truth scoring, the store, the tables, the CLI end to end."""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from archer.benchmark import runner
from archer.benchmark.learners import LEARNERS
from archer.benchmark.nsweep import NSweepConfig, run_nsweep, summarise_nsweep
from archer.benchmark.runner import BenchmarkConfig, run_benchmark, run_one, session_seed
from archer.benchmark.scenarios import SCENARIOS, get_scenario
from archer.benchmark.store import BenchmarkStore, SessionRecord
from archer.cli import main
from archer.reporting.benchmark import markdown_table, summarise, summarise_records
from archer.reporting.nsweep import write_nsweep
from archer.tasks import noiseless_outcome

SRC = Path(__file__).resolve().parents[2] / "src"


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_every_scenario_builds_a_task_whose_start_misses(name):
    spec = get_scenario(name)
    task = spec.build(np.random.default_rng(0))
    miss = float(noiseless_outcome(task, spec.start).distance)
    assert 0.05 < miss < 2.0
    if name == "far_start":
        assert miss > 1.0


def test_noisy_scenarios_see_noise_but_are_judged_on_the_truth():
    spec = get_scenario("obs_3cm_ctrl")
    task = spec.build(np.random.default_rng(1))
    seen = [task.evaluate(spec.start).feedback for _ in range(3)]
    truth = noiseless_outcome(task, spec.start).feedback
    assert not np.allclose(seen[0], seen[1])
    np.testing.assert_array_equal(truth, noiseless_outcome(task, spec.start).feedback)


def test_unknown_names_are_refused_with_the_choices():
    with pytest.raises(ValueError, match=r"unknown scenario 'moon'.*paper"):
        get_scenario("moon")
    with pytest.raises(ValueError, match=r"unknown learner 'oracle'.*robust_archer"):
        BenchmarkConfig(learners=("oracle",))


def test_every_learner_meets_the_same_seeds_and_noise():
    a = session_seed(0, "obs_1cm", 5).spawn(2)[1]
    b = session_seed(0, "obs_1cm", 5).spawn(2)[1]
    assert a.generate_state(2).tolist() == b.generate_state(2).tolist()
    one = run_one("obs_1cm", "archer", 5, 6, 0)
    two = run_one("obs_1cm", "archer", 5, 6, 0)
    np.testing.assert_array_equal(one.truth, two.truth)
    np.testing.assert_array_equal(one.observed, two.observed)
    assert not np.array_equal(one.truth, one.observed)  # told the noisy distance, scored on truth


def test_summary_counts_first_hits_on_the_truth():
    def record(truth):
        truth = np.array(truth, dtype=float)
        return SessionRecord("paper", "x", 0, truth, truth, 5.0, False, {"a": 1}, 0.1)

    far = [1.0] * 60
    hit3 = [1.0, 1.0, 0.01] + [0.0] * 57
    row = summarise_records([record(hit3), record(hit3), record(far)], 0.05)
    assert row["solved"] == pytest.approx(2 / 3)
    assert row["median_first_hit"] == 3 and row["p90_first_hit"] is None
    assert row["mean_first_hit"] == pytest.approx((3 + 3 + 61) / 3)
    assert row["mean_d@5"] == pytest.approx(1 / 3)
    assert row["safeguards"] == {"a": 3} and row["sessions_with_safeguards"] == 3


def test_benchmark_resumes_and_refuses_another_configuration(tmp_path):
    config = BenchmarkConfig(sessions=2, trials=5, scenarios=("paper",), learners=("archer",))
    seen = []
    run_benchmark(config, tmp_path, n_jobs=1, progress=lambda d, t: seen.append((d, t))).close()
    assert seen[-1] == (2, 2)
    seen.clear()
    store = run_benchmark(config, tmp_path, n_jobs=1, progress=lambda d, t: seen.append((d, t)))
    assert seen == [(0, 0)]  # nothing left to run
    assert len(store.records("paper", "archer")) == 2
    store.close()
    other = BenchmarkConfig(sessions=3, trials=5, scenarios=("paper",), learners=("archer",))
    with pytest.raises(ValueError, match="another configuration"):
        run_benchmark(other, tmp_path, n_jobs=1)


def test_a_learner_without_its_package_is_skipped_and_says_how_to_install(tmp_path, monkeypatch):
    monkeypatch.setattr(runner, "available", lambda name: name != "dfols")
    config = BenchmarkConfig(
        sessions=1, trials=4, scenarios=("paper",), learners=("archer", "dfols")
    )
    store = run_benchmark(config, tmp_path, n_jobs=1)
    summary = summarise(store)
    store.close()
    assert summary["skipped"] == {"dfols": "dfols"}
    assert [r["learner"] for r in summary["rows"]] == ["archer"]
    assert 'dfols (pip install "archer[dfols]")' in markdown_table(summary)


def test_store_keeps_sessions_across_connections(tmp_path):
    store = BenchmarkStore(tmp_path / "b.sqlite")
    store.bind_config({"x": 1})
    store.add([SessionRecord("s", "l", 3, np.ones(4), np.ones(4), 2.0, False, {}, 0.5)])
    store.close()
    again = BenchmarkStore(tmp_path / "b.sqlite")
    (record,) = again.records("s", "l")
    assert record.session == 3 and record.truth.tolist() == [1.0] * 4
    assert again.done("s", "l") == {3}
    again.close()


def test_cli_benchmark_end_to_end(tmp_path):
    out = tmp_path / "bench"
    args = ["benchmark", "--sessions", "3", "--trials", "8", "--jobs", "1", "--out", str(out)]
    args += ["--scenario", "paper", "--scenario", "obs_1cm"]
    args += ["--learner", "archer", "--learner", "robust_archer", "--learner", "dfols"]
    with pytest.raises(SystemExit) as exc:
        main(args)
    assert exc.value.code in (0, None)
    for name in ("benchmark.csv", "benchmark.json", "benchmark.md"):
        assert (out / name).stat().st_size > 0
    assert (out / "curves_paper.png").stat().st_size > 0
    rows = list(csv.DictReader(open(out / "benchmark.csv", encoding="utf-8")))
    assert len(rows) == 6 and {r["learner"] for r in rows} == {"archer", "robust_archer", "dfols"}
    assert "GPL-3.0" in (out / "benchmark.md").read_text()
    summary = json.loads((out / "benchmark.json").read_text())
    assert summary["config"]["sessions"] == 3 and summary["machine"]


def test_cli_benchmark_bad_scenario_is_one_line_and_exit_code_1(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(SRC))
    proc = subprocess.run(
        [sys.executable, "-m", "archer", "benchmark", "--scenario", "moon", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert proc.returncode == 1
    assert proc.stderr.strip().startswith("archer: error: unknown scenario 'moon'")
    assert "Traceback" not in proc.stderr


def test_nsweep_compares_every_n_on_the_same_cells(tmp_path):
    store = run_nsweep(NSweepConfig(sessions=2, trials=6), tmp_path, n_jobs=1)
    summary = summarise_nsweep(store)
    store.close()
    assert len(summary["cells"]) == 8
    assert all(set(c["by_n"]) == {"3", "4", "5", "8"} for c in summary["cells"])
    assert all(c["winner"] in (3, 4, 5, 8) for c in summary["cells"])
    paths = write_nsweep(summary, tmp_path)
    assert all(p.stat().st_size > 0 for p in paths)


def test_the_learner_table_is_the_documented_one():
    assert list(LEARNERS) == [
        "archer",
        "robust_archer",
        "power",
        "cma_es",
        "dfols",
        "pibb",
        "random_search",
    ]
