"""The journal of format 3: every offered learner, linear size, one clear line for bad input."""

from __future__ import annotations

import json
import sqlite3
import warnings

import numpy as np
import pytest
from journal_helpers import dump, shoot

from archer import Session
from archer.learners.registry import learner_entry, learner_names, make_learner
from archer.results.journal import BLOCK, JournalError, upgrade_journal

OFFERED = [n for n in learner_names() if learner_entry(n).available]


def _alone(name: str, trials: int, seed: int) -> list[np.ndarray]:
    """The θ a learner proposes in one process with nothing stored."""
    learner = make_learner(name, [4.0, 0.3, 2.2], seed=seed)
    out = []
    for _ in range(trials):
        theta = learner.ask()
        out.append(theta)
        learner.tell(theta, shoot(theta))
    out.append(learner.ask())
    getattr(learner, "close", lambda: None)()
    return out


@pytest.mark.parametrize("name", OFFERED)
def test_every_offered_learner_resumes_bit_identically(tmp_path, name):
    path = tmp_path / "s.archer.db"
    Session.create(path, learner=name, seed=5).close()
    shown = []
    for _ in range(9):  # a new process would do the same: every step reopens the journal
        with Session.open(path) as s:
            theta = s.next_theta()
            shown.append(theta)
            s.record(shoot(theta))
    with Session.open(path) as s:
        shown.append(s.next_theta())
        assert s.learner().n_told == 9 and s.best is not None
    assert [t.tobytes() for t in shown] == [t.tobytes() for t in _alone(name, 9, 5)]
    with Session.open(path) as s:  # undo rebuilds the state before trial 9 by replay
        s.undo()
        assert s.record(shoot(s.next_theta())).tobytes() == shown[-1].tobytes()


@pytest.mark.parametrize("name", ["cma_es", "dfols"])
def test_the_session_commands_work_with_the_peers(tmp_path, cli, name):
    if name not in OFFERED:
        pytest.skip(f"{name} is not installed")
    folder = ["--dir", str(tmp_path)]
    assert cli("session", "start", "q", "--learner", name, "--seed", "1", *folder)[0] == 0
    for hit in (("0.1", "0.2"), ("0.3", "-0.1")):
        code, out, err = cli("session", "record", "q", "--hit", *hit, *folder)
        assert code == 0, err
    code, out, err = cli("session", "status", "q", *folder)
    assert code == 0 and "best: trial 1" in out, err


def test_each_trial_is_stored_once_and_one_state_in_all(tmp_path):
    """Linear size: the blocks hold each trial's θ and feedback once; the one state does not
    grow; a full block is never rewritten."""
    path = tmp_path / "s.archer.db"
    sizes = {}
    with Session.create(path, "archer", seed=2) as s:
        for n in range(1, 301):
            s.record(shoot(s.next_theta()))
            if n in (10, 300):
                with sqlite3.connect(path) as conn:
                    (state,) = conn.execute("SELECT state FROM pending").fetchall()
                    blocks = conn.execute(
                        "SELECT first, count, length(thetas), length(feedback) FROM blocks "
                        "ORDER BY block"
                    ).fetchall()
                conn.close()
                sizes[n] = len(state[0])
                assert "thetas" not in json.loads(state[0])
                assert sum(b[1] for b in blocks) == n
                assert all(b[2:] == (24 * b[1], 16 * b[1]) for b in blocks)
                assert [b[0] for b in blocks] == [1 + BLOCK * k for k in range(len(blocks))]
    assert blocks[0][1] == BLOCK and blocks[1][1] == 300 - BLOCK
    assert abs(sizes[300] - sizes[10]) < 40  # counters may gain a key or a digit


def test_a_journal_of_format_1_is_refused_with_one_line_then_upgraded(tmp_path, cli):
    path = tmp_path / "old.archer.db"
    _format_1(path, trials=5)
    before = path.read_bytes()
    code, _, err = cli("session", "status", str(path))
    assert code == 1 and len(err.strip().splitlines()) == 1
    assert "format 1" in err and "archer session upgrade" in err
    assert path.read_bytes() == before
    code, out, err = cli("session", "upgrade", str(path))
    assert code == 0 and "5 trials" in out, err
    assert (tmp_path / "old.archer.db.format1").read_bytes() == before
    straight = tmp_path / "new.archer.db"
    with Session.create(straight, "archer", seed=3) as s:
        for _ in range(5):
            s.record(shoot(s.next_theta()))
    assert dump(path) == dump(straight)
    with pytest.raises(JournalError, match="not a session journal of format 1 or 2"):
        upgrade_journal(path)  # it is up to date
    again = tmp_path / "again.archer.db"
    _format_1(again, trials=2)
    (tmp_path / "again.archer.db.format1").write_bytes(b"")
    with pytest.raises(FileExistsError, match="already exists"):
        upgrade_journal(again)


def test_a_journal_of_format_2_is_refused_then_upgraded_to_the_same_session(tmp_path, cli):
    path = tmp_path / "two.archer.db"
    _format_2(path, trials=7)
    before = path.read_bytes()
    code, _, err = cli("session", "record", str(path), "--hit", "0", "0")
    assert code == 1 and "format 2" in err and "archer session upgrade" in err
    assert path.read_bytes() == before
    assert cli("session", "upgrade", str(path))[0] == 0
    assert (tmp_path / "two.archer.db.format2").read_bytes() == before
    straight = tmp_path / "new.archer.db"
    with Session.create(straight, "archer", seed=3) as s:
        for _ in range(7):
            s.record(shoot(s.next_theta()))
    assert dump(path) == dump(straight)
    with Session.open(path) as s:
        assert [t.trial for t in s.trials] == list(range(1, 8)) and s.trials[0].recorded_at == "r1"


def _old_journal(conn, version, trials_columns):
    """The tables and rows every older format shares (format ``version``, a ``trials`` table of
    ``trials_columns``); the learner of its session, before its first ask."""
    learner = make_learner("archer", [4.0, 0.3, 2.2], seed=3)
    config = {
        "learner": "archer",
        "learner_class": "archer.learners.archer:ARCHER",
        "theta0": [4.0, 0.3, 2.2],
        "target": None,
        "seed": 3,
        "options": learner.state_dict()["config"],
    }
    conn.executescript(
        "CREATE TABLE archer_format (name TEXT NOT NULL, version INTEGER NOT NULL);"
        "CREATE TABLE session (id INTEGER PRIMARY KEY, config TEXT, created_at TEXT);"
        f"CREATE TABLE trials ({trials_columns});"
    )
    conn.execute("INSERT INTO archer_format VALUES ('archer-session', ?)", (version,))
    conn.execute("INSERT INTO session VALUES (1, ?, 't')", (json.dumps(config),))
    return learner


def _format_2(path, trials):
    """A journal as the second format wrote it: a row of JSON text per trial."""
    conn = sqlite3.connect(path)
    with conn:
        learner = _old_journal(
            conn,
            2,
            "trial INTEGER PRIMARY KEY, theta TEXT NOT NULL, state TEXT, digest TEXT, "
            "proposed_at TEXT NOT NULL, feedback TEXT, recorded_at TEXT",
        )
        for n in range(1, trials + 1):
            theta = learner.ask()
            fb = shoot(theta)
            conn.execute(
                "INSERT INTO trials VALUES (?, ?, NULL, NULL, ?, ?, ?)",
                (n, json.dumps(theta.tolist()), f"p{n}", json.dumps(fb), f"r{n}"),
            )
            learner.tell(theta, fb)
        state = json.dumps(learner.state_dict(history=False))
        conn.execute(
            "INSERT INTO trials VALUES (?, ?, ?, 'digest', 'p', NULL, NULL)",
            (trials + 1, json.dumps(learner.ask().tolist()), state),
        )
    conn.close()


def _format_1(path, trials):
    """A journal as the first release wrote it: a full learner state on every row."""
    conn = sqlite3.connect(path)
    with conn:
        learner = _old_journal(
            conn,
            1,
            "trial INTEGER PRIMARY KEY, theta TEXT NOT NULL, state TEXT NOT NULL, "
            "proposed_at TEXT NOT NULL, feedback TEXT, recorded_at TEXT",
        )
        for n in range(1, trials + 2):
            theta = learner.ask()
            fb = shoot(theta) if n <= trials else None
            conn.execute(
                "INSERT INTO trials VALUES (?, ?, ?, 't', ?, ?)",
                (
                    n,
                    json.dumps(theta.tolist()),
                    json.dumps(learner.state_dict()),
                    None if fb is None else json.dumps(fb),
                    None if fb is None else "t",
                ),
            )
            if fb is not None:
                learner.tell(theta, fb)
    conn.close()


def test_a_hit_too_large_is_one_line_and_stores_nothing(tmp_path, cli):
    folder = ["--dir", str(tmp_path)]
    assert cli("session", "start", "u", "--seed", "1", *folder)[0] == 0
    before = dump(tmp_path / "u.archer.db")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        code, _, err = cli("session", "record", "u", "--hit", "1e300", "1e300", *folder)
    assert code == 1 and "too large" in err and len(err.strip().splitlines()) == 1
    assert [w.message for w in caught] == []
    assert dump(tmp_path / "u.archer.db") == before


@pytest.mark.parametrize(
    "trial, message",
    [("0", "trials are numbered from 1, got trial 0"), ("3", "trial 3 has not been proposed")],
)
def test_a_trial_number_that_does_not_exist_is_named(tmp_path, cli, trial, message):
    folder = ["--dir", str(tmp_path)]
    assert cli("session", "start", "u", "--seed", "1", *folder)[0] == 0
    before = dump(tmp_path / "u.archer.db")
    code, _, err = cli("session", "record", "u", "--hit", "0", "0", "--trial", trial, *folder)
    assert code == 1 and message in err and "another process" not in err
    assert dump(tmp_path / "u.archer.db") == before


@pytest.mark.parametrize(
    "sql, message",
    [
        ("UPDATE blocks SET thetas = x'0102'", "the thetas of block 0 (trials from 1) does not"),
        ("UPDATE blocks SET count = 2", "the thetas of block 0 (trials from 1) does not hold 2"),
        ("UPDATE blocks SET feedback = 'text'", "the feedback of block 0 (trials from 1) does"),
        ("UPDATE blocks SET feedback = CAST(x'fffe' AS TEXT)", "column 'feedback'"),
        ("UPDATE blocks SET first = 2", "block 0 (trials from 2) does not follow"),
        ("UPDATE pending SET trial = 7", "3 trials are recorded but the pending trial is 7"),
        ("UPDATE pending SET theta = x'00'", "the theta of trial 4 does not hold 1 rows"),
        ("UPDATE blocks SET times = '[['", "the times of block 0 is not valid JSON"),
        (
            "UPDATE blocks SET feedback = CAST(substr(feedback, 1, 40) || x'000000000000f87f' AS "
            "BLOB)",
            "the feedback of block 0 (trials from 1) holds a non-finite value",
        ),
        ("UPDATE session SET config = '{bad'", "its session config is not valid JSON"),
        ("UPDATE pending SET state = 'nope'", "the learner state of trial 4"),
    ],
)
def test_damaged_rows_are_named_with_the_file(tmp_path, cli, sql, message):
    path = tmp_path / "d.archer.db"
    with Session.create(path, seed=1) as s:
        for _ in range(3):
            s.record(shoot(s.next_theta()))
    with sqlite3.connect(path) as conn:
        conn.execute(sql)
    conn.close()
    code, _, err = cli("session", "status", str(path))
    assert code == 1 and len(err.strip().splitlines()) == 1
    assert str(path) in err and "damaged" in err and message in err, err


def test_a_damaged_page_is_named_with_the_file(tmp_path, cli):
    path = tmp_path / "d.archer.db"
    with Session.create(path, seed=1) as s:
        for _ in range(30):
            s.record(shoot(s.next_theta()))
    data = bytearray(path.read_bytes())
    page = 4096
    assert len(data) > 3 * page
    data[2 * page : 3 * page] = b"\xa5" * page  # a page of the trials table is garbage
    path.write_bytes(bytes(data))
    code, _, err = cli("session", "status", str(path))
    assert code == 1 and len(err.strip().splitlines()) == 1
    assert str(path) in err and "damaged" in err, err
    with pytest.raises(JournalError, match="damaged"):
        Session.open(path)


def test_blocks_fill_split_and_shrink_across_record_undo_and_prior(tmp_path, monkeypatch):
    """With blocks of 4 trials: 9 records make blocks of 4, 4, 1; undo empties and shrinks the
    last block; recording again gives the uninterrupted session; a session started from it
    copies its trials into blocks of its own."""
    import archer.results.journal as journal

    monkeypatch.setattr(journal, "BLOCK", 4)
    straight, path = tmp_path / "a.archer.db", tmp_path / "b.archer.db"
    for p in (straight, path):
        with Session.create(p, seed=4) as s:
            for _ in range(9):
                s.record(shoot(s.next_theta()))

    def counts(p):
        with sqlite3.connect(p) as conn:
            rows = conn.execute("SELECT first, count FROM blocks ORDER BY block").fetchall()
        conn.close()
        return rows

    assert counts(path) == [(1, 4), (5, 4), (9, 1)]
    with Session.open(path) as s:
        removed = [s.undo().trial, s.undo().trial]
        assert removed == [9, 8] and counts(path) == [(1, 4), (5, 3)]
        for _ in range(2):
            s.record(shoot(s.next_theta()))
    assert dump(path) == dump(straight)
    with Session.open(path) as old:
        new = Session.create(tmp_path / "c.archer.db", seed=5, prior=old)
    with new, Session.open(straight) as reference:
        assert counts(new.path) == [(1, 4), (5, 4), (9, 1)] and new.n_prior == 9
        assert [t.theta.tobytes() for t in new.trials] == [
            t.theta.tobytes() for t in reference.trials
        ]
        new.record(shoot(new.next_theta()))
        assert counts(new.path) == [(1, 4), (5, 4), (9, 2)]
