"""The results store: one SQLite file per study run, written by every command that runs sessions.

``archer sweep``, ``archer benchmark``, ``archer n-sweep`` and ``archer reproduce`` all write this
one format, and ``archer report`` / ``archer export`` read any of them. Tables:

- ``meta``: the format (``archer-results``) and its version, the study's name, its normalised
  config (JSON) and the config's SHA-256 hash, and JSON notes (e.g. learners skipped).
- ``sessions``: one row per finished session: its grid cell (learner and task labels, registry
  names, options), its session index and seeds, how it ended, its summary (first hit and best
  distance on the truth, the learner's safeguard counters); ``timings`` holds its wall time
  apart, so that everything else depends on the config alone.
- ``trials``: one row per trial (:class:`TrialRow`): θ and feedback (JSON lists of exact floats;
  feedback ``NULL`` for a failed trial), the learner's distance, the noise-free distance of the
  commanded θ, whether the shot reached, and the safeguards that fired while it was proposed.

Rules, the same for every writer:

- a file is checked *before* anything is created in it: an existing file that is not a results
  store of this version is refused with one line naming it (a session journal, a store of an
  older archer, any other file) and is left byte for byte unchanged;
- a store is bound to one config (by hash); another config is refused before any work;
- a session and all its trials are written in one transaction (``BEGIN IMMEDIATE``, WAL,
  ``synchronous=NORMAL``), so ``kill -9`` at any moment leaves only complete sessions; rows are
  never updated or deleted;
- a writer turns the file back into a single self-contained file when it closes (the WAL is
  checkpointed), so a finished store can be copied and read anywhere.
"""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

FORMAT_NAME = "archer-results"
FORMAT_VERSION = 2
SQLITE_MAGIC = b"SQLite format 3\x00"

SCHEMA = """
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE sessions (
    session INTEGER PRIMARY KEY,
    learner TEXT NOT NULL,
    learner_name TEXT NOT NULL,
    learner_options TEXT NOT NULL,
    task TEXT NOT NULL,
    preset TEXT NOT NULL,
    task_options TEXT NOT NULL,
    seed_index INTEGER NOT NULL,
    seed TEXT NOT NULL,
    trials INTEGER NOT NULL,
    stop_reason TEXT NOT NULL,
    success_radius REAL NOT NULL,
    first_hit INTEGER,
    best_distance REAL NOT NULL,
    final_distance REAL NOT NULL,
    max_theta_norm REAL NOT NULL,
    counters TEXT NOT NULL
);
CREATE TABLE timings (
    session INTEGER PRIMARY KEY REFERENCES sessions(session),
    wall_s REAL NOT NULL
);
CREATE TABLE trials (
    session INTEGER NOT NULL REFERENCES sessions(session),
    trial INTEGER NOT NULL,
    theta TEXT NOT NULL,
    feedback TEXT,
    distance REAL,
    true_distance REAL,
    reached INTEGER NOT NULL,
    events TEXT NOT NULL,
    PRIMARY KEY (session, trial)
);
"""

SESSION_COLUMNS = (
    "session",
    "learner",
    "learner_name",
    "learner_options",
    "task",
    "preset",
    "task_options",
    "seed_index",
    "seed",
    "trials",
    "stop_reason",
    "success_radius",
    "first_hit",
    "best_distance",
    "final_distance",
    "max_theta_norm",
    "counters",
)


class StoreError(ValueError):
    """A file that cannot be used as a results store: another kind, version or config."""


class TrialRow(NamedTuple):
    """One trial, as every archer file stores and exports it (the store, the session journal).

    Attributes:
        session: the session it belongs to (an index, or a journal's name).
        trial: 1-based trial number within the session.
        theta: the commanded θ.
        feedback: what the learner was told, or ``None`` for a failed trial.
        distance: ‖feedback − target‖, or ``None`` for a failed trial.
        true_distance: the noise-free distance of the commanded θ, ``None`` where unknown.
        reached: whether the shot produced a real outcome.
        events: the safeguards that fired while the learner proposed this trial.
    """

    session: int | str
    trial: int
    theta: tuple[float, ...]
    feedback: tuple[float, ...] | None
    distance: float | None
    true_distance: float | None
    reached: bool
    events: tuple[str, ...]


@dataclass(frozen=True)
class SessionRecord:
    """What one finished session adds to a store: its ``sessions`` row and its trial rows."""

    session: dict[str, Any]
    trials: list[TrialRow]


def json_floats(values: Iterable[float]) -> str:
    """A JSON list of floats, exact (``repr``) and five times faster than ``json.dumps``."""
    return "[" + ", ".join(map(repr, values)) + "]"


class ResultsStore:
    """An open results store; use :func:`open_results` or the context manager.

    Args:
        path: the SQLite file.
        create: create the file if it does not exist (writers); readers need an existing one.
        readonly: open for reading only (``archer report``, ``archer export``).
    """

    def __init__(self, path: str | Path, *, create: bool = False, readonly: bool = False) -> None:
        self.path = Path(path)
        self.readonly = readonly
        exists = self.path.exists()
        if not exists and not create:
            raise StoreError(f"no results store at {str(self.path)!r}")
        if exists:
            _check_header(self.path)
        elif not self.path.parent.is_dir():
            raise OSError(
                f"cannot create {str(self.path)!r}: folder {str(self.path.parent)!r} is missing"
            )
        if exists:
            self._check_format()
        mode = "ro" if readonly else ("rw" if exists else "rwc")
        self.conn = self._connect(f"mode={mode}")
        self._writing = False
        if not exists:
            try:
                self._create()
            except BaseException:
                self.conn.close()
                raise

    def _connect(self, query: str) -> sqlite3.Connection:
        try:
            return sqlite3.connect(
                f"{self.path.resolve().as_uri()}?{query}",
                uri=True,
                isolation_level=None,
                timeout=30.0,
            )
        except sqlite3.Error as exc:
            raise StoreError(f"cannot open {str(self.path)!r}: {exc}") from exc

    # ------------------------------------------------------------------ opening
    def _create(self) -> None:
        with self._transaction() as conn:
            for statement in SCHEMA.split(";"):
                if statement.strip():
                    conn.execute(statement)
            conn.executemany(
                "INSERT INTO meta VALUES (?, ?)",
                [("format", FORMAT_NAME), ("version", str(FORMAT_VERSION))],
            )

    def _check_format(self) -> None:
        """Refuse, with one line, any SQLite file that is not a results store of this version.

        The check reads the file as immutable (no lock, no WAL or shared-memory file created),
        so a refused file is left exactly as it was; a file whose WAL exists (a writer is at
        work, or was killed) is read through its WAL instead.
        """
        wal = Path(f"{self.path}-wal").exists()
        conn = self._connect("mode=ro" if wal else "mode=ro&immutable=1")
        try:
            tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master")}
            meta = dict(conn.execute("SELECT key, value FROM meta")) if "meta" in tables else {}
        except sqlite3.DatabaseError as exc:
            raise StoreError(f"{str(self.path)!r} is not an archer results store ({exc})") from exc
        finally:
            conn.close()
        if "archer_format" in tables:
            raise StoreError(
                f"{str(self.path)!r} is an archer session journal, not a results store; "
                "use 'archer session export' to read it"
            )
        if meta.get("format") != FORMAT_NAME:
            if "sessions" in tables and "meta" in tables:
                raise StoreError(
                    f"{str(self.path)!r} was written by an older archer (results format 1); "
                    "run the command again into a new store"
                )
            raise StoreError(f"{str(self.path)!r} is not an archer results store")
        if meta.get("version") != str(FORMAT_VERSION):
            raise StoreError(
                f"{str(self.path)!r} has results format {meta.get('version')!r}; this archer "
                f"reads format {FORMAT_VERSION} only"
            )

    def __enter__(self) -> ResultsStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _start_writing(self) -> None:
        """WAL and its durability for the writer, set only once the file is known to be ours."""
        if self.readonly:
            raise StoreError(f"{str(self.path)!r} is open for reading only")
        if not self._writing:
            self.conn.execute("PRAGMA journal_mode=WAL")
            self.conn.execute("PRAGMA synchronous=NORMAL")
            self._writing = True

    def close(self) -> None:
        """Close the store; a writer first folds the WAL back into the file."""
        try:
            if self._writing:
                self.conn.execute("PRAGMA journal_mode=DELETE")
        except sqlite3.Error:  # another connection still reads it: the WAL stays, safely
            pass
        finally:
            self.conn.close()

    @contextmanager
    def _transaction(self) -> Iterator[sqlite3.Connection]:
        self.conn.execute("BEGIN IMMEDIATE")
        try:
            yield self.conn
        except BaseException:
            self.conn.execute("ROLLBACK")
            raise
        self.conn.execute("COMMIT")

    # ------------------------------------------------------------------ config
    def meta(self) -> dict[str, str]:
        """The ``meta`` table as a dict."""
        return dict(self.conn.execute("SELECT key, value FROM meta").fetchall())

    def claim(self, name: str, config: Mapping[str, Any], config_hash: str) -> None:
        """Bind a new store to this config, or check that an existing one was written by it.

        Raises:
            StoreError: the store holds another config (nothing is written then).
        """
        meta = self.meta()
        if "config_hash" not in meta:
            self._start_writing()
            with self._transaction() as conn:
                rows = {
                    "name": name,
                    "config": json.dumps(config, sort_keys=True),
                    "config_hash": config_hash,
                }
                conn.executemany("INSERT INTO meta VALUES (?, ?)", rows.items())
            return
        if meta["config_hash"] != config_hash:
            raise StoreError(
                f"the store {str(self.path)!r} holds another config (study "
                f"{meta.get('name')!r}, hash {meta['config_hash'][:12]}; this config has "
                f"{config_hash[:12]}); use another store or output folder"
            )
        self._start_writing()

    def config(self) -> dict[str, Any]:
        """The normalised config the store was written by."""
        meta = self.meta()
        if "config" not in meta:
            raise StoreError(f"the store {str(self.path)!r} holds no study yet")
        config: dict[str, Any] = json.loads(meta["config"])
        return config

    def note(self, key: str, value: Any) -> None:
        """Store a JSON note under ``note:KEY`` (e.g. the learners a run skipped)."""
        self._start_writing()
        with self._transaction() as conn:
            conn.execute(
                "INSERT OR REPLACE INTO meta VALUES (?, ?)",
                (f"note:{key}", json.dumps(value, sort_keys=True)),
            )

    def notes(self) -> dict[str, Any]:
        """Every note, by key."""
        return {
            k.removeprefix("note:"): json.loads(v)
            for k, v in self.meta().items()
            if k.startswith("note:")
        }

    # ------------------------------------------------------------------ sessions
    def done(self) -> set[int]:
        """Indices of the sessions already stored."""
        return {row[0] for row in self.conn.execute("SELECT session FROM sessions")}

    def count(self) -> int:
        """How many sessions are stored."""
        return int(self.conn.execute("SELECT count(*) FROM sessions").fetchone()[0])

    def write(self, records: Sequence[SessionRecord]) -> None:
        """Store finished sessions and all their trials in one transaction."""
        session_sql = (
            f"INSERT INTO sessions ({', '.join(SESSION_COLUMNS)}) "
            f"VALUES ({', '.join('?' * len(SESSION_COLUMNS))})"
        )
        trial_sql = f"INSERT INTO trials VALUES ({', '.join('?' * len(TrialRow._fields))})"
        self._start_writing()
        try:
            with self._transaction() as conn:
                for record in records:
                    conn.execute(session_sql, [record.session[c] for c in SESSION_COLUMNS])
                    conn.executemany(trial_sql, [_trial_values(t) for t in record.trials])
                    conn.execute(
                        "INSERT INTO timings VALUES (?, ?)",
                        (record.session["session"], record.session.get("wall_s", 0.0)),
                    )
        except sqlite3.IntegrityError as exc:
            raise StoreError(
                f"a session is already in {str(self.path)!r} ({exc}): is another run writing "
                "this store? Nothing was overwritten"
            ) from exc

    def sessions(self) -> list[dict[str, Any]]:
        """Every stored session row with its ``wall_s``, by session index (JSON decoded)."""
        columns = ", ".join(f"s.{c}" for c in SESSION_COLUMNS)
        cursor = self.conn.execute(
            f"SELECT {columns}, t.wall_s FROM sessions s LEFT JOIN timings t USING (session) "
            "ORDER BY s.session"
        )
        rows = []
        for values in cursor:
            row = dict(zip((*SESSION_COLUMNS, "wall_s"), values, strict=True))
            for key in ("learner_options", "task_options", "seed", "counters"):
                row[key] = json.loads(row[key])
            rows.append(row)
        return rows

    def trials(self, session: int | None = None) -> Iterator[TrialRow]:
        """Every stored trial (or those of one session), by session then trial."""
        sql = "SELECT * FROM trials"
        params: tuple[Any, ...] = ()
        if session is not None:
            sql += " WHERE session = ?"
            params = (session,)
        for row in self.conn.execute(sql + " ORDER BY session, trial", params):
            yield TrialRow(
                row[0],
                row[1],
                tuple(json.loads(row[2])),
                None if row[3] is None else tuple(json.loads(row[3])),
                row[4],
                row[5],
                bool(row[6]),
                tuple(e for e in row[7].split(";") if e),
            )

    def column(self, name: str) -> dict[int, list[Any]]:
        """Per session, one numeric trial column (``distance`` or ``true_distance``) in order."""
        if name not in ("distance", "true_distance", "reached"):
            raise ValueError(f"column must be distance, true_distance or reached, got {name!r}")
        out: dict[int, list[Any]] = {}
        for session, value in self.conn.execute(
            f"SELECT session, {name} FROM trials ORDER BY session, trial"
        ):
            out.setdefault(session, []).append(value)
        return out


def _trial_values(row: TrialRow) -> tuple[Any, ...]:
    return (
        row.session,
        row.trial,
        json_floats(row.theta),
        None if row.feedback is None else json_floats(row.feedback),
        row.distance,
        row.true_distance,
        int(row.reached),
        ";".join(row.events),
    )


def _check_header(path: Path) -> None:
    """Refuse a file that is not SQLite at all, reading only its first 16 bytes."""
    if path.is_dir():
        raise StoreError(f"{str(path)!r} is a folder, not a results store")
    try:
        with open(path, "rb") as handle:
            head = handle.read(len(SQLITE_MAGIC))
    except OSError as exc:
        raise OSError(f"cannot read {str(path)!r}: {exc.strerror or exc}") from exc
    if head != SQLITE_MAGIC:
        raise StoreError(f"{str(path)!r} is not an archer results store (not an SQLite file)")


def open_results(path: str | Path) -> ResultsStore:
    """Open an existing results store for reading (any command's output)."""
    return ResultsStore(path, readonly=True)
