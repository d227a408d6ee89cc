"""Nothing a user types destroys data: outputs that are an input, or an archer file, are refused."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from archer import Session

STUDY = """name = "g"
root_seed = 1
seeds = 2
trials = 4
[[learners]]
name = "archer"
[[tasks]]
preset = "paper"
"""


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file of ``folder`` (names and bytes; links as their target)."""
    return {p.name: p.read_bytes() if p.is_file() else b"<dir>" for p in sorted(folder.iterdir())}


@pytest.fixture(scope="module")
def template(tmp_path_factory):
    """A results store g.sqlite, a session journal u.archer.db and the study config ex.toml."""
    from archer.runs.grid import loads_toml
    from archer.runs.sweep import sweep

    folder = tmp_path_factory.mktemp("template")
    (folder / "ex.toml").write_text(STUDY)
    sweep(loads_toml(STUDY, "ex.toml"), folder / "g.sqlite", backend="sequential")
    with Session.create(folder / "u.archer.db", seed=1) as s:
        s.record([0.1, 0.2])
    return folder


@pytest.fixture
def world(template, tmp_path, monkeypatch):
    """A fresh copy of the template, with a symbolic link and a hard link to its files."""
    shutil.copytree(template, tmp_path, dirs_exist_ok=True)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "gs.archer.db").write_bytes((tmp_path / "g.sqlite").read_bytes())
    os.symlink("g.sqlite", tmp_path / "glink.csv")
    os.link(tmp_path / "u.archer.db", tmp_path / "uhard.csv")
    return tmp_path


@pytest.mark.parametrize(
    "args, message",
    [
        (["export", "g.sqlite", "g.sqlite"], "it is the input"),
        (["export", "g.sqlite", "glink.csv"], "it is the input"),
        (["export", "g.sqlite", "./sub/../g.sqlite"], "it is the input"),
        (["export", "g.sqlite", "u.archer.db"], "is an SQLite database"),
        (["session", "export", "u", "--csv", "u.archer.db"], "it is the input"),
        (["session", "export", "u", "--csv", "uhard.csv"], "it is the input"),
        (["session", "export", "u", "--csv", "g.sqlite"], "is an SQLite database"),
        (["sweep", "ex.toml", "--store", "g3.sqlite", "--csv", "g3.sqlite"], "it is the input"),
        (["sweep", "ex.toml", "--store", "g.sqlite", "--csv", "glink.csv"], "it is the input"),
        (["sweep", "ex.toml", "--store", "g4.sqlite", "--csv", "ex.toml"], "it is the input"),
        (["sweep", "ex.toml", "--store", "u.archer.db"], "session journal, not a results store"),
        (["sweep", "ex.toml", "--store", "uhard.csv"], "session journal, not a results store"),
        (["sweep", "ex.toml", "--store", "ex.toml"], "not an archer results store"),
        (["report", "g.sqlite", "--figure", "glink.csv"], "it is the input"),
        (["report", "u.archer.db"], "session journal, not a results store"),
        (["session", "status", "gs"], "not an archer session journal"),
        (["session", "record", "gs", "--hit", "0", "0"], "not an archer session journal"),
    ],
)
def test_a_refused_output_changes_no_file(world, cli, args, message):
    (world / "sub").mkdir()
    before = snapshot(world)
    code, _, err = cli(*args)
    assert code == 1
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert snapshot(world) == before


def test_reading_any_store_creates_no_file(world, cli):
    before = snapshot(world)
    code, _, err = cli("export", "g.sqlite", "t.csv")
    assert code == 0, err
    after = snapshot(world)
    assert set(after) - set(before) == {"t.csv"}
    assert all(after[k] == v for k, v in before.items())


def test_export_to_a_missing_folder_names_the_target(world, cli):
    before = snapshot(world)
    code, _, err = cli("export", "g.sqlite", "nowhere/t.csv")
    assert code == 1 and "nowhere/t.csv" in err and ".tmp" not in err, err
    code, _, err = cli("session", "export", "u", "--csv", "nowhere/u.csv")
    assert code == 1 and "nowhere/u.csv" in err and ".tmp" not in err, err
    assert snapshot(world) == before
