"""A session against a changing task: new targets, a moved face, drift.

:func:`run_schedule` plays a :class:`~archer.tasks.changing.ChangingArchery` (with or without
noise wrappers) against a learner, trial by trial. At each change of phase (a new target, or a
face at another distance) the learner is handled by a *policy*:

* ``"memory"``: the same learner goes on; on a new target it is told so
  (:meth:`~archer.learners.base.Learner.retarget`), on a changed system it is told nothing and
  must notice by itself (:mod:`archer.learners.forgetting`). With ``prior`` trials of an old
  session it starts from them (:meth:`~archer.learners.base.Learner.from_history`).
* ``"restart"``: a new learner of the same entry, started at the θ the old one found best and
  aimed at the new target, as one would restart DFO-LS, CMA-ES or the published ARCHER; with
  ``prior`` trials it starts at the old trial closest to the target.

Every trial is judged on the truth: the noise-free outcome of the commanded θ on the system of
that trial, against the target of that trial.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from archer._validation import Array, at_least, positive
from archer.learners.base import History, Learner
from archer.learners.registry import LearnerEntry
from archer.tasks.base import Task
from archer.tasks.changing import ChangingArchery
from archer.tasks.noise import core_task

POLICIES = ("memory", "restart")


@dataclass(frozen=True)
class ScheduleResult:
    """Every trial of a session against a changing task.

    Attributes:
        policy: ``"memory"`` or ``"restart"``.
        thetas: the commanded θ, shape ``(T, d)``.
        feedback: what the learner was told, shape ``(T, m)``.
        targets: the target of each trial, shape ``(T, m)``.
        true_distances: ‖noise-free outcome − target‖ of each trial, shape ``(T,)``.
        changes: the 0-based trials at which a new phase started.
    """

    policy: str
    thetas: Array
    feedback: Array
    targets: Array
    true_distances: Array
    changes: tuple[int, ...]

    def first_hits(self, radius: float = 0.05) -> list[int | None]:
        """For each change, the trials it took to hit within ``radius`` (1 = the first trial
        after the change), or ``None`` if its phase ended without a hit."""
        positive(radius, "radius")
        ends = [*self.changes[1:], self.true_distances.size]
        out: list[int | None] = []
        for start, end in zip(self.changes, ends, strict=True):
            hits = np.flatnonzero(self.true_distances[start:end] < radius)
            out.append(int(hits[0]) + 1 if hits.size else None)
        return out

    def share_within(self, radius: float, first: int, last: int) -> float:
        """The share of trials ``first`` … ``last`` (1-based, inclusive) within ``radius``."""
        positive(radius, "radius")
        return float(np.mean(self.true_distances[first - 1 : last] < radius))


def run_schedule(
    task: Task,
    entry: LearnerEntry,
    trials: int,
    *,
    seed: int | np.random.SeedSequence,
    policy: str = "memory",
    prior: History | None = None,
    learner: Learner | None = None,
    stop_within: float | None = None,
    **options: Any,
) -> ScheduleResult:
    """Run ``trials`` trials of ``entry``'s learner on a changing task.

    Args:
        task: a :class:`~archer.tasks.changing.ChangingArchery`, maybe inside noise wrappers;
            its trial counter must be at 0.
        entry: the learner's registry entry.
        trials: the budget, at least 1.
        seed: the learner's stream; a learner restarted at trial t draws from its child t.
        policy: ``"memory"`` or ``"restart"`` (module docstring).
        prior: trials of an earlier session to start from.
        learner: a learner to go on with instead (``"memory"`` only; it is changed in place
            and retargeted to the task's first target if that differs from its own).
        stop_within: stop at the first trial whose true distance is below this (for first
            hits); ``None`` runs every trial.
        **options: the learner's hyper-parameters.
    """
    at_least(trials, 1, "trials")
    if stop_within is not None:
        positive(stop_within, "stop_within")
    if policy not in POLICIES:
        raise ValueError(f"policy must be one of {POLICIES}, got {policy!r}")
    core = core_task(task)
    if not isinstance(core, ChangingArchery):
        raise TypeError(f"run_schedule needs a ChangingArchery task, got {type(core).__name__}")
    if core.trial != 0:
        raise ValueError(f"the task has already shot {core.trial} trials; build a fresh one")
    merged = {**entry.options, **options}
    if learner is None:
        learner = _first_learner(entry, core, seed, policy, prior, merged)
    elif policy != "memory" or prior is not None:
        raise ValueError("a learner to go on with takes the memory policy and no prior trials")
    else:
        learner = _on_change(learner, entry, core.target_at(0), seed, policy, 0, merged)
    changes = [t for t, _ in core.changes(trials)]
    thetas, feedback, targets, truth = [], [], [], []
    try:
        for t in range(trials):
            if t in changes:
                learner = _on_change(learner, entry, core.target_at(t), seed, policy, t, merged)
            theta = learner.ask()
            true = core.outcome_at(t, theta)
            out = task.evaluate(theta)
            learner.tell(theta, out.feedback)
            thetas.append(theta)
            feedback.append(np.asarray(out.feedback, dtype=float))
            targets.append(core.target_at(t))
            truth.append(float(np.linalg.norm(np.asarray(true.feedback) - targets[-1])))
            if stop_within is not None and truth[-1] < stop_within:
                break
    finally:
        _close(learner)
    return ScheduleResult(
        policy=policy,
        thetas=np.array(thetas),
        feedback=np.array(feedback),
        targets=np.array(targets),
        true_distances=np.array(truth),
        changes=(0, *changes),
    )


def phase_seed(seed: int | np.random.SeedSequence, phase: int) -> np.random.SeedSequence:
    """The learner stream of phase ``phase``: the seed itself for phase 0, else its child."""
    base = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    if phase == 0:
        return base
    return np.random.SeedSequence(base.entropy, spawn_key=(*base.spawn_key, phase))


def _first_learner(
    entry: LearnerEntry,
    core: ChangingArchery,
    seed: int | np.random.SeedSequence,
    policy: str,
    prior: History | None,
    options: dict[str, Any],
) -> Learner:
    target = core.target_at(0)
    if prior is None:
        return entry.cls(core.theta0, target, seed=phase_seed(seed, 0), **options)
    if policy == "memory":
        return entry.cls.from_history(
            prior.thetas, prior.feedback, target, seed=phase_seed(seed, 0), **options
        )
    closest = int(np.argmin(np.linalg.norm(prior.feedback - target, axis=1)))
    return entry.cls(prior.thetas[closest], target, seed=phase_seed(seed, 0), **options)


def _on_change(
    learner: Learner,
    entry: LearnerEntry,
    target: Array,
    seed: int | np.random.SeedSequence,
    policy: str,
    trial: int,
    options: dict[str, Any],
) -> Learner:
    if policy == "memory":
        if learner.target is None or not np.array_equal(target, learner.target):
            learner.retarget(target)
        return learner
    best = learner.best
    start = learner.theta0 if best is None else best.theta
    _close(learner)
    return entry.cls(start, target, seed=phase_seed(seed, trial), **options)


def _close(learner: Learner) -> None:
    close = getattr(learner, "close", None)
    if callable(close):
        close()
