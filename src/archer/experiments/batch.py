"""Many sessions of one learner advanced together: one numpy step for all of them per trial.

:func:`run_archer_batch` and :func:`run_power_batch` give, session for session, the same numbers
bit for bit as :func:`~archer.experiments.session.run_session` with :class:`~archer.ARCHER` or
:class:`~archer.PoWER` and the same seeds (tests/experiments/test_batch.py checks it with
``assert_array_equal``): each session's own ``Generator`` supplies the same N(0, I) vectors in
the same order as the single learner draws (taken in one call per session, which a Generator
fills with the same numbers as many calls), the regression is the pure
:func:`~archer.learners.archer_step` over a leading batch axis, and every distance is computed
with the same floating-point operations as the learner (a dot product, :func:`_norms`). So a
sweep may split its sessions into batches of any size without changing a stored number.

Each session has its own task (its own noise streams); :func:`~archer.tasks.noise.evaluate_each`
evaluates all of them with one call of the underlying task where they share it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from archer._validation import Array, SeedLike, as_rng, at_least, positive, vector
from archer.experiments.session import SessionResult
from archer.learners.archer import ARCHER, ARCHERConfig, archer_step
from archer.learners.power import PoWER, PoWERConfig
from archer.tasks.base import Task
from archer.tasks.noise import evaluate_each


def _norms(diff: Array) -> Array:
    """‖row‖ for each row of ``diff`` (k, m) as ``np.linalg.norm`` of one vector: √(x·x)."""
    return np.sqrt((diff[:, None, :] @ diff[:, :, None])[:, 0, 0])


def _insert_sorted(order: Array, keys: Array, new_index: int, new_keys: Array) -> None:
    """Insert trial ``new_index`` into each row's ``order`` (ascending ``keys``, ties by index).

    ``new_index`` trials came before, so the first ``min(new_index, width)`` slots are filled.
    The rows then hold what ``np.argsort(all_keys, kind="stable")[:width]`` would give.
    """
    filled = min(new_index, keys.shape[1])
    pos = (keys[:, :filled] <= new_keys[:, None]).sum(axis=1)[:, None]
    cols = np.arange(keys.shape[1])[None, :]
    prev_keys = np.concatenate([keys[:, :1], keys[:, :-1]], axis=1)
    prev_order = np.concatenate([order[:, :1], order[:, :-1]], axis=1)
    keys[:] = np.where(cols < pos, keys, np.where(cols == pos, new_keys[:, None], prev_keys))
    order[:] = np.where(cols < pos, order, np.where(cols == pos, new_index, prev_order))


class _Batch:
    """The trials of k sessions, a mask of those still running, and the shared loop."""

    def __init__(
        self,
        tasks: Sequence[Task],
        theta0: ArrayLike,
        seeds: Sequence[SeedLike],
        trials: int,
        target: ArrayLike | None,
        stop_within: float | None,
    ) -> None:
        at_least(trials, 1, "trials")
        if stop_within is not None:
            positive(stop_within, "stop_within")
        if len(tasks) != len(seeds) or not seeds:
            raise ValueError(
                f"need one task per seed, got {len(tasks)} tasks and {len(seeds)} seeds"
            )
        self.tasks, self.trials, self.stop_within = list(tasks), trials, stop_within
        self.theta0 = vector(theta0, "theta0")
        self.target = None if target is None else vector(target, "target")
        k, d = len(seeds), self.theta0.size
        # A learner draws at most one N(0, I) vector per trial, in order: draw each session's
        # whole supply at once (a Generator gives the same numbers in one call as in many).
        self.normals = np.stack([as_rng(seed).standard_normal((trials, d)) for seed in seeds])
        self.used = np.zeros(k, dtype=int)
        self.thetas = np.zeros((k, trials, d))
        self.feedback: Array = np.zeros((k, trials, 0))
        self.dist = np.zeros((k, trials))  # the learner's own distance per trial
        self.reached = np.zeros((k, trials), dtype=bool)
        self.fired = np.zeros((k, trials), dtype=bool)  # the tie-break fired on this trial
        self.shared = all(task is tasks[0] for task in tasks)
        self.count = np.zeros(k, dtype=int)
        self.active = np.arange(k)

    def normal(self, rows: NDArray[np.intp]) -> Array:
        """The next N(0, I) vector of each session in ``rows``, as its learner would draw it."""
        out = self.normals[rows, self.used[rows]]
        self.used[rows] += 1
        return out

    def tell(self, n: int, rows: NDArray[np.intp], theta: Array) -> Array:
        """Evaluate trial ``n`` of the sessions ``rows``; return the learner's distances."""
        if self.shared:
            out = self.tasks[0].evaluate(theta)
        else:
            out = evaluate_each([self.tasks[i] for i in rows], theta)
        fb = np.asarray(out.feedback, dtype=float).reshape(len(rows), -1)
        if not np.all(np.isfinite(fb)):
            raise ValueError(f"a task returned non-finite feedback: {fb[~np.isfinite(fb)][0]}")
        if self.target is None:
            self.target = np.zeros(fb.shape[1])
        if self.feedback.shape[2] == 0:
            self.feedback = np.zeros((*self.thetas.shape[:2], fb.shape[1]))
        self.thetas[rows, n] = theta
        self.feedback[rows, n] = fb
        self.reached[rows, n] = np.asarray(out.reached, dtype=bool).reshape(len(rows))
        dist = _norms(fb - self.target)
        self.dist[rows, n] = dist
        self.count[rows] = n + 1
        if self.stop_within is not None:
            self.active = self.active[dist >= self.stop_within]
        return dist

    def results(self, name: str) -> list[SessionResult]:
        assert self.target is not None
        distances = np.linalg.norm(self.feedback - self.target, axis=-1)  # as run_session's
        events = ((), ("tie_breaks",))
        out = []
        for i, n in enumerate(self.count.tolist()):
            fired = self.fired[i, :n]
            ties = int(fired.sum())
            stopped = self.stop_within is not None and self.dist[i, n - 1] < self.stop_within
            out.append(
                SessionResult(
                    learner=name,
                    thetas=self.thetas[i, :n].copy(),
                    feedback=self.feedback[i, :n].copy(),
                    distances=distances[i, :n].copy(),
                    reached=self.reached[i, :n].copy(),
                    target=self.target.copy(),
                    counters={"tie_breaks": ties} if ties else {},
                    events=tuple(map(events.__getitem__, fired.tolist())),
                    stop_reason="within" if stopped else "budget",
                )
            )
        return out


def run_archer_batch(
    tasks: Sequence[Task],
    theta0: ArrayLike,
    seeds: Sequence[SeedLike],
    trials: int = 60,
    stop_within: float | None = None,
    target: ArrayLike | None = None,
    **options: Any,
) -> list[SessionResult]:
    """Run ``len(seeds)`` ARCHER sessions together; session i is ``run_session(tasks[i],
    ARCHER(theta0, target, seed=seeds[i], **options), trials, stop_within)``, bit for bit.

    The algorithm is ARCHER's (learners/archer.py): warm-up draws, the N best trials by
    distance (kept sorted incrementally, ties by trial order), the regression step of [CE Eqs.
    5–6] for all sessions at once, and the tie-break of paper-spec §7 where a proposal repeats a
    past trial.
    """
    cfg = ARCHERConfig(**options)
    batch = _Batch(tasks, theta0, seeds, trials, target, stop_within)
    k = len(seeds)
    width = cfg.n_best
    order = np.zeros((k, width), dtype=int)
    keys = np.full((k, width), np.inf)
    for n in range(trials):
        rows = batch.active
        if rows.size == 0:
            break
        if n < cfg.warmup:
            if n == 0 and cfg.clean_first_trial:
                theta = np.tile(batch.theta0, (rows.size, 1))
            else:
                theta = batch.theta0 + cfg.warmup_std * batch.normal(rows)
        else:
            assert batch.target is not None
            best = order[rows, : min(n, width)]
            top_thetas = batch.thetas[rows[:, None], best]
            top_feedback = batch.feedback[rows[:, None], best]
            theta = archer_step(top_thetas, top_feedback, batch.target, cfg.ridge, cfg.rcond)
            if cfg.tie_break:
                past = batch.thetas[:, :n] if rows.size == k else batch.thetas[rows, :n]
                diff = past - theta[:, None, :]
                # min ‖θ_i − θ_new‖ as the learner's norm: √ of the smallest Σ diff² (√ is monotone)
                gap = np.sqrt(np.add.reduce(diff * diff, axis=-1).min(axis=1))
                fired = np.flatnonzero(gap <= cfg.tie_tolerance)
                if fired.size:
                    batch.fired[rows[fired], n] = True
                    radius = batch.dist[rows[fired], best[fired, 0]]
                    noise = batch.normal(rows[fired])
                    theta[fired] = top_thetas[fired, 0] + radius[:, None] * noise
        dist = batch.tell(n, rows, theta)
        sub_order, sub_keys = order[rows], keys[rows]
        _insert_sorted(sub_order, sub_keys, n, dist)
        order[rows], keys[rows] = sub_order, sub_keys
    return batch.results(ARCHER.name)


def run_power_batch(
    tasks: Sequence[Task],
    theta0: ArrayLike,
    seeds: Sequence[SeedLike],
    trials: int = 60,
    stop_within: float | None = None,
    target: ArrayLike | None = None,
    **options: Any,
) -> list[SessionResult]:
    """Run ``len(seeds)`` PoWER sessions together, bit for bit as ``run_session`` with
    ``PoWER(theta0, target, seed=seeds[i], **options)`` and the default return exp(−d).

    The algorithm is PoWER's (learners/power.py): θ_k = θ̄ + s ⊙ ξ, the σ best returns of the
    whole history (kept sorted incrementally) and the return-weighted mean of [CE Eqs. 2–4];
    with ``adapt_variance`` also Kober's variance over the ``variance_best`` best trials.
    """
    cfg = PoWERConfig(**options)
    batch = _Batch(tasks, theta0, seeds, trials, target, stop_within)
    k, d = len(seeds), batch.theta0.size
    mean = np.tile(batch.theta0, (k, 1))
    std = np.full((k, d), cfg.exploration_std)
    returns = np.zeros((k, trials))
    order = np.zeros((k, cfg.n_best), dtype=int)
    keys = np.full((k, cfg.n_best), np.inf)
    for n in range(trials):
        rows = batch.active
        if rows.size == 0:
            break
        theta = mean[rows] + std[rows] * batch.normal(rows)
        dist = batch.tell(n, rows, theta)
        value = np.exp(-dist)
        if not np.all(value > 0):  # as PoWER._observe: the returns must stay positive
            raise ValueError(f"reward must return a finite positive number, got {value.min()!r}")
        returns[rows, n] = value
        sub_order, sub_keys = order[rows], keys[rows]
        _insert_sorted(sub_order, sub_keys, n, -value)
        order[rows], keys[rows] = sub_order, sub_keys
        top = sub_order[:, : min(n + 1, cfg.n_best)]
        old_mean = mean[rows]
        weights = returns[rows[:, None], top]
        diff = batch.thetas[rows[:, None], top] - old_mean[:, None, :]
        mean[rows] = old_mean + (weights[:, None, :] @ diff)[:, 0, :] / weights.sum(axis=1)[:, None]
        if cfg.adapt_variance:
            every = np.argsort(-returns[rows, : n + 1], axis=1, kind="stable")
            top = every[:, : cfg.variance_best]
            weights = returns[rows[:, None], top]
            sq = (batch.thetas[rows[:, None], top] - old_mean[:, None, :]) ** 2
            var = (weights[:, None, :] @ sq)[:, 0, :] / weights.sum(axis=1)[:, None]
            s0_sq = cfg.exploration_std**2
            low, high = cfg.variance_clip
            std[rows] = np.sqrt(np.clip(var, low * s0_sq, high * s0_sq))
    return batch.results(PoWER.name)
