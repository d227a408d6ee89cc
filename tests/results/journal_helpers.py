"""Helpers shared by the journal tests (the kill tests run ``run`` in a forked child)."""

from __future__ import annotations

import sqlite3
import time
from pathlib import Path

from archer import ArcheryTask, Session


def dump(path: Path) -> list[tuple[object, ...]]:
    """Everything a journal stores except the wall-clock times."""
    conn = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    try:
        rows = conn.execute("SELECT trial, theta, state, feedback FROM trials ORDER BY trial")
        out = [("config", *conn.execute("SELECT config FROM session").fetchone())]
        return out + list(rows)
    finally:
        conn.close()


def shoot(theta: object) -> list[float]:
    """The hit of θ on the paper's noise-free archery task."""
    return ArcheryTask().evaluate(theta).feedback.tolist()  # type: ignore[arg-type]


def run(
    path: Path, trials: int, seed: int = 7, pause: float = 0.0, learner: str = "archer"
) -> Session:
    """Open (or create) the session at ``path`` and record until ``trials`` are recorded."""
    session = (
        Session.open(path) if path.exists() else Session.create(path, learner=learner, seed=seed)
    )
    print("START", flush=True)
    while len(session.trials) < trials:
        theta = session.next_theta()
        time.sleep(pause)
        session.record(shoot(theta))
        print(f"recorded {session.pending_trial - 1}", flush=True)
    return session
