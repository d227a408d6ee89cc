"""What happens to ARCHER when one of its three conditions [CE §3.1] fails.

The README's "Does ARCHER fit your system?" shows the table this prints.

On the paper's noise-free archery task, ``--sessions`` seeded sessions of 60 trials per row;
first hit = first trial whose *true* hit is within 5 cm of the real centre.

1. known target: the camera's idea of the centre is 10 cm off (the learner aims at a wrong
   target); ARCHER converges, on the wrong point.
2. decomposable feedback: the learner gets only the distance ‖r‖ (a 1-D "score"), not r.
3. smooth f: the hit is reported rounded to a grid (1, 5, 10 cm), so f is piecewise constant.

    python benchmarks/bench_conditions.py [--sessions 300]
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

import numpy as np

from archer import ArcheryTask, optimize

TASK = ArcheryTask()


def true_firsts(
    f: Callable[[np.ndarray], np.ndarray], target: np.ndarray | None, learner: str, sessions: int
) -> tuple[np.ndarray, np.ndarray]:
    """(first trial with a true hit < 5 cm or inf, true miss of the best reported θ) per seed."""
    firsts, misses = [], []
    for seed in range(sessions):
        res = optimize(f, TASK.theta0, target=target, learner=learner, trials=60, seed=seed)
        true = TASK.evaluate(res.history.thetas).distance
        hits = np.flatnonzero(true < 0.05)
        firsts.append(hits[0] + 1.0 if hits.size else np.inf)
        misses.append(float(TASK.evaluate(res.theta).distance))
    return np.array(firsts), np.array(misses)


def row(name: str, learner: str, firsts: np.ndarray, misses: np.ndarray) -> str:
    """One line of the table."""
    med = np.median(firsts)
    return (f"{name:<40} {learner:<7} {med if np.isfinite(med) else '>60':>6} "
            f"{np.isfinite(firsts).mean():7.0%} {np.median(misses) * 100:10.2f}")  # fmt: skip


def main() -> None:
    """Print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", type=int, default=300)
    n = parser.parse_args().sessions
    hit = lambda th: TASK.evaluate(th).feedback  # noqa: E731
    offset = np.array([0.1, 0.0])
    cases: list[tuple[str, Callable[[np.ndarray], np.ndarray], np.ndarray | None]] = [
        ("all three hold (the paper's task)", hit, None),
        ("1. target known 10 cm wrong", lambda th: hit(th) - offset, None),
        (
            "2. feedback = distance only (1-D)",
            lambda th: np.array([TASK.evaluate(th).distance]),
            None,
        ),
    ]
    for grid in (0.01, 0.05, 0.10):
        cases.append((f"3. hit rounded to {grid * 100:g} cm (not smooth)",
                      lambda th, g=grid: np.round(hit(th) / g) * g, None))  # fmt: skip
    print(f"{n} sessions x 60 trials per row; true hit = on the real centre")
    print(f"{'case':<40} {'learner':<7} {'median':>6} {'solved':>7} {'best miss (cm)':>10}")
    for name, f, target in cases:
        for learner in ("archer", "power"):
            print(row(name, learner, *true_firsts(f, target, learner, n)), flush=True)


if __name__ == "__main__":
    main()
