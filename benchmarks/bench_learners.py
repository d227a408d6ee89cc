"""Speed of every benchmark learner: milliseconds per 60-trial session, per scenario.

Run: ``PYTHONPATH=src python benchmarks/bench_learners.py [sessions]`` (default 20). Prints a
table; the time includes the task (the drag scenarios integrate every shot).
"""

from __future__ import annotations

import sys
from time import perf_counter

from archer.benchmark.learners import LEARNERS, available
from archer.benchmark.runner import _one_blas_thread, run_one

SCENARIOS = ("paper", "obs_3cm_ctrl", "drag_wind")


def main(sessions: int = 20) -> None:
    """Print ms per session for each learner × scenario."""
    print(f"{'learner':<15}" + "".join(f"{s:>15}" for s in SCENARIOS) + "   (ms / session)")
    with _one_blas_thread():
        for name in LEARNERS:
            if not available(name):
                print(f"{name:<15}  skipped: optional package not installed")
                continue
            cells = []
            for scenario in SCENARIOS:
                start = perf_counter()
                for s in range(sessions):
                    run_one(scenario, name, s, 60, 0)
                cells.append(1000 * (perf_counter() - start) / sessions)
            print(f"{name:<15}" + "".join(f"{c:>15.1f}" for c in cells))


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 20)
