"""The one results store: a file is checked before anything is created in it."""

import sqlite3
from dataclasses import dataclass

import pytest

from archer import ArcheryTask, Session
from archer.learners import Learner
from archer.learners.registry import register_learner
from archer.results.export import export_store_csv, read_trials_csv
from archer.results.store import ResultsStore, StoreError, open_results
from archer.runs.sweep import sweep

CONFIG = {
    "name": "s",
    "root_seed": 1,
    "seeds": 2,
    "trials": 4,
    "learners": [{"name": "archer"}],
    "tasks": [{"preset": "paper"}],
}


def other(**changes):
    return {**CONFIG, **changes}


def files(folder):
    return sorted(p.name for p in folder.iterdir())


def test_a_finished_store_is_one_file_and_reading_it_creates_nothing(tmp_path):
    store = tmp_path / "s.sqlite"
    sweep(CONFIG, store, backend="sequential")
    assert files(tmp_path) == ["s.sqlite"]
    before = store.read_bytes()
    with open_results(store) as db:
        assert db.count() == 2 and len(list(db.trials())) == 8
    assert files(tmp_path) == ["s.sqlite"] and store.read_bytes() == before


@pytest.mark.parametrize("kind", ["journal", "text", "empty", "v1", "newer", "foreign"])
def test_a_file_of_another_kind_or_version_is_refused_and_left_unchanged(tmp_path, kind):
    path = tmp_path / "x.db"
    if kind == "journal":
        Session.create(path, seed=0).close()
    elif kind == "text":
        path.write_text("learner,trial\narcher,1\n")
    elif kind == "empty":
        path.write_bytes(b"")
    else:
        with sqlite3.connect(path) as conn:
            conn.execute("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
            if kind == "v1":  # a sweep store of the first release
                conn.execute("CREATE TABLE sessions (session INTEGER PRIMARY KEY)")
                conn.execute("INSERT INTO meta VALUES ('schema', '1')")
            elif kind == "newer":
                conn.execute("INSERT INTO meta VALUES ('format', 'archer-results')")
                conn.execute("INSERT INTO meta VALUES ('version', '99')")
            else:
                conn.execute("CREATE TABLE shoes (size INTEGER)")
        conn.close()
    before = path.read_bytes()
    messages = {
        "journal": "session journal",
        "text": "not an SQLite file",
        "empty": "not an SQLite file",
        "v1": "older archer",
        "newer": "format '99'",
        "foreign": "not an archer results store",
    }
    with pytest.raises(StoreError, match=messages[kind]):
        sweep(CONFIG, path, backend="sequential")
    with pytest.raises(StoreError, match=messages[kind]):
        open_results(path)
    assert path.read_bytes() == before
    assert files(tmp_path) == ["x.db"]


def test_a_store_of_another_config_is_refused_byte_for_byte_unchanged(tmp_path):
    store = tmp_path / "s.sqlite"
    sweep(CONFIG, store, backend="sequential")
    before = store.read_bytes()
    with pytest.raises(StoreError, match="holds another config"):
        sweep(other(trials=5), store, backend="sequential")
    assert store.read_bytes() == before and files(tmp_path) == ["s.sqlite"]


@dataclass(frozen=True)
class _Cfg:
    pass


class Exploding(Learner):
    """Fails on its first proposal, as a run that dies before its first session."""

    Config = _Cfg
    name = "exploding-for-tests"

    def _propose(self):
        raise RuntimeError("boom")


def test_a_run_that_fails_before_its_first_session_leaves_no_store(tmp_path):
    register_learner("exploding-for-tests", Exploding, replace=True)
    store = tmp_path / "sub" / "s.sqlite"
    with pytest.raises(RuntimeError, match="boom"):
        sweep(other(learners=[{"name": "exploding-for-tests"}]), store, backend="sequential")
    assert not store.exists() and files(store.parent) == []
    outcome = sweep(CONFIG, store, backend="sequential")  # the corrected command is not blocked
    assert outcome.ran == 2


def test_a_run_that_fails_after_storing_keeps_what_it_stored(tmp_path):
    register_learner("exploding-for-tests", Exploding, replace=True)
    store = tmp_path / "s.sqlite"
    sweep(CONFIG, store, backend="sequential")
    before = store.read_bytes()
    with pytest.raises(StoreError):
        sweep(other(learners=[{"name": "exploding-for-tests"}]), store, backend="sequential")
    assert store.read_bytes() == before


def test_export_writes_the_one_csv_convention_and_never_over_its_input(tmp_path):
    store = tmp_path / "s.sqlite"
    sweep(CONFIG, store, backend="sequential")
    with ResultsStore(store, readonly=True) as db:
        assert export_store_csv(db, tmp_path / "t.csv") == 8
        before = store.read_bytes()
        with pytest.raises(StoreError, match="it is the input"):
            export_store_csv(db, store)
        link = tmp_path / "link.sqlite"
        link.symlink_to(store)
        with pytest.raises(StoreError, match="it is the input"):
            export_store_csv(db, link)
    assert store.read_bytes() == before
    rows = read_trials_csv(tmp_path / "t.csv")
    assert [r["trial"] for r in rows] == [1, 2, 3, 4] * 2
    assert rows[0]["learner"] == "archer" and len(rows[0]["theta"]) == 3
    task = ArcheryTask()
    assert rows[0]["true_distance"] == float(task.evaluate(rows[0]["theta"]).distance)


def test_reading_a_missing_store_is_a_clear_error(tmp_path):
    with pytest.raises(StoreError, match="no results store"):
        open_results(tmp_path / "missing.sqlite")
    assert files(tmp_path) == []
