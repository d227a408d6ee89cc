"""Speed of the batched tasks, the batched sessions and the sweep's parallel speed-up.

    PYTHONPATH=src python benchmarks/bench_scale.py            # the README table (~1 min)
    PYTHONPATH=src python benchmarks/bench_scale.py --quick    # smaller sizes, a smoke run

Prints one markdown table. Every rate is the best of a few repeats in this one process (the
sweep rows apart, which run worker processes).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from archer import ARCHER, PoWER, run_session
from archer.learners.registry import learner_entry
from archer.runs.grid import parse_config
from archer.runs.session import run_sessions
from archer.runs.sweep import sweep
from archer.tasks import ArcheryTask, DragArcheryTask
from archer.tasks.drag import reference_hit


def batched(name: str) -> Callable[..., object]:
    """The learner's batched runner, through the engine's entry point."""
    return lambda tasks, theta0, seeds, trials: run_sessions(
        tasks, learner_entry(name), theta0, seeds, trials
    )


def best_time(fn: Callable[[], object], repeat: int) -> float:
    """The fastest of ``repeat`` runs of ``fn``, seconds."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def near_solutions(rng: np.random.Generator, n: int) -> np.ndarray:
    """Shots around the solution set v_z = gD/(2 v_x), v_y = 0 of the drag-free task."""
    vx = rng.uniform(2.0, 9.0, n)
    vz = 9.81 * 2.2 / (2 * vx) + rng.uniform(-1.0, 1.0, n)
    return np.column_stack([vx, rng.uniform(-1.0, 1.0, n), vz])


def closed_form(n: int, repeat: int) -> list[tuple[str, str, float, str, str]]:
    task = ArcheryTask()
    theta = task.theta0 + 0.3 * np.random.default_rng(0).standard_normal((n, 3))
    vx, vy, vz = (np.ascontiguousarray(theta[:, i]) for i in range(3))

    def bare() -> None:  # the formula alone on contiguous columns: the limit to approach
        t = 2.2 / vx
        np.hypot(vy * t, (vz - 0.5 * 9.81 * t) * t)

    rows = []
    for name, fn in (
        ("ArcheryTask.evaluate", lambda: task.evaluate(theta)),
        ("bare numpy formula", bare),
    ):
        seconds = best_time(fn, repeat)
        target = "≥ 20,000,000/s" if name.startswith("Archery") else "(reference)"
        rows.append(
            (f"closed form: {name}", f"{n:,} shots", seconds, f"{n / seconds:,.0f} shots/s", target)
        )
    return rows


def drag_error(n: int) -> float:
    """Worst |hit − solve_ivp hit| (m) over ``n`` random shots, k and winds (``reference_hit``)."""
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(n // 10):
        k = rng.uniform(0.01, 0.05)
        direction = rng.standard_normal(3)
        wind = rng.uniform(0.0, 2.0) * direction / np.linalg.norm(direction)
        shots = near_solutions(rng, 10)
        ours = DragArcheryTask(drag=k, wind=tuple(wind)).evaluate(shots).feedback
        for v, hit in zip(shots, ours, strict=True):
            worst = max(worst, float(np.abs(reference_hit(v, k, wind)[0] - hit).max()))
    return worst


def drag(n: int, repeat: int, n_check: int) -> list[tuple[str, str, float, str, str]]:
    task = DragArcheryTask()
    theta = near_solutions(np.random.default_rng(0), n)
    seconds = best_time(lambda: task.evaluate(theta), repeat)
    error = drag_error(n_check)
    return [
        (
            f"drag + wind (RK4, {task.steps} steps), max error vs solve_ivp {error * 1e6:.2g} µm "
            f"over {n_check} random shots",
            f"{n:,} shots",
            seconds,
            f"{n / seconds:,.0f} shots/s",
            "≥ 200,000/s, < 0.1 mm",
        )
    ]


def sessions(k: int, trials: int, repeat: int) -> list[tuple[str, str, float, str, str]]:
    task = ArcheryTask()
    seeds = [np.random.SeedSequence(0, spawn_key=(i, 0)) for i in range(k)]
    rows = []
    for name, runner, cls in (
        ("ARCHER", batched("archer"), ARCHER),
        ("PoWER", batched("power"), PoWER),
    ):
        seconds = best_time(lambda r=runner: r([task] * k, task.theta0, seeds, trials), repeat)
        target = "< 0.5 s" if name == "ARCHER" else ""
        rows.append(
            (
                f"{name}, batched sessions",
                f"{k:,} × {trials} trials",
                seconds,
                f"{k / seconds:,.0f} sessions/s",
                target,
            )
        )
        few = max(k // 20, 10)
        one = best_time(
            lambda c=cls, f=few: [
                run_session(task, c(task.theta0, seed=s), trials) for s in seeds[:f]
            ],
            1,
        )
        rows.append(
            (
                f"{name}, one session at a time (run_session)",
                f"{few:,} × {trials} trials",
                one,
                f"{few / one:,.0f} sessions/s",
                "(reference)",
            )
        )
    return rows


def _burn(n: int) -> int:
    total = 0
    for i in range(n):
        total += i * i
    return total


def parallel_control(n: int) -> list[tuple[str, str, float, str, str]]:
    """The machine's spare parallelism right now: a pure-Python busy loop on 1 and 2 workers."""
    from joblib import Parallel, delayed

    Parallel(n_jobs=2)(delayed(_burn)(10) for _ in range(2))  # start the workers
    times = {}
    rows = []
    for workers in (1, 2):
        times[workers] = best_time(
            lambda w=workers: Parallel(n_jobs=w)(delayed(_burn)(n) for _ in range(8)), 2
        )
        rows.append(
            (
                f"control: busy loop, loky, {workers} worker{'s' * (workers > 1)}",
                "8 jobs",
                times[workers],
                "",
                f"speed-up {times[1] / times[workers]:.2f}×",
            )
        )
    return rows


def sweep_speedup(n_seeds: int) -> list[tuple[str, str, float, str, str]]:
    config = parse_config(
        {
            "name": "bench",
            "root_seed": 0,
            "seeds": n_seeds,
            "trials": 60,
            "chunk_size": 32,
            "learners": [{"name": "archer"}, {"name": "power"}],
            "tasks": [{"preset": "drag", "grid": {"observation_std": [0.0, 0.005]}}],
        }
    )
    rows = []
    times = {}
    with tempfile.TemporaryDirectory() as tmp:
        for workers in (1, 2):
            runs = []
            for attempt in range(2):  # best of two: the machine may be shared
                store = Path(tmp) / f"w{workers}-{attempt}.sqlite"
                start = time.perf_counter()
                sweep(config, store, n_jobs=workers, backend="loky")
                runs.append(time.perf_counter() - start)
            times[workers] = min(runs)
            rows.append(
                (
                    f"sweep, loky, {workers} worker{'s' * (workers > 1)} (drag, 4 cells)",
                    f"{len(config.sessions):,} sessions × 60",
                    times[workers],
                    f"{len(config.sessions) / times[workers]:,.0f} sessions/s",
                    f"speed-up {times[1] / times[workers]:.2f}×",
                )
            )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small sizes (a smoke run)")
    args = parser.parse_args()
    quick = args.quick
    rows = []
    rows += closed_form(10**5 if quick else 10**6, 3 if quick else 10)
    rows += drag(10**3 if quick else 10**4, 3 if quick else 10, 20 if quick else 200)
    rows += sessions(100 if quick else 1000, 60, 1 if quick else 5)
    rows += sweep_speedup(20 if quick else 400)
    rows += parallel_control(300_000 if quick else 3_000_000)
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"cores: {os.cpu_count()}, load average at the end: {load}, numpy {np.__version__}")
    print("| benchmark | size | best time (s) | rate | target / note |")
    print("|---|---|---:|---:|---|")
    for name, size, seconds, rate, target in rows:
        print(f"| {name} | {size} | {seconds:.4f} | {rate} | {target} |")


if __name__ == "__main__":
    main()
