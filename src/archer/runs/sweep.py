"""The engine: every pending session of a study, in parallel, streamed into the results store.

Every command that runs many sessions (``archer sweep``, ``benchmark``, ``n-sweep``,
``reproduce``) is a study run by :func:`sweep`:

1. Validate the config (:mod:`archer.runs.grid`), then open the store and bind it to the config,
   before any work: a file of another kind or a store of another config is refused and left
   unchanged, a finished study does nothing.
2. Split the pending sessions into jobs of at most ``chunk_size`` sessions of one cell; a job runs
   them with :func:`~archer.runs.session.run_sessions` (the learner's batched runner where it has
   one, which gives the same numbers), with BLAS held to one thread (tiny matrices run about 15×
   faster that way than on a contended pool).
3. Run the jobs with joblib: ``loky`` across local cores (default), ``sequential`` in this
   process, or ``dask`` on a ``distributed`` cluster (a scheduler address or a local cluster).
   Results come back as jobs finish and this process writes each job's sessions in one
   transaction, so a crash loses at most the running jobs. A worker ends itself when this
   process dies (:func:`end_with_parent`), so ``kill -9`` leaves no worker behind.

Every number depends only on the config: a session's streams come from the one seeding rule
(:mod:`archer.runs.seeds`), so the store is the same for any worker count, backend or order.
A run that fails before it stored its first session removes the store it created, so the
corrected command is not refused.
"""

from __future__ import annotations

import json
import os
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from time import perf_counter
from typing import Any

import numpy as np
from joblib import Parallel, delayed, parallel_config
from threadpoolctl import threadpool_limits

from archer.results.store import ResultsStore, SessionRecord, StoreError, TrialRow
from archer.runs.grid import SessionSpec, StudyConfig, load_config, parse_config
from archer.runs.seeds import session_seeds
from archer.runs.session import SessionResult, run_sessions
from archer.tasks.base import Task
from archer.tasks.noise import NoiseWrapper, core_task, noiseless_outcome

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
        unavailable: learners whose optional package is missing (name → the archer extra);
            their sessions were not run.
    """

    store: Path
    total: int
    skipped: int
    ran: int
    unavailable: dict[str, str]


def default_store(name: str) -> Path:
    """``archer-results/NAME.sqlite`` under the current folder, for the study called ``name``."""
    return Path("archer-results") / f"{name}.sqlite"


def sweep(
    config: StudyConfig | Mapping[str, Any] | str | Path,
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
        config: a :class:`StudyConfig`, a dict in the TOML layout, or the path of a TOML file.
        store: the SQLite results file; default ``archer-results/NAME.sqlite``.
        resume: continue a store that holds part of this study. Without it a partly written
            store is refused (a finished one just does nothing).
        n_jobs: joblib workers (−1: one per core); ignored by ``sequential``.
        backend: ``"loky"`` (local processes), ``"sequential"`` or ``"dask"``.
        dask_scheduler: with ``backend="dask"``, the scheduler's address; ``None`` starts a local
            cluster of ``n_jobs`` workers (``pip install "archer[dask]"``).
        progress: called as ``progress(done, to_run)`` after each job is stored.

    Raises:
        ValueError: a bad config or backend, a file that is not a results store, a store of
            another config, or a partly written one without ``resume``; all before any session
            runs.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, int) or n_jobs == 0 or n_jobs < -1:
        raise ValueError(f"n_jobs must be a positive integer or -1, got {n_jobs!r}")
    if dask_scheduler is not None and backend != "dask":
        raise ValueError(f"dask_scheduler={dask_scheduler!r} needs backend='dask'")
    cfg = _as_config(config)
    path = Path(store) if store is not None else default_store(cfg.name)
    created = not path.exists()
    if created:
        path.parent.mkdir(parents=True, exist_ok=True)
    stored = 0
    try:
        with ResultsStore(path, create=True) as db:
            db.claim(cfg.name, cfg.normalised, cfg.config_hash)
            done = db.done()
            missing = {
                s.entry.name: s.entry.requires for s in cfg.sessions if not s.entry.available
            }
            unavailable = {name: req[1] for name, req in missing.items() if req is not None}
            if unavailable:
                db.note("unavailable", unavailable)
            pending = [
                s for s in cfg.sessions if s.index not in done and s.entry.name not in unavailable
            ]
            if done and pending and not resume:
                raise StoreError(
                    f"the store {str(path)!r} already holds {len(done)} of {len(cfg.sessions)} "
                    f"sessions of this study; resume it (--resume) to run the other "
                    f"{len(pending)}"
                )
            if pending:
                for records in _execute(
                    chunks(pending, cfg.chunk_size), cfg, n_jobs, backend, dask_scheduler
                ):
                    db.write(records)
                    stored += len(records)
                    if progress is not None:
                        progress(stored, len(pending))
    except BaseException:
        if created and stored == 0:
            _remove_store(path)
        raise
    return SweepOutcome(path, len(cfg.sessions), len(done), len(pending), unavailable)


def _remove_store(path: Path) -> None:
    """Remove a store this run created and never wrote a session to (and its WAL files)."""
    for suffix in ("", "-wal", "-shm", "-journal"):
        Path(f"{path}{suffix}").unlink(missing_ok=True)


def _as_config(config: StudyConfig | Mapping[str, Any] | str | Path) -> StudyConfig:
    if isinstance(config, StudyConfig):
        return config
    if isinstance(config, str | Path):
        return load_config(config)
    if isinstance(config, Mapping):
        return parse_config(config)
    raise TypeError(f"config must be a StudyConfig, a dict or a TOML path, got {config!r}")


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
    cfg: StudyConfig,
    n_jobs: int,
    backend: str,
    dask_scheduler: str | None,
) -> Iterator[list[SessionRecord]]:
    params = (cfg.root_seed, cfg.trials, cfg.stop_within)
    if backend == "sequential":
        for job in jobs:
            yield run_job(job, *params)
        return
    calls = (delayed(run_job)(job, *params) for job in jobs)
    workers = min(n_jobs if n_jobs > 0 else _cores(), len(jobs))  # never more than the work
    if backend == "loky":
        with parallel_config(backend="loky", initializer=end_with_parent, initargs=(os.getpid(),)):
            yield from Parallel(n_jobs=workers, return_as="generator_unordered")(calls)
        return
    with _dask_client(dask_scheduler, workers), parallel_config(backend="dask"):
        yield from Parallel(return_as="generator_unordered")(calls)


def _cores() -> int:
    from joblib import cpu_count

    return max(1, int(cpu_count()))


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
    with (
        LocalCluster(n_workers=n_jobs, threads_per_worker=1) as cluster,
        Client(cluster) as client,
    ):
        yield client


_watching: list[int] = []  # the parent this process watches, once started


def end_with_parent(parent: int, poll_s: float = 0.5) -> None:
    """Exit this process as soon as ``parent``, the process that started it, is gone (the
    initializer of the loky workers).

    joblib's loky workers outlive a parent killed with ``kill -9`` (they wait for work for
    minutes); a daemon thread polls ``os.getppid()``, which is no longer ``parent`` once the
    parent has died (the orphan is adopted; also if it died while this worker was starting), and
    ends the worker with ``os._exit``. Started once per process.
    """
    if _watching:
        return
    _watching.append(parent)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(poll_s)
        os._exit(1)

    threading.Thread(target=watch, name="archer-parent-watch", daemon=True).start()


def run_job(
    job: Sequence[SessionSpec], root_seed: int, trials: int, stop_within: float | None
) -> list[SessionRecord]:
    """Run the sessions of one job (one cell) and return what the store records of them."""
    first = job[0]
    seeds = [session_seeds(root_seed, s.task, s.seed_index) for s in job]
    tasks = [
        s.task_preset.make(seed.task, **s.task_options) for s, seed in zip(job, seeds, strict=True)
    ]
    theta0: Any = tasks[0].theta0  # type: ignore[attr-defined]
    start = perf_counter()
    with threadpool_limits(limits=1, user_api="blas"):
        results = run_sessions(
            tasks,
            first.entry,
            theta0,
            [seed.learner for seed in seeds],
            trials,
            stop_within,
            **first.learner_options,
        )
    wall = (perf_counter() - start) / len(job)
    truth = noise_free_feedback(tasks, results)
    return [
        session_record(s, task, result, true_fb, root_seed, wall)
        for s, task, result, true_fb in zip(job, tasks, results, truth, strict=True)
    ]


def noise_free_feedback(tasks: Sequence[Task], results: Sequence[SessionResult]) -> list[Any]:
    """Per session, the noise-free feedback of its commanded θ (what success is judged on).

    A task without ``noiseless`` is taken as noise-free (its feedback is the truth). Chains of
    noise wrappers around equal cores are evaluated in one batched call of the core.
    """
    cores = [core_task(task) for task in tasks]
    if not any(isinstance(task, NoiseWrapper) for task in tasks):
        return [r.feedback for r in results]
    if all(core == cores[0] for core in cores):
        thetas = np.concatenate([r.thetas for r in results])
        fb = np.asarray(cores[0].evaluate(thetas).feedback, dtype=float)
        return np.split(fb, np.cumsum([r.n_trials for r in results])[:-1])
    return [noiseless_outcome(t, r.thetas).feedback for t, r in zip(tasks, results, strict=True)]


def session_record(
    spec: SessionSpec,
    task: Task,
    result: SessionResult,
    true_fb: Any,
    root_seed: int,
    wall_s: float,
) -> SessionRecord:
    """The store's rows for one session; success is judged on the noise-free outcome."""
    true_fb = np.asarray(true_fb, dtype=float)
    true_dist = np.linalg.norm(true_fb.reshape(result.n_trials, -1) - result.target, axis=1)
    radius = float(getattr(task, "success_radius", 0.05))
    hits = np.flatnonzero(true_dist < radius)
    seeds = session_seeds(root_seed, spec.task, spec.seed_index)
    session = {
        "session": spec.index,
        "learner": spec.learner,
        "learner_name": spec.learner_name,
        "learner_options": _json(spec.learner_options),
        "task": spec.task,
        "preset": spec.preset,
        "task_options": _json(spec.task_options),
        "seed_index": spec.seed_index,
        "seed": _json(
            {
                "root_seed": root_seed,
                "learner": list(seeds.learner.spawn_key),
                "task": list(seeds.task.spawn_key),
            }
        ),
        "trials": result.n_trials,
        "stop_reason": result.stop_reason,
        "success_radius": radius,
        "first_hit": int(hits[0]) + 1 if hits.size else None,
        "best_distance": float(true_dist.min()),
        "final_distance": float(true_dist[-1]),
        "max_theta_norm": float(np.linalg.norm(result.thetas, axis=1).max()),
        "counters": _json(result.counters),
        "wall_s": wall_s,
    }
    events = result.events or tuple(() for _ in range(result.n_trials))
    thetas, feedback = result.thetas.tolist(), result.feedback.tolist()
    trials = [
        TrialRow(
            spec.index,
            t + 1,
            tuple(thetas[t]),
            tuple(feedback[t]),
            float(result.distances[t]),
            float(true_dist[t]),
            bool(result.reached[t]),
            tuple(events[t]),
        )
        for t in range(result.n_trials)
    ]
    return SessionRecord(session, trials)


def _json(value: Any) -> str:
    return json.dumps(value, sort_keys=True)
