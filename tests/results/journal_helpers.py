"""Helpers shared by the journal tests (the kill tests run ``run`` in a forked child)."""

from __future__ import annotations

import json
import sqlite3
import time
from pathlib import Path

from archer import ArcheryTask, Session


def dump(path: Path) -> list[tuple[object, ...]]:
    """Everything a journal stores except the wall-clock times and the digest: the config,
    then one (trial, θ bytes, None, feedback bytes) per recorded trial, then the pending
    (trial, θ bytes, state, None)."""
    conn = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    try:
        out: list[tuple[object, ...]] = [
            ("config", *conn.execute("SELECT config FROM session").fetchone())
        ]
        d = len(json.loads(out[0][1])["theta0"])  # type: ignore[arg-type]
        for first, count, thetas, feedback in conn.execute(
            "SELECT first, count, thetas, feedback FROM blocks ORDER BY block"
        ):
            m = len(feedback) // 8 // count
            for i in range(count):
                theta = thetas[8 * d * i : 8 * d * (i + 1)]
                out.append((first + i, theta, None, feedback[8 * m * i : 8 * m * (i + 1)]))
        out += [(*row, None) for row in conn.execute("SELECT trial, theta, state FROM pending")]
        return out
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
