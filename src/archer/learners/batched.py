"""What the batched runners of ARCHER and PoWER share: many sessions advanced in one numpy loop.

A batched runner runs k sessions of one learner together, one vectorised step for all of them
per trial, and gives session for session the same numbers bit for bit as running k learners one
at a time (``run_session`` with the same seeds): each session's own ``Generator`` supplies the
same N(0, I) vectors in the same order as the single learner draws them (taken in one call per
session, which a Generator fills with the same numbers as many calls), and every distance is
computed with the same floating-point operations as the learner's (√(x·x), :func:`row_norms`).

The runner never sees a task: it is handed ``evaluate(rows, thetas) -> (feedback, reached)``,
which shoots trial θ of each session in ``rows``, so learners stay independent of tasks.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from archer._validation import Array, SeedLike, as_rng, at_least, positive, vector

BatchEvaluate = Callable[[NDArray[np.intp], Array], tuple[Array, Array]]
"""``evaluate(rows, thetas) -> (feedback (k, m), reached (k,))`` for the sessions ``rows``."""


class BatchTrials(NamedTuple):
    """The trials of k sessions run together.

    Attributes:
        thetas: shape ``(k, T, d)``; rows past a session's ``counts`` are unused.
        feedback: shape ``(k, T, m)``.
        reached: shape ``(k, T)``.
        counts: trials each session ran, shape ``(k,)`` (fewer than T if it stopped early).
        fired: per safeguard name, a ``(k, T)`` mask of the trials on which it fired.
        target: the target r_T all sessions aimed at.
    """

    thetas: Array
    feedback: Array
    reached: NDArray[np.bool_]
    counts: NDArray[np.intp]
    fired: dict[str, NDArray[np.bool_]]
    target: Array


def row_norms(diff: Array) -> Array:
    """‖row‖ for each row of ``diff`` (k, m), bit for bit as ``np.linalg.norm`` of one vector."""
    return np.sqrt((diff[:, None, :] @ diff[:, :, None])[:, 0, 0])


def insert_sorted(order: Array, keys: Array, new_index: int, new_keys: Array) -> None:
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


class Batch:
    """The trials of k sessions, which of them still run, and the shared tell step."""

    def __init__(
        self,
        evaluate: BatchEvaluate,
        theta0: ArrayLike,
        seeds: Sequence[SeedLike],
        trials: int,
        target: ArrayLike | None,
        stop_within: float | None,
    ) -> None:
        at_least(trials, 1, "trials")
        if stop_within is not None:
            positive(stop_within, "stop_within")
        if not seeds:
            raise ValueError("a batch needs at least one seed")
        self.evaluate, self.stop_within = evaluate, stop_within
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
        self.fired: dict[str, NDArray[np.bool_]] = {}
        self.counts = np.zeros(k, dtype=np.intp)
        self.active = np.arange(k)

    @property
    def size(self) -> int:
        """k, the number of sessions."""
        return int(self.counts.size)

    def normal(self, rows: NDArray[np.intp]) -> Array:
        """The next N(0, I) vector of each session in ``rows``, as its learner would draw it."""
        out = self.normals[rows, self.used[rows]]
        self.used[rows] += 1
        return out

    def fire(self, event: str, rows: NDArray[np.intp], trial: int) -> None:
        """Count safeguard ``event`` for the sessions ``rows`` on ``trial`` (0-based)."""
        mask = self.fired.setdefault(event, np.zeros(self.thetas.shape[:2], dtype=bool))
        mask[rows, trial] = True

    def tell(self, n: int, rows: NDArray[np.intp], theta: Array) -> Array:
        """Shoot trial ``n`` of the sessions ``rows``; return the learner's distances."""
        feedback, reached = self.evaluate(rows, theta)
        fb = np.asarray(feedback, dtype=float).reshape(len(rows), -1)
        if not np.all(np.isfinite(fb)):
            raise ValueError(f"a task returned non-finite feedback: {fb[~np.isfinite(fb)][0]}")
        if self.target is None:
            self.target = np.zeros(fb.shape[1])
        if self.feedback.shape[2] == 0:
            self.feedback = np.zeros((*self.thetas.shape[:2], fb.shape[1]))
        self.thetas[rows, n] = theta
        self.feedback[rows, n] = fb
        self.reached[rows, n] = np.asarray(reached, dtype=bool).reshape(len(rows))
        dist = row_norms(fb - self.target)
        if not np.all(np.isfinite(dist)):
            raise ValueError(f"feedback too large: its distance to the target overflows ({fb})")
        self.dist[rows, n] = dist
        self.counts[rows] = n + 1
        if self.stop_within is not None:
            self.active = self.active[dist >= self.stop_within]
        return dist

    def result(self) -> BatchTrials:
        """Everything the sessions did."""
        assert self.target is not None
        return BatchTrials(
            self.thetas, self.feedback, self.reached, self.counts, self.fired, self.target.copy()
        )
