"""Session journal: no recorded trial is lost, resumes are bit-identical, writers never clash."""

from __future__ import annotations

import csv
import multiprocessing
import os
import signal
import sqlite3
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from journal_helpers import dump, run, shoot

from archer import Session
from archer.learners import Learner
from archer.results.journal import JournalError, session_path


class _Child:
    """A forked child that runs ``journal_helpers.run`` and reports on a pipe (a cheap Popen).

    Forking from the test process skips the interpreter start and the imports a fresh process
    would pay for each of the many kills below.
    """

    def __init__(
        self, path: Path, trials: int, pause: float, hold: bool = False, learner: str = "archer"
    ) -> None:
        read, write = os.pipe()
        self.pid = os.fork()
        if self.pid == 0:  # the child: run, report, never return into pytest
            os.close(read)
            code = 0
            try:
                sys.stdout = os.fdopen(write, "w", buffering=1)
                run(path, trials, pause=pause, learner=learner).close()
                if hold:  # stop between a record and the next θ, until killed
                    print("READY", flush=True)
                    time.sleep(60)
            except BaseException:
                code = 1
            finally:
                os._exit(code)
        os.close(write)
        self.stdout = os.fdopen(read, "r")
        self.returncode: int | None = None

    def wait(self, timeout: float) -> int:
        deadline = time.monotonic() + timeout
        while self.returncode is None:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
            if pid:
                self.returncode = os.waitstatus_to_exitcode(status)
            elif time.monotonic() >= deadline:
                raise subprocess.TimeoutExpired("journal child", timeout)
            else:
                time.sleep(0.001)
        return self.returncode

    def send_signal(self, sig: int) -> None:
        os.kill(self.pid, sig)

    def communicate(self) -> tuple[str, None]:
        out = self.stdout.read()
        self.stdout.close()
        self.wait(60)
        return out, None


def test_the_pending_theta_is_stored_and_shown_again_until_recorded(tmp_path):
    path = tmp_path / "s.archer.db"
    with Session.create(path, seed=3) as s:
        first = s.next_theta()
        assert np.array_equal(first, s.next_theta())
    with Session.open(path) as s:
        assert np.array_equal(first, s.next_theta())
        assert s.pending_trial == 1 and s.trials == [] and s.best is None
        assert s.config["learner"] == "robust_archer"  # the recommended learner by default


def test_a_reopened_session_continues_bit_identically(tmp_path):
    straight, resumed = tmp_path / "a.archer.db", tmp_path / "b.archer.db"
    run(straight, 12).close()
    for stop in (3, 4, 9, 12):  # close and reopen at several points, ARCHER's warm-up included
        run(resumed, stop).close()
    assert dump(resumed) == dump(straight)
    with Session.open(straight) as a, Session.open(resumed) as b:
        assert a.next_theta().tobytes() == b.next_theta().tobytes()
        assert a.best is not None and a.best.distance < 0.05  # ARCHER converged on the task


def test_sigkill_between_record_and_next_loses_nothing(tmp_path):
    straight, killed = tmp_path / "a.archer.db", tmp_path / "b.archer.db"
    with run(straight, 6) as s:
        theta7 = s.next_theta()
    run(straight, 10).close()
    child = _Child(killed, 6, 0.0, hold=True)
    assert child.stdout is not None
    assert "READY" in [line.strip() for line in iter(child.stdout.readline, "READY\n")] + ["READY"]
    child.send_signal(signal.SIGKILL)
    child.communicate()
    assert child.returncode == -signal.SIGKILL
    with Session.open(killed) as s:  # all 6 trials survived and the θ shown next is the same
        assert len(s.trials) == 6
        assert s.next_theta().tobytes() == theta7.tobytes()
    run(killed, 10).close()  # resume
    assert dump(killed) == dump(straight)


@pytest.mark.parametrize("learner", ["archer", "robust_archer", "cma_es", "dfols"])
def test_sigkill_at_random_moments_loses_nothing(tmp_path, learner):
    """ARCHER and robust ARCHER (the default of ``archer session start``) record in
    milliseconds and are killed at random; a peer's record replays its
    history (tenths of a second), so it is killed at random moments after 1 to 3 records.

    The pauses between records outlast the kill windows, so at least two runs are killed
    however fast the machine: 20 × 5 ms > 2 × 50 ms, and a peer's last 2 × 50 ms > 80 ms.
    """
    straight, killed = tmp_path / "a.archer.db", tmp_path / "b.archer.db"
    total, peer = (20, False) if learner in ("archer", "robust_archer") else (10, True)
    run(straight, total, learner=learner).close()
    reference = dump(straight)
    rng = np.random.default_rng(0)
    kills, done = 0, []
    while len(done) < total:
        child = _Child(killed, total, 0.05 if peer else 0.005, learner=learner)
        assert child.stdout is not None
        assert child.stdout.readline().strip() == "START"
        for _ in range(int(rng.integers(1, 4)) if peer else 0):
            if not child.stdout.readline():
                break
        try:
            child.wait(timeout=float(rng.uniform(0.0, 0.08 if peer else 0.05)))
        except subprocess.TimeoutExpired:
            child.send_signal(signal.SIGKILL)
            kills += 1
        out, _ = child.communicate()
        reported = [
            int(line.split()[1]) for line in out.splitlines() if line.startswith("recorded")
        ]  # (with a peer, the lines read above were checked by the prefix test below)
        *done, (trial, theta, state, feedback) = dump(killed)
        assert feedback is None and done == reference[: len(done)]  # a prefix of the clean run
        assert (trial, theta) == reference[len(done)][:2] and state is not None
        assert all(r <= trial - 1 for r in reported)  # every reported record is stored
        done = done[1:]  # without the config row
    assert kills >= 2
    assert dump(killed) == reference


def test_two_writers_one_wins_the_other_gets_a_clear_error(tmp_path):
    path = tmp_path / "s.archer.db"
    run(path, 4).close()
    before = dump(path)
    ctx = multiprocessing.get_context("fork")
    barrier, results = ctx.Barrier(4), ctx.Queue()
    procs = [
        ctx.Process(target=_record_after_barrier, args=(path, barrier, results)) for _ in range(4)
    ]
    for p in procs:
        p.start()
    outcomes = sorted(results.get(timeout=30) for _ in procs)
    for p in procs:
        p.join(timeout=30)
    assert outcomes[-1] == "ok" and outcomes.count("ok") == 1
    losers = outcomes[:-1]
    assert all(o.startswith("JournalConflict: trial 5 is already recorded (hit [") for o in losers)
    assert all(o.endswith("the pending trial is 6: nothing written") for o in losers)
    with Session.open(path) as s:  # consistent: exactly one more trial, checked on open
        assert s.pending_trial == 6 and len(s.trials) == 5
    assert dump(path)[:5] == before[:5]


def _record_after_barrier(path, barrier, results):
    session = Session.open(path, timeout=20)
    theta = session.next_theta()
    barrier.wait()
    try:
        session.record(shoot(theta))
        results.put("ok")
    except JournalError as exc:
        results.put(f"{type(exc).__name__}: {exc}")


def test_a_writer_blocked_by_a_held_lock_fails_cleanly_and_writes_nothing(tmp_path):
    path = tmp_path / "s.archer.db"
    run(path, 2).close()
    before = dump(path)
    holder = sqlite3.connect(path, isolation_level=None)
    holder.execute("BEGIN IMMEDIATE")
    try:
        with Session.open(path, timeout=0.05) as s, pytest.raises(JournalError, match="locked"):
            s.record([0.1, 0.1])
    finally:
        holder.execute("ROLLBACK")
        holder.close()
    assert dump(path) == before


def test_undo_removes_the_last_record_and_shows_its_theta_again(tmp_path):
    path, clean = tmp_path / "s.archer.db", tmp_path / "clean.archer.db"
    run(clean, 6).close()
    s = run(path, 5)
    theta6 = s.next_theta()
    s.record([0.3, 0.3])  # a typo for trial 6
    removed = s.undo()
    assert removed.trial == 6 and removed.feedback.tolist() == [0.3, 0.3]
    assert s.pending_trial == 6 and np.array_equal(s.next_theta(), theta6)
    s.record(shoot(theta6))
    s.close()
    assert dump(path) == dump(clean)  # the mistake left no trace


def test_undo_refuses_when_there_is_nothing_or_the_wrong_trial(tmp_path):
    path = tmp_path / "s.archer.db"
    with Session.create(path, seed=0) as s:
        with pytest.raises(ValueError, match="nothing to undo"):
            s.undo()
        s.record([0.1, 0.2])
        with pytest.raises(ValueError, match="trial 4 has not been proposed yet"):
            s.undo(trial=4)
        with pytest.raises(ValueError, match="trials are numbered from 1, got trial 0"):
            s.undo(trial=0)
        assert s.undo(trial=1).trial == 1


@pytest.mark.parametrize(
    ("feedback", "error", "match"),
    [
        ([np.nan, 0.0], ValueError, "non-finite"),
        ([0.1, np.inf], ValueError, "non-finite"),
        ([0.1, 0.2, 0.3], ValueError, "3 components but the target has 2"),
        (["a", "b"], TypeError, "numeric"),
        ([], ValueError, "empty"),
    ],
)
def test_bad_feedback_is_refused_and_changes_nothing(tmp_path, feedback, error, match):
    path = tmp_path / "s.archer.db"
    run(path, 2).close()
    before = dump(path)
    with Session.open(path) as s, pytest.raises(error, match=match):
        s.record(feedback)
    assert dump(path) == before


def test_bad_session_arguments_are_refused_and_leave_no_file(tmp_path):
    path = tmp_path / "s.archer.db"
    with pytest.raises(ValueError, match="unknown learner 'cmaes'"):
        Session.create(path, learner="cmaes")
    with pytest.raises(ValueError, match="theta0 contains a non-finite value"):
        Session.create(path, theta0=[1.0, np.nan])
    with pytest.raises(TypeError, match="has no field 'n_bets'; valid fields: scale"):
        Session.create(path, n_bets=3)
    with pytest.raises(FileNotFoundError, match="no session journal"):
        Session.open(path)
    assert list(tmp_path.iterdir()) == []
    Session.create(path, seed=1).close()
    with pytest.raises(FileExistsError, match="already exists"):
        Session.create(path, seed=1)


def test_a_newer_or_unknown_format_is_refused(tmp_path):
    path = tmp_path / "s.archer.db"
    run(path, 1).close()
    for version, why in ((4, "newer archer"), (0, "unknown format")):
        conn = sqlite3.connect(path)
        with conn:
            conn.execute("UPDATE archer_format SET version = ?", (version,))
        conn.close()
        with pytest.raises(JournalError, match=f"written by an? {why}"):
            Session.open(path)
    other = tmp_path / "other.db"
    sqlite3.connect(other).execute("CREATE TABLE t (x)").connection.close()
    with pytest.raises(JournalError, match="not an archer session journal"):
        Session.open(other)
    junk = tmp_path / "junk.archer.db"
    junk.write_bytes(b"this is not sqlite at all" * 100)
    with pytest.raises(JournalError, match="not an archer session journal"):
        Session.open(junk)


def test_a_tampered_journal_is_refused_as_inconsistent(tmp_path):
    path = tmp_path / "s.archer.db"
    run(path, 3).close()
    conn = sqlite3.connect(path)
    with conn:
        other = np.array([[0.5, 0.5], [0.25, 0.25], [0.125, 0.125]]).tobytes()
        conn.execute("UPDATE blocks SET feedback = ?", (other,))  # the same size, changed
    conn.close()
    with pytest.raises(JournalError, match="inconsistent"):
        Session.open(path)


def test_power_sessions_and_options_round_trip(tmp_path):
    path = tmp_path / "p.archer.db"
    s = Session.create(path, learner="power", theta0=[1.0, 2.0], target=[0.5], seed=2, n_best=2)
    s.record([0.4])
    s.close()
    with Session.open(path) as s:
        assert s.learner_name == "power" and s.config["options"]["n_best"] == 2
        learner = s.learner()
        assert learner.config.n_best == 2 and learner.target.tolist() == [0.5]
        assert s.trials[0].distance == pytest.approx(0.1)


def test_no_seed_stores_fresh_entropy_so_resumes_stay_reproducible(tmp_path):
    path = tmp_path / "s.archer.db"
    with Session.create(path) as s:
        seed = s.config["seed"]
        assert isinstance(seed, int) and seed > 2**32
    with Session.open(path) as s:
        assert s.config["seed"] == seed


def test_export_csv_has_one_exact_row_per_trial(tmp_path):
    s = run(tmp_path / "s.archer.db", 4)
    out = s.export_csv(tmp_path / "s.csv")
    with out.open() as handle:
        rows = list(csv.DictReader(handle))
    assert [int(r["trial"]) for r in rows] == [1, 2, 3, 4]
    for row, trial in zip(rows, s.trials, strict=True):
        assert [float(row[f"theta_{i}"]) for i in (1, 2, 3)] == trial.theta.tolist()
        assert [float(row[f"feedback_{i}"]) for i in (1, 2)] == trial.feedback.tolist()
        assert float(row["distance"]) == trial.distance


def test_session_path_rules(tmp_path, monkeypatch):
    monkeypatch.setenv("ARCHER_HOME", str(tmp_path))
    assert session_path("bow") == tmp_path / "bow.archer.db"
    assert session_path("bow.archer.db", "x") == Path("x/bow.archer.db")
    assert session_path("/abs/bow") == Path("/abs/bow.archer.db")
    with pytest.raises(ValueError, match="non-empty"):
        session_path(" ")


OPS = st.lists(
    st.one_of(st.just("undo"), st.tuples(*[st.floats(-0.5, 0.5, allow_nan=False)] * 2)),
    max_size=10,
)


@given(ops=OPS)
@settings(
    max_examples=20, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
def test_any_records_and_undos_leave_the_journal_of_the_surviving_records(tmp_path, ops):
    """Property: after any mix of records and undos the journal (θ, states, feedback) is
    exactly that of a session that only ever recorded the surviving feedback."""
    folder = Path(tempfile.mkdtemp(dir=tmp_path))
    model: list[list[float]] = []
    with Session.create(folder / "s.archer.db", seed=11) as s:
        for op in ops:
            if op == "undo" and not model:
                with pytest.raises(ValueError, match="nothing to undo"):
                    s.undo()
            elif op == "undo":
                assert s.undo().feedback.tolist() == model.pop()
            else:
                s.record(list(op))
                model.append(list(op))
        assert [t.feedback.tolist() for t in s.trials] == model
    with Session.create(folder / "clean.archer.db", seed=11) as clean:
        for fb in model:
            clean.record(fb)
    assert dump(folder / "s.archer.db") == dump(folder / "clean.archer.db")


@dataclass(frozen=True)
class _ToyConfig:
    step: float = 0.1


class _Toy(Learner):
    """A learner defined outside archer: the journal finds it by its import path."""

    Config = _ToyConfig
    name = "toy-for-tests"

    def _propose(self):
        return self.theta0 + self.config.step * self.n_told


def test_sessions_rebuild_a_users_learner_class_from_its_import_path(tmp_path):
    path = tmp_path / "t.archer.db"
    with Session.create(path, learner=_Toy, theta0=[0.0], step=0.5) as s:
        assert s.next_theta().tolist() == [0.0]
        assert s.record([1.0]).tolist() == [0.5]
    with Session.open(path) as s:
        assert s.learner_name == "toy-for-tests" and s.record([2.0]).tolist() == [1.0]
