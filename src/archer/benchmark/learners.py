"""The benchmark's learners, and the one place that says what each of them is given.

Every learner starts from the scenario's θ₀ and knows nothing else about the task (not the
noise, not the physics, not the success radius). Every learner's *initial* exploration has the
same scale, s₀ = 0.5 m/s per component of θ, ARCHER's published warm-up std (paper-spec §7):

===============  ==================================================  ======================
learner          how s₀ enters                                       later exploration
===============  ==================================================  ======================
archer           warm-up trials 1–3 = θ₀ + s₀·N(0, I)  (published)   none (tie-break only)
robust_archer    warm-up simplex of radius s₀ around θ₀              geometry probes of s₀
power            θ₀ + s·N(0, I) with s = 0.15 m/s, see below         constant s
cma_es           σ₀ = s₀ (pycma's default population λ = 7)          adapted by CMA
dfols            ρ_beg = s₀: θ₀ and d probes of length s₀            trust region
pibb             N(μ, s₀² I), K = 10 per update, h = 10              std × 0.8 per update
random_search    θ_best + s₀·N(0, I)                                 constant s₀
===============  ==================================================  ======================

PoWER is the one exception: its exploration never shrinks, so with s₀ = 0.5 m/s it can hardly
ever land inside 5 cm; it gets s = 0.15 m/s and σ = 4, the values calibrated for the
reproduction (paper-spec §6), i.e. PoWER as the paper's comparison uses it.

Scalar learners (PoWER, CMA-ES, PI-BB) reduce the vector feedback with the paper's return
R = exp(−‖r − r_T‖) [CE Eq. 1]; the others use the vector itself.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable

import numpy as np

from archer._validation import Array
from archer.learners import ARCHER, PoWER
from archer.learners.base import Learner
from archer.learners.cma_es import CMAES
from archer.learners.dfols import DFOLS
from archer.learners.pibb import PIBB
from archer.learners.random_search import RandomSearch
from archer.learners.robust import RobustARCHER

EXPLORATION_SCALE = 0.5  # s₀, m/s per component of θ
POWER_STD = 0.15  # paper-spec §6

LearnerFactory = Callable[[Array, np.random.Generator], Learner]

LEARNERS: dict[str, LearnerFactory] = {
    "archer": lambda theta0, rng: ARCHER(theta0, seed=rng, warmup_std=EXPLORATION_SCALE),
    "robust_archer": lambda theta0, rng: RobustARCHER(
        theta0, seed=rng, probe_scale=EXPLORATION_SCALE
    ),
    "power": lambda theta0, rng: PoWER(theta0, seed=rng, exploration_std=POWER_STD),
    "cma_es": lambda theta0, rng: CMAES(theta0, seed=rng, sigma0=EXPLORATION_SCALE),
    "dfols": lambda theta0, rng: DFOLS(theta0, seed=rng, rhobeg=EXPLORATION_SCALE),
    "pibb": lambda theta0, rng: PIBB(theta0, seed=rng, exploration_std=EXPLORATION_SCALE),
    "random_search": lambda theta0, rng: RandomSearch(theta0, seed=rng, std=EXPLORATION_SCALE),
}
"""Name → ``factory(theta0, rng)``, in the order of the tables."""

OPTIONAL: dict[str, tuple[str, str]] = {"cma_es": ("cma", "peers"), "dfols": ("dfols", "dfols")}
"""Learners behind an optional package: name → (import name, archer extra)."""

NOTES: dict[str, str] = {
    "dfols": 'DFO-LS is GPL-3.0-or-later, so it is an optional extra: pip install "archer[dfols]"',
}
"""What the tables say about a learner that took part."""


def available(name: str) -> bool:
    """Whether learner ``name``'s optional package (if any) is installed."""
    if name not in OPTIONAL:
        return True
    return importlib.util.find_spec(OPTIONAL[name][0]) is not None


def get_learner(name: str) -> LearnerFactory:
    """The factory of learner ``name``; ``ValueError`` listing the known ones otherwise."""
    if name not in LEARNERS:
        raise ValueError(f"unknown learner {name!r}; choose from {', '.join(LEARNERS)}")
    return LEARNERS[name]
