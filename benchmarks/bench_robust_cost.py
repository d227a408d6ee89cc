"""Cost of robust ARCHER: milliseconds per trial (ask + tell), without the task, at d ≤ 10.

Run from the source checkout: ``python benchmarks/bench_robust_cost.py [--trials 200]``. Each row
runs one session on a smooth map R^d → R^m (:func:`archer.tasks.general.smooth_map`) with BLAS
held to one thread, and times only the learner's ``ask`` and ``tell``. The goal: under 2 ms.
The change detector's first test imports ``scipy.stats`` (about a second, once per process);
that import is done before the timing, so it is not charged to whichever session first runs
the detector.
"""

from __future__ import annotations

import argparse
from time import perf_counter

import numpy as np
from threadpoolctl import threadpool_limits

from archer.learners.forgetting import change_threshold
from archer.learners.robust import RobustARCHER
from archer.tasks.general import smooth_map

SHAPES = ((2, 2), (3, 2), (5, 3), (6, 3), (10, 5), (10, 10), (10, 15))


def per_trial(d: int, m: int, trials: int, seed: int = 0) -> tuple[float, float]:
    """(mean, max over the last 20 trials) ms of ask + tell for one session."""
    task = smooth_map(d, m, seed)
    learner = RobustARCHER(task.theta0, seed=seed)
    times = []
    for _ in range(trials):
        start = perf_counter()
        theta = learner.ask()
        asked = perf_counter() - start
        feedback = task.evaluate(theta).feedback
        start = perf_counter()
        learner.tell(theta, feedback)
        times.append(asked + perf_counter() - start)
    ms = 1e3 * np.array(times)
    return float(ms.mean()), float(ms[-20:].max())


def main() -> None:
    """Print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=200)
    args = parser.parse_args()
    print(f"| d | m | mean ms / trial ({args.trials} trials) | max ms, last 20 trials |")
    print("|---:|---:|---:|---:|")
    change_threshold(2, 10, 1e-3)  # the one-time import of scipy.stats (module docstring)
    with threadpool_limits(limits=1, user_api="blas"):
        for d, m in SHAPES:
            mean, late = per_trial(d, m, args.trials)
            print(f"| {d} | {m} | {mean:.2f} | {late:.2f} |")


if __name__ == "__main__":
    main()
