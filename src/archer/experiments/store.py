"""The sweep's results store: one SQLite file (WAL), one row per session and one per trial.

- ``meta``: the sweep's name, its normalised config (JSON) and the config's hash.
- ``sessions``: one row per finished session: its grid cell, seed, config hash and summary.
- ``trials``: one row per trial: θ, feedback (JSON lists, exact floats), the learner's distance,
  the noise-free distance of the commanded θ, ``reached`` and the safeguards that fired.

A session and all its trials are written in one transaction, so a crash or ``kill -9`` at any
moment leaves every finished session complete and no half session. Nothing is ever updated or
deleted: a store written by another config is refused before anything is written to it.
"""

from __future__ import annotations

import csv
import json
import sqlite3
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from archer.experiments.storage import atomic_write

SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS sessions (
    session INTEGER PRIMARY KEY,
    learner TEXT NOT NULL,
    learner_name TEXT NOT NULL,
    learner_options TEXT NOT NULL,
    task TEXT NOT NULL,
    variant TEXT NOT NULL,
    task_options TEXT NOT NULL,
    seed_index INTEGER NOT NULL,
    seed TEXT NOT NULL,
    config_hash TEXT NOT NULL,
    trials INTEGER NOT NULL,
    stop_reason TEXT NOT NULL,
    success_radius REAL NOT NULL,
    first_hit INTEGER,
    best_distance REAL NOT NULL,
    final_distance REAL NOT NULL,
    counters TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS trials (
    session INTEGER NOT NULL REFERENCES sessions(session),
    trial INTEGER NOT NULL,
    theta TEXT NOT NULL,
    feedback TEXT NOT NULL,
    distance REAL NOT NULL,
    true_distance REAL NOT NULL,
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
    "variant",
    "task_options",
    "seed_index",
    "seed",
    "config_hash",
    "trials",
    "stop_reason",
    "success_radius",
    "first_hit",
    "best_distance",
    "final_distance",
    "counters",
)
TRIAL_COLUMNS = (
    "session",
    "trial",
    "theta",
    "feedback",
    "distance",
    "true_distance",
    "reached",
    "events",
)


@dataclass(frozen=True)
class SessionRecord:
    """What a finished session adds to the store: its ``sessions`` row and its ``trials`` rows."""

    session: dict[str, Any]
    trials: list[tuple[Any, ...]]


class SweepStore:
    """An open results store. Use as a context manager, or call :meth:`close`.

    Args:
        path: the SQLite file; created (with its folder) if missing.
        readonly: open an existing store for reading only (``archer report``).
    """

    def __init__(self, path: str | Path, *, readonly: bool = False) -> None:
        self.path = Path(path)
        if readonly and not self.path.is_file():
            raise OSError(f"no results store at {str(self.path)!r}")
        if not readonly:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        uri = f"file:{self.path.resolve()}?mode={'ro' if readonly else 'rwc'}"
        try:
            self.conn = sqlite3.connect(uri, uri=True, isolation_level=None, timeout=30.0)
            if not readonly:
                self.conn.execute("PRAGMA journal_mode=WAL")
                self.conn.execute("PRAGMA synchronous=NORMAL")
                self.conn.executescript(SCHEMA)
            self.conn.execute("SELECT count(*) FROM sessions").fetchone()
        except sqlite3.DatabaseError as exc:
            raise ValueError(f"{str(self.path)!r} is not an archer results store: {exc}") from exc

    def __enter__(self) -> SweepStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the connection (the file stays consistent whether or not this runs)."""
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
        """The ``meta`` table as a dict (empty for a new store)."""
        return dict(self.conn.execute("SELECT key, value FROM meta").fetchall())

    def claim(self, name: str, config: Mapping[str, Any], config_hash: str) -> None:
        """Bind a new store to this config, or check that an existing one was written by it.

        Raises:
            ValueError: the store holds another config (nothing is written then).
        """
        with self._transaction() as conn:
            meta = dict(conn.execute("SELECT key, value FROM meta").fetchall())
            if not meta:
                rows = {
                    "name": name,
                    "config": json.dumps(config, sort_keys=True),
                    "config_hash": config_hash,
                    "schema": "1",
                }
                conn.executemany("INSERT INTO meta VALUES (?, ?)", rows.items())
                return
        if meta.get("config_hash") != config_hash:
            raise ValueError(
                f"the store {str(self.path)!r} was written by another config (sweep "
                f"{meta.get('name')!r}, hash {meta.get('config_hash', '?')[:12]}, this config "
                f"has {config_hash[:12]}); use another --store or restore that config"
            )

    def config(self) -> dict[str, Any]:
        """The normalised config the store was written by."""
        meta = self.meta()
        if "config" not in meta:
            raise ValueError(f"the store {str(self.path)!r} holds no sweep yet")
        config: dict[str, Any] = json.loads(meta["config"])
        return config

    # ------------------------------------------------------------------ sessions
    def done(self) -> set[int]:
        """Indices of the sessions already stored."""
        return {row[0] for row in self.conn.execute("SELECT session FROM sessions")}

    def write(self, records: Sequence[SessionRecord]) -> None:
        """Store finished sessions and all their trials in one transaction."""
        session_sql = (
            f"INSERT INTO sessions ({', '.join(SESSION_COLUMNS)}) "
            f"VALUES ({', '.join('?' * len(SESSION_COLUMNS))})"
        )
        trial_sql = f"INSERT INTO trials VALUES ({', '.join('?' * len(TRIAL_COLUMNS))})"
        try:
            with self._transaction() as conn:
                for record in records:
                    conn.execute(session_sql, [record.session[c] for c in SESSION_COLUMNS])
                    conn.executemany(trial_sql, record.trials)
        except sqlite3.IntegrityError as exc:
            raise ValueError(
                f"a session is already in {str(self.path)!r} ({exc}): is another sweep writing "
                "this store? Nothing was overwritten"
            ) from exc

    def sessions(self) -> list[dict[str, Any]]:
        """Every stored session row, by session index."""
        cursor = self.conn.execute(
            f"SELECT {', '.join(SESSION_COLUMNS)} FROM sessions ORDER BY session"
        )
        return [dict(zip(SESSION_COLUMNS, row, strict=True)) for row in cursor]

    def trials(self) -> list[tuple[Any, ...]]:
        """Every stored trial row, by session then trial."""
        return list(self._trial_rows())

    def true_distances(self) -> dict[int, list[float]]:
        """Per session, the noise-free distance of each trial, in trial order."""
        out: dict[int, list[float]] = {}
        cursor = self.conn.execute(
            "SELECT session, true_distance FROM trials ORDER BY session, trial"
        )
        for session, value in cursor:
            out.setdefault(session, []).append(value)
        return out

    def _trial_rows(self) -> Iterator[tuple[Any, ...]]:
        yield from self.conn.execute(
            f"SELECT {', '.join(TRIAL_COLUMNS)} FROM trials ORDER BY session, trial"
        )

    def export_csv(self, path: str | Path) -> int:
        """Write one CSV row per trial (θ and feedback split into columns); return the row count.

        Columns: the session's cell (learner, learner_options, task, task_options, seed_index),
        then session, trial, theta_1.., feedback_1.., distance, true_distance, reached, events.
        """
        cells = {s["session"]: s for s in self.sessions()}
        first = self.conn.execute("SELECT theta, feedback FROM trials LIMIT 1").fetchone()
        d, m = (len(json.loads(first[0])), len(json.loads(first[1]))) if first else (0, 0)
        header = ["learner", "learner_options", "task", "task_options", "seed_index"]
        header += ["session", "trial"]
        header += [f"theta_{i + 1}" for i in range(d)] + [f"feedback_{i + 1}" for i in range(m)]
        header += ["distance", "true_distance", "reached", "events"]
        count = 0
        with atomic_write(Path(path)) as handle:
            writer = csv.writer(handle)
            writer.writerow(header)
            for (
                session,
                trial,
                theta,
                feedback,
                dist,
                true_dist,
                reached,
                events,
            ) in self._trial_rows():
                cell = cells[session]
                writer.writerow(
                    [cell[k] for k in header[:5]]
                    + [session, trial, *json.loads(theta), *json.loads(feedback)]
                    + [repr(dist), repr(true_dist), reached, events]
                )
                count += 1
        return count
