"""The benchmark's results on disk: one SQLite row per session, committed as it arrives.

SQLite in WAL mode (design §3): a crash or ``kill -9`` loses no finished session, and running the
same command again with the same ``--out`` only runs the sessions that are missing. The
benchmark's configuration is stored with the results; a different one in the same folder is an
error rather than a silent mix.
"""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from archer._validation import Array

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS sessions (
    scenario TEXT NOT NULL,
    learner TEXT NOT NULL,
    session INTEGER NOT NULL,
    truth TEXT NOT NULL,       -- JSON list: noise-free distance of each commanded θ, metres
    observed TEXT NOT NULL,    -- JSON list: the distance the learner was told, metres
    max_speed REAL NOT NULL,   -- largest ‖θ‖ of the session, m/s
    nonfinite INTEGER NOT NULL,
    counters TEXT NOT NULL,    -- JSON object: the learner's safeguard counters
    wall_s REAL NOT NULL,
    PRIMARY KEY (scenario, learner, session)
);
"""


@dataclass(frozen=True)
class SessionRecord:
    """One finished session, as stored."""

    scenario: str
    learner: str
    session: int
    truth: Array
    observed: Array
    max_speed: float
    nonfinite: bool
    counters: dict[str, int]
    wall_s: float


class BenchmarkStore:
    """The SQLite file of one benchmark run (module docstring)."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._db = sqlite3.connect(self.path)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.executescript(_SCHEMA)

    def close(self) -> None:
        """Close the database."""
        self._db.close()

    def bind_config(self, config: dict[str, Any]) -> None:
        """Store ``config``, or check that it equals the one already stored.

        Raises:
            ValueError: the folder holds a run with a different configuration.
        """
        text = json.dumps(config, sort_keys=True)
        row = self._db.execute("SELECT value FROM meta WHERE key = 'config'").fetchone()
        if row is None:
            with self._db:
                self._db.execute("INSERT INTO meta VALUES ('config', ?)", (text,))
        elif row[0] != text:
            raise ValueError(
                f"{self.path} holds a benchmark with another configuration ({row[0]}); "
                "use another --out folder"
            )

    def config(self) -> dict[str, Any]:
        """The stored configuration."""
        row = self._db.execute("SELECT value FROM meta WHERE key = 'config'").fetchone()
        if row is None:
            raise ValueError(f"{self.path} holds no benchmark configuration")
        out: dict[str, Any] = json.loads(row[0])
        return out

    def set_meta(self, key: str, value: Any) -> None:
        """Store a JSON value under ``key`` (e.g. the skipped learners, the machine)."""
        with self._db:
            self._db.execute(
                "INSERT OR REPLACE INTO meta VALUES (?, ?)",
                (key, json.dumps(value, sort_keys=True)),
            )

    def meta(self, key: str, default: Any = None) -> Any:
        """The JSON value stored under ``key``."""
        row = self._db.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        return default if row is None else json.loads(row[0])

    def done(self, scenario: str, learner: str) -> set[int]:
        """Sessions of ``scenario`` × ``learner`` already stored."""
        rows = self._db.execute(
            "SELECT session FROM sessions WHERE scenario = ? AND learner = ?", (scenario, learner)
        )
        return {int(r[0]) for r in rows}

    def add(self, records: Iterable[SessionRecord]) -> None:
        """Commit finished sessions (one transaction)."""
        with self._db:
            self._db.executemany(
                "INSERT OR REPLACE INTO sessions VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
                [
                    (
                        r.scenario,
                        r.learner,
                        r.session,
                        json.dumps(r.truth.tolist()),
                        json.dumps(r.observed.tolist()),
                        r.max_speed,
                        int(r.nonfinite),
                        json.dumps(r.counters, sort_keys=True),
                        r.wall_s,
                    )
                    for r in records
                ],
            )

    def records(self, scenario: str, learner: str) -> list[SessionRecord]:
        """All stored sessions of ``scenario`` × ``learner``, by session number."""
        rows = self._db.execute(
            "SELECT * FROM sessions WHERE scenario = ? AND learner = ? ORDER BY session",
            (scenario, learner),
        )
        return [
            SessionRecord(
                scenario=r[0],
                learner=r[1],
                session=int(r[2]),
                truth=np.array(json.loads(r[3]), dtype=float),
                observed=np.array(json.loads(r[4]), dtype=float),
                max_speed=float(r[5]),
                nonfinite=bool(r[6]),
                counters=json.loads(r[7]),
                wall_s=float(r[8]),
            )
            for r in rows
        ]
