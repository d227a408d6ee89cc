"""Run a sweep: every pending session of the grid, in parallel, streamed into the store.

1. Validate the config (experiments/config.py) and bind the store to it, before any work: a
   store written by another config is refused, a finished sweep does nothing.
2. Split the pending sessions into jobs of at most ``chunk_size`` sessions of one cell; a job
   runs them with the learner's batch runner (bit-identical to one at a time) or one by one.
3. Run the jobs with joblib: ``loky`` across local cores (default), ``sequential`` in this
   process, or ``dask`` on a ``distributed`` cluster (a scheduler address or a local cluster).
   Results come back as jobs finish (``return_as="generator_unordered"``) and this process
   writes each job's sessions in one transaction, so a crash loses at most the running jobs.

Every number depends only on the config: a session's streams come from its seed index
(experiments/config.py), so the store is the same for any worker count, backend or order.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from joblib import Parallel, delayed, parallel_config

from archer.experiments.config import (
    SessionSpec,
    SweepConfig,
    learner_seed,
    load_config,
    parse_config,
    task_seed,
)
from archer.experiments.registry import BATCH_RUNNERS, make_learner, make_task
from archer.experiments.session import SessionResult, run_session
from archer.experiments.store import SessionRecord, SweepStore
from archer.tasks.base import Task
from archer.tasks.noise import NoiseWrapper, noiseless_outcome

BACKENDS = ("loky", "sequential", "dask")
ProgressFn = Callable[[int, int], None]
"""``progress(sessions_done, sessions_to_run)``, called after each stored job."""


@dataclass(frozen=True)
class SweepOutcome:
    """What a call of :func:`sweep` did.

    Attributes:
        store: the results file.
        total: sessions in the grid.
        skipped: sessions already in the store before this call.
        ran: sessions run and stored by this call.
    """

    store: Path
    total: int
    skipped: int
    ran: int


def default_store(config: SweepConfig) -> Path:
    """``archer-results/NAME.sqlite`` under the current folder."""
    return Path("archer-results") / f"{config.name}.sqlite"


def sweep(
    config: SweepConfig | Mapping[str, Any] | str | Path,
    store: str | Path | None = None,
    *,
    resume: bool = False,
    n_jobs: int = -1,
    backend: str = "loky",
    dask_scheduler: str | None = None,
    progress: ProgressFn | None = None,
) -> SweepOutcome:
    """Run every session of ``config`` that ``store`` does not hold yet.

    Args:
        config: a :class:`SweepConfig`, a dict in the TOML layout, or the path of a TOML file.
        store: the SQLite results file; default ``archer-results/NAME.sqlite``.
        resume: continue a store that holds part of this sweep. Without it a partly written
            store is refused (a finished one just does nothing).
        n_jobs: joblib workers (−1: one per core); ignored by ``sequential``.
        backend: ``"loky"`` (local processes), ``"sequential"`` or ``"dask"``.
        dask_scheduler: with ``backend="dask"``, the scheduler's address; ``None`` starts a local
            cluster of ``n_jobs`` workers (``pip install "archer[dask]"``).
        progress: called as ``progress(done, to_run)`` after each job is stored.

    Raises:
        ValueError: a bad config or backend, or a store written by another config or partly
            written without ``resume``; raised before any session runs.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, int) or n_jobs == 0 or n_jobs < -1:
        raise ValueError(f"n_jobs must be a positive integer or -1, got {n_jobs!r}")
    if dask_scheduler is not None and backend != "dask":
        raise ValueError(f"dask_scheduler={dask_scheduler!r} needs backend='dask'")
    cfg = _as_config(config)
    path = Path(store) if store is not None else default_store(cfg)
    with SweepStore(path) as db:
        db.claim(cfg.name, cfg.normalised, cfg.config_hash)
        done = db.done()
        pending = [s for s in cfg.sessions if s.index not in done]
        if done and pending and not resume:
            raise ValueError(
                f"the store {str(path)!r} already holds {len(done)} of {len(cfg.sessions)} "
                f"sessions of this sweep; pass resume (--resume) to run the other {len(pending)}"
            )
        if pending:
            jobs = chunks(pending, cfg.chunk_size)
            finished = 0
            for records in _execute(jobs, cfg, n_jobs, backend, dask_scheduler):
                db.write(records)
                finished += len(records)
                if progress is not None:
                    progress(finished, len(pending))
    return SweepOutcome(path, len(cfg.sessions), len(done), len(pending))


def _as_config(config: SweepConfig | Mapping[str, Any] | str | Path) -> SweepConfig:
    if isinstance(config, SweepConfig):
        return config
    if isinstance(config, str | Path):
        return load_config(config)
    if isinstance(config, Mapping):
        return parse_config(config)
    raise TypeError(f"config must be a SweepConfig, a dict or a TOML path, got {config!r}")


def chunks(sessions: Sequence[SessionSpec], size: int) -> list[list[SessionSpec]]:
    """Consecutive runs of at most ``size`` sessions that share a cell, in grid order."""
    out: list[list[SessionSpec]] = []
    for spec in sessions:
        if out and out[-1][-1].cell == spec.cell and len(out[-1]) < size:
            out[-1].append(spec)
        else:
            out.append([spec])
    return out


def _execute(
    jobs: list[list[SessionSpec]],
    cfg: SweepConfig,
    n_jobs: int,
    backend: str,
    dask_scheduler: str | None,
) -> Iterator[list[SessionRecord]]:
    params = (cfg.root_seed, cfg.trials, cfg.stop_within, cfg.config_hash)
    calls = (delayed(run_job)(job, *params) for job in jobs)
    if backend == "sequential":
        for job in jobs:
            yield run_job(job, *params)
        return
    if backend == "loky":
        yield from Parallel(n_jobs=n_jobs, backend="loky", return_as="generator_unordered")(calls)
        return
    with _dask_client(dask_scheduler, n_jobs), parallel_config(backend="dask"):
        yield from Parallel(return_as="generator_unordered")(calls)


@contextmanager
def _dask_client(address: str | None, n_jobs: int) -> Iterator[Any]:
    try:
        from distributed import Client, LocalCluster
    except ImportError as exc:  # pragma: no cover - the test extra installs it
        raise ImportError(
            'the dask backend needs dask.distributed: pip install "archer[dask]"'
        ) from exc
    if address is not None:
        with Client(address) as client:
            yield client
        return
    workers = None if n_jobs == -1 else n_jobs
    with (
        LocalCluster(n_workers=workers, threads_per_worker=1) as cluster,
        Client(cluster) as client,
    ):
        yield client


def run_job(
    job: Sequence[SessionSpec],
    root_seed: int,
    trials: int,
    stop_within: float | None,
    config_hash: str,
) -> list[SessionRecord]:
    """Run the sessions of one job (one cell) and return what the store records of them."""
    first = job[0]
    tasks = [make_task(s.variant, task_seed(root_seed, s.seed_index), s.task_options) for s in job]
    theta0: Any = tasks[0].theta0  # type: ignore[attr-defined]
    seeds = [learner_seed(root_seed, s.seed_index) for s in job]
    runner = BATCH_RUNNERS.get(first.learner_name)
    if runner is not None:
        results = runner(tasks, theta0, seeds, trials, stop_within, **first.learner_options)
    else:
        results = [
            run_session(
                task,
                make_learner(s.learner_name, theta0, seed, s.learner_options),
                trials,
                stop_within,
            )
            for s, task, seed in zip(job, tasks, seeds, strict=True)
        ]
    truth = _noise_free_feedback(tasks, results)
    return [
        _record(s, task, result, true_fb, root_seed, config_hash)
        for s, task, result, true_fb in zip(job, tasks, results, truth, strict=True)
    ]


def _noise_free_feedback(tasks: Sequence[Task], results: Sequence[SessionResult]) -> list[Any]:
    """Per session, the noise-free feedback of its commanded θ (what success is judged on).

    A task without ``noiseless`` is taken as noise-free (its feedback is the truth). Chains of
    noise wrappers around equal cores are evaluated in one batched call of the core.
    """
    cores = [_core(task) for task in tasks]
    if not any(core is not task for core, task in zip(cores, tasks, strict=True)):
        return [r.feedback for r in results]
    if all(core == cores[0] for core in cores):
        thetas = np.concatenate([r.thetas for r in results])
        fb = np.asarray(cores[0].evaluate(thetas).feedback, dtype=float)
        return np.split(fb, np.cumsum([r.n_trials for r in results])[:-1])
    return [noiseless_outcome(t, r.thetas).feedback for t, r in zip(tasks, results, strict=True)]


def _core(task: Task) -> Task:
    """The task inside every noise wrapper."""
    while isinstance(task, NoiseWrapper):
        task = task.task
    return task


def _record(
    spec: SessionSpec,
    task: Task,
    result: SessionResult,
    true_fb: Any,
    root_seed: int,
    config_hash: str,
) -> SessionRecord:
    """The store's rows for one session; distances to the target of the noise-free outcome."""
    true_fb = np.asarray(true_fb, dtype=float)
    true_dist = np.linalg.norm(true_fb.reshape(result.n_trials, -1) - result.target, axis=1)
    radius = float(getattr(task, "success_radius", 0.05))
    hits = np.flatnonzero(true_dist < radius)
    session = {
        "session": spec.index,
        "learner": spec.learner,
        "learner_name": spec.learner_name,
        "learner_options": json.dumps(spec.learner_options, sort_keys=True),
        "task": spec.task,
        "variant": spec.variant,
        "task_options": json.dumps(spec.task_options, sort_keys=True),
        "seed_index": spec.seed_index,
        "seed": json.dumps(
            {"root_seed": root_seed, "learner": [spec.seed_index, 0], "task": [spec.seed_index, 1]}
        ),
        "config_hash": config_hash,
        "trials": result.n_trials,
        "stop_reason": result.stop_reason,
        "success_radius": radius,
        "first_hit": int(hits[0]) + 1 if hits.size else None,
        "best_distance": float(true_dist.min()),
        "final_distance": float(true_dist[-1]),
        "counters": json.dumps(result.counters, sort_keys=True),
    }
    events = result.events or tuple(() for _ in range(result.n_trials))
    thetas, feedback = result.thetas.tolist(), result.feedback.tolist()
    trials = [
        (
            spec.index,
            t + 1,
            _json_list(thetas[t]),
            _json_list(feedback[t]),
            float(result.distances[t]),
            float(true_dist[t]),
            int(result.reached[t]),
            ";".join(events[t]),
        )
        for t in range(result.n_trials)
    ]
    return SessionRecord(session, trials)


def _json_list(values: list[float]) -> str:
    """``json.dumps`` of a list of finite floats, five times faster (``repr`` is exact)."""
    return "[" + ", ".join(map(repr, values)) + "]"
