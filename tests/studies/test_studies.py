"""The shipped studies (paper, benchmark, N-study), run by the one engine, and their reports."""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from archer.cli import main
from archer.learners.registry import learner_entry
from archer.reporting.metrics import Cell, cell_row, load_cells
from archer.reporting.tables import markdown_table
from archer.results.store import ResultsStore, open_results
from archer.runs.grid import parse_config
from archer.runs.sweep import sweep
from archer.studies import STUDIES, load_study, select

SRC = Path(__file__).resolve().parents[2] / "src"


def small(name, seeds=2, trials=6, **pick):
    config = select(load_study(name), **pick)
    config.update(seeds=seeds, trials=trials)
    return config


@pytest.mark.parametrize("name", STUDIES)
def test_every_shipped_study_is_a_valid_config(name):
    cfg = parse_config(load_study(name))
    assert cfg.name == name and cfg.sessions


def test_the_benchmark_runs_every_learner_on_every_scenario():
    study = load_study("benchmark")
    assert [e["name"] for e in study["learners"]] == [
        "archer",
        "robust_archer",
        "power",
        "cma_es",
        "dfols",
        "pibb",
        "random_search",
    ]
    assert len(study["tasks"]) == 8 and study["seeds"] == 1000


def test_select_keeps_named_entries_and_refuses_unknown_ones():
    config = select(load_study("benchmark"), learners=["dfols"], tasks=["paper", "bow_2pct"])
    assert [e["name"] for e in config["learners"]] == ["dfols"]
    assert [t["preset"] for t in config["tasks"]] == ["paper", "bow_2pct"]
    with pytest.raises(ValueError, match=r"no task 'moon'; choose from paper, "):
        select(load_study("benchmark"), tasks=["moon"])


def test_select_takes_a_learner_by_its_label_too():
    general = load_study("general")
    both = select(general, learners=["dfols"])
    assert [e.get("label", e["name"]) for e in both["learners"]] == ["dfols", "dfols_own_rhobeg"]
    own = select(general, learners=["dfols_own_rhobeg", "robust_archer"])
    assert [e.get("label", e["name"]) for e in own["learners"]] == [
        "robust_archer",
        "dfols_own_rhobeg",
    ]
    with pytest.raises(ValueError, match=r"choose from robust_archer, dfols, dfols_own_rhobeg, "):
        select(general, learners=["dfols_own"])


def test_noisy_cells_are_told_the_noise_but_judged_on_the_truth(tmp_path):
    store = tmp_path / "b.sqlite"
    sweep(small("benchmark", learners=["archer", "power"], tasks=["obs_1cm"]), store, n_jobs=1)
    with open_results(store) as db:
        rows = list(db.trials())
        seeds = {(s["learner"], s["seed_index"]): s["seed"]["task"] for s in db.sessions()}
    assert all(r.distance != r.true_distance for r in rows)
    assert seeds[("archer", 1)] == seeds[("power", 1)] != seeds[("archer", 0)]


def test_cell_rows_count_first_hits_on_the_truth():
    def session(i, first_hit, counters):
        return {
            "session": i,
            "first_hit": first_hit,
            "success_radius": 0.05,
            "wall_s": 0.1,
            "counters": counters,
            "max_theta_norm": 5.0,
        }

    far = [1.0] * 60
    hit3 = [1.0, 1.0, 0.01] + [0.0] * 57
    truth = np.array([hit3, hit3, far])
    cell = Cell(
        "x",
        "paper",
        (session(0, 3, {"a": 1}), session(1, 3, {"a": 2}), session(2, None, {})),
        truth,
        truth,
        60,
    )
    row = cell_row(cell)
    assert row["solved"] == pytest.approx(2 / 3)
    assert row["median_first_hit"] == 3 and row["p90_first_hit"] is None
    assert row["mean_first_hit"] == pytest.approx((3 + 3 + 61) / 3)
    assert row["mean_d@5"] == pytest.approx(1 / 3)
    assert row["safeguards"] == {"a": 3} and row["sessions_with_safeguards"] == 2
    assert "| x | 66.7% | 3 | never | 22.33 |" in markdown_table([row], {"paper": "the task"})


def test_a_learner_without_its_package_is_skipped_and_named(tmp_path, monkeypatch):
    entry = learner_entry("dfols")
    monkeypatch.setattr(type(entry), "available", property(lambda self: self.name != "dfols"))
    store = tmp_path / "b.sqlite"
    outcome = sweep(small("benchmark", learners=["archer", "dfols"], tasks=["paper"]), store)
    assert outcome.unavailable == {"dfols": "dfols"} and outcome.ran == 2
    with open_results(store) as db:
        assert db.notes()["unavailable"] == {"dfols": "dfols"}
        assert {c.learner for c in load_cells(db)} == {"archer"}


def test_cli_benchmark_end_to_end(tmp_path):
    out = tmp_path / "bench"
    args = ["benchmark", "--sessions", "3", "--trials", "8", "--jobs", "1", "--out", str(out)]
    args += ["--task", "paper", "--task", "obs_1cm"]
    args += ["--learner", "archer", "--learner", "robust_archer", "--learner", "dfols"]
    with pytest.raises(SystemExit) as exc:
        main(args)
    assert exc.value.code in (0, None)
    for name in ("benchmark.csv", "benchmark.json", "benchmark.md", "benchmark.sqlite"):
        assert (out / name).stat().st_size > 0
    assert (out / "curves_paper.png").stat().st_size > 0
    rows = list(csv.DictReader(open(out / "benchmark.csv", encoding="utf-8")))
    assert len(rows) == 6 and {r["learner"] for r in rows} == {"archer", "robust_archer", "dfols"}
    summary = json.loads((out / "benchmark.json").read_text())
    assert summary["config"]["seeds"] == 3 and summary["machine"]
    assert len(summary["rows"]) == 6


def test_cli_benchmark_bad_task_is_one_line_and_exit_code_1(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(SRC))
    proc = subprocess.run(
        [sys.executable, "-m", "archer", "benchmark", "--task", "moon", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert proc.returncode == 1
    assert proc.stderr.strip().startswith("archer: error: study 'benchmark' has no task 'moon'")
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "benchmark.sqlite").exists()


def test_nsweep_compares_every_n_on_the_same_cells(tmp_path, capsys):
    args = ["n-sweep", "--sessions", "2", "--trials", "6", "--jobs", "1", "--out", str(tmp_path)]
    with pytest.raises(SystemExit):
        main(args)
    summary = json.loads((tmp_path / "nsweep.json").read_text())
    assert len(summary["cells"]) == 8
    assert all(set(c["by_n"]) == {"3", "4", "5", "8"} for c in summary["cells"])
    assert all(c["winner"] in (3, 4, 5, 8) for c in summary["cells"])
    assert (tmp_path / "nsweep.png").stat().st_size > 0
    with open_results(tmp_path / "nsweep.sqlite") as db:
        streams: dict = {}
        for s in db.sessions():
            streams.setdefault((s["task"], s["seed_index"]), set()).add(str(s["seed"]))
    assert all(len(v) == 1 for v in streams.values())  # every N of a cell: the same seeds


@pytest.mark.parametrize(
    "command",
    [
        ["reproduce", "--sessions", "2", "--trials", "5"],
        ["benchmark", "--sessions", "2", "--trials", "5", "--task", "paper", "--learner", "power"],
        ["n-sweep", "--sessions", "1", "--trials", "4"],
    ],
)
def test_report_and_export_read_the_output_of_every_command(tmp_path, capsys, command):
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exc:
        main([*command, "--jobs", "1", "--out", str(out)])
    assert exc.value.code in (0, None)
    (store,) = out.glob("*.sqlite")
    capsys.readouterr()
    with pytest.raises(SystemExit) as exc:
        main(["report", str(store), "--figure", str(tmp_path / "r.png")])
    assert exc.value.code in (0, None)
    assert "learner" in capsys.readouterr().out and (tmp_path / "r.png").exists()
    with pytest.raises(SystemExit) as exc:
        main(["export", str(store), str(tmp_path / "t.csv")])
    assert exc.value.code in (0, None)
    with ResultsStore(store, readonly=True) as db:
        expected = sum(s["trials"] for s in db.sessions())
    assert len((tmp_path / "t.csv").read_text().splitlines()) == expected + 1
    assert sorted(p.name for p in out.iterdir() if p.name.startswith("paper.sqlite-")) == []
