"""Speed of every benchmark learner: milliseconds per 60-trial session, per scenario.

Run from the source checkout: ``python benchmarks/bench_learners.py [--sessions 20]``. Each
learner runs through the engine in this process (one BLAS thread, batched where the learner has
a batched runner); the time includes the task (the drag scenarios integrate every shot).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from archer.reporting.metrics import cell_row, load_cells
from archer.results.store import open_results
from archer.runs.sweep import sweep
from archer.studies import load_study, select

SCENARIOS = ("paper", "obs_3cm_ctrl", "drag_wind")


def main() -> None:
    """Print ms per session for each learner × scenario."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", type=int, default=20, help="sessions per cell")
    args = parser.parse_args()
    config = select(load_study("benchmark"), tasks=SCENARIOS)
    config.update(seeds=args.sessions)
    with tempfile.TemporaryDirectory() as folder:
        store = Path(folder) / "speed.sqlite"
        outcome = sweep(config, store, backend="sequential")
        with open_results(store) as db:
            rows = [cell_row(c) for c in load_cells(db)]
    learners = list(dict.fromkeys(r["learner"] for r in rows))
    print(f"{'learner':<15}" + "".join(f"{s:>15}" for s in SCENARIOS) + "   (ms / session)")
    for name in learners:
        cells = {r["task"]: r["ms_per_session"] for r in rows if r["learner"] == name}
        print(f"{name:<15}" + "".join(f"{cells[s]:>15.1f}" for s in SCENARIOS))
    for name, extra in outcome.unavailable.items():
        print(f'{name:<15}  skipped: pip install "archer[{extra}]"')


if __name__ == "__main__":
    main()
