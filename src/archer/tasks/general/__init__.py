"""General tasks, beyond archery: reaching arms, a bouncing throw, smooth maps, and the
Moré–Garbow–Hillstrom least-squares problems; each a :class:`ResidualTask` (target zero)."""

from archer.tasks.general.arms import planar_arm, spatial_arm
from archer.tasks.general.base import ResidualTask
from archer.tasks.general.maps import smooth_map
from archer.tasks.general.mgh import HELD_OUT, PROBLEMS, mgh
from archer.tasks.general.throw import bounce_throw

__all__ = [
    "HELD_OUT",
    "PROBLEMS",
    "ResidualTask",
    "bounce_throw",
    "mgh",
    "planar_arm",
    "smooth_map",
    "spatial_arm",
]
