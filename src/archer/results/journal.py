"""In-the-loop sessions that never lose a trial: an SQLite journal per session.

A real trial costs minutes, so every trial is committed to the journal before anything else
happens. The journal (Python's ``sqlite3``, WAL mode, ``synchronous=FULL``) holds:

* ``archer_format``: the name ``archer-session`` and the format version (2); a journal of
  another name or version is refused, never misread (format 1 journals can be upgraded with
  :func:`upgrade_journal`, ``archer session upgrade NAME``);
* ``session``: how the learner was built (name, θ₀, target, seed, hyper-parameters);
* ``trials``: one row per trial, each stored once: the θ shown and, once recorded, the feedback.
  The last row is the *pending* trial, the θ to execute next; it alone also carries the
  learner's state (``Learner.state_dict()``, RNG included, without the history, which the rows
  hold) as it was just before it proposed that θ, and a SHA-256 digest of the recorded trials.

The journal's size is linear in the trials. To continue, the learner is rebuilt from the
pending state and the recorded rows, asked again, and must propose the stored θ bit for bit
(a learner whose state is restored by replay, like CMA-ES or DFO-LS, replays its history).
:meth:`Session.record` stores the feedback, the learner's next θ and its state in one
transaction. Killing the process at any moment leaves either the old or the new journal, and a
resumed session continues exactly: its next θ is bit-identical to the one an uninterrupted
session would have shown.

Writers take the write lock first (``BEGIN IMMEDIATE``) and check that the trial they record is
still the pending one, so of two processes recording at once one wins and the other gets a
:class:`JournalConflict`.
"""

from __future__ import annotations

import hashlib
import json
import os
import sqlite3
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from archer._validation import Array, brief, positive, short, vector
from archer.learners.base import Best, Learner
from archer.learners.options import make_config
from archer.learners.registry import learner_class, learner_entry, make_learner
from archer.results.export import refuse_same_file, write_trials_csv
from archer.results.store import TrialRow
from archer.tasks.geometry import DEFAULT_THETA0

FORMAT_NAME = "archer-session"
FORMAT_VERSION = 2
SUFFIX = ".archer.db"

_SCHEMA = """
CREATE TABLE archer_format (name TEXT NOT NULL, version INTEGER NOT NULL);
CREATE TABLE session (
    id INTEGER PRIMARY KEY CHECK (id = 1),
    config TEXT NOT NULL,
    created_at TEXT NOT NULL
);
CREATE TABLE trials (
    trial INTEGER PRIMARY KEY,
    theta TEXT NOT NULL,
    state TEXT,
    digest TEXT,
    proposed_at TEXT NOT NULL,
    feedback TEXT,
    recorded_at TEXT
);
"""
HISTORY = ("thetas", "feedback")
"""The keys of a learner state that the trial rows hold instead."""


class JournalError(OSError):
    """The journal file cannot be used: not a journal, a newer format, inconsistent or locked."""


class JournalConflict(JournalError):
    """Another process recorded (or undid) the trial this one meant to change."""


class Trial(NamedTuple):
    """One recorded trial: 1-based number, θ, feedback, distance to the target, UTC time."""

    trial: int
    theta: Array
    feedback: Array
    distance: float
    recorded_at: str


class Session:
    """One in-the-loop learning session stored in an SQLite journal.

    Build one with :meth:`create` or :meth:`open`; every method reads the journal afresh, so
    several ``Session`` objects (or processes) may look at the same file.

    Example:
        >>> s = Session.create("bow.archer.db", learner="archer", seed=0)   # doctest: +SKIP
        >>> theta = s.next_theta()          # execute it, measure the hit   # doctest: +SKIP
        >>> theta = s.record([0.12, -0.05])  # stored; returns the next θ    # doctest: +SKIP
    """

    def __init__(self, path: Path, conn: sqlite3.Connection) -> None:
        """Use :meth:`create` or :meth:`open`."""
        self.path = path
        self._conn = conn
        self.config: dict[str, Any] = self._load(
            self._one("SELECT config FROM session")[0], "its session config"
        )
        if not isinstance(self.config, dict):
            raise JournalError(f"{path} is damaged: its session config is not a table")
        self._expected = self._pending().number

    # ------------------------------------------------------------------ construction
    @classmethod
    def create(
        cls,
        path: str | os.PathLike[str],
        learner: str | type[Learner] = "archer",
        theta0: ArrayLike | None = None,
        target: ArrayLike | None = None,
        seed: int | None = None,
        *,
        timeout: float = 5.0,
        prior: Session | None = None,
        **options: Any,
    ) -> Session:
        """Create a new session journal at ``path`` and store its first θ.

        Args:
            path: the journal file; it must not exist yet.
            learner: a name of the learner registry (:mod:`archer.learners.registry`), or a
                :class:`Learner` subclass defined in an importable module (the journal stores
                its import path).
            theta0: the starting parameters; default the archery task's (4.0, 0.3, 2.2) m/s.
            target: the desired feedback r_T; default zeros of the first feedback's size.
            seed: the learner's seed (a non-negative int); ``None`` draws fresh entropy and
                stores it, so a resumed session stays reproducible.
            timeout: seconds to wait for another process's write lock.
            prior: an older session whose recorded trials this one starts from
                (:meth:`Learner.from_history`); they are copied in as its first trials and
                marked as prior (:attr:`n_prior`), and θ₀ defaults to the one closest to
                the target. A journal of another task shape is refused.
            **options: the learner's hyper-parameters (e.g. ``n_best=4``).
        """
        path = Path(path)
        if path.exists():
            raise FileExistsError(f"a session journal already exists at {path}")
        if not path.parent.is_dir():
            raise FileNotFoundError(f"cannot create {path}: folder {path.parent} does not exist")
        if seed is None:
            seed = int(np.random.SeedSequence().entropy)  # type: ignore[arg-type]
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
            raise TypeError(f"seed must be a non-negative int or None, got {seed!r}")
        old = [] if prior is None else _prior_trials(prior, theta0, target)
        if old:
            kind, fixed = (learner, {}) if isinstance(learner, type) else _registered(learner)
            thetas, feedback = np.array([t.theta for t in old]), np.array([t.feedback for t in old])
            built = kind.from_history(
                thetas, feedback, target, theta0=theta0, seed=int(seed), **{**fixed, **options}
            )
        elif isinstance(learner, type) and issubclass(learner, Learner):
            built = learner(
                DEFAULT_THETA0 if theta0 is None else theta0, target, seed=int(seed), **options
            )
        else:
            start = DEFAULT_THETA0 if theta0 is None else theta0
            built = make_learner(learner, start, target, seed=int(seed), **options)
        try:
            state = built.state_dict()
            config = {
                "learner": built.name,
                "learner_class": f"{type(built).__module__}:{type(built).__qualname__}",
                "theta0": built.theta0.tolist(),
                "target": None if built.target is None else built.target.tolist(),
                "seed": int(seed),
                "options": state["config"],
            }
            if prior is not None:
                config["prior"] = {"journal": str(prior.path), "trials": len(old)}
            theta = built.ask()
        finally:
            _close(built)
        rows = [
            (_dumps(t.theta.tolist()), _dumps(t.feedback.tolist()), t.recorded_at, t.recorded_at)
            for t in old
        ]
        _new_journal(path, config, rows, _dumps(theta.tolist()), _without_history(state), timeout)
        return cls.open(path, timeout=timeout)

    @classmethod
    def open(cls, path: str | os.PathLike[str], *, timeout: float = 5.0) -> Session:
        """Open an existing journal, refusing other formats and checking its consistency."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no session journal at {path}")
        conn = _connect(path, timeout, create=False)
        try:
            _check_format(conn, path)
            session = cls(path, conn)
            session._check_consistency()
        except BaseException:
            conn.close()
            raise
        return session

    def close(self) -> None:
        """Close the journal (nothing is pending in memory: every write is already committed)."""
        self._conn.close()

    def __enter__(self) -> Session:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ the loop
    @property
    def pending_trial(self) -> int:
        """The 1-based number of the trial whose θ is to be executed next."""
        return self._pending().number

    def next_theta(self) -> Array:
        """The θ to execute next; the same θ until a feedback is recorded for it."""
        pending = self._pending()
        self._expected = pending.number
        return pending.theta

    def record(self, feedback: ArrayLike, *, trial: int | None = None) -> Array:
        """Store the feedback of the pending trial and return the next θ (already stored).

        Args:
            feedback: what the pending θ produced, e.g. the (x, y) hit relative to the centre.
            trial: the trial this feedback belongs to; default the pending trial this object
                last saw. If another process has recorded it meanwhile, nothing is written.

        Raises:
            JournalConflict: the pending trial is no longer ``trial``.
            ValueError: the feedback is not finite, too large or has the wrong size, or
                ``trial`` is not a trial of this session (nothing is written).
        """
        expected = self._expected if trial is None else trial
        with self._write():
            pending = self._pending()
            number = pending.number
            _check_number(expected, number, self.path)
            if expected < number:
                done = self._recorded()[expected - 1]
                hit = short(done.feedback.tolist())
                raise JournalConflict(
                    f"trial {expected} is already recorded (hit {hit}); the pending trial is "
                    f"{number}: nothing written"
                )
            rows = self._rows()
            learner = self._rebuild(pending, rows)
            try:
                with np.errstate(over="ignore", invalid="ignore"):  # the learner says why
                    learner.tell(pending.theta, feedback)
                fb_text = _dumps(vector(feedback, "feedback").tolist())
                state = _without_history(learner.state_dict())
                nxt = learner.ask()
            finally:
                _close(learner)
            history = [(r[1], r[2]) for r in rows] + [(pending.theta_text, fb_text)]
            self._conn.execute(
                "UPDATE trials SET feedback = ?, recorded_at = ?, state = NULL, digest = NULL "
                "WHERE trial = ?",
                (fb_text, _now(), number),
            )
            self._conn.execute(
                "INSERT INTO trials (trial, theta, state, digest, proposed_at) "
                "VALUES (?, ?, ?, ?, ?)",
                (number + 1, _dumps(nxt.tolist()), _dumps(state), _digest(history), _now()),
            )
        self._expected = number + 1
        return nxt

    def retarget(self, new_target: ArrayLike) -> Array:
        """Aim at ``new_target`` from the pending trial on; return its new θ (already stored).

        The learner keeps every trial and its model (:meth:`Learner.retarget`); the pending θ,
        proposed for the old target and not yet executed, is replaced. The journal keeps each
        retarget with the trial it came before, so that :meth:`undo` can replay it.

        Raises:
            ValueError: the target is not finite or not of the feedback's size (nothing is
                written).
            TypeError: the learner cannot be aimed anew.
        """
        with self._write():
            pending = self._pending()
            learner = self._rebuild(pending, self._rows())
            try:
                learner.retarget(new_target)
                assert learner.target is not None
                state = _without_history(learner.state_dict())
                nxt = learner.ask()
            finally:
                _close(learner)
            config = {
                **self.config,
                "retargets": [
                    *self.config.get("retargets", []),
                    [pending.number, learner.target.tolist()],
                ],
            }
            self._conn.execute("UPDATE session SET config = ? WHERE id = 1", (_dumps(config),))
            self._conn.execute(
                "UPDATE trials SET theta = ?, state = ?, proposed_at = ? WHERE trial = ?",
                (_dumps(nxt.tolist()), _dumps(state), _now(), pending.number),
            )
        self.config = config
        self._expected = pending.number
        return nxt

    @property
    def n_prior(self) -> int:
        """How many of the first trials came from an older session (``create(prior=...)``)."""
        return int(self.config.get("prior", {}).get("trials", 0))

    def _retarget_before(self, learner: Learner, number: int) -> None:
        """Replay the retargets the journal holds for the trial ``number``."""
        for at, target in self.config.get("retargets", []):
            if at == number:
                learner.retarget(target)

    def undo(self, *, trial: int | None = None) -> Trial:
        """Remove the last recorded trial; its θ becomes the pending θ again.

        The learner's state before it proposed that θ is rebuilt by replaying the trials before
        it (the journal keeps one state, the pending one).

        Args:
            trial: the trial to remove; default the last one. Anything else is refused.

        Returns:
            The removed trial.
        """
        with self._write():
            pending = self._pending().number
            if pending == 1:
                raise ValueError(f"nothing to undo in {self.path}: no trial has been recorded yet")
            if pending - 1 <= self.n_prior:
                raise ValueError(
                    f"nothing to undo in {self.path}: trial {pending - 1} is a prior trial of "
                    f"{self.config['prior']['journal']}"
                )
            expected = pending - 1 if trial is None else trial
            _check_number(expected, pending, self.path)
            _check_expected("undo", expected, pending - 1, pending)
            rows = self._rows()
            removed = self._recorded()[-1]
            learner = _fresh(self.config, rows)
            try:
                for number, theta_text, fb_text, _ in rows[self.n_prior : -1]:
                    self._retarget_before(learner, number)
                    theta = self._theta(learner, theta_text, number)
                    learner.tell(theta, self._load(fb_text, f"the feedback of trial {number}"))
                self._retarget_before(learner, pending - 1)
                state = _without_history(learner.state_dict())
                self._theta(learner, rows[-1][1], pending - 1)
            finally:
                _close(learner)
            self._conn.execute("DELETE FROM trials WHERE trial = ?", (pending,))
            self._conn.execute(
                "UPDATE trials SET feedback = NULL, recorded_at = NULL, state = ?, digest = ? "
                "WHERE trial = ?",
                (_dumps(state), _digest([(r[1], r[2]) for r in rows[:-1]]), pending - 1),
            )
        self._expected = pending - 1
        return removed

    # ------------------------------------------------------------------ what is stored
    @property
    def learner_name(self) -> str:
        """The learner's name (``"archer"``, ``"power"``)."""
        return str(self.config["learner"])

    def learner(self) -> Learner:
        """A learner rebuilt from the journal, having proposed the pending θ (its next ``ask``
        follows it)."""
        return self._rebuild(self._pending(), self._rows())

    @property
    def trials(self) -> list[Trial]:
        """Every recorded trial, in order."""
        return self._recorded()

    @property
    def best(self) -> Best | None:
        """The recorded trial closest to the target (the first of equals), or ``None`` before
        the first record."""
        trials = self._recorded()
        if not trials:
            return None
        t = min(trials, key=lambda t: t.distance)
        return Best(t.theta, t.feedback, t.distance, t.trial)

    def export_csv(self, path: str | os.PathLike[str]) -> Path:
        """Write one row per recorded trial to ``path`` in archer's one CSV convention
        (:mod:`archer.results.export`), with the time each was recorded as a last column."""
        path = Path(path)
        refuse_same_file(path, self.path)
        trials = self._recorded()
        d = len(self.config["theta0"])
        m = trials[0].feedback.size if trials else 0
        name = self.path.name.removesuffix(SUFFIX)
        rows = (
            (
                (),
                TrialRow(
                    name,
                    t.trial,
                    tuple(t.theta.tolist()),
                    tuple(t.feedback.tolist()),
                    t.distance,
                    None,
                    True,
                    (),
                ),
                (t.recorded_at,),
            )
            for t in trials
        )
        write_trials_csv(path, rows, d, m, extra=("recorded_at",))
        return path

    # ------------------------------------------------------------------ internals
    def _rebuild(self, pending: _Pending, rows: list[tuple[int, str, str, str]]) -> Learner:
        """The learner from the pending state and the recorded rows, having asked the pending
        θ again (it must be the stored one, bit for bit)."""
        state = {
            **pending.state,
            "thetas": self._column(rows, 1, "theta"),
            "feedback": self._column(rows, 2, "feedback"),
        }
        cls = learner_class(state["learner"], self.config.get("learner_class"))
        try:
            learner = cls.from_state(state)
        except (KeyError, TypeError, ValueError) as exc:
            raise JournalError(f"{self.path} is inconsistent: its learner state ({exc})") from exc
        try:
            self._theta(learner, pending.theta_text, pending.number)
        except BaseException:
            _close(learner)
            raise
        return learner

    def _theta(self, learner: Learner, theta_text: str, number: int) -> Array:
        return _ask_stored(learner, theta_text, number, self.path)

    def _load(self, text: Any, what: str) -> Any:
        return _load(text, what, self.path)

    def _one(self, sql: str, params: tuple[Any, ...] = ()) -> Any:
        try:
            return self._conn.execute(sql, params).fetchone()
        except sqlite3.Error as exc:
            raise _journal_error(exc, self.path) from exc

    def _pending(self) -> _Pending:
        row = self._one(
            "SELECT trial, theta, state, digest, feedback FROM trials ORDER BY trial DESC"
        )
        if row is None or row[4] is not None or row[2] is None:
            raise JournalError(f"{self.path} has no pending trial: the journal is damaged")
        number = int(row[0])
        theta = np.array(self._load(row[1], f"the theta of trial {number}"), dtype=float)
        state = self._load(row[2], f"the learner state of trial {number}")
        if not isinstance(state, dict):
            raise JournalError(f"{self.path} is damaged: the learner state is not a table")
        return _Pending(number, theta, row[1], state, row[3])

    def _rows(self) -> list[tuple[int, str, str, str]]:
        """The recorded rows as stored: (trial, θ text, feedback text, recorded_at)."""
        try:
            return self._conn.execute(
                "SELECT trial, theta, feedback, recorded_at FROM trials "
                "WHERE feedback IS NOT NULL ORDER BY trial"
            ).fetchall()
        except sqlite3.Error as exc:
            raise _journal_error(exc, self.path) from exc

    def _column(self, rows: list[tuple[int, str, str, str]], index: int, what: str) -> list[Any]:
        """One JSON column of the rows, parsed in one go (a damaged row is then named)."""
        try:
            values: list[Any] = json.loads("[" + ",".join(str(r[index]) for r in rows) + "]")
        except (TypeError, ValueError):
            values = [self._load(r[index], f"the {what} of trial {r[0]}") for r in rows]
        if len(values) != len(rows):  # a text that holds two values, "1], [2"
            raise JournalError(f"{self.path} is damaged: a {what} holds more than one value")
        return values

    def _recorded(self) -> list[Trial]:
        target = self._pending().state.get("target") or self.config.get("target")
        rows = self._rows()
        out = []
        for row, theta, feedback in zip(
            rows, self._column(rows, 1, "theta"), self._column(rows, 2, "feedback"), strict=True
        ):
            fb = np.array(feedback, dtype=float)
            goal = np.zeros_like(fb) if target is None else np.asarray(target, dtype=float)
            distance = float(np.linalg.norm(fb - goal))
            out.append(Trial(int(row[0]), np.array(theta, dtype=float), fb, distance, row[3]))
        return out

    @contextmanager
    def _write(self) -> Iterator[None]:
        """One write transaction holding the lock from its start (``BEGIN IMMEDIATE``)."""
        try:
            self._conn.execute("BEGIN IMMEDIATE")
        except sqlite3.Error as exc:
            raise _journal_error(exc, self.path) from exc
        try:
            yield
            self._conn.execute("COMMIT")
        except BaseException as exc:
            if self._conn.in_transaction:
                self._conn.execute("ROLLBACK")
            if isinstance(exc, sqlite3.Error):
                raise _journal_error(exc, self.path) from exc
            raise

    def _check_consistency(self) -> None:
        """Trials 1..n recorded in order, one pending trial n + 1 holding the one state, and
        the pending digest is that of the recorded rows (a changed trial is refused)."""
        shape = self._one(
            "SELECT count(*), min(trial), max(trial), sum(feedback IS NULL), "
            "sum(state IS NOT NULL), max(CASE WHEN feedback IS NULL AND state IS NOT NULL "
            "THEN trial END) FROM trials"
        )
        count = shape[0]  # (n + 1, 1, n + 1, one pending, one state, the pending is the last)
        if count < 1 or tuple(shape) != (count, 1, count, 1, 1, count):
            raise JournalError(
                f"{self.path} is inconsistent: its trials are not 1..n recorded and one pending"
            )
        history = [(r[1], r[2]) for r in self._rows()]
        if self._pending().digest != _digest(history):
            raise JournalError(
                f"{self.path} is damaged or inconsistent: its recorded trials differ from their "
                "digest (they were changed after they were recorded)"
            )


def _fresh(config: dict[str, Any], rows: list[tuple[int, str, str, str]]) -> Learner:
    """The learner as :meth:`Session.create` built it, before its first ``ask`` (from the prior
    trials among ``rows``, if the session has any)."""
    cls = learner_class(config["learner"], config.get("learner_class"))
    options: Any = make_config(cls.Config, config["options"])
    n_prior = int(config.get("prior", {}).get("trials", 0))
    if not n_prior:
        return cls(config["theta0"], config["target"], seed=config["seed"], config=options)
    thetas = [json.loads(r[1]) for r in rows[:n_prior]]
    feedback = [json.loads(r[2]) for r in rows[:n_prior]]
    return cls.from_history(
        thetas,
        feedback,
        config["target"],
        theta0=config["theta0"],
        seed=config["seed"],
        config=options,
    )


def _registered(name: str) -> tuple[type[Learner], dict[str, Any]]:
    """The class and fixed hyper-parameters of the registry's learner ``name``."""
    entry = learner_entry(name)
    return entry.cls, entry.options


def _prior_trials(
    prior: Session, theta0: ArrayLike | None, target: ArrayLike | None
) -> list[Trial]:
    """The recorded trials of ``prior``, refused if it has none or another task shape."""
    trials = prior.trials
    if not trials:
        raise ValueError(f"{prior.path} has no recorded trial to start from")
    d, m = trials[0].theta.size, trials[0].feedback.size
    for name, value, size in (("theta0", theta0, d), ("target", target, m)):
        if value is not None and np.size(value) != size:
            raise ValueError(
                f"{prior.path} is another task's journal: its trials have {size} values of "
                f"{'θ' if name == 'theta0' else 'feedback'}, the new {name} has {np.size(value)}"
            )
    return trials


def _ask_stored(learner: Learner, theta_text: str, number: int, path: Path) -> Array:
    """Ask ``learner``; the θ must be the stored θ of trial ``number``, bit for bit."""
    theta = np.array(_load(theta_text, f"the theta of trial {number}", path), dtype=float)
    asked = learner.ask()
    if not np.array_equal(asked, theta):
        raise JournalError(
            f"{path} is inconsistent: the learner proposes {brief(asked)} for trial "
            f"{number}, the journal holds {brief(theta)}"
        )
    return theta


def _load(text: Any, what: str, path: Path) -> Any:
    """JSON text read from a journal; damage is a :class:`JournalError` naming it and the file."""
    try:
        return json.loads(text)
    except (TypeError, ValueError) as exc:
        raise JournalError(f"{path} is damaged: {what} is not valid JSON ({exc})") from exc


def upgrade_journal(path: str | os.PathLike[str], *, timeout: float = 5.0) -> Path:
    """Convert a format-1 journal (a learner state on every row) to the current format.

    The learner is rebuilt by replaying the recorded trials (each asked θ must be the stored
    one); the new journal replaces the old file atomically, and the old file is kept as
    ``PATH.format1``. Returns the kept old file.
    """
    path = Path(path)
    backup = path.with_name(path.name + ".format1")
    if backup.exists():
        raise FileExistsError(f"cannot upgrade {path}: {backup} already exists")
    conn = _connect(path, timeout, create=False)
    try:
        version = conn.execute("SELECT name, version FROM archer_format").fetchall()
        if version != [(FORMAT_NAME, 1)]:
            raise JournalError(f"{path} is not a session journal of format 1 ({version!r})")
        config = _load(conn.execute("SELECT config FROM session").fetchone()[0], "config", path)
        rows = conn.execute(
            "SELECT trial, theta, feedback, proposed_at, recorded_at FROM trials ORDER BY trial"
        ).fetchall()
    except sqlite3.Error as exc:
        raise _journal_error(exc, path) from exc
    finally:
        conn.close()
    if Path(f"{path}-wal").exists():
        raise JournalError(f"cannot upgrade {path}: another process has it open; try again")
    *recorded, pending = rows
    learner = _fresh(config, [])  # a format 1 journal has no prior trials
    try:
        for number, theta_text, fb_text, _, _ in recorded:
            theta = _ask_stored(learner, theta_text, number, path)
            learner.tell(theta, _load(fb_text, f"the feedback of trial {number}", path))
        state = _without_history(learner.state_dict())
        _ask_stored(learner, pending[1], pending[0], path)
    finally:
        _close(learner)
    os.link(path, backup)
    _new_journal(path, config, [r[1:] for r in recorded], pending[1], state, timeout, replace=True)
    return backup


class _Pending(NamedTuple):
    """The pending row: its number, θ (and its stored text), the learner state, the digest."""

    number: int
    theta: Array
    theta_text: str
    state: dict[str, Any]
    digest: str | None


def _without_history(state: dict[str, Any]) -> dict[str, Any]:
    """A learner state without what the trial rows hold (:data:`HISTORY`)."""
    return {k: v for k, v in state.items() if k not in HISTORY}


def _digest(history: list[tuple[str, str]]) -> str:
    """SHA-256 of the recorded rows' stored texts, in order."""
    h = hashlib.sha256()
    for theta, feedback in history:
        h.update(f"{theta}|{feedback}\n".encode())
    return h.hexdigest()


def _close(learner: Any) -> None:
    """End a learner's worker thread, if it has one (DFO-LS)."""
    close = getattr(learner, "close", None)
    if callable(close):
        close()


def _new_journal(
    path: Path,
    config: dict[str, Any],
    recorded: list[tuple[str, str, str, str]],
    theta: str,
    state: dict[str, Any],
    timeout: float,
    *,
    replace: bool = False,
) -> None:
    """Write a complete journal under a temporary name, then move it into place atomically.

    ``recorded`` holds (θ text, feedback text, proposed_at, recorded_at) of the recorded trials;
    ``theta`` and ``state`` are the pending trial's. Without ``replace`` an existing ``path``
    is never replaced (another process created the session meanwhile).
    """
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    leftovers = (tmp, tmp.with_name(tmp.name + "-wal"), tmp.with_name(tmp.name + "-shm"))
    for leftover in leftovers:
        leftover.unlink(missing_ok=True)
    try:
        conn = _connect(tmp, timeout, create=True)
        try:
            with conn:
                conn.executescript(_SCHEMA)
                conn.execute(
                    "INSERT INTO archer_format VALUES (?, ?)", (FORMAT_NAME, FORMAT_VERSION)
                )
                conn.execute("INSERT INTO session VALUES (1, ?, ?)", (_dumps(config), _now()))
                conn.executemany(
                    "INSERT INTO trials (trial, theta, feedback, proposed_at, recorded_at) "
                    "VALUES (?, ?, ?, ?, ?)",
                    [(i + 1, t, f, p, r) for i, (t, f, p, r) in enumerate(recorded)],
                )
                conn.execute(
                    "INSERT INTO trials (trial, theta, state, digest, proposed_at) "
                    "VALUES (?, ?, ?, ?, ?)",
                    (
                        len(recorded) + 1,
                        theta,
                        _dumps(state),
                        _digest([(t, f) for t, f, _, _ in recorded]),
                        _now(),
                    ),
                )
        finally:
            conn.close()
        if replace:
            os.replace(tmp, path)
        else:  # atomic: fails if another process created the session meanwhile
            os.link(tmp, path)
        _fsync_folder(path.parent)
    finally:
        for leftover in leftovers:
            leftover.unlink(missing_ok=True)


def _connect(path: Path, timeout: float, *, create: bool) -> sqlite3.Connection:
    positive(timeout, "timeout", allow_zero=True)
    uri = path.resolve().as_uri() + ("?mode=rwc" if create else "?mode=rw")
    try:
        conn = sqlite3.connect(uri, uri=True, timeout=timeout, isolation_level=None)
        if create:
            conn.execute("PRAGMA journal_mode=WAL")
        conn.execute("PRAGMA synchronous=FULL")  # a committed trial survives a power loss
    except sqlite3.Error as exc:
        raise _journal_error(exc, path) from exc
    return conn


def _check_format(conn: sqlite3.Connection, path: Path) -> None:
    try:
        rows = conn.execute("SELECT name, version FROM archer_format").fetchall()
    except sqlite3.Error as exc:
        raise JournalError(f"{path} is not an archer session journal ({exc})") from exc
    if len(rows) != 1 or rows[0][0] != FORMAT_NAME:
        raise JournalError(f"{path} is not an archer session journal (format {rows!r})")
    version = rows[0][1]
    if version == 1:
        raise JournalError(
            f"{path} is a session journal of format 1 (an older archer, whose journal grew "
            f"quadratically); convert it with 'archer session upgrade {path}' (the old file "
            "is kept next to it)"
        )
    if not isinstance(version, int) or version != FORMAT_VERSION:
        newer = isinstance(version, int) and version > FORMAT_VERSION
        why = "a newer archer" if newer else "an unknown format"
        raise JournalError(
            f"{path} was written by {why} (journal format {version!r}); "
            f"this archer reads format {FORMAT_VERSION} only"
        )


def _check_expected(what: str, expected: int, actual: int, pending: int) -> None:
    """Refuse to change trial ``expected`` when the journal's trial to change is ``actual``."""
    if actual != expected:
        raise JournalConflict(
            f"cannot {what} trial {expected}: the pending trial is {pending} "
            "(another process may have recorded or undone a trial meanwhile)"
        )


def _check_number(trial: Any, pending: int, path: Path) -> None:
    """Refuse a trial number that this session has not proposed (0, negative, the future)."""
    if isinstance(trial, bool) or not isinstance(trial, int | np.integer) or trial < 1:
        raise ValueError(f"trials are numbered from 1, got trial {trial!r} (in {path})")
    if trial > pending:
        raise ValueError(
            f"trial {trial} has not been proposed yet in {path}: the pending trial is {pending}"
        )


def _journal_error(exc: sqlite3.Error, path: Path) -> JournalError:
    text = str(exc)
    if "locked" in text or "busy" in text:
        return JournalError(f"{path} is locked by another process; try again ({text})")
    if "not a database" in text:
        return JournalError(f"{path} is not an archer session journal ({text})")
    if "malformed" in text or "corrupt" in text:
        return JournalError(f"{path} is damaged: SQLite reports '{text}'; restore it from a backup")
    return JournalError(f"{path}: {text}")


def _fsync_folder(folder: Path) -> None:
    """Make a new directory entry durable (POSIX; a no-op where folders cannot be opened)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _dumps(value: Any) -> str:
    return json.dumps(value, sort_keys=True, allow_nan=False)


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds")


def session_path(name: str, home: str | os.PathLike[str] | None = None) -> Path:
    """Where the session called ``name`` lives: ``NAME.archer.db`` inside ``home``.

    ``name`` may be a path (relative names are taken inside ``home``); the suffix
    ``.archer.db`` is added unless present. ``home`` defaults to ``$ARCHER_HOME`` and then to
    the current folder.
    """
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"a session name must be a non-empty string, got {name!r}")
    file = Path(name if name.endswith(SUFFIX) else name + SUFFIX).expanduser()
    base = Path(home if home is not None else os.environ.get("ARCHER_HOME") or ".")
    return file if file.is_absolute() else base / file
