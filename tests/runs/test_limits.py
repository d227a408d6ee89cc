"""Sizes a study may have, refused with one clear line before anything is planned or created."""

from __future__ import annotations

import importlib

import pytest

from archer.cli import main
from archer.runs.grid import MAX_CELLS, MAX_SESSIONS, MAX_TRIALS, loads_toml, parse_config
from archer.runs.sweep import sweep

STUDY = {
    "name": "l",
    "root_seed": 1,
    "seeds": 2,
    "trials": 4,
    "learners": [{"name": "archer"}],
    "tasks": [{"preset": "paper"}],
}


def study(**changes):
    return {**STUDY, **changes}


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"trials": 10**12}, f"trials must be at most {MAX_TRIALS:,}"),
        ({"seeds": 10**12}, f"seeds must be at most {MAX_SESSIONS:,}"),
        ({"seeds": 99999999999999999999999}, "seeds must be at most"),
        (
            {
                "learners": [{"name": "archer", "grid": {"n_best": list(range(2, 2002))}}],
                "tasks": [{"preset": "paper", "grid": {"observation_std": [0.0] * 1600}}],
            },
            f"more than {MAX_CELLS:,}",
        ),
        ({"seeds": 600_000, "learners": [{"name": "archer"}, {"name": "power"}]}, "sessions"),
    ],
)
def test_sizes_beyond_the_limits_are_refused_before_planning(tmp_path, changes, message):
    with pytest.raises(ValueError, match=message):
        sweep(study(**changes), tmp_path / "s.sqlite", backend="sequential")
    assert list(tmp_path.iterdir()) == []


def test_a_missing_root_seed_says_it_is_missing():
    data = study()
    del data["root_seed"]
    with pytest.raises(ValueError, match="root_seed is missing"):
        parse_config(data)


def test_a_grid_message_lists_a_few_values_only():
    with pytest.raises(ValueError) as info:
        parse_config(study(seeds=[0.5] * 229))
    assert str(info.value).count(",") < 20


@pytest.mark.parametrize(
    "args",
    [
        ["benchmark", "--sessions", "99999999999999999999999", "--trials", "3"],
        ["benchmark", "--trials", str(10**12), "--sessions", "2"],
        ["n-sweep", "--sessions", "99999999999999999999999"],
    ],
)
def test_huge_command_line_sizes_are_one_line(tmp_path, capsys, monkeypatch, args):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as info:
        main([*args, "--out", "o", "-j", "1"])
    err = capsys.readouterr().err
    assert info.value.code == 1 and "must be at most" in err and len(err.splitlines()) == 1
    assert not list((tmp_path / "o").glob("*.sqlite"))


def test_workers_are_never_more_than_the_jobs(tmp_path, monkeypatch):
    sweep_module = importlib.import_module("archer.runs.sweep")
    seen = {}
    real = sweep_module.Parallel

    def spy(*args, **kwargs):
        seen["n_jobs"] = kwargs["n_jobs"]
        return real(*args, **{**kwargs, "n_jobs": 1})

    monkeypatch.setattr(sweep_module, "Parallel", spy)
    sweep(study(), tmp_path / "s.sqlite", n_jobs=1000, backend="loky")
    assert seen["n_jobs"] == 1  # two sessions of one cell: one job


def test_deep_or_badly_encoded_toml_names_the_file(tmp_path, capsys):
    deep = tmp_path / "deep.toml"
    deep.write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b'name = "x\xff"\n')
    for path, message in ((deep, "nested too deeply"), (bad, "not UTF-8")):
        with pytest.raises(SystemExit):
            main(["sweep", str(path)])
        err = capsys.readouterr().err
        assert str(path) in err and message in err and len(err.splitlines()) == 1
    with pytest.raises(ValueError, match="nested too deeply"):
        loads_toml("a = " + "{b = " * 3000 + "1" + "}" * 3000, "x.toml")


def test_a_run_refused_before_its_first_session_leaves_no_store(tmp_path, cli, monkeypatch):
    monkeypatch.chdir(tmp_path)
    args = ["--sessions", "2", "--trials", "3", "--task", "paper", "--learner", "archer"]
    code, _, err = cli("benchmark", *args, "--jobs", "0", "--out", "o")
    assert code == 1 and "n_jobs must be a positive integer" in err
    assert list((tmp_path / "o").iterdir()) == []  # so the corrected command is not refused
