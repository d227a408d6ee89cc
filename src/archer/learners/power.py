"""PoWER: Policy learning by Weighting Exploration with the Returns [CE §3.1, Eqs. 2–4].

Readable top to bottom:

1. Each trial explores around the current mean: θ_k = θ̄ + s ⊙ ξ, ξ ~ N(0, I).
2. Its vector feedback is reduced to a scalar return, by default R = exp(−‖r − r_T‖) [CE Eq. 1].
3. The importance sampler keeps the σ best trials of the whole history [CE Eqs. 3–4], and the
   mean moves to θ̄ ← θ̄ + Σ (θ_k − θ̄) R_k / Σ R_k over them [CE Eq. 2].
4. Optionally the exploration variance is re-estimated from the best trials with Kober's rule
   s² = Σ R (θ_k − θ̄)² / Σ R, clipped to [0.1, 10] × s₀² (Kober & Peters' sample code). Off by
   default.

:meth:`PoWER.run_batch` runs many sessions of this rule in one numpy loop, bit for bit as many
learners would.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from archer._validation import Array, SeedLike, at_least, positive
from archer.learners.base import RewardFn, ScalarLearner, exp_distance_reward
from archer.learners.batched import Batch, BatchEvaluate, BatchTrials, insert_sorted
from archer.learners.options import check_fields, make_config


def power_update(mean: Array, thetas: Array, returns: Array, n_best: int) -> Array:
    """The PoWER mean update with importance sampling [CE Eqs. 2–4].

    θ_{n+1} = θ_n + ⟨(θ_k − θ_n) R_k⟩_w / ⟨R_k⟩_w, where ⟨·⟩_w sums over the ``n_best`` (σ)
    trials with the highest returns among all past trials. θ_n cancels, so the result is the
    return-weighted centroid of those trials.

    Args:
        mean: current mean θ_n, shape ``(d,)``.
        thetas: all past trials' parameters, shape ``(n, d)``.
        returns: their returns, shape ``(n,)``; must be positive (PoWER treats them as an
            improper probability distribution).
        n_best: σ; fewer are used while fewer trials exist.
    """
    if np.any(returns <= 0):
        raise ValueError(f"PoWER needs positive returns, got min {returns.min()}")
    top = np.argsort(-returns, kind="stable")[:n_best]  # ind(1), ind(2), …: best first
    weights = returns[top]
    return mean + weights @ (thetas[top] - mean) / weights.sum()


def kober_variance(mean: Array, thetas: Array, returns: Array, n_best: int) -> Array:
    """Kober's adaptive exploration: s² = Σ R (θ_k − θ̄)² / Σ R over the ``n_best`` best trials."""
    top = np.argsort(-returns, kind="stable")[:n_best]
    weights = returns[top]
    variance: Array = weights @ (thetas[top] - mean) ** 2 / weights.sum()
    return variance


@dataclass(frozen=True)
class PoWERConfig:
    """PoWER's hyper-parameters; [CE] gives none, so they are calibrated on the paper's task.

    Attributes:
        n_best: σ, the number of best past trials the importance sampler reuses; 4 [ours]
            (Kober's sample code uses 10, which learns more slowly on the archery task).
        exploration_std: s, the constant exploration std per component; 0.15 m/s [ours], the
            value with the fewest trials to the first hit on the paper's task.
        adapt_variance: re-estimate s from the best trials (Kober's rule); off by default.
        variance_best: how many best trials the variance estimate uses; 100 (Kober's sample).
        variance_clip: bounds on the adapted variance relative to s₀²; (0.1, 10) (Kober's sample).
    """

    n_best: int = 4
    exploration_std: float = 0.15
    adapt_variance: bool = False
    variance_best: int = 100
    variance_clip: tuple[float, float] = (0.1, 10.0)

    def __post_init__(self) -> None:
        check_fields(self)
        at_least(self.n_best, 1, "n_best")
        positive(self.exploration_std, "exploration_std")
        at_least(self.variance_best, 2, "variance_best")
        low, high = self.variance_clip
        positive(low, "variance_clip[0]")
        if not high >= low:
            raise ValueError(
                f"variance_clip must be (low, high) with high >= low, got {self.variance_clip}"
            )


class PoWER(ScalarLearner):
    """PoWER with importance sampling over the σ best trials [CE §3.1].

    It receives the same vector feedback as every learner and reduces it with ``reward``
    (``reward(feedback, target) -> float``, default the paper's exp(−‖r − r_T‖)).
    """

    Config: ClassVar[type] = PoWERConfig
    name: ClassVar[str] = "power"
    config: PoWERConfig

    def __init__(
        self,
        theta0: ArrayLike,
        target: ArrayLike | None = None,
        *,
        seed: SeedLike = None,
        reward: RewardFn = exp_distance_reward,
        config: PoWERConfig | None = None,
        **options: Any,
    ) -> None:
        super().__init__(theta0, target, seed=seed, reward=reward, config=config, **options)
        self.mean = self.theta0.copy()
        self.std = np.full(self.theta0.size, self.config.exploration_std)
        self._returns: list[float] = []

    def _propose(self) -> Array:
        return self.mean + self.std * self.rng.standard_normal(self.mean.size)

    def _observe(self, theta: Array, feedback: Array) -> None:
        value = self._return(feedback)
        if value <= 0:
            raise ValueError(f"reward must return a finite positive number, got {value!r}")
        self._returns.append(value)
        thetas, returns = np.array(self._thetas), np.array(self._returns)
        old_mean = self.mean
        self.mean = power_update(old_mean, thetas, returns, self.config.n_best)
        if self.config.adapt_variance:
            s0_sq = self.config.exploration_std**2
            var = kober_variance(old_mean, thetas, returns, self.config.variance_best)
            low, high = self.config.variance_clip
            self.std = np.sqrt(np.clip(var, low * s0_sq, high * s0_sq))

    def _extra_state(self) -> dict[str, Any]:
        return {"mean": self.mean.tolist(), "std": self.std.tolist(), "returns": self._returns}

    def _load_extra_state(self, extra: dict[str, Any]) -> None:
        self.mean = np.array(extra["mean"], dtype=float)
        self.std = np.array(extra["std"], dtype=float)
        self._returns = [float(r) for r in extra["returns"]]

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
        ``PoWER(theta0, target, seed=seeds[i], **options)`` (default return exp(−d)) run alone.

        The same algorithm as :meth:`_propose` / :meth:`_observe` for all sessions in one numpy
        step per trial: θ_k = θ̄ + s ⊙ ξ, the σ best returns of the whole history (kept sorted
        incrementally) and the return-weighted mean of [CE Eqs. 2–4]; with ``adapt_variance``
        also Kober's variance over the ``variance_best`` best trials. Arguments as
        :meth:`archer.learners.ARCHER.run_batch`; ``options`` are :class:`PoWERConfig` fields.
        """
        cfg = make_config(PoWERConfig, options)
        batch = Batch(evaluate, theta0, seeds, trials, target, stop_within)
        k, d = batch.size, batch.theta0.size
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
            if not np.all(value > 0):  # as _observe: the returns must stay positive
                raise ValueError(
                    f"reward must return a finite positive number, got {value.min()!r}"
                )
            returns[rows, n] = value
            sub_order, sub_keys = order[rows], keys[rows]
            insert_sorted(sub_order, sub_keys, n, -value)
            order[rows], keys[rows] = sub_order, sub_keys
            top = sub_order[:, : min(n + 1, cfg.n_best)]
            old_mean = mean[rows]
            weights = returns[rows[:, None], top]
            diff = batch.thetas[rows[:, None], top] - old_mean[:, None, :]
            step = (weights[:, None, :] @ diff)[:, 0, :] / weights.sum(axis=1)[:, None]
            mean[rows] = old_mean + step
            if cfg.adapt_variance:
                every = np.argsort(-returns[rows, : n + 1], axis=1, kind="stable")
                top = every[:, : cfg.variance_best]
                weights = returns[rows[:, None], top]
                sq = (batch.thetas[rows[:, None], top] - old_mean[:, None, :]) ** 2
                var = (weights[:, None, :] @ sq)[:, 0, :] / weights.sum(axis=1)[:, None]
                s0_sq = cfg.exploration_std**2
                low, high = cfg.variance_clip
                std[rows] = np.sqrt(np.clip(var, low * s0_sq, high * s0_sq))
        return batch.result()
