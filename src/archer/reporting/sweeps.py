"""A sweep's learning curves and summary table, read from its results store only.

Success is judged on the noise-free outcome of the commanded θ (the store's ``true_distance``
and ``first_hit``), so noisy cells are compared on what they really hit.
"""

from __future__ import annotations

import json
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from archer._validation import Array
from archer.experiments.store import SweepStore
from archer.reporting.summary import quantile_or_none


@dataclass(frozen=True)
class CellCurves:
    """The stored sessions of one grid cell.

    Attributes:
        learner: the learner's label.
        task: the task's label.
        best: best-so-far noise-free distance, shape (sessions, trials); a session that stopped
            early keeps its last value.
        first_hits: 1-based first trial inside the success radius, ``inf`` if none.
        tie_breaks: safeguard counts summed over the cell's sessions.
        success_radius: the task's success radius, metres.
    """

    learner: str
    task: str
    best: Array
    first_hits: Array
    tie_breaks: int
    success_radius: float


def load_cells(store: SweepStore) -> list[CellCurves]:
    """Group the stored sessions by cell (in grid order) with their curves."""
    config = store.config()
    sessions = store.sessions()
    if not sessions:
        raise ValueError(f"the store {str(store.path)!r} holds no finished session yet")
    width = int(config["trials"])
    curves: dict[int, Array] = {}
    for session, values in store.true_distances().items():
        best = np.minimum.accumulate(np.asarray(values))
        curves[session] = np.pad(best, (0, width - best.size), mode="edge")
    cells: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for s in sessions:
        cells[(s["learner"], s["task"])].append(s)
    out = []
    for (learner, task), members in cells.items():
        hits = [np.inf if s["first_hit"] is None else float(s["first_hit"]) for s in members]
        ties = sum(json.loads(s["counters"]).get("tie_breaks", 0) for s in members)
        best = np.stack([curves[s["session"]] for s in members])
        radius = float(members[0]["success_radius"])
        out.append(CellCurves(learner, task, best, np.asarray(hits), ties, radius))
    return out


def summary_rows(cells: list[CellCurves]) -> list[dict[str, Any]]:
    """One row per cell: sessions, solved fraction, median / p90 first hit, final best distance."""
    rows = []
    for cell in cells:
        rows.append(
            {
                "learner": cell.learner,
                "task": cell.task,
                "sessions": int(cell.best.shape[0]),
                "solved_fraction": float(np.isfinite(cell.first_hits).mean()),
                "median_first_hit": quantile_or_none(cell.first_hits, 0.5),
                "p90_first_hit": quantile_or_none(cell.first_hits, 0.9),
                "median_final_best": float(np.median(cell.best[:, -1])),
                "tie_breaks": cell.tie_breaks,
            }
        )
    return rows


def plot_sweep_curves(cells: list[CellCurves], path: Path, title: str) -> None:
    """Median best-so-far noise-free distance per trial with the interquartile band, log scale."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 5), dpi=120)
    ax = fig.add_subplot()
    floor = 1e-6  # distances below (a converged ARCHER reaches 0) are drawn at the floor
    for cell in cells:
        q25, q50, q75 = np.quantile(np.maximum(cell.best, floor), [0.25, 0.5, 0.75], axis=0)
        trials = np.arange(1, q50.size + 1)
        label = f"{cell.learner} · {cell.task} ({cell.best.shape[0]})"
        (line,) = ax.plot(trials, q50, lw=1.8, label=label)
        ax.fill_between(trials, q25, q75, color=line.get_color(), alpha=0.15, lw=0)
    radius = float(np.median([cell.success_radius for cell in cells]))
    ax.axhline(radius, color="0.3", ls="--", lw=1, label=f"success radius {radius:g} m")
    ax.set_yscale("log")
    ax.set_xlabel("Number of rollouts")
    ax.set_ylabel(f"Best distance so far [m] (noise-free; < {floor:g} drawn at {floor:g})")
    ax.set_title(title)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    fig.savefig(path)
