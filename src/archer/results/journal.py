"""In-the-loop sessions that never lose a trial: an SQLite journal per session.

A real trial costs minutes, so every trial is committed to the journal before anything else
happens. The journal (Python's ``sqlite3``, WAL mode, ``synchronous=FULL``) holds:

* ``archer_format``: the name ``archer-session`` and the format version (3); a journal of
  another name or version is refused, never misread (journals of formats 1 and 2 are converted
  by :func:`upgrade_journal`, ``archer session upgrade NAME``);
* ``session``: how the learner was built (name, θ₀, target, seed, hyper-parameters);
* ``blocks``: the recorded trials, each stored once, in blocks of up to :data:`BLOCK`
  consecutive trials: the number of the block's first trial, its θ and its feedback as
  little-endian float64 rows (exact, bit for bit), and the times each trial was proposed and
  recorded (JSON);
* ``pending``: the trial to execute next: its number and θ, the learner's state as it was just
  before it proposed that θ (``Learner.state_dict(history=False)``, RNG included), and a
  SHA-256 digest of the recorded trials.

The journal's size is linear in the trials, and a ``record`` reads a few blocks rather than a
row per trial and rewrites only the last block, so its time hardly grows with the session. To
continue, the learner is rebuilt from the pending state and the recorded trials, asked again,
and must propose the stored θ bit for bit (a learner whose state is restored by replay, like
CMA-ES or DFO-LS, replays its history, which does grow with the session).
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
from archer.learners.batched import row_norms
from archer.learners.options import make_config
from archer.learners.registry import learner_class, learner_entry, make_learner
from archer.results.export import refuse_same_file, write_trials_csv
from archer.results.store import TrialRow
from archer.tasks.geometry import DEFAULT_THETA0

FORMAT_NAME = "archer-session"
FORMAT_VERSION = 3
SUFFIX = ".archer.db"
BLOCK = 256
"""The most trials one row of ``blocks`` holds."""

_SCHEMA = """
CREATE TABLE archer_format (name TEXT NOT NULL, version INTEGER NOT NULL);
CREATE TABLE session (
    id INTEGER PRIMARY KEY CHECK (id = 1),
    config TEXT NOT NULL,
    created_at TEXT NOT NULL
);
CREATE TABLE blocks (
    block INTEGER PRIMARY KEY,
    first INTEGER NOT NULL,
    count INTEGER NOT NULL,
    thetas BLOB NOT NULL,
    feedback BLOB NOT NULL,
    times TEXT NOT NULL
);
CREATE TABLE pending (
    id INTEGER PRIMARY KEY CHECK (id = 1),
    trial INTEGER NOT NULL,
    theta BLOB NOT NULL,
    state TEXT NOT NULL,
    digest TEXT NOT NULL,
    proposed_at TEXT NOT NULL
);
"""
_F8 = np.dtype("<f8")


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
        self._expected = self._pending_number()

    # ------------------------------------------------------------------ construction
    @classmethod
    def create(
        cls,
        path: str | os.PathLike[str],
        learner: str | type[Learner] = "robust_archer",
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
        old = _Trials.empty() if prior is None else _prior_trials(prior, theta0, target)
        if old.n:
            kind, fixed = (learner, {}) if isinstance(learner, type) else _registered(learner)
            built = kind.from_history(
                old.thetas,
                old.feedback,
                target,
                theta0=theta0,
                seed=int(seed),
                **{**fixed, **options},
            )
        elif isinstance(learner, type) and issubclass(learner, Learner):
            built = learner(
                DEFAULT_THETA0 if theta0 is None else theta0, target, seed=int(seed), **options
            )
        else:
            start = DEFAULT_THETA0 if theta0 is None else theta0
            built = make_learner(learner, start, target, seed=int(seed), **options)
        try:
            state = built.state_dict(history=False)
            config = {
                "learner": built.name,
                "learner_class": f"{type(built).__module__}:{type(built).__qualname__}",
                "theta0": built.theta0.tolist(),
                "target": None if built.target is None else built.target.tolist(),
                "seed": int(seed),
                "options": state["config"],
            }
            if prior is not None:
                config["prior"] = {"journal": str(prior.path), "trials": old.n}
            theta = built.ask()
        finally:
            _close(built)
        _new_journal(path, config, old, theta, state, timeout)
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
            session._check_digest(session._pending(), session._history())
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
        return self._pending_number()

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
            history = self._history()
            learner = self._rebuild(pending, history)
            try:
                with np.errstate(over="ignore", invalid="ignore"):  # the learner says why
                    learner.tell(pending.theta, feedback)
                fb = vector(feedback, "feedback")
                state = learner.state_dict(history=False)
                nxt = learner.ask()
            finally:
                _close(learner)
            now = _now()
            grown = history.appended(pending.theta, fb)
            self._append(history, grown, [pending.proposed_at, now])
            self._set_pending(number + 1, nxt, state, grown.digest(), now)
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
            history = self._history()
            learner = self._rebuild(pending, history)
            try:
                learner.retarget(new_target)
                assert learner.target is not None
                state = learner.state_dict(history=False)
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
            self._set_pending(pending.number, nxt, state, history.digest(), _now())
        self.config = config
        self._expected = pending.number
        return nxt

    @property
    def n_prior(self) -> int:
        """How many of the first trials came from an older session (``create(prior=...)``)."""
        return int(self.config.get("prior", {}).get("trials", 0))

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
            history = self._history()
            removed = self._recorded()[-1]
            kept = history.without_last()
            learner = _replayed(self.config, kept, self.path)
            try:
                state = learner.state_dict(history=False)
                _ask_stored(learner, removed.theta, pending - 1, self.path)
            finally:
                _close(learner)
            proposed_at, _ = self._drop_last(history)
            self._set_pending(pending - 1, removed.theta, state, kept.digest(), proposed_at)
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
        return self._rebuild(self._pending(), self._history())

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
    def _rebuild(self, pending: _Pending, history: _Trials) -> Learner:
        """The learner from the pending state and the recorded trials, having asked the pending
        θ again (it must be the stored one, bit for bit)."""
        state = {**pending.state, "thetas": history.thetas, "feedback": history.feedback}
        cls = learner_class(state["learner"], self.config.get("learner_class"))
        try:
            learner = cls.from_state(state)
        except (KeyError, TypeError, ValueError) as exc:
            raise JournalError(f"{self.path} is inconsistent: its learner state ({exc})") from exc
        try:
            _ask_stored(learner, pending.theta, pending.number, self.path)
        except BaseException:
            _close(learner)
            raise
        return learner

    def _load(self, text: Any, what: str) -> Any:
        return _load(text, what, self.path)

    def _one(self, sql: str, params: tuple[Any, ...] = ()) -> Any:
        try:
            return self._conn.execute(sql, params).fetchone()
        except sqlite3.Error as exc:
            raise _journal_error(exc, self.path) from exc

    def _pending_number(self) -> int:
        row = self._one("SELECT trial FROM pending")
        if row is None or type(row[0]) is not int or row[0] < 1:
            raise JournalError(f"{self.path} has no pending trial: the journal is damaged")
        return int(row[0])

    def _pending(self) -> _Pending:
        number = self._pending_number()
        row = self._one("SELECT trial, theta, state, digest, proposed_at FROM pending")
        what, d = f"the theta of trial {number}", len(self.config["theta0"])
        theta = _floats(row[1], 1, _width(row[1], what, self.path, d, 1))
        if not np.isfinite(theta).all():
            raise JournalError(f"{self.path} is damaged: {what} holds a non-finite value")
        state = self._load(row[2], f"the learner state of trial {number}")
        if not isinstance(state, dict):
            raise JournalError(f"{self.path} is damaged: the learner state is not a table")
        return _Pending(number, theta[0], state, str(row[3]), str(row[4]))

    def _history(self) -> _Trials:
        """The recorded trials, joined from their blocks (a damaged block is named)."""
        try:
            rows = self._conn.execute(
                "SELECT block, first, count, thetas, feedback FROM blocks ORDER BY block"
            ).fetchall()
        except sqlite3.Error as exc:
            raise _journal_error(exc, self.path) from exc
        d, m, n = len(self.config["theta0"]), None, 0
        for block, first, count, theta_bytes, fb_bytes in rows:
            what = f"block {block} (trials from {first!r})"
            if first != n + 1 or type(count) is not int or not 1 <= count <= BLOCK:
                raise JournalError(
                    f"{self.path} is inconsistent: {what} does not follow trial {n} with "
                    f"1..{BLOCK} trials (it says {count!r})"
                )
            _width(theta_bytes, f"the thetas of {what}", self.path, d, count)
            m = _width(fb_bytes, f"the feedback of {what}", self.path, m, count)
            n += count
        pending = self._pending_number()
        if pending != n + 1:
            raise JournalError(
                f"{self.path} is inconsistent: {n} trials are recorded but the pending trial "
                f"is {pending}"
            )
        trials = _Trials(
            _floats(b"".join(r[3] for r in rows), n, d),
            _floats(b"".join(r[4] for r in rows), n, m or 0),
            _Block(*rows[-1][:3]) if rows else None,
        )
        for name, values in (("thetas", trials.thetas), ("feedback", trials.feedback)):
            bad = np.flatnonzero(~np.isfinite(values).all(axis=1))
            if bad.size:
                block = next(r for r in rows if r[1] + r[2] > bad[0] + 1)
                raise JournalError(
                    f"{self.path} is damaged: the {name} of block {block[0]} (trials from "
                    f"{block[1]}) holds a non-finite value"
                )
        return trials

    def _recorded(self) -> list[Trial]:
        history = self._history()
        times = self._times()
        target = self._pending().state.get("target") or self.config.get("target")
        goal = np.zeros(history.feedback.shape[1]) if target is None else np.asarray(target)
        distances = row_norms(history.feedback - goal).tolist() if history.n else []
        return [
            Trial(i + 1, history.thetas[i].copy(), history.feedback[i].copy(), dist, times[i][1])
            for i, dist in enumerate(distances)
        ]

    def _times(self) -> list[list[str]]:
        """(proposed_at, recorded_at) of each recorded trial."""
        try:
            rows = self._conn.execute("SELECT block, times FROM blocks ORDER BY block").fetchall()
        except sqlite3.Error as exc:
            raise _journal_error(exc, self.path) from exc
        out: list[list[str]] = []
        for block, text in rows:
            out += self._load(text, f"the times of block {block}")
        return out

    def _append(self, history: _Trials, grown: _Trials, times: list[str]) -> None:
        """Store the trial ``grown`` adds to ``history``: in the last block, or in a new one
        when that is full."""
        last = history.last
        if last is None or last.size == BLOCK:
            block = 0 if last is None else last.block + 1
            self._conn.execute(
                "INSERT INTO blocks VALUES (?, ?, 1, ?, ?, ?)",
                (
                    block,
                    grown.n,
                    _blob(grown.thetas[-1]),
                    _blob(grown.feedback[-1]),
                    _dumps([times]),
                ),
            )
        else:
            self._update_last(grown, last, [*self._last_times(last), times])

    def _drop_last(self, history: _Trials) -> list[str]:
        """Remove the last recorded trial from its block; return its (proposed, recorded) times."""
        last = history.last
        assert last is not None
        times = self._last_times(last)
        if last.size == 1:
            self._conn.execute("DELETE FROM blocks WHERE block = ?", (last.block,))
        else:
            self._update_last(history.without_last(), last, times[:-1])
        return times[-1]

    def _update_last(self, history: _Trials, last: _Block, times: list[list[str]]) -> None:
        """Rewrite block ``last`` as the trials of ``history`` from its first trial on."""
        start = last.first - 1
        self._conn.execute(
            "UPDATE blocks SET count = ?, thetas = ?, feedback = ?, times = ? WHERE block = ?",
            (
                history.n - start,
                _blob(history.thetas[start:]),
                _blob(history.feedback[start:]),
                _dumps(times),
                last.block,
            ),
        )

    def _last_times(self, last: _Block) -> list[list[str]]:
        row = self._one("SELECT times FROM blocks WHERE block = ?", (last.block,))
        times = self._load(row[0], f"the times of block {last.block}")
        if not isinstance(times, list) or len(times) != last.size:
            raise JournalError(f"{self.path} is damaged: the times of block {last.block}")
        return times

    def _set_pending(
        self, number: int, theta: Array, state: dict[str, Any], digest: str, proposed_at: str
    ) -> None:
        self._conn.execute(
            "UPDATE pending SET trial = ?, theta = ?, state = ?, digest = ?, proposed_at = ? "
            "WHERE id = 1",
            (number, _blob(theta), _dumps(state), digest, proposed_at),
        )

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

    def _check_digest(self, pending: _Pending, history: _Trials) -> None:
        """The pending digest must be that of the recorded trials (a changed trial is refused)."""
        if pending.digest != history.digest():
            raise JournalError(
                f"{self.path} is damaged or inconsistent: its recorded trials differ from their "
                "digest (they were changed after they were recorded)"
            )


class _Block(NamedTuple):
    """Where the last block of recorded trials is: its key, first trial and trial count."""

    block: int
    first: int
    size: int


class _Trials(NamedTuple):
    """The recorded trials as arrays (n, d) and (n, m), and the last block that holds them."""

    thetas: Array
    feedback: Array
    last: _Block | None

    @classmethod
    def empty(cls) -> _Trials:
        """No trials (a session without prior trials)."""
        return cls(np.empty((0, 0)), np.empty((0, 0)), None)

    @property
    def n(self) -> int:
        return int(self.thetas.shape[0])

    def appended(self, theta: Array, feedback: Array) -> _Trials:
        """These trials and one more (the block bookkeeping stays that of the stored ones)."""
        fb = feedback.reshape(1, -1)
        rows = np.vstack([self.feedback, fb]) if self.n else fb  # (0, 0) before the first trial
        return _Trials(np.vstack([self.thetas, theta]), rows, self.last)

    def without_last(self) -> _Trials:
        return _Trials(self.thetas[:-1], self.feedback[:-1], self.last)

    def digest(self) -> str:
        """SHA-256 of all recorded θ, then all feedback, as little-endian float64."""
        h = hashlib.sha256(_blob(self.thetas))
        h.update(_blob(self.feedback))
        return h.hexdigest()


class _Pending(NamedTuple):
    """The pending trial: its number, θ, the learner state, the digest, when it was proposed."""

    number: int
    theta: Array
    state: dict[str, Any]
    digest: str
    proposed_at: str


def _blob(values: ArrayLike) -> bytes:
    """Values as little-endian float64 bytes (exact)."""
    return np.ascontiguousarray(values, dtype=_F8).tobytes()


def _width(data: Any, what: str, path: Path, width: int | None, count: int) -> int:
    """The number of float64 columns the bytes ``data`` hold as ``count`` rows (``width``
    if given); anything else is a :class:`JournalError` naming ``what``."""
    size = len(data) if isinstance(data, bytes) else -1
    if width is None and size > 0 and size % (8 * count) == 0:
        width = size // (8 * count)
    if width is None or size != 8 * width * count:
        raise JournalError(f"{path} is damaged: {what} does not hold {count} rows of numbers")
    return width


def _floats(data: bytes, count: int, width: int) -> Array:
    """``count`` rows of ``width`` little-endian float64 values (the size is checked)."""
    return np.frombuffer(data, dtype=_F8).astype(float).reshape(count, width)


def _fresh(config: dict[str, Any], prior: _Trials) -> Learner:
    """The learner as :meth:`Session.create` built it, before its first ``ask`` (from the
    session's prior trials, if it has any)."""
    cls = learner_class(config["learner"], config.get("learner_class"))
    options: Any = make_config(cls.Config, config["options"])
    if not prior.n:
        return cls(config["theta0"], config["target"], seed=config["seed"], config=options)
    return cls.from_history(
        prior.thetas,
        prior.feedback,
        config["target"],
        theta0=config["theta0"],
        seed=config["seed"],
        config=options,
    )


def _replayed(config: dict[str, Any], trials: _Trials, path: Path) -> Learner:
    """The learner of a session with the recorded ``trials``, rebuilt by replaying them (each
    asked θ must be the stored one), its retargets included; it has not asked the next θ."""
    n_prior = int(config.get("prior", {}).get("trials", 0))
    prior = _Trials(trials.thetas[:n_prior], trials.feedback[:n_prior], None)
    learner = _fresh(config, prior)
    retargets = config.get("retargets", [])
    try:
        for i in range(n_prior, trials.n):
            _retarget_before(learner, retargets, i + 1)
            theta = _ask_stored(learner, trials.thetas[i], i + 1, path)
            learner.tell(theta, trials.feedback[i])
        _retarget_before(learner, retargets, trials.n + 1)
    except BaseException:
        _close(learner)
        raise
    return learner


def _retarget_before(learner: Learner, retargets: list[Any], number: int) -> None:
    """Replay the retargets a journal holds for the trial ``number``."""
    for at, target in retargets:
        if at == number:
            learner.retarget(target)


def _registered(name: str) -> tuple[type[Learner], dict[str, Any]]:
    """The class and fixed hyper-parameters of the registry's learner ``name``."""
    entry = learner_entry(name)
    return entry.cls, entry.options


def _prior_trials(prior: Session, theta0: ArrayLike | None, target: ArrayLike | None) -> _Trials:
    """The recorded trials of ``prior``, refused if it has none or another task shape."""
    trials = prior._history()
    if not trials.n:
        raise ValueError(f"{prior.path} has no recorded trial to start from")
    d, m = trials.thetas.shape[1], trials.feedback.shape[1]
    for name, value, size in (("theta0", theta0, d), ("target", target, m)):
        if value is not None and np.size(value) != size:
            raise ValueError(
                f"{prior.path} is another task's journal: its trials have {size} values of "
                f"{'θ' if name == 'theta0' else 'feedback'}, the new {name} has {np.size(value)}"
            )
    return _Trials(trials.thetas, trials.feedback, None)


def _ask_stored(learner: Learner, theta: Array, number: int, path: Path) -> Array:
    """Ask ``learner``; the θ must be the stored θ of trial ``number``, bit for bit."""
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


def _close(learner: Any) -> None:
    """End a learner's worker thread, if it has one (DFO-LS)."""
    close = getattr(learner, "close", None)
    if callable(close):
        close()


def upgrade_journal(path: str | os.PathLike[str], *, timeout: float = 5.0) -> Path:
    """Convert a journal of format 1 (a learner state on every row) or 2 (a trial per row, as
    JSON text) to the current format.

    The learner is rebuilt by replaying the recorded trials (each asked θ must be the stored
    one, so a changed trial is refused); the new journal replaces the old file atomically, and
    the old file is kept as ``PATH.formatN``. Returns the kept old file.
    """
    path = Path(path)
    conn = _connect(path, timeout, create=False)
    try:
        version = conn.execute("SELECT name, version FROM archer_format").fetchall()
        if version not in ([(FORMAT_NAME, 1)], [(FORMAT_NAME, 2)]):
            raise JournalError(f"{path} is not a session journal of format 1 or 2 ({version!r})")
        config = _load(conn.execute("SELECT config FROM session").fetchone()[0], "config", path)
        rows = conn.execute(
            "SELECT trial, theta, feedback, proposed_at, recorded_at FROM trials ORDER BY trial"
        ).fetchall()
    except sqlite3.Error as exc:
        raise _journal_error(exc, path) from exc
    finally:
        conn.close()
    backup = path.with_name(f"{path.name}.format{version[0][1]}")
    if backup.exists():
        raise FileExistsError(f"cannot upgrade {path}: {backup} already exists")
    if Path(f"{path}-wal").exists():
        raise JournalError(f"cannot upgrade {path}: another process has it open; try again")
    *recorded, pending = rows

    def values(index: int, what: str, of: list[Any]) -> Array:
        return np.array([_load(r[index], f"the {what} of trial {r[0]}", path) for r in of])

    d = len(config["theta0"])
    trials = _Trials(
        values(1, "theta", recorded).reshape(len(recorded), d),
        values(2, "feedback", recorded).reshape(len(recorded), -1),
        None,
    )
    theta = values(1, "theta", [pending]).reshape(d)
    learner = _replayed(config, trials, path)
    try:
        state = learner.state_dict(history=False)
        _ask_stored(learner, theta, pending[0], path)
    finally:
        _close(learner)
    times = [[r[3], r[4]] for r in recorded]
    os.link(path, backup)
    _new_journal(path, config, trials, theta, state, timeout, times=times, replace=True)
    return backup


def _new_journal(
    path: Path,
    config: dict[str, Any],
    recorded: _Trials,
    theta: Array,
    state: dict[str, Any],
    timeout: float,
    *,
    times: list[list[str]] | None = None,
    replace: bool = False,
) -> None:
    """Write a complete journal under a temporary name, then move it into place atomically.

    ``recorded`` holds the recorded trials and ``times`` their (proposed_at, recorded_at)
    (default: now); ``theta`` and ``state`` are the pending trial's. Without ``replace`` an
    existing ``path`` is never replaced (another process created the session meanwhile).
    """
    now = _now()
    times = [[now, now]] * recorded.n if times is None else times
    blocks = [
        (
            k,
            start + 1,
            min(BLOCK, recorded.n - start),
            _blob(recorded.thetas[start : start + BLOCK]),
            _blob(recorded.feedback[start : start + BLOCK]),
            _dumps(times[start : start + BLOCK]),
        )
        for k, start in enumerate(range(0, recorded.n, BLOCK))
    ]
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
                conn.execute("INSERT INTO session VALUES (1, ?, ?)", (_dumps(config), now))
                conn.executemany("INSERT INTO blocks VALUES (?, ?, ?, ?, ?, ?)", blocks)
                conn.execute(
                    "INSERT INTO pending VALUES (1, ?, ?, ?, ?, ?)",
                    (recorded.n + 1, _blob(theta), _dumps(state), recorded.digest(), now),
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
    if version in (1, 2):
        why = "grew quadratically" if version == 1 else "was read a row per trial"
        raise JournalError(
            f"{path} is a session journal of format {version} (an older archer, whose journal "
            f"{why}); convert it with 'archer session upgrade {path}' (the old file is kept "
            "next to it)"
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
    if "malformed" in text or "corrupt" in text or "decode" in text:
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
