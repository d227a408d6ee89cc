"""``archer sweep``, ``archer report`` and ``archer export`` end to end."""

import csv
import shutil
import sqlite3
from pathlib import Path

import pytest

from archer.cli import main

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "sweep.toml"


def small_example(tmp_path):
    path = tmp_path / "example.toml"
    path.write_text(EXAMPLE.read_text().replace("seeds = 50 ", "seeds = 3 "))
    return path


def run(*args):
    with pytest.raises(SystemExit) as exit_info:
        main(list(args))
    return exit_info.value.code


def test_sweep_report_and_export_from_the_sample_config(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    config = small_example(tmp_path)
    assert run("sweep", str(config), "--backend", "sequential", "--csv", "t.csv") == 0
    out = capsys.readouterr().out
    assert "ran 27 sessions" in out and "wrote 1620 trials to t.csv" in out
    store = tmp_path / "archer-results" / "example.sqlite"
    assert run("sweep", str(config), "-j", "1") == 0
    assert "nothing to do" in capsys.readouterr().out
    assert run("report", str(store), "--figure", "curves.png") == 0
    table = capsys.readouterr().out
    assert "archer[n_best=5]" in table and "drag-wind[observation_std=0.01]" in table
    assert "100.0%" in table
    assert (tmp_path / "curves.png").stat().st_size > 10_000
    assert run("export", str(store), "again.csv") == 0
    rows = list(csv.DictReader(open(tmp_path / "again.csv", newline="")))
    assert len(rows) == 1620 and rows[0]["learner"] == "archer[n_best=3]"
    assert set(rows[0]) >= {"theta_1", "theta_3", "feedback_2", "true_distance", "seed_index"}
    assert (tmp_path / "t.csv").read_text() == (tmp_path / "again.csv").read_text()


def test_the_report_comes_from_the_store_alone(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    config = small_example(tmp_path)
    assert run("sweep", str(config), "--backend", "sequential", "-q") == 0
    moved = tmp_path / "elsewhere" / "copy.sqlite"
    moved.parent.mkdir()
    shutil.copy(tmp_path / "archer-results" / "example.sqlite", moved)
    config.unlink()
    capsys.readouterr()
    assert run("report", str(moved)) == 0
    assert "example" in capsys.readouterr().out
    assert moved.with_suffix(".png").exists()


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('root_seed = 1\nseeds = 2\ncolour = "red"\n', "unknown key 'colour'"),
        ('root_seed = 1\nseeds = 2\n[[learners]]\nname = "nope"\n', "unknown learner 'nope'"),
        ("root_seed = 1\nseeds = 2\n", "grid is empty"),
    ],
)
def test_bad_configs_exit_1_with_one_line(tmp_path, capsys, monkeypatch, text, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "bad.toml").write_text(text)
    assert run("sweep", "bad.toml") == 1
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "archer-results").exists()


def test_a_store_of_another_config_exits_1_and_keeps_its_contents(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    config = small_example(tmp_path)
    assert run("sweep", str(config), "--backend", "sequential", "-q") == 0
    store = tmp_path / "archer-results" / "example.sqlite"
    before = sqlite3.connect(store).execute("SELECT count(*) FROM trials").fetchone()
    config.write_text(config.read_text().replace("trials = 60", "trials = 30"))
    assert run("sweep", str(config), "--backend", "sequential") == 1
    assert "holds another config" in capsys.readouterr().err
    assert sqlite3.connect(store).execute("SELECT count(*) FROM trials").fetchone() == before
    assert run("report", str(tmp_path / "missing.sqlite")) == 1
    assert "no results store" in capsys.readouterr().err


def test_the_sample_config_is_the_one_the_docs_show():
    from archer.runs.grid import load_config

    assert len(load_config(EXAMPLE).sessions) == 450
    body = "\n".join(line for line in EXAMPLE.read_text().splitlines() if not line.startswith("#"))
    docs = (EXAMPLE.parents[1] / "docs" / "sweeps.md").read_text()
    assert body.strip() in docs
