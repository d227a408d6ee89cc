"""``archer.optimize``: aim your own system in a few lines.

Any ``f(θ) -> feedback vector`` (or a task with ``evaluate``) and a target feedback r_T:
ARCHER (or PoWER) proposes θ, ``f`` is evaluated, and the loop stops after ``trials`` trials
or at the first trial closer than ``stop_within`` to the target.

ARCHER needs the three conditions of [CE §3.1]: a known target, feedback that decomposes into
components (a vector, not a score) and a smooth ``f``; see the README, "Does ARCHER fit your
system?".
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from numpy.typing import ArrayLike

from archer._validation import Array, SeedLike
from archer.learners.base import Learner
from archer.learners.registry import make_learner
from archer.runs.session import SessionResult, run_session
from archer.tasks.base import Task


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
        history: every trial (θ, feedback, distances, …) as a :class:`SessionResult`.
        learner: the learner at the end; ``run_session(f, result.learner, ...)`` continues.
    """

    theta: Array
    feedback: Array
    distance: float
    trial: int
    stop_reason: str
    history: SessionResult
    learner: Learner

    @property
    def n_trials(self) -> int:
        """How many trials were run."""
        return self.history.n_trials


def optimize(
    f: Task | Callable[[Array], ArrayLike],
    theta0: ArrayLike,
    target: ArrayLike | None = None,
    learner: str = "archer",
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
        learner: a name of the learner registry (:mod:`archer.learners.registry`), e.g.
            ``"archer"``, ``"robust_archer"``, ``"power"``, ``"dfols"``.
        trials: the budget, at least 1.
        stop_within: stop at the first trial closer than this to the target; ``None`` runs the
            whole budget.
        seed: seed of the learner's exploration (int, ``Generator`` or ``None``).
        **options: the learner's hyper-parameters, e.g. ``n_best=4`` or ``warmup_std=0.1``
            (the fields of its config, e.g. ``ARCHERConfig``).

    Example:
        >>> import numpy as np
        >>> f = lambda th: np.array([th[0] + 2 * th[1], th[1] ** 3])
        >>> res = optimize(f, [1.0, 1.0], target=[1.0, 0.125], seed=0, trials=30)
        >>> bool(res.distance < 1e-6)
        True
    """
    built = make_learner(learner, theta0, target, seed=seed, **options)
    history = run_session(f, built, trials=trials, stop_within=stop_within)
    best = built.best
    assert best is not None  # at least one trial ran
    return OptimizeResult(
        theta=best.theta,
        feedback=best.feedback,
        distance=best.distance,
        trial=best.trial,
        stop_reason=history.stop_reason,
        history=history,
        learner=built,
    )
