"""ARCHER: Augmented Reward CHainEd Regression [CE §3.2, Eqs. 5–6].

Readable top to bottom:

1. Trials 1..``warmup`` are θ₀ plus large random exploratory noise [CE Fig. 3 caption].
2. Afterwards, sort all trials by distance to the target r_T (the same order as the scalar
   return of Eq. 1) and keep the N best; r₁ is the closest.
3. Express r_{1,T} = r_T − r₁ as a combination of r_{1,i} = r_i − r₁ (Eq. 5), Ŵ = r_{1,T} U†,
   and transfer the weights to parameter space (Eq. 6): θ_new = θ₁ + Ŵ Θ, Θ rows θ_i − θ₁.
4. Tie-break [ours]: in a noise-free simulator a prediction that does worse than the N-th best
   leaves the best-N set unchanged, and the rule would repeat it forever. If θ_new lies within
   ``tie_tolerance`` of a past trial (or of a failed one, :meth:`Learner.tell_failure`), try
   θ₁ + c‖r₁ − r_T‖·N(0, I) instead (c = ``tie_break_scale``, 1 by default), and count the event
   in ``counters["tie_breaks"]``.

:meth:`ARCHER.run_batch` runs many sessions of this rule in one numpy loop, bit for bit as many
learners would.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from archer._validation import Array, SeedLike, at_least, positive
from archer.learners.base import Learner
from archer.learners.batched import Batch, BatchEvaluate, BatchTrials, insert_sorted
from archer.learners.options import check_fields, make_config


def archer_step(
    thetas: Array, feedback: Array, target: Array, ridge: float = 0.0, rcond: float = 1e-10
) -> Array:
    """One ARCHER regression step over the N best trials [CE Eqs. 5–6].

    Args:
        thetas: the N best parameter vectors, best first, shape ``(..., N, d)``.
        feedback: their outcomes, same order, shape ``(..., N, m)``.
        target: the desired outcome r_T, shape ``(m,)``.
        ridge: λ ≥ 0. With λ = 0 the published least-norm solution Ŵ = r_{1,T} U† (pinv with
            cut-off ``rcond``); with λ > 0 the ridge form of footnote 1,
            Ŵ = r_{1,T} Uᵀ (U Uᵀ + λI)⁻¹.
        rcond: relative singular-value cut-off of the pseudoinverse.

    Returns:
        θ_new = θ₁ + Σ_i w_i θ_{1,i+1}, shape ``(..., d)``. Leading batch axes are supported,
        so many sessions can be stepped at once.
    """
    theta_diff = thetas[..., 1:, :] - thetas[..., :1, :]  # Θ: rows θ_{1,i}, (..., N−1, d)
    u = feedback[..., 1:, :] - feedback[..., :1, :]  # U: rows r_{1,i}, (..., N−1, m)
    r_1t = target - feedback[..., 0, :]  # r_{1,T}, (..., m)
    if ridge == 0.0:
        u_pinv = np.linalg.pinv(u, rcond=rcond)  # (..., m, N−1)
    else:
        gram = u @ np.swapaxes(u, -1, -2) + ridge * np.eye(u.shape[-2])
        u_pinv = np.swapaxes(u, -1, -2) @ np.linalg.inv(gram)
    weights = np.einsum("...m,...mk->...k", r_1t, u_pinv)  # Ŵ, (..., N−1)
    return thetas[..., 0, :] + np.einsum("...k,...kd->...d", weights, theta_diff)


@dataclass(frozen=True)
class ARCHERConfig:
    """ARCHER's hyper-parameters; the defaults reproduce the paper's simulation.

    Attributes:
        n_best: N, trials in the regression; 3 in simulation and on the robot [CE §3.2].
        warmup: trials drawn with large exploratory noise before the first regression; 3
            ("the first 3 trials of ARCHER", [CE Fig. 3 caption]); at least 2, since a
            regression needs two points.
        warmup_std: std of that noise per component, θ's units; 0.5 m/s [ours]: the paper gives
            no value, and 0.5 m/s spreads the first hits over about the 0.5 m face.
        clean_first_trial: if true, trial 1 is θ₀ itself; off by default, since the paper's
            caption has all three first trials noisy.
        ridge: λ of the ridge form (footnote 1 of [CE]); 0 is the published pinv.
        rcond: pseudoinverse cut-off [ours].
        tie_break: apply the tie-break of the module docstring (needed in a noise-free
            simulator).
        tie_tolerance: distance to a past θ under which a proposal counts as a repeat.
        tie_break_scale: θ units per feedback unit of the tie-break radius; 1 for the
            velocity θ (m/s per metre of miss); 1/k in hand-vector mode, where θ is k times
            smaller [ours].
    """

    n_best: int = 3
    warmup: int = 3
    warmup_std: float = 0.5
    clean_first_trial: bool = False
    ridge: float = 0.0
    rcond: float = 1e-10
    tie_break: bool = True
    tie_tolerance: float = 1e-9
    tie_break_scale: float = 1.0

    def __post_init__(self) -> None:
        check_fields(self)
        at_least(self.n_best, 2, "n_best")
        at_least(self.warmup, 2, "warmup")
        positive(self.warmup_std, "warmup_std")
        positive(self.ridge, "ridge", allow_zero=True)
        positive(self.rcond, "rcond")
        positive(self.tie_tolerance, "tie_tolerance", allow_zero=True)
        positive(self.tie_break_scale, "tie_break_scale")


class ARCHER(Learner):
    """ARCHER [CE §3.2]: chained linear vector regression over the N best trials.

    Example:
        >>> learner = ARCHER(theta0=[4.0, 0.3, 2.2], seed=0)   # target r_T = 0 by default
        >>> theta = learner.ask(); learner.tell(theta, [0.1, -0.2])
    """

    Config: ClassVar[type] = ARCHERConfig
    name: ClassVar[str] = "archer"
    reuses_history: ClassVar[bool] = True
    config: ARCHERConfig

    def _propose(self) -> Array:
        cfg = self.config
        n = self.n_told
        if n < cfg.warmup:
            if n == 0 and cfg.clean_first_trial:
                return self.theta0.copy()
            return self.theta0 + cfg.warmup_std * self.rng.standard_normal(self.theta0.size)
        assert self.target is not None  # set by the first tell
        order = np.argsort(self._distances, kind="stable")[: cfg.n_best]
        thetas = self._thetas.array[order]
        feedback = self._feedback.array[order]
        theta_new = archer_step(thetas, feedback, self.target, cfg.ridge, cfg.rcond)
        if cfg.tie_break and self._repeats_a_trial(theta_new):
            self._count("tie_breaks")
            radius = cfg.tie_break_scale * self._distances[order[0]]
            theta_new = thetas[0] + radius * self.rng.standard_normal(self.theta0.size)
        return theta_new

    def _propose_batch(self, n: int) -> Array:
        if self.n_told + n > self.config.warmup:
            raise ValueError(
                f"ARCHER proposes one trial at a time after its {self.config.warmup} warm-up "
                f"trials; ask({n}) after {self.n_told} told trials goes past them"
            )
        return super()._propose_batch(n)

    def _repeats_a_trial(self, theta: Array) -> bool:
        tried = np.vstack([self._thetas.array, *self._failures])
        gaps = np.linalg.norm(tried - theta, axis=1)
        return bool(np.min(gaps) <= self.config.tie_tolerance)

    @classmethod
    def run_batch(
        cls,
        evaluate: BatchEvaluate,
        theta0: ArrayLike,
        seeds: Sequence[SeedLike],
        trials: int = 60,
        *,
        target: ArrayLike | None = None,
        stop_within: float | None = None,
        **options: Any,
    ) -> BatchTrials:
        """Run ``len(seeds)`` sessions at once; session i is bit for bit the session of
        ``ARCHER(theta0, target, seed=seeds[i], **options)`` run alone (``run_session``).

        The same algorithm as :meth:`_propose`, for all sessions in one numpy step per trial:
        the warm-up draws, the N best trials by distance (kept sorted incrementally, ties by
        trial order), :func:`archer_step` over a leading batch axis, and the tie-break.

        Args:
            evaluate: ``evaluate(rows, thetas) -> (feedback, reached)`` for the sessions
                ``rows`` (:mod:`archer.learners.batched`).
            theta0: the common start.
            seeds: one seed per session.
            trials: the budget of each session.
            target: r_T; default zeros.
            stop_within: a session stops at its first trial closer than this to the target.
            **options: :class:`ARCHERConfig` fields.
        """
        cfg = make_config(ARCHERConfig, options)
        batch = Batch(evaluate, theta0, seeds, trials, target, stop_within)
        k, width = batch.size, cfg.n_best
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
                    # min ‖θ_i − θ_new‖ as the learner computes it: √ of the least Σ diff²
                    gap = np.sqrt(np.add.reduce(diff * diff, axis=-1).min(axis=1))
                    tied = np.flatnonzero(gap <= cfg.tie_tolerance)
                    if tied.size:
                        batch.fire("tie_breaks", rows[tied], n)
                        radius = cfg.tie_break_scale * batch.dist[rows[tied], best[tied, 0]]
                        noise = batch.normal(rows[tied])
                        theta[tied] = top_thetas[tied, 0] + radius[:, None] * noise
            dist = batch.tell(n, rows, theta)
            sub_order, sub_keys = order[rows], keys[rows]
            insert_sorted(sub_order, sub_keys, n, dist)
            order[rows], keys[rows] = sub_order, sub_keys
        return batch.result()
