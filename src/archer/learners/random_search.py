"""Random search: the floor every learner should clear.

Each trial is the best trial so far plus Gaussian noise, θ = θ_best + s ξ, ξ ~ N(0, I), with a
constant std s (θ₀ until the first trial is told). It uses only the ranking of distances, no
model and no step-size control: whatever a learner gains over it comes from using the feedback.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from archer._validation import Array, positive
from archer.learners.base import Learner
from archer.learners.options import check_fields


@dataclass(frozen=True)
class RandomSearchConfig:
    """Random search's one hyper-parameter.

    Attributes:
        std: s, per component, θ units; the benchmark's common exploration scale 0.5.
    """

    std: float = 0.5

    def __post_init__(self) -> None:
        check_fields(self)
        positive(self.std, "std")


class RandomSearch(Learner):
    """θ = θ_best + s·N(0, I) (module docstring)."""

    Config: ClassVar[type] = RandomSearchConfig
    name: ClassVar[str] = "random_search"
    reuses_history: ClassVar[bool] = True
    config: RandomSearchConfig

    def _propose(self) -> Array:
        best = self.best
        centre = self.theta0 if best is None else best.theta
        return centre + self.config.std * self.rng.standard_normal(centre.size)
