"""What a results store says, cell by cell: first hits, solved fractions, distances, costs.

Every report (``archer report``, the benchmark's tables, the N-study, the reproduction) reads a
store through :func:`load_cells` and summarises each cell with :func:`cell_row`. Success is
judged on the truth, the noise-free outcome of the commanded θ (the store's ``true_distance``),
so noisy cells are compared on what they really hit.

Row fields (:func:`cell_row`):

- ``solved``: fraction of sessions with a hit within the success radius;
- ``median_first_hit`` / ``p90_first_hit``: observed values of the first-hit trial, ``None``
  where that quantile is unsolved (:func:`quantile_or_none`);
- ``mean_first_hit``: the mean first-hit trial, an unsolved session counting as budget + 1;
- ``mean_d@k``: mean truth distance at trial k, each distance clipped at ``clip`` so one wild
  shot does not hide the rest (such shots are counted in ``absurd_sessions``: ‖θ‖ above
  ``absurd_theta``); a session that stopped early keeps its last distance;
- ``wall_s`` and ``ms_per_session``: seconds spent in the cell's sessions (learner + task);
- ``safeguards``: the learners' counters summed over sessions; ``sessions_with_safeguards``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from archer._validation import Array
from archer.results.store import ResultsStore, StoreError

CHECKPOINTS = (5, 10, 20, 60)
CLIP = 2.0  # metres: distances are clipped here for means and curves
ABSURD_THETA = 100.0  # ‖θ‖ above this is an absurd shot (m/s for the archery velocity θ)


def first_hits(distances: Array, radius: float) -> Array:
    """1-based trial of the first distance below ``radius`` per session (rows); ``inf`` if none."""
    hit = distances < radius
    return np.where(hit.any(axis=1), hit.argmax(axis=1) + 1.0, np.inf)


def quantile_or_none(values: Array, q: float) -> float | None:
    """The ``q`` quantile taken as an observed value (inverted CDF); ``None`` if it is unsolved.

    Sessions that never hit count as ``inf``, so a median is ``None`` when half never hit.
    """
    value = float(np.quantile(values, q, method="inverted_cdf"))
    return value if np.isfinite(value) else None


def speedup(slow: float | None, fast: float | None) -> float | None:
    """Ratio of two median first hits, ``slow / fast``; ``None`` when either is unsolved."""
    return None if slow is None or fast is None else slow / fast


@dataclass(frozen=True)
class Cell:
    """The stored sessions of one grid cell (one learner label × one task label).

    Attributes:
        learner: the learner's label.
        task: the task's label.
        sessions: the stored session rows, by session index.
        truth: noise-free distance per trial, shape (sessions, budget); a session that stopped
            early keeps its last value (NaN for a failed trial).
        observed: the distance the learner was told, same shape and padding.
        budget: trials per session in the config.
    """

    learner: str
    task: str
    sessions: tuple[dict[str, Any], ...]
    truth: Array
    observed: Array
    budget: int

    @property
    def success_radius(self) -> float:
        """The task's success radius."""
        return float(self.sessions[0]["success_radius"])

    @property
    def first_hits(self) -> Array:
        """Each session's first hit on the truth (``inf`` if none)."""
        return np.array(
            [np.inf if s["first_hit"] is None else s["first_hit"] for s in self.sessions],
            dtype=float,
        )

    @property
    def best_so_far(self) -> Array:
        """Running minimum of the truth distance per session."""
        return np.fmin.accumulate(self.truth, axis=1)


def load_cells(store: ResultsStore) -> list[Cell]:
    """Group the stored sessions by cell, in grid order, with their distances per trial."""
    config = store.config()
    sessions = store.sessions()
    if not sessions:
        raise StoreError(f"the store {str(store.path)!r} holds no finished session yet")
    budget = int(config["trials"])
    truth, observed = store.column("true_distance"), store.column("distance")
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for s in sessions:
        groups.setdefault((s["learner"], s["task"]), []).append(s)
    cells = []
    for (learner, task), members in groups.items():
        cells.append(
            Cell(
                learner,
                task,
                tuple(members),
                _padded([truth[s["session"]] for s in members], budget),
                _padded([observed[s["session"]] for s in members], budget),
                budget,
            )
        )
    return cells


def _padded(rows: Sequence[Sequence[float | None]], width: int) -> Array:
    out = np.full((len(rows), width), np.nan)
    for i, row in enumerate(rows):
        values = np.array([np.nan if v is None else v for v in row], dtype=float)
        out[i, : values.size] = values
        if values.size < width:
            out[i, values.size :] = values[-1]
    return out


def cell_row(
    cell: Cell,
    checkpoints: Sequence[int] = CHECKPOINTS,
    clip: float = CLIP,
    absurd_theta: float = ABSURD_THETA,
) -> dict[str, Any]:
    """The summary row of one cell (module docstring)."""
    hits = cell.first_hits
    wall = float(sum(s["wall_s"] for s in cell.sessions))
    counters: dict[str, int] = {}
    for s in cell.sessions:
        for key, value in s["counters"].items():
            counters[key] = counters.get(key, 0) + value
    clipped = np.minimum(np.nan_to_num(cell.truth, nan=clip), clip)
    row: dict[str, Any] = {
        "learner": cell.learner,
        "task": cell.task,
        "sessions": len(cell.sessions),
        "solved": float(np.isfinite(hits).mean()),
        "median_first_hit": quantile_or_none(hits, 0.5),
        "p90_first_hit": quantile_or_none(hits, 0.9),
        "mean_first_hit": float(np.where(np.isfinite(hits), hits, cell.budget + 1).mean()),
    }
    for k in checkpoints:
        row[f"mean_d@{k}"] = float(clipped[:, k - 1].mean()) if k <= cell.budget else None
    row.update(
        mean_d_final=float(clipped[:, -1].mean()),
        median_best_final=float(np.median(cell.best_so_far[:, -1])),
        wall_s=wall,
        ms_per_session=1000 * wall / len(cell.sessions),
        absurd_sessions=int(sum(s["max_theta_norm"] > absurd_theta for s in cell.sessions)),
        sessions_with_safeguards=int(sum(bool(s["counters"]) for s in cell.sessions)),
        safeguards=counters,
        curve=clipped.mean(axis=0).tolist(),
    )
    return row
