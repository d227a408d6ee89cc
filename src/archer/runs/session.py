"""Learning sessions: the loop that joins a task and a learner, one session or many at once."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from archer._validation import Array, SeedLike, at_least, positive
from archer.learners.base import Learner
from archer.learners.batched import BatchTrials
from archer.learners.registry import LearnerEntry
from archer.tasks.base import Task, as_task
from archer.tasks.noise import evaluate_each


@dataclass(frozen=True)
class SessionResult:
    """Every trial of one session, in order.

    Attributes:
        learner: the learner's name.
        thetas: the executed θ, shape ``(T, d)``.
        feedback: what each trial returned, shape ``(T, m)``.
        distances: ``‖feedback − target‖``, shape ``(T,)``.
        reached: ``False`` where the shot never produced a real outcome, shape ``(T,)``.
        target: the learner's target r_T.
        counters: how often each of the learner's safeguards fired (e.g. ``tie_breaks``).
        events: per trial, the names of the safeguards that fired while the learner proposed it.
        stop_reason: ``"budget"`` (all trials used) or ``"within"`` (stopped at ``stop_within``).
    """

    learner: str
    thetas: Array
    feedback: Array
    distances: Array
    reached: NDArray[np.bool_]
    target: Array
    counters: dict[str, int] = field(default_factory=dict)
    events: tuple[tuple[str, ...], ...] = ()
    stop_reason: str = "budget"

    @property
    def n_trials(self) -> int:
        """Number of trials run."""
        return int(self.distances.size)

    def first_hit(self, radius: float = 0.05) -> int | None:
        """1-based index of the first trial within ``radius`` of the target, or ``None``."""
        positive(radius, "radius")
        hits = np.flatnonzero(self.distances < radius)
        return int(hits[0]) + 1 if hits.size else None

    def fired_before_first_hit(self, event: str, radius: float = 0.05) -> bool:
        """Whether safeguard ``event`` fired on a trial up to the first hit (or at all, if none)."""
        last = self.first_hit(radius) or self.n_trials
        return any(event in fired for fired in self.events[:last])

    def best_so_far(self) -> Array:
        """Running minimum of the distance, shape ``(T,)``."""
        return np.minimum.accumulate(self.distances)


def run_session(
    task: Task | Callable[[Array], ArrayLike],
    learner: Learner,
    trials: int = 60,
    stop_within: float | None = None,
) -> SessionResult:
    """Run ``learner`` on ``task`` for up to ``trials`` trials.

    Args:
        task: anything with ``evaluate(theta) -> Outcome``, or a callable ``f(theta) -> feedback``.
        learner: an ask/tell learner; it may already hold trials (they are not repeated).
        trials: the budget of new trials, at least 1.
        stop_within: stop at the first trial closer than this to the target ([CE §4.1]'s
            Fig. 2 mode uses 0.05 m); ``None`` runs the whole budget (Fig. 3 mode).
    """
    at_least(trials, 1, "trials")
    if stop_within is not None:
        positive(stop_within, "stop_within")
    task = as_task(task)
    thetas, feedback, reached, events = [], [], [], []
    stop_reason = "budget"
    for _ in range(trials):
        before = dict(learner.counters)
        theta = learner.ask()
        events.append(tuple(k for k, v in learner.counters.items() if v > before.get(k, 0)))
        outcome = task.evaluate(theta)
        learner.tell(theta, outcome.feedback)
        thetas.append(theta)
        feedback.append(np.asarray(outcome.feedback, dtype=float))
        reached.append(bool(outcome.reached))
        assert learner.target is not None  # set by the first tell
        if stop_within is not None and np.linalg.norm(feedback[-1] - learner.target) < stop_within:
            stop_reason = "within"
            break
    assert learner.target is not None
    fb = np.array(feedback)
    return SessionResult(
        learner=learner.name,
        thetas=np.array(thetas),
        feedback=fb,
        distances=np.linalg.norm(fb - learner.target, axis=1),
        reached=np.array(reached),
        target=learner.target.copy(),
        counters=dict(learner.counters),
        events=tuple(events),
        stop_reason=stop_reason,
    )


def run_sessions(
    tasks: Sequence[Task],
    entry: LearnerEntry,
    theta0: ArrayLike,
    seeds: Sequence[SeedLike],
    trials: int = 60,
    stop_within: float | None = None,
    target: ArrayLike | None = None,
    **options: Any,
) -> list[SessionResult]:
    """Session i is ``run_session(tasks[i], entry.build(theta0, target, seed=seeds[i]), ...)``.

    A learner class with its own batched runner (``run_batch``: ARCHER, PoWER) runs all sessions
    in one numpy loop, which gives the same numbers bit for bit; any other runs them one by one.
    Learners with a ``close()`` (the DFO-LS adapter's worker thread) are closed afterwards.
    """
    if len(tasks) != len(seeds):
        raise ValueError(f"need one task per seed, got {len(tasks)} tasks and {len(seeds)} seeds")
    merged = {**entry.options, **options}
    if entry.batched:

        def evaluate(rows: NDArray[np.intp], thetas: Array) -> tuple[Array, Array]:
            out = evaluate_each([tasks[i] for i in rows], thetas)
            return np.asarray(out.feedback, dtype=float), np.asarray(out.reached, dtype=bool)

        batch = entry.cls.run_batch(  # type: ignore[attr-defined]
            evaluate, theta0, seeds, trials, target=target, stop_within=stop_within, **merged
        )
        return sessions_from_batch(entry.cls.name, batch, stop_within)
    results = []
    for task, seed in zip(tasks, seeds, strict=True):
        learner = entry.cls(theta0, target, seed=seed, **merged)
        try:
            results.append(run_session(task, learner, trials, stop_within))
        finally:
            close = getattr(learner, "close", None)
            if callable(close):
                close()
    return results


def sessions_from_batch(
    name: str, batch: BatchTrials, stop_within: float | None
) -> list[SessionResult]:
    """The :class:`SessionResult` of each session of a batched run."""
    distances = np.linalg.norm(batch.feedback - batch.target, axis=-1)  # as run_session's
    out = []
    for i, n in enumerate(batch.counts.tolist()):
        fired = {event: mask[i, :n] for event, mask in batch.fired.items()}
        events = tuple(tuple(event for event, mask in fired.items() if mask[t]) for t in range(n))
        counters = {event: int(mask.sum()) for event, mask in fired.items() if mask.any()}
        last = np.linalg.norm(batch.feedback[i, n - 1] - batch.target)  # run_session's test
        stopped = stop_within is not None and bool(last < stop_within)
        out.append(
            SessionResult(
                learner=name,
                thetas=batch.thetas[i, :n].copy(),
                feedback=batch.feedback[i, :n].copy(),
                distances=distances[i, :n].copy(),
                reached=batch.reached[i, :n].copy(),
                target=batch.target.copy(),
                counters=counters,
                events=events,
                stop_reason="within" if stopped else "budget",
            )
        )
    return out
