"""CMA-ES through pycma (``cma``, BSD-3; extra ``peers``): an adapter, not a re-implementation.

pycma asks for a whole population (λ = 4 + ⌊3 ln d⌋ = 7 for d = 3, Hansen's default) and wants
all of it told back at once. The adapter buffers it: :meth:`~archer.learners.base.Learner.ask`
hands out the population's members one by one, and when the last one has been told the
population goes to ``es.tell`` in the order it was asked.

Seeding without the global RNG (pycma issues #54, #221 and #228): pycma draws its normal
numbers through the option ``randn``; the adapter passes a function that draws from the
learner's own ``numpy.random.Generator`` and sets ``seed=nan`` ("do not touch"), so
``np.random``'s global state is never read or written.

The vector feedback is reduced to a scalar with ``reward`` (default exp(−‖r − r_T‖), [CE Eq. 1]);
pycma minimises −reward. CMA-ES only uses ranks, so any increasing transform of the distance
gives the same run.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from archer._validation import Array, SeedLike, at_least, brief, positive, short
from archer.learners.base import RewardFn, ScalarLearner, exp_distance_reward
from archer.learners.options import check_fields
from archer.learners.peers._replay import ReplayLearner, require


@dataclass(frozen=True)
class CMAESConfig:
    """CMA-ES hyper-parameters.

    Attributes:
        sigma0: initial step size σ₀, θ units; the benchmark's common exploration scale 0.5.
        popsize: λ; ``None`` for pycma's default 4 + ⌊3 ln d⌋ (Hansen 2016, Table 1).
    """

    sigma0: float = 0.5
    popsize: int | None = None

    def __post_init__(self) -> None:
        check_fields(self)
        positive(self.sigma0, "sigma0")
        if self.popsize is not None:
            at_least(self.popsize, 2, "popsize")


class CMAES(ReplayLearner, ScalarLearner):
    """CMA-ES (pycma) behind the ask/tell contract of :class:`~archer.learners.base.Learner`.

    Example:
        >>> learner = CMAES(theta0=[4.0, 0.3, 2.2], seed=0)
        >>> theta = learner.ask(); learner.tell(theta, [0.1, -0.2])
    """

    Config: ClassVar[type] = CMAESConfig
    name: ClassVar[str] = "cma_es"
    config: CMAESConfig

    def __init__(
        self,
        theta0: ArrayLike,
        target: ArrayLike | None = None,
        *,
        seed: SeedLike = None,
        reward: RewardFn = exp_distance_reward,
        config: CMAESConfig | None = None,
        **options: Any,
    ) -> None:
        cma = require("cma", "cma", "peers", "CMAES")
        super().__init__(theta0, target, seed=seed, reward=reward, config=config, **options)
        opts: dict[str, Any] = {
            "seed": np.nan,  # pycma leaves np.random alone ...
            "randn": self._randn,  # ... and draws from our Generator instead
            "verbose": -9,
            "verb_log": 0,
            "verb_disp": 0,
        }
        if self.config.popsize is not None:
            opts["popsize"] = self.config.popsize
        self.es = cma.CMAEvolutionStrategy(self.theta0.tolist(), self.config.sigma0, opts)
        self._population: list[Array] = []  # asked, in order
        self._values: list[float] = []  # told values of the population's first members

    def _randn(self, *shape: int) -> Array:
        return self.rng.standard_normal(shape)

    def _propose(self) -> Array:
        if not self._population:
            self._population = [np.array(x, dtype=float) for x in self.es.ask()]
            self._values = []
        if len(self._values) >= len(self._population):  # pragma: no cover - tell() empties it
            raise RuntimeError("CMA-ES population already fully asked")
        return self._population[len(self._values)].copy()

    def _propose_batch(self, n: int) -> Array:
        raise ValueError(
            f"the CMA-ES adapter proposes one θ at a time (the population is buffered); "
            f"got ask({n})"
        )

    def tell(self, theta: ArrayLike, feedback: ArrayLike) -> None:
        """Record a trial; it must be the θ this learner asked last, in order."""
        expected = self._population[len(self._values)] if self._population else None
        if expected is None or not np.array_equal(np.asarray(theta, dtype=float), expected):
            raise ValueError(
                "CMA-ES must be told the θ it asked, in order; "
                f"expected {None if expected is None else brief(expected)}, got {short(theta)}"
            )
        super().tell(theta, feedback)

    def _observe(self, theta: Array, feedback: Array) -> None:
        value = self._return(feedback)
        self._values.append(-value)
        if len(self._values) == len(self._population):
            self.es.tell(self._population, self._values)
            self._population, self._values = [], []

    @property
    def mean(self) -> Array:
        """The distribution mean (pycma's ``xfavorite``, its current best estimate)."""
        return np.array(self.es.mean, dtype=float)

    def _restore_kwargs(self) -> dict[str, Any]:
        return {"reward": self.reward}
