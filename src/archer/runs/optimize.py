"""``archer.optimize``: aim your own system in a few lines.

Any ``f(θ) -> feedback vector`` (or a task with ``evaluate``) and a target feedback r_T: a
learner of the registry (robust ARCHER by default) proposes θ, ``f`` is evaluated, and the loop
stops after ``trials`` trials or at the first trial closer than ``stop_within`` to the target.
A trial whose ``f`` raises an ``Exception`` or returns a non-finite (or overflowing) feedback is
a failed trial: the learner is told so (:meth:`~archer.learners.base.Learner.tell_failure`),
the reason is kept in :attr:`OptimizeResult.failures`, and the loop goes on.

ARCHER needs the three conditions of [CE §3.1]: a known target, feedback that decomposes into
components (a vector, not a score) and a smooth ``f``; see the README, "Does ARCHER fit your
system?".
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from archer._validation import Array, SeedLike, at_least, positive
from archer.learners.base import Learner
from archer.learners.registry import learner_names, make_learner
from archer.runs.session import SessionResult
from archer.tasks.base import Task, as_task


@dataclass(frozen=True)
class OptimizeResult:
    """What :func:`optimize` found.

    Attributes:
        theta: the best θ tried (closest feedback to the target).
        feedback: its feedback.
        distance: its distance ‖feedback − target‖.
        trial: its 1-based trial number.
        stop_reason: ``"within"`` (a trial came closer than ``stop_within``) or ``"budget"``
            (all ``trials`` were used).
        history: every trial that gave feedback (θ, feedback, distances, …) as a
            :class:`SessionResult`.
        learner: the learner at the end; ``run_session(f, result.learner, ...)`` continues.
        failures: ``(θ, reason)`` of every failed trial, in order.
        stationary: the learner's verdict that its best θ is a stationary point of
            ‖f − target‖² that does not reach the target (more outputs than inputs); ``False``
            for learners that do not tell.
    """

    theta: Array
    feedback: Array
    distance: float
    trial: int
    stop_reason: str
    history: SessionResult
    learner: Learner
    failures: tuple[tuple[Array, str], ...] = ()
    stationary: bool = False

    @property
    def n_trials(self) -> int:
        """How many trials were run, failed ones included."""
        return self.history.n_trials + len(self.failures)


def optimize(
    f: Task | Callable[[Array], ArrayLike],
    theta0: ArrayLike,
    target: ArrayLike | None = None,
    learner: str = "robust_archer",
    trials: int = 60,
    *,
    stop_within: float | None = None,
    seed: SeedLike = None,
    **options: Any,
) -> OptimizeResult:
    """Learn the θ whose feedback ``f(θ)`` reaches ``target``.

    Args:
        f: ``f(θ) -> feedback`` (a finite vector of the same size on every call), or a task
            with ``evaluate(θ) -> Outcome``.
        theta0: the starting θ.
        target: the desired feedback r_T; default zeros (feedback is an error vector).
        learner: a name of the learner registry (:mod:`archer.learners.registry`), one of
            LEARNERS; ``"robust_archer"``, the recommended learner, by default;
            ``"archer"`` is the published rule.
        trials: the budget, at least 1, failed trials included.
        stop_within: stop at the first trial closer than this to the target; ``None`` runs the
            whole budget.
        seed: seed of the learner's exploration (int, ``Generator`` or ``None``).
        **options: the learner's hyper-parameters, e.g. ``scale=0.1`` for robust ARCHER or
            ``n_best=4`` for ARCHER (the fields of its config, e.g. ``RobustARCHERConfig``).

    Raises:
        RuntimeError: every trial failed (the last failure is chained).

    Example:
        >>> import numpy as np
        >>> f = lambda th: np.array([th[0] + 2 * th[1], th[1] ** 3])
        >>> res = optimize(f, [1.0, 1.0], target=[1.0, 0.125], seed=0, trials=30)
        >>> bool(res.distance < 1e-6)
        True
    """
    at_least(trials, 1, "trials")
    if stop_within is not None:
        positive(stop_within, "stop_within")
    built = make_learner(learner, theta0, target, seed=seed, **options)
    history, failures = _loop(as_task(f), built, trials, stop_within)
    best = built.best
    assert best is not None  # _loop raises when every trial failed
    return OptimizeResult(
        theta=best.theta,
        feedback=best.feedback,
        distance=best.distance,
        trial=best.trial,
        stop_reason=history.stop_reason,
        history=history,
        learner=built,
        failures=tuple(failures),
        stationary=bool(getattr(built, "stationary", False)),
    )


assert optimize.__doc__ is not None
optimize.__doc__ = optimize.__doc__.replace("LEARNERS", ", ".join(map(repr, learner_names())))


def _loop(
    task: Task, learner: Learner, trials: int, stop_within: float | None
) -> tuple[SessionResult, list[tuple[Array, str]]]:
    """ask → evaluate → tell (or ``tell_failure``) up to ``trials`` times.

    Returns the trials that gave feedback as a :class:`SessionResult` and the failed ones as
    ``(θ, reason)``; raises ``RuntimeError`` (the last failure chained) if every trial failed.
    """
    thetas, feedback, reached, events = [], [], [], []
    failures: list[tuple[Array, str]] = []
    last_error: Exception | None = None
    stop_reason = "budget"
    for _ in range(trials):
        before = dict(learner.counters)
        theta = learner.ask()
        fired = tuple(k for k, v in learner.counters.items() if v > before.get(k, 0))
        try:
            outcome = task.evaluate(theta)
            learner.tell(theta, outcome.feedback)  # refuses non-finite or overflowing feedback
        except Exception as exc:  # the user's system failed at θ: a failed trial
            learner.tell_failure(theta)
            failures.append((theta, f"{type(exc).__name__}: {exc}"))
            last_error = exc
            continue
        thetas.append(theta)
        feedback.append(np.asarray(outcome.feedback, dtype=float))
        reached.append(bool(outcome.reached))
        events.append(fired)
        assert learner.target is not None
        if stop_within is not None and np.linalg.norm(feedback[-1] - learner.target) < stop_within:
            stop_reason = "within"
            break
    if learner.target is None:
        raise RuntimeError(f"all {trials} trials failed; the last: {failures[-1][1]}") from (
            last_error
        )
    d, target = learner.theta0.size, learner.target.copy()
    fb = np.array(feedback).reshape(-1, target.size)
    history = SessionResult(
        learner=learner.name,
        thetas=np.array(thetas).reshape(-1, d),
        feedback=fb,
        distances=np.linalg.norm(fb - target, axis=1),
        reached=np.array(reached, dtype=bool),
        target=target,
        counters=dict(learner.counters),
        events=tuple(events),
        stop_reason=stop_reason,
    )
    return history, failures
