"""How the next θ is chosen: ask/tell learners. Learners never import tasks.

Every learner is registered by name in :mod:`archer.learners.registry`, the one table that
commands, studies, sessions and :func:`archer.optimize` build learners from.
"""

from archer.learners.archer import ARCHER, ARCHERConfig, archer_step
from archer.learners.base import Best, History, Learner, ScalarLearner, exp_distance_reward
from archer.learners.peers import CMAES, DFOLS, CMAESConfig, DFOLSConfig
from archer.learners.pibb import PIBB, PIBBConfig, pibb_weights
from archer.learners.power import PoWER, PoWERConfig, kober_variance, power_update
from archer.learners.random_search import RandomSearch, RandomSearchConfig
from archer.learners.robust import RobustARCHER, RobustARCHERConfig

__all__ = [
    "ARCHER",
    "CMAES",
    "DFOLS",
    "PIBB",
    "ARCHERConfig",
    "Best",
    "CMAESConfig",
    "DFOLSConfig",
    "History",
    "Learner",
    "PIBBConfig",
    "PoWER",
    "PoWERConfig",
    "RandomSearch",
    "RandomSearchConfig",
    "RobustARCHER",
    "RobustARCHERConfig",
    "ScalarLearner",
    "archer_step",
    "exp_distance_reward",
    "kober_variance",
    "pibb_weights",
    "power_update",
]
