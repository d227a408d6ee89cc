"""PI-BB: black-box Path Integral Policy Improvement (Stulp & Sigaud, ICML 2012).

Readable top to bottom (after ``dmpbbo/bbo/updaters.py``):

1. Each update draws K trials θ_k ~ N(μ, Σ) around the mean (one at a time through ``ask``).
2. Their vector feedback is reduced to a cost J_k = −reward (default reward exp(−‖r − r_T‖)).
3. Weights P_k ∝ exp(−h (J_k − min J) / (max J − min J)), eliteness h = 10
   (:func:`pibb_weights`); the new mean is μ ← Σ_k P_k θ_k.
4. The exploration decays, Σ ← γ² Σ (dmpbbo's "decay" updater, γ = 0.8 per update; PI-BB has
   no covariance adaptation, that is PI²-CMA).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from archer._validation import Array, SeedLike, at_least, positive
from archer.learners.base import RewardFn, ScalarLearner, exp_distance_reward
from archer.learners.options import check_fields


def pibb_weights(costs: Array, eliteness: float) -> Array:
    """PI-BB's normalised weights P_k ∝ exp(−h (J_k − min J) / (max J − min J)).

    All-equal costs give equal weights. The weights are positive and sum to 1.
    """
    span = float(np.max(costs) - np.min(costs))
    scaled = np.zeros_like(costs) if span == 0 else (costs - np.min(costs)) / span
    weights = np.exp(-eliteness * scaled)
    out: Array = weights / weights.sum()
    return out


@dataclass(frozen=True)
class PIBBConfig:
    """PI-BB hyper-parameters (defaults: Stulp & Sigaud 2012 and their ``dmpbbo`` code).

    Attributes:
        exploration_std: initial std of N(μ, Σ) per component, θ units; the benchmark's common
            exploration scale 0.5.
        batch: K, trials per update (10, as in Stulp & Sigaud's experiments).
        eliteness: h (10, Stulp & Sigaud).
        decay: γ, the exploration std is multiplied by it after each update (0.8, dmpbbo).
    """

    exploration_std: float = 0.5
    batch: int = 10
    eliteness: float = 10.0
    decay: float = 0.8

    def __post_init__(self) -> None:
        check_fields(self)
        positive(self.exploration_std, "exploration_std")
        at_least(self.batch, 2, "batch")
        positive(self.eliteness, "eliteness")
        if not 0 < self.decay <= 1:
            raise ValueError(f"decay must be in (0, 1], got {self.decay}")


class PIBB(ScalarLearner):
    """PI-BB (module docstring); a scalar learner, like PoWER it takes ``reward=``."""

    Config: ClassVar[type] = PIBBConfig
    name: ClassVar[str] = "pibb"
    config: PIBBConfig

    def __init__(
        self,
        theta0: ArrayLike,
        target: ArrayLike | None = None,
        *,
        seed: SeedLike = None,
        reward: RewardFn = exp_distance_reward,
        config: PIBBConfig | None = None,
        **options: Any,
    ) -> None:
        super().__init__(theta0, target, seed=seed, reward=reward, config=config, **options)
        self.mean = self.theta0.copy()
        self.std = self.config.exploration_std
        self._costs: list[float] = []  # of the current batch

    def _propose(self) -> Array:
        return self.mean + self.std * self.rng.standard_normal(self.mean.size)

    def _observe(self, theta: Array, feedback: Array) -> None:
        value = self._return(feedback)
        self._costs.append(-value)
        if len(self._costs) == self.config.batch:
            thetas = np.array(self._thetas[-self.config.batch :])
            weights = pibb_weights(np.array(self._costs), self.config.eliteness)
            self.mean = weights @ thetas
            self.std *= self.config.decay
            self._costs = []

    def _extra_state(self) -> dict[str, Any]:
        return {"mean": self.mean.tolist(), "std": self.std, "costs": self._costs}

    def _load_extra_state(self, extra: dict[str, Any]) -> None:
        self.mean = np.array(extra["mean"], dtype=float)
        self.std = float(extra["std"])
        self._costs = [float(c) for c in extra["costs"]]
