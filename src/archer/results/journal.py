"""In-the-loop sessions that never lose a trial: an SQLite journal per session.

A real trial costs minutes, so every trial is committed to the journal before anything else
happens. The journal (Python's ``sqlite3``, WAL mode, ``synchronous=FULL``) holds:

* ``archer_format``: the name ``archer-session`` and the format version; a journal of another
  name or version is refused, never misread;
* ``session``: how the learner was built (name, θ₀, target, seed, hyper-parameters);
* ``trials``: one row per trial: the θ shown, the learner's full state right after it proposed
  that θ (``Learner.state_dict()``, RNG included) and, once recorded, the feedback.

All rows but the last carry feedback; the last is the *pending* trial, the θ to execute next.
The pending θ is stored before it is returned, so asking again shows the same θ, and
:meth:`Session.record` stores the feedback, the learner's next θ and its state in one
transaction. Killing the process at any moment leaves either the old or the new journal, and
a resumed session continues from the stored state: its next θ is bit-identical to the one an
uninterrupted session would have shown.

Writers take the write lock first (``BEGIN IMMEDIATE``) and check that the trial they record is
still the pending one, so of two processes recording at once one wins and the other gets a
:class:`JournalConflict`.
"""

from __future__ import annotations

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

from archer._validation import Array, positive
from archer.learners.base import Best, Learner
from archer.learners.registry import learner_class, learner_entry
from archer.results.export import refuse_same_file, write_trials_csv
from archer.results.store import TrialRow
from archer.tasks.geometry import DEFAULT_THETA0

FORMAT_NAME = "archer-session"
FORMAT_VERSION = 1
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
    state TEXT NOT NULL,
    proposed_at TEXT NOT NULL,
    feedback TEXT,
    recorded_at TEXT
);
"""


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
        self.config: dict[str, Any] = json.loads(self._one("SELECT config FROM session")[0])
        self._expected = self._pending()[0]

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
        kind, fixed = (learner, {}) if isinstance(learner, type) else _registered(learner)
        old = [] if prior is None else _prior_trials(prior, theta0, target)
        if old:
            thetas, feedback = np.array([t.theta for t in old]), np.array([t.feedback for t in old])
            built = kind.from_history(
                thetas, feedback, target, theta0=theta0, seed=int(seed), **{**fixed, **options}
            )
        else:
            start = DEFAULT_THETA0 if theta0 is None else theta0
            built = kind(start, target, seed=int(seed), **{**fixed, **options})
        config = {
            "learner": built.name,
            "learner_class": f"{type(built).__module__}:{type(built).__qualname__}",
            "theta0": built.theta0.tolist(),
            "target": None if built.target is None else built.target.tolist(),
            "seed": int(seed),
            "options": built.state_dict()["config"],
        }
        if prior is not None:
            config["prior"] = {"journal": str(prior.path), "trials": len(old)}
        loaded = built.state_dict()
        theta = built.ask()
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
                    conn.executemany(  # the prior trials, recorded when the old session was
                        "INSERT INTO trials VALUES (?, ?, ?, ?, ?, ?)",
                        _prior_rows(old, _dumps(loaded)),
                    )
                    conn.execute(
                        "INSERT INTO trials (trial, theta, state, proposed_at) VALUES (?, ?, ?, ?)",
                        (len(old) + 1, _dumps(theta.tolist()), _dumps(built.state_dict()), _now()),
                    )
            finally:
                conn.close()
            os.link(tmp, path)  # atomic: fails if another process created the session meanwhile
            _fsync_folder(path.parent)
        finally:
            for leftover in leftovers:
                leftover.unlink(missing_ok=True)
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
        return self._pending()[0]

    def next_theta(self) -> Array:
        """The θ to execute next; the same θ until a feedback is recorded for it."""
        trial, theta, _ = self._pending()
        self._expected = trial
        return theta

    def record(self, feedback: ArrayLike, *, trial: int | None = None) -> Array:
        """Store the feedback of the pending trial and return the next θ (already stored).

        Args:
            feedback: what the pending θ produced, e.g. the (x, y) hit relative to the centre.
            trial: the trial this feedback belongs to; default the pending trial this object
                last saw. If another process has recorded it meanwhile, nothing is written.

        Raises:
            JournalConflict: the pending trial is no longer ``trial``.
            ValueError: the feedback is not finite or has the wrong size (nothing is written).
        """
        expected = self._expected if trial is None else trial
        with self._write():
            number, theta, state = self._pending()
            if number != expected and expected < number and expected >= 1:
                done = self._recorded()[expected - 1]
                raise JournalConflict(
                    f"trial {expected} is already recorded (hit {done.feedback.tolist()}); the "
                    f"pending trial is {number}: nothing written"
                )
            _check_expected("record", expected, number, number)
            learner = self._rebuild(state)
            learner.tell(theta, feedback)
            fb = learner.history.feedback[-1]
            nxt = learner.ask()
            self._conn.execute(
                "UPDATE trials SET feedback = ?, recorded_at = ? WHERE trial = ?",
                (_dumps(fb.tolist()), _now(), number),
            )
            self._conn.execute(
                "INSERT INTO trials (trial, theta, state, proposed_at) VALUES (?, ?, ?, ?)",
                (number + 1, _dumps(nxt.tolist()), _dumps(learner.state_dict()), _now()),
            )
        self._expected = number + 1
        return nxt

    def retarget(self, new_target: ArrayLike) -> Array:
        """Aim at ``new_target`` from the pending trial on; return its new θ (already stored).

        The learner keeps every trial and its model (:meth:`Learner.retarget`); the pending θ,
        proposed for the old target and not yet executed, is replaced.

        Raises:
            ValueError: the target is not finite or not of the feedback's size (nothing is
                written).
            TypeError: the learner cannot be aimed anew.
        """
        with self._write():
            number, _, state = self._pending()
            learner = self._rebuild(state)
            learner.retarget(new_target)
            nxt = learner.ask()
            self._conn.execute(
                "UPDATE trials SET theta = ?, state = ?, proposed_at = ? WHERE trial = ?",
                (_dumps(nxt.tolist()), _dumps(learner.state_dict()), _now(), number),
            )
        self._expected = number
        return nxt

    @property
    def n_prior(self) -> int:
        """How many of the first trials came from an older session (``create(prior=...)``)."""
        return int(self.config.get("prior", {}).get("trials", 0))

    def undo(self, *, trial: int | None = None) -> Trial:
        """Remove the last recorded trial; its θ becomes the pending θ again.

        Args:
            trial: the trial to remove; default the last one. Anything else is refused.

        Returns:
            The removed trial.
        """
        with self._write():
            pending = self._pending()[0]
            if pending == 1:
                raise ValueError(f"nothing to undo in {self.path}: no trial has been recorded yet")
            if pending - 1 <= self.n_prior:
                raise ValueError(
                    f"nothing to undo in {self.path}: trial {pending - 1} is a prior trial of "
                    f"{self.config['prior']['journal']}"
                )
            _check_expected("undo", pending - 1 if trial is None else trial, pending - 1, pending)
            removed = self._recorded()[-1]
            self._conn.execute("DELETE FROM trials WHERE trial = ?", (pending,))
            self._conn.execute(
                "UPDATE trials SET feedback = NULL, recorded_at = NULL WHERE trial = ?",
                (pending - 1,),
            )
        self._expected = pending - 1
        return removed

    # ------------------------------------------------------------------ what is stored
    @property
    def learner_name(self) -> str:
        """The learner's name (``"archer"``, ``"power"``)."""
        return str(self.config["learner"])

    def learner(self) -> Learner:
        """A learner rebuilt from the journal (its next ``ask()`` follows the pending θ)."""
        return self._rebuild(self._pending()[2])

    @property
    def trials(self) -> list[Trial]:
        """Every recorded trial, in order."""
        return self._recorded()

    @property
    def best(self) -> Best | None:
        """The recorded trial closest to the target, or ``None`` before the first record."""
        return self.learner().best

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

    def _rebuild(self, state: dict[str, Any]) -> Learner:
        cls = learner_class(state["learner"], self.config.get("learner_class"))
        return cls.from_state(state)

    # ------------------------------------------------------------------ internals
    def _one(self, sql: str, params: tuple[Any, ...] = ()) -> Any:
        try:
            return self._conn.execute(sql, params).fetchone()
        except sqlite3.Error as exc:
            raise _journal_error(exc, self.path) from exc

    def _pending(self) -> tuple[int, Array, dict[str, Any]]:
        row = self._one(
            "SELECT trial, theta, state FROM trials WHERE feedback IS NULL ORDER BY trial"
        )
        if row is None:
            raise JournalError(f"{self.path} has no pending trial: the journal is damaged")
        return int(row[0]), np.array(json.loads(row[1]), dtype=float), json.loads(row[2])

    def _recorded(self) -> list[Trial]:
        try:
            rows = self._conn.execute(
                "SELECT trial, theta, feedback, recorded_at FROM trials "
                "WHERE feedback IS NOT NULL ORDER BY trial"
            ).fetchall()
        except sqlite3.Error as exc:
            raise _journal_error(exc, self.path) from exc
        target = self._pending()[2]["target"]
        out = []
        for number, theta, feedback, recorded_at in rows:
            fb = np.array(json.loads(feedback), dtype=float)
            distance = float(np.linalg.norm(fb - np.asarray(target, dtype=float)))
            out.append(
                Trial(
                    int(number), np.array(json.loads(theta), dtype=float), fb, distance, recorded_at
                )
            )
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
        """The pending state's history must be exactly the recorded trials, in order."""
        state = self._pending()[2]
        trials = self._recorded()
        numbers = [t.trial for t in trials]
        same = (
            numbers == list(range(1, len(trials) + 1))
            and state["thetas"] == [t.theta.tolist() for t in trials]
            and state["feedback"] == [t.feedback.tolist() for t in trials]
        )
        if not same:
            raise JournalError(
                f"{self.path} is inconsistent: the stored learner state does not match its trials"
            )


def _prior_rows(old: list[Trial], state: str) -> list[tuple[Any, ...]]:
    """Rows of ``trials`` for the prior trials: θ, the state they load into, times, feedback."""
    return [
        (
            i + 1,
            _dumps(t.theta.tolist()),
            state,
            t.recorded_at,
            _dumps(t.feedback.tolist()),
            t.recorded_at,
        )
        for i, t in enumerate(old)
    ]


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


def _journal_error(exc: sqlite3.Error, path: Path) -> JournalError:
    text = str(exc)
    if "locked" in text or "busy" in text:
        return JournalError(f"{path} is locked by another process; try again ({text})")
    if "not a database" in text:
        return JournalError(f"{path} is not an archer session journal ({text})")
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
