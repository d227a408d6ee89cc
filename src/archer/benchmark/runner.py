"""``archer benchmark``'s engine: every learner on every scenario, the same seeds for all.

1. Session s of scenario c uses ``SeedSequence(seed, spawn_key=(crc32(c), s))``, split into a
   learner stream and a task stream. Every learner gets the same two streams in session s, so
   they meet the same noise; no number depends on the worker count or the order.
2. A session is :func:`~archer.experiments.session.run_session`; afterwards every commanded θ
   is scored on the truth, the noise-free outcome of the commanded θ
   (:func:`~archer.tasks.noiseless_outcome`).
3. Sessions run in chunks across cores with joblib (loky); each finished chunk is committed to
   the SQLite store (:mod:`archer.benchmark.store`) before anything is computed from it, and a
   rerun with the same folder only runs what is missing.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from time import perf_counter

import numpy as np
from joblib import Parallel, delayed
from threadpoolctl import threadpool_limits

from archer._validation import at_least, positive
from archer.benchmark.learners import LEARNERS, OPTIONAL, available, get_learner
from archer.benchmark.scenarios import SCENARIOS, get_scenario
from archer.benchmark.store import BenchmarkStore, SessionRecord
from archer.experiments.session import run_session
from archer.tasks import noiseless_outcome

QUICK_SESSIONS = 100


@dataclass(frozen=True)
class BenchmarkConfig:
    """What ``archer benchmark`` runs.

    Attributes:
        sessions: sessions per scenario × learner (1,000 for the README; ``--quick`` 100).
        trials: trials per session (60, [CE §4.1]).
        seed: root of every session's seed.
        radius: success radius on the truth, metres (5 cm, [CE §4.1]).
        scenarios: scenario names (default all, :mod:`archer.benchmark.scenarios`).
        learners: learner names (default all, :mod:`archer.benchmark.learners`).
        chunk: sessions per parallel job.
    """

    sessions: int = 1000
    trials: int = 60
    seed: int = 0
    radius: float = 0.05
    scenarios: tuple[str, ...] = field(default_factory=lambda: tuple(SCENARIOS))
    learners: tuple[str, ...] = field(default_factory=lambda: tuple(LEARNERS))
    chunk: int = 25

    def __post_init__(self) -> None:
        at_least(self.sessions, 1, "sessions")
        at_least(self.trials, 1, "trials")
        at_least(self.seed, 0, "seed")
        positive(self.radius, "radius")
        at_least(self.chunk, 1, "chunk")
        for name in self.scenarios:
            get_scenario(name)
        for name in self.learners:
            get_learner(name)
        if not self.scenarios or not self.learners:
            raise ValueError("a benchmark needs at least one scenario and one learner")


def session_seed(root: int, scenario: str, session: int) -> np.random.SeedSequence:
    """The seed of session ``session`` of ``scenario``: the same for every learner."""
    return np.random.SeedSequence(root, spawn_key=(zlib.crc32(scenario.encode()), session))


def run_one(scenario: str, learner: str, session: int, trials: int, root: int) -> SessionRecord:
    """One session, scored on the truth (module docstring, steps 1–2)."""
    spec = get_scenario(scenario)
    learner_seed, task_seed = session_seed(root, scenario, session).spawn(2)
    task = spec.build(np.random.default_rng(task_seed))
    model = get_learner(learner)(spec.start, np.random.default_rng(learner_seed))
    start = perf_counter()
    try:
        result = run_session(task, model, trials=trials)
    finally:
        close = getattr(model, "close", None)
        if callable(close):
            close()
    wall = perf_counter() - start
    truth = np.asarray(noiseless_outcome(task, result.thetas).distance, dtype=float)
    speeds = np.linalg.norm(result.thetas, axis=1)
    return SessionRecord(
        scenario=scenario,
        learner=learner,
        session=session,
        truth=truth,
        observed=result.distances,
        max_speed=float(np.max(speeds)),
        nonfinite=not bool(np.all(np.isfinite(result.thetas)) and np.all(np.isfinite(truth))),
        counters=dict(result.counters),
        wall_s=wall,
    )


def run_chunk(
    scenario: str, learner: str, sessions: list[int], trials: int, root: int
) -> list[SessionRecord]:
    """Several sessions in one worker, with BLAS held to one thread (module docstring)."""
    with _one_blas_thread():
        return [run_one(scenario, learner, s, trials, root) for s in sessions]


@contextmanager
def _one_blas_thread() -> Iterator[None]:
    """Tiny matrices (3×3) run ~15× faster on one BLAS thread than on a contended pool."""
    with threadpool_limits(limits=1, user_api="blas"):
        yield


def run_benchmark(
    config: BenchmarkConfig,
    out: Path,
    n_jobs: int = -1,
    progress: Callable[[int, int], None] | None = None,
) -> BenchmarkStore:
    """Run (or complete) the benchmark into ``out/benchmark.sqlite`` and return the store.

    Args:
        config: what to run.
        out: the output folder (created if needed).
        n_jobs: joblib workers (−1: all cores).
        progress: called as ``progress(done, total)`` sessions after each chunk.

    Learners whose optional package is missing are skipped and listed in the store's
    ``skipped`` entry (name → the extra that installs them).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    store = BenchmarkStore(out / "benchmark.sqlite")
    store.bind_config(asdict(config))

    skipped = {name: OPTIONAL[name][1] for name in config.learners if not available(name)}
    store.set_meta("skipped", skipped)
    jobs = []
    for scenario in config.scenarios:
        for learner in config.learners:
            if learner in skipped:
                continue
            done = store.done(scenario, learner)
            missing = [s for s in range(config.sessions) if s not in done]
            for i in range(0, len(missing), config.chunk):
                jobs.append((scenario, learner, missing[i : i + config.chunk]))
    total = sum(len(j[2]) for j in jobs)
    finished = 0
    if progress is not None:
        progress(finished, total)
    if jobs:
        parallel = Parallel(n_jobs=n_jobs, return_as="generator_unordered")
        tasks = (delayed(run_chunk)(sc, ln, ss, config.trials, config.seed) for sc, ln, ss in jobs)
        for records in parallel(tasks):
            store.add(records)
            finished += len(records)
            if progress is not None:
                progress(finished, total)
    return store
