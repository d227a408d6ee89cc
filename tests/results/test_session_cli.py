"""``archer session ...``: the in-the-loop commands, their one-line errors and the journal."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from journal_helpers import dump, shoot

from archer import Session

SRC = Path(__file__).resolve().parents[2] / "src"


def _theta(out: str) -> list[float]:
    line = [x for x in out.splitlines() if ": theta = (" in x][-1]
    return [float(v) for v in line.split("(")[1].rstrip(")").split(",")]


def test_a_whole_session_from_the_terminal(tmp_path, cli):
    d = str(tmp_path)
    code, out, _ = cli("session", "start", "bow", "--seed", "0", "--dir", d)
    assert code == 0 and "trial 1: theta = (" in out
    assert cli("session", "next", "bow", "--dir", d)[1] == out.splitlines()[-1] + "\n"
    journal = tmp_path / "bow.archer.db"
    for _ in range(6):
        theta = Session.open(journal).next_theta()
        x, y = shoot(theta)
        code, out, _ = cli("session", "record", "bow", "--hit", repr(x), repr(y), "--dir", d)
        assert code == 0 and "recorded" in out
    code, out, _ = cli("session", "status", "bow", "--dir", d)
    assert code == 0 and "pending" in out and "best: trial" in out
    with Session.open(journal) as s:
        assert len(s.trials) == 6 and f"best: trial {s.best.trial}," in out
    code, out, _ = cli("session", "undo", "bow", "--dir", d)
    assert code == 0 and "trial 6 removed" in out and "trial 6: theta" in out
    csv_file = tmp_path / "bow.csv"
    code, out, _ = cli("session", "export", "bow", "--csv", str(csv_file), "--dir", d)
    assert code == 0 and len(csv_file.read_text().splitlines()) == 1 + 5


def test_negative_numbers_and_archer_home(tmp_path, cli, monkeypatch):
    monkeypatch.setenv("ARCHER_HOME", str(tmp_path))
    code, out, _ = cli("session", "start", "cat", "--theta0", "-1,2", "--dim", "2",
                        "--target", "0.5,-0.5", "--learner", "power", "--seed", "4")  # fmt: skip
    assert code == 0
    code, out, _ = cli("session", "record", "cat", "--hit", "-0.25", "-1e-2")
    assert code == 0 and "hit (-0.25, -0.01)" in out
    with Session.open(tmp_path / "cat.archer.db") as s:
        assert s.learner_name == "power" and s.trials[0].feedback.tolist() == [-0.25, -0.01]


BAD_RECORDS = [
    (["--hit", "0.1"], "requires 2 arguments"),
    (["--hit", "0.1", "0.2", "0.3"], "unexpected extra argument"),
    (["--hit", "nan", "0.1"], "--hit must be finite numbers, got nan"),
    (["--hit", "0.1", "inf"], "--hit must be finite numbers, got inf"),
    (["--hit", "a", "0.1"], "--hit must be numbers, got 'a'"),
    (["--hit", "0.1,0.2", "0.3"], "--hit must be two numbers"),
    ([], "give the hit either as --hit X Y or as --image PATH"),
    (["--hit", "0.1", "0.2", "--trial", "9"], "trial 9 has not been proposed yet"),
    (["--hit", "0.1", "0.2", "--trial", "2"], "trial 2 is already recorded (hit [0.05, -0.1])"),
]


@pytest.mark.parametrize(("args", "message"), BAD_RECORDS)
def test_a_bad_record_is_one_line_exit_1_and_changes_nothing(tmp_path, cli, args, message):
    d = str(tmp_path)
    cli("session", "start", "bow", "--seed", "0", "--dir", d)
    for hit in ((0.1, 0.2), (0.05, -0.1)):
        cli("session", "record", "bow", "--hit", *map(str, hit), "--dir", d)
    before = dump(tmp_path / "bow.archer.db")
    code, out, err = cli("session", "record", "bow", "--dir", d, *args)
    assert code == 1 and out == ""
    assert err.count("\n") == 1 and err.startswith("archer: error: ") and message in err
    assert dump(tmp_path / "bow.archer.db") == before


BAD_STARTS = [
    (["--theta0", "4,0.3"], "--theta0 must have 3 numbers (--dim), got 2"),
    (["--theta0", "4,x,2"], "--theta0 must be numbers, got 'x'"),
    (["--theta0", "4,nan,2"], "--theta0 must be finite numbers"),
    (["--dim", "2"], "--theta0 is required when --dim is 2"),
    (["--target", "1"], "--target must be two numbers"),
    (["--learner", "sgd"], "unknown learner 'sgd'"),
    (["--seed", "-3"], "seed must be non-negative"),
    (["--option", "n_bets=4"], "has no field 'n_bets'; valid fields: "),
    (["--learner", "archer", "--option", "n_best=1"], "n_best must be at least 2, got 1"),
    (["--option", "n_best"], "--option must be KEY=VALUE, got 'n_best'"),
]


@pytest.mark.parametrize(("args", "message"), BAD_STARTS)
def test_a_bad_start_is_one_line_and_creates_nothing(tmp_path, cli, args, message):
    code, out, err = cli("session", "start", "bow", *args, "--dir", str(tmp_path))
    assert code == 1 and out == "" and err.count("\n") == 1 and message in err
    assert list(tmp_path.iterdir()) == []


def test_learner_options_are_stored(tmp_path, cli):
    args = [
        "--learner=archer",
        "--option=n_best=4",
        "--option=warmup_std=0.25",
        "--option=tie_break=false",
    ]
    code, _, err = cli("session", "start", "bow", *args, "--dir", str(tmp_path))
    assert code == 0, err
    with Session.open(tmp_path / "bow.archer.db") as s:
        config = s.learner().config
        assert (config.n_best, config.warmup_std, config.tie_break) == (4, 0.25, False)


def test_unknown_session_and_existing_session_are_one_line_errors(tmp_path, cli):
    d = str(tmp_path)
    commands = [["record", "nope", "--hit", "0", "0"], ["status", "nope"], ["undo", "nope"]]
    commands += [["next", "nope"], ["export", "nope", "--csv", str(tmp_path / "x.csv")]]
    for cmd in commands:
        code, _, err = cli("session", *cmd, "--dir", d)
        assert code == 1 and err.count("\n") == 1 and "no session journal at" in err
    assert list(tmp_path.iterdir()) == []
    cli("session", "start", "bow", "--dir", d)
    before = dump(tmp_path / "bow.archer.db")
    code, _, err = cli("session", "start", "bow", "--seed", "1", "--dir", d)
    assert code == 1 and "already exists" in err
    code, _, err = cli("session", "undo", "bow", "--dir", d)
    assert code == 1 and "nothing to undo" in err
    assert dump(tmp_path / "bow.archer.db") == before


def test_the_installed_command_runs_in_a_real_process(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(SRC), "ARCHER_HOME": str(tmp_path)}

    def archer(*args: str) -> subprocess.CompletedProcess[str]:
        cmd = [sys.executable, "-m", "archer", "session", *args]
        return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=60)

    first = archer("start", "bow", "--seed", "5")
    again = archer("next", "bow")
    assert first.returncode == 0 and again.stdout.splitlines()[-1] == first.stdout.splitlines()[-1]
    assert np.allclose(_theta(first.stdout), Session.open(tmp_path / "bow.archer.db").next_theta(),
                       rtol=1e-5)  # fmt: skip
    bad = archer("record", "bow", "--hit", "1")
    assert bad.returncode == 1 and bad.stderr.count("\n") == 1
