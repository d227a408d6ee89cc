"""Robust ARCHER on ``far_start`` with and without bounds on θ: first hits and the fastest shot.

    PYTHONPATH=src python benchmarks/bench_bounds.py [--sessions 1000] [--jobs 2]

Runs the ``benchmark`` study restricted to ``robust_archer`` on ``far_start`` (root seed 0, 60
trials), once as shipped and once with ``lower=[0.5, -30, -30]``, ``upper=[30, 30, 30]`` m/s (a
bow's top speed). Prints one markdown table: solved share, mean and median first hit (an unsolved
session counts as 61), the largest ‖θ‖ of any trial, and the sessions faster than 20 and 100 m/s.
The store is written to a temporary folder.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from archer.reporting.metrics import cell_row, load_cells
from archer.results.store import open_results
from archer.runs.sweep import sweep
from archer.studies import load_study, select

BOUNDS = {"lower": [0.5, -30.0, -30.0], "upper": [30.0, 30.0, 30.0]}


def main() -> None:
    """Run both cells and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", type=int, default=1000, help="sessions per cell")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes")
    args = parser.parse_args()
    config = select(load_study("benchmark"), learners=("robust_archer",), tasks=("far_start",))
    config["learners"].append({"name": "robust_archer", "label": "bounded", "options": BOUNDS})
    config.update(seeds=args.sessions, trials=60, root_seed=0)
    with tempfile.TemporaryDirectory() as folder:
        store = Path(folder) / "bounds.sqlite"
        backend = "sequential" if args.jobs == 1 else "loky"
        sweep(config, store, n_jobs=args.jobs, backend=backend)
        with open_results(store) as db:
            cells = load_cells(db)
    print("| learner | sessions | solved | mean 1st hit | median | max ‖θ‖ m/s | > 20 | > 100 |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for cell in cells:
        row, over_100 = cell_row(cell, absurd_theta=20.0), cell_row(cell, absurd_theta=100.0)
        fastest = max(s["max_theta_norm"] for s in cell.sessions)
        median = "never" if row["median_first_hit"] is None else f"{row['median_first_hit']:.0f}"
        print(
            f"| {cell.learner} | {row['sessions']} | {row['solved']:.1%} | "
            f"{row['mean_first_hit']:.2f} | {median} | {fastest:.4g} | "
            f"{row['absurd_sessions']} | {over_100['absurd_sessions']} |"
        )


if __name__ == "__main__":
    main()
