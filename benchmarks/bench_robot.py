"""First-hit distribution of ARCHER and PoWER in the ``robot`` scenario versus the clean simulation.

The paper: 5 trials in simulation, about 10 on the real robot (ARCHER, Kormushev & Caldwell
§4.2); PoWER 19 in simulation (one typical run each, their Fig. 2). Here: ``--sessions``
sessions of 60 trials per row, first hit = first trial whose *measured* hit is within 5 cm of
the centre (what the experimenter sees); "aim" = first trial whose commanded θ would hit within
5 cm without noise.

Run from the source checkout:

    python benchmarks/bench_robot.py                 # 1,000 sessions per row
    python benchmarks/bench_robot.py --sessions 100  # quicker
    python benchmarks/bench_robot.py --csv docs/img/robot_first_hit.csv   # store every session
"""

from __future__ import annotations

import argparse
import csv
import time
from typing import Any

import numpy as np
from joblib import Parallel, delayed

from archer import run_session
from archer.learners.registry import make_learner
from archer.runs.seeds import session_seeds
from archer.tasks.archery import ArcheryTask
from archer.tasks.noise import noiseless_outcome
from archer.tasks.robot import RobotPreset

TRIALS, RADIUS = 60, 0.05


def scenarios(
    preset: RobotPreset,
) -> dict[str, tuple[RobotPreset | None, dict[str, dict[str, Any]]]]:
    """Each row: the preset (``None`` = the clean simulation) and the learners' options."""
    robot_opts: dict[str, dict[str, Any]] = dict(preset.learner_options())
    one_at_a_time = {
        "robot: control error only": RobotPreset(preset.hand_gain, preset.hand_std, 0.0, 0.0),
        "robot: bow variability only": RobotPreset(preset.hand_gain, 0.0, preset.bow_std, 0.0),
        "robot: measurement only": RobotPreset(preset.hand_gain, 0.0, 0.0, preset.observation_std),
        "robot: no noise (hand vector)": RobotPreset(preset.hand_gain, 0.0, 0.0, 0.0),
    }
    rows: dict[str, tuple[RobotPreset | None, dict[str, dict[str, Any]]]] = {
        "simulation (velocity θ, no noise)": (None, {"archer": {}, "power": {}}),
        "robot (all three noises)": (preset, robot_opts),
    }
    rows.update({name: (p, robot_opts) for name, p in one_at_a_time.items()})
    return rows


def one_session(
    preset: RobotPreset | None, learner: str, options: dict[str, Any], i: int
) -> tuple[float, float]:
    """(first measured hit, first good aim) of session ``i``; ``inf`` where none in 60 trials."""
    seeds = session_seeds(2024, "robot", i)  # every row and learner meets the same draws
    task: Any = ArcheryTask() if preset is None else preset.task(seeds.task)
    result = run_session(
        task, make_learner(learner, task.theta0, seed=seeds.learner, **options), TRIALS
    )
    measured = result.first_hit(RADIUS)
    clean = noiseless_outcome(task, result.thetas)
    aims = np.flatnonzero(clean.distance < RADIUS)
    return (np.inf if measured is None else measured), (aims[0] + 1.0 if aims.size else np.inf)


def summary(firsts: np.ndarray) -> str:
    """median, mean (of solved), 10th/90th percentile, share ≤ 10 trials, share solved."""
    solved = np.isfinite(firsts)
    pct = np.percentile(firsts, [10, 50, 90], method="higher")
    fmt = [f"{p:g}" if np.isfinite(p) else ">60" for p in pct]
    mean = firsts[solved].mean() if solved.any() else np.nan
    return (f"{fmt[1]:>6} {mean:6.1f} {fmt[0]:>5} {fmt[2]:>5} "
            f"{(firsts <= 10).mean():6.0%} {solved.mean():7.1%}")  # fmt: skip


def main() -> None:
    """Print the table."""
    parser = argparse.ArgumentParser(description="robot-scenario first-hit benchmark")
    parser.add_argument("--sessions", type=int, default=1000)
    parser.add_argument("--jobs", type=int, default=-1, help="joblib workers")
    parser.add_argument("--csv", help="write every session's first hits to this CSV file")
    args = parser.parse_args()
    stored: list[tuple[str, str, int, float, float]] = []
    preset = RobotPreset()
    print(f"robot preset: {preset}; {args.sessions} sessions x {TRIALS} trials per row")
    cols = f"{'median':>6} {'mean':>6} {'p10':>5} {'p90':>5} {'<=10':>6} {'solved':>7}"
    head = f"{'scenario':<34} {'learner':<7} {cols}"
    print(f"\nfirst trial with the measured hit within 5 cm\n{head}")
    aims = []
    start = time.perf_counter()
    for name, (p, options) in scenarios(preset).items():
        for learner, opts in options.items():
            pairs = Parallel(n_jobs=args.jobs, batch_size=50)(
                delayed(one_session)(p, learner, opts, i) for i in range(args.sessions)
            )
            firsts = np.array(pairs)
            stored += [(name, learner, i, *pair) for i, pair in enumerate(pairs)]
            print(f"{name:<34} {learner:<7} {summary(firsts[:, 0])}", flush=True)
            aims.append(f"{name:<34} {learner:<7} {summary(firsts[:, 1])}")
    print(f"\nfirst trial whose commanded θ hits within 5 cm without noise (the aim)\n{head}")
    print("\n".join(aims))
    print(f"\nsensitivity: all three noise magnitudes times m (measured hit within 5 cm)\n{head}")
    for m in (0.5, 2.0, 3.0):
        p = RobotPreset(preset.hand_gain, m * preset.hand_std, m * preset.bow_std,
                        m * preset.observation_std)  # fmt: skip
        for learner, opts in preset.learner_options().items():
            pairs = Parallel(n_jobs=args.jobs, batch_size=50)(
                delayed(one_session)(p, learner, opts, i) for i in range(args.sessions)
            )
            print(f"{f'robot, noise x {m:g}':<34} {learner:<7} {summary(np.array(pairs)[:, 0])}")
    print(f"\n({time.perf_counter() - start:.0f} s)")
    if args.csv:
        with open(args.csv, "w", newline="", encoding="utf-8") as handle:
            writer = csv.writer(handle)
            writer.writerow(["scenario", "learner", "session", "first_hit", "first_aim"])
            writer.writerows(stored)


if __name__ == "__main__":
    main()
