"""How the next θ is chosen: ask/tell learners. Learners never import tasks."""

from archer.learners.archer import ARCHER, ARCHERConfig, archer_step
from archer.learners.base import Best, History, Learner, exp_distance_reward
from archer.learners.power import PoWER, PoWERConfig, kober_variance, power_update

__all__ = [
    "ARCHER",
    "ARCHERConfig",
    "Best",
    "History",
    "Learner",
    "PoWER",
    "PoWERConfig",
    "archer_step",
    "exp_distance_reward",
    "kober_variance",
    "power_update",
]
