"""The paper's open question (§3.2): which N should ARCHER use, given noise and nonlinearity?

[CE §3.2] argues that N should grow with the observation noise (more points average it out of the
weights) and shrink with the nonlinearity (only the closest points are linear enough), and used
N = 3 because the real observations were nearly exact. This sweep answers it for the published
rule (:class:`~archer.learners.archer.ARCHER`, warm-up 3 trials of s₀ = 0.5 m/s, pinv, tie-break):

- N ∈ {3, 4, 5, 8} × observation noise σ_r ∈ {0, 0.5, 1, 2} cm × drag off / on
  (k = 0.03 /m with a 1.5 m/s cross-wind, the ``drag_wind`` scenario), from θ₀ = (4, 0.3, 2.2);
- session s of a noise × drag cell uses the same seeds for every N, so the N are compared on the
  same noise draws and warm-up perturbations;
- success is judged on the truth, as in ``archer benchmark``; the sessions are stored in the same
  kind of SQLite file (:mod:`archer.benchmark.store`).
"""

from __future__ import annotations

import zlib
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from time import perf_counter
from typing import Any

import numpy as np
from joblib import Parallel, delayed

from archer._validation import at_least
from archer.benchmark.runner import _one_blas_thread
from archer.benchmark.scenarios import DRAG_STEPS, PAPER_THETA0
from archer.benchmark.store import BenchmarkStore, SessionRecord
from archer.experiments.session import run_session
from archer.learners import ARCHER
from archer.reporting.benchmark import summarise_records
from archer.tasks import ArcheryTask, DragArcheryTask, ObservationNoise, Task, noiseless_outcome

N_VALUES = (3, 4, 5, 8)
NOISE_LEVELS = (0.0, 0.005, 0.01, 0.02)  # metres
DRAG = (False, True)


@dataclass(frozen=True)
class NSweepConfig:
    """What ``archer n-sweep`` runs (module docstring)."""

    sessions: int = 300
    trials: int = 60
    seed: int = 0
    radius: float = 0.05
    chunk: int = 50

    def __post_init__(self) -> None:
        at_least(self.sessions, 1, "sessions")
        at_least(self.trials, 1, "trials")
        at_least(self.seed, 0, "seed")
        at_least(self.chunk, 1, "chunk")


def cell_name(noise: float, drag: bool) -> str:
    """The store's scenario key of one noise × drag cell, e.g. ``obs=0.01,drag=on``."""
    return f"obs={noise:g},drag={'on' if drag else 'off'}"


def build_task(noise: float, drag: bool, rng: np.random.Generator) -> Task:
    """The cell's task: ballistic or drag + wind, with observation noise σ_r = ``noise``."""
    base: Task = (
        DragArcheryTask(drag=0.03, wind=(0.0, 1.5, 0.0), steps=DRAG_STEPS)
        if drag
        else ArcheryTask()
    )
    return ObservationNoise(base, noise, seed=rng) if noise > 0 else base


def run_cell_chunk(
    noise: float, drag: bool, n_best: int, sessions: list[int], config: NSweepConfig
) -> list[SessionRecord]:
    """Sessions of ARCHER with N = ``n_best`` on one cell, scored on the truth."""
    name = cell_name(noise, drag)
    records = []
    with _one_blas_thread():
        for s in sessions:
            seq = np.random.SeedSequence(config.seed, spawn_key=(zlib.crc32(name.encode()), s))
            learner_seed, task_seed = seq.spawn(2)
            task = build_task(noise, drag, np.random.default_rng(task_seed))
            learner = ARCHER(PAPER_THETA0, seed=np.random.default_rng(learner_seed), n_best=n_best)
            start = perf_counter()
            result = run_session(task, learner, trials=config.trials)
            truth = np.asarray(noiseless_outcome(task, result.thetas).distance, dtype=float)
            records.append(
                SessionRecord(
                    scenario=name,
                    learner=f"N={n_best}",
                    session=s,
                    truth=truth,
                    observed=result.distances,
                    max_speed=float(np.linalg.norm(result.thetas, axis=1).max()),
                    nonfinite=not bool(np.all(np.isfinite(truth))),
                    counters=dict(result.counters),
                    wall_s=perf_counter() - start,
                )
            )
    return records


def run_nsweep(
    config: NSweepConfig,
    out: Path,
    n_jobs: int = -1,
    progress: Callable[[int, int], None] | None = None,
) -> BenchmarkStore:
    """Run (or complete) the sweep into ``out/nsweep.sqlite``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    store = BenchmarkStore(out / "nsweep.sqlite")
    store.bind_config(asdict(config))
    jobs = []
    for drag in DRAG:
        for noise in NOISE_LEVELS:
            for n_best in N_VALUES:
                done = store.done(cell_name(noise, drag), f"N={n_best}")
                missing = [s for s in range(config.sessions) if s not in done]
                for i in range(0, len(missing), config.chunk):
                    jobs.append((noise, drag, n_best, missing[i : i + config.chunk]))
    total, finished = sum(len(j[3]) for j in jobs), 0
    if progress is not None:
        progress(0, total)
    if jobs:
        parallel = Parallel(n_jobs=n_jobs, return_as="generator_unordered")
        for records in parallel(delayed(run_cell_chunk)(*job, config) for job in jobs):
            store.add(records)
            finished += len(records)
            if progress is not None:
                progress(finished, total)
    return store


def summarise_nsweep(store: BenchmarkStore) -> dict[str, Any]:
    """Per cell and N: the benchmark's statistics, and which N wins each cell.

    The winner of a cell has the lowest mean first-hit trial (unsolved sessions count as the
    budget + 1); ties go to the smaller N.
    """
    config = store.config()
    cells = []
    for drag in DRAG:
        for noise in NOISE_LEVELS:
            name = cell_name(noise, drag)
            rows = {}
            for n_best in N_VALUES:
                records = store.records(name, f"N={n_best}")
                if len(records) != config["sessions"]:
                    raise ValueError(
                        f"{store.path}: {name}, N={n_best} has {len(records)} of "
                        f"{config['sessions']} sessions; run the sweep again to complete it"
                    )
                row = summarise_records(records, config["radius"])
                row.pop("curve"), row.pop("median_curve")
                rows[str(n_best)] = row
            winner = min(N_VALUES, key=lambda n: (rows[str(n)]["mean_first_hit"], n))
            cells.append({"noise": noise, "drag": drag, "by_n": rows, "winner": winner})
    return {"config": config, "n_values": list(N_VALUES), "cells": cells}
