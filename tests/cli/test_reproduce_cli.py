"""End-to-end tests of the command line."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from archer.cli import main
from archer.results.export import read_trials_csv

SRC = str(Path(__file__).resolve().parents[2] / "src")


def run_cli(*args, cwd=None):
    env = {**os.environ, "PYTHONPATH": SRC}
    env.pop("ARCHER_DEBUG", None)
    return subprocess.run(
        [sys.executable, "-m", "archer", *args], capture_output=True, text=True, env=env, cwd=cwd
    )


def test_reproduce_end_to_end_in_a_temp_folder(tmp_path):
    out = tmp_path / "results"
    proc = run_cli("reproduce", "--sessions", "3", "--trials", "10", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    for name in ("fig2.png", "fig3.png", "trials.csv", "summary.json", "paper.sqlite"):
        assert (out / name).stat().st_size > 0
    assert "speed-up" in proc.stdout and "archer" in proc.stdout
    rows = read_trials_csv(out / "trials.csv")
    assert {r["learner"] for r in rows} == {"power", "archer"}
    archer_rows = [r for r in rows if r["learner"] == "archer"]
    distances = np.array([r["distance"] for r in archer_rows]).reshape(3, 10)
    summary = json.loads((out / "summary.json").read_text())
    archer = summary["learners"]["archer"]
    hits = distances < 0.05
    expected = [int(np.argmax(h)) + 1 if h.any() else None for h in hits]
    assert archer["first_hits"] == expected
    assert len(archer["mean_curve"]) == 10
    np.testing.assert_allclose(archer["mean_curve"], distances.mean(axis=0))


def test_both_learners_of_the_reproduction_meet_the_same_seeds(tmp_path):
    from archer.results.store import open_results

    out = tmp_path / "r"
    with pytest.raises(SystemExit):
        main(["reproduce", "--sessions", "3", "--trials", "5", "--out", str(out)])
    with open_results(out / "paper.sqlite") as db:
        seeds = {}
        for s in db.sessions():
            seeds.setdefault(s["seed_index"], set()).add(json.dumps(s["seed"]))
    assert len(seeds) == 3 and all(len(v) == 1 for v in seeds.values())


def test_reproduce_is_reproducible(tmp_path):
    for name in ("a", "b"):
        main_args = ["reproduce", "--sessions", "2", "--trials", "6", "--out", str(tmp_path / name)]
        with pytest.raises(SystemExit) as exit_info:
            main(main_args)
        assert exit_info.value.code in (0, None)
    assert (tmp_path / "a/trials.csv").read_text() == (tmp_path / "b/trials.csv").read_text()


def test_unknown_option_fails_cleanly():
    proc = run_cli("reproduce", "--sesions", "3")
    assert proc.returncode != 0
    assert "No such option" in proc.stderr and "Traceback" not in proc.stderr


def test_unwritable_output_folder_is_one_line(tmp_path):
    blocker = tmp_path / "file.txt"
    blocker.write_text("not a folder")
    proc = run_cli("reproduce", "--sessions", "1", "--trials", "3", "--out", str(blocker / "sub"))
    assert proc.returncode == 1
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "cannot write to output folder" in lines[0]


@pytest.mark.parametrize(
    ("args", "word"), [(["--trials", "0"], "trials"), (["--sessions", "-1"], "sessions")]
)
def test_impossible_values_are_one_line(tmp_path, args, word):
    proc = run_cli("reproduce", "--out", str(tmp_path), *args)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert word in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_python_dash_m_works_like_the_command():
    proc = run_cli("--version")
    assert proc.returncode == 0 and proc.stdout.startswith("archer ")
