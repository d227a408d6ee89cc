"""Gymnasium environments (extra ``gym``): one arrow per episode.

Importing this module registers the ids (``import archer`` alone never imports gymnasium):

========================== ===================================================================
``archer/Archery-v0``       the paper's task: θ = launch velocity (m/s), no noise, no air
``archer/ArcheryNoisy-v0``  the same θ with the robot's three noises (control error, bow
                            variability, camera error), in m/s: :class:`RobotPreset` ÷ k
``archer/ArcheryWindy-v0``  quadratic drag and a 1.5 m/s cross wind (:class:`DragArcheryTask`)
``archer/ArcheryRobot-v0``  the ``robot`` preset itself: θ = hand vector (metres) and its noises
========================== ===================================================================

``gym.make("archer.envs:archer/Archery-v0")`` imports and registers in one go. For vector
environments use :func:`make_vec`, which sets same-step autoreset so that every ``step`` is a
real shot.
"""

from __future__ import annotations

try:
    import gymnasium
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ImportError('archer.envs needs gymnasium: pip install "archer[gym]"') from exc

from archer.envs.archery import PRESETS, ArcheryEnv, make_vec, rollout

__all__ = ["PRESETS", "ArcheryEnv", "make_vec", "register_envs", "rollout"]

ENTRY_POINT = "archer.envs.archery:ArcheryEnv"
IDS = {
    "archer/Archery-v0": "clean",
    "archer/ArcheryNoisy-v0": "noisy",
    "archer/ArcheryWindy-v0": "windy",
    "archer/ArcheryRobot-v0": "robot",
}


def register_envs() -> None:
    """Register the ids above (again harmless); ``max_episode_steps`` stays ``None`` on purpose."""
    for env_id, preset in IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point=ENTRY_POINT, kwargs={"preset": preset})


register_envs()
