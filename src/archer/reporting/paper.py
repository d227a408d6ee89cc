"""The reproduction's outputs [CE §4.1], from the ``paper`` study's store only.

- Fig. 3 mode: every session of PoWER and ARCHER, the whole budget; mean ± std of the distance
  per trial.
- Fig. 2 mode: one session of each learner stopped when the arrow lands within the success
  radius. A learner's choices never depend on later trials, so this is exactly the first-hit
  prefix of session 0 of the Fig. 3 run, read back from the store.

:func:`write_paper_outputs` writes ``trials.csv`` (the one CSV convention), ``summary.json``,
``fig3.png`` and ``fig2.png``.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from archer._validation import Array
from archer.reporting.figures import plot_learning_curves, plot_trajectories
from archer.reporting.metrics import first_hits, load_cells, quantile_or_none, speedup
from archer.results.export import export_store_csv, write_json
from archer.results.store import ResultsStore, StoreError


def paper_summary(store: ResultsStore) -> dict[str, Any]:
    """Per learner: first hits, their median and p90, solved fraction, mean and std curves,
    the Fig. 2 run (session 0's first-hit prefix) and the tie-breaks."""
    config = store.config()
    cells = {cell.learner: cell for cell in load_cells(store)}
    missing = {"power", "archer"} - set(cells)
    if missing:
        raise StoreError(
            f"{str(store.path)!r} holds no {sorted(missing)[0]} sessions: not a paper study"
        )
    learners: dict[str, Any] = {}
    for name in ("power", "archer"):
        cell = cells[name]
        radius = cell.success_radius
        hits = first_hits(cell.observed, radius)
        fired_early = 0
        for s, hit in zip(cell.sessions, hits, strict=True):
            last = int(hit) if np.isfinite(hit) else cell.budget
            rows = list(store.trials(s["session"]))[:last]
            fired_early += any("tie_breaks" in r.events for r in rows)
        first = next(
            s
            for s in cell.sessions
            if s["seed_index"] == min(x["seed_index"] for x in cell.sessions)
        )
        fig2_hit = bool(np.isfinite(hits[cell.sessions.index(first)]))
        fig2_trials = int(hits[cell.sessions.index(first)]) if fig2_hit else cell.budget
        learners[name] = {
            "first_hits": [int(h) if np.isfinite(h) else None for h in hits],
            "median_first_hit": quantile_or_none(hits, 0.5),
            "p90_first_hit": quantile_or_none(hits, 0.9),
            "solved_fraction": float(np.isfinite(hits).mean()),
            "mean_curve": cell.observed.mean(axis=0).tolist(),
            "std_curve": cell.observed.std(axis=0).tolist(),
            "fig2_session": first["session"],
            "fig2_trials": fig2_trials,
            "fig2_hit": fig2_hit,
            "tie_breaks": int(sum(s["counters"].get("tie_breaks", 0) for s in cell.sessions)),
            "sessions_tie_break_before_hit": fired_early,
        }
    return {
        "config": {
            "sessions": len(cells["archer"].sessions),
            "trials": config["trials"],
            "seed": config["root_seed"],
        },
        "learners": learners,
        "speedup_median_first_hit": speedup(
            learners["power"]["median_first_hit"], learners["archer"]["median_first_hit"]
        ),
    }


def write_paper_outputs(
    store: ResultsStore,
    out: Path,
    trajectory: Callable[[Array], Array],
    geometry: dict[str, float],
) -> dict[str, Any]:
    """Write ``trials.csv``, ``summary.json``, ``fig3.png`` and ``fig2.png`` into ``out``.

    Args:
        store: the ``paper`` study's store.
        out: the output folder.
        trajectory: ``trajectory(theta) -> (n, 3)`` points of one flight (the task's).
        geometry: ``distance``, ``face_radius``, ``success_radius`` and ``target_height`` of the
            task, for Fig. 2's target.

    Returns:
        The summary written to ``summary.json`` (with ``geometry`` under ``task``).
    """
    export_store_csv(store, out / "trials.csv")
    summary = paper_summary(store)
    summary["task"] = dict(geometry)
    write_json(out / "summary.json", summary)
    learners = summary["learners"]
    plot_learning_curves(
        {n: (np.array(s["mean_curve"]), np.array(s["std_curve"])) for n, s in learners.items()},
        out / "fig3.png",
        n_sessions=summary["config"]["sessions"],
    )
    paths = {}
    for name, s in learners.items():
        rows = list(store.trials(s["fig2_session"]))[: s["fig2_trials"]]
        paths[name] = [trajectory(np.array(r.theta)) for r in rows]
    plot_trajectories(
        paths,
        out / "fig2.png",
        distance=geometry["distance"],
        face_radius=geometry["face_radius"],
        success_radius=geometry["success_radius"],
        target_height=geometry["target_height"],
    )
    return summary
