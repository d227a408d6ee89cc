"""``ArcheryEnv``: one shot per episode, the 2-D hit as observation, R = exp(−‖hit‖) as reward.

The task stays a pure problem object and the env is a thin shell around it (Gymnasium's own
advice for wrapping a simulator). ``reset`` returns a zero observation (nothing has been shot
yet) and the context in ``info``; ``step(θ)`` shoots once and ends the episode (``terminated=True``,
``truncated=False``). The noise of the noisy presets is drawn from ``env.np_random``, so
``reset(seed=s)`` fixes every draw that follows.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from archer._validation import Array, at_least, vector
from archer.tasks.archery import ArcheryTask
from archer.tasks.presets import make_task
from archer.tasks.robot import RobotPreset

DEFAULT = ArcheryTask()  # the geometry every preset shares (face 0.5 m, success 5 cm)
OBS_LIMIT = 10.0  # metres; the never-reaching penalty (0, −10) m lies on the bound
VELOCITY_LOW = np.array([0.5, -5.0, -5.0])  # m/s: the nominal range of actions
VELOCITY_HIGH = np.array([10.0, 5.0, 10.0])


def _task(name: str, rng: np.random.Generator) -> Any:
    return make_task(name, rng)


TASKS = {"clean": "paper", "noisy": "robot_velocity", "windy": "drag", "robot": "robot"}
"""The task preset (:mod:`archer.tasks.presets`) behind each env preset."""

PRESETS: dict[str, Callable[[np.random.Generator], Any]] = {
    env: functools.partial(_task, name) for env, name in TASKS.items()
}
"""Task factories by env preset; each gets the env's ``np_random`` for its noise."""


class ArcheryEnv(gym.Env[np.ndarray, np.ndarray]):
    """One arrow per episode at the target face.

    Args:
        preset: ``"clean"``, ``"noisy"``, ``"windy"`` or ``"robot"`` (see :data:`PRESETS`).
        task_factory: instead of a preset, ``f(rng) -> task`` for any archery-like task with
            ``theta0``, 3-D θ and 2-D feedback.

    Spaces: the action is θ, a ``Box`` over the nominal range (velocity 0.5…10 m/s forward,
    ±5 m/s sideways, −5…10 m/s up; divided by k for the hand-vector preset); actions outside
    it are shot as given, never clipped. The observation is the hit (lateral, vertical) in
    metres relative to the centre, clipped to ±10 m; ``info["hit"]`` has it unclipped.
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 - gymnasium's convention

    def __init__(
        self,
        preset: str = "clean",
        task_factory: Callable[[np.random.Generator], Any] | None = None,
    ) -> None:
        if task_factory is None:
            if preset not in PRESETS:
                raise ValueError(f"unknown preset {preset!r}; choose one of {sorted(PRESETS)}")
            task_factory = PRESETS[preset]
        self.preset = preset
        self._factory = task_factory
        self.task: Any = task_factory(np.random.default_rng(0))  # replaced on the first reset
        scale = 1.0 / RobotPreset().hand_gain if preset == "robot" else 1.0
        self.theta0: Array = np.asarray(self.task.theta0, dtype=np.float64).copy()
        self.action_space = spaces.Box(
            VELOCITY_LOW * scale, VELOCITY_HIGH * scale, dtype=np.float64
        )
        self.observation_space = spaces.Box(-OBS_LIMIT, OBS_LIMIT, shape=(2,), dtype=np.float64)
        self._can_shoot = False

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode; ``seed`` re-seeds ``np_random`` and so the task's noise."""
        first = self._np_random is None
        super().reset(seed=seed)
        if seed is not None or first:
            self.task = self._factory(self.np_random)
        self._can_shoot = True
        return np.zeros(2), {"theta0": self.theta0.copy(), "preset": self.preset}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Shoot θ = ``action`` once; the episode ends."""
        if not self._can_shoot:
            raise RuntimeError("call reset() before step(): each episode is a single shot")
        theta = vector(action, "action", size=3)
        out = self.task.evaluate(theta)
        hit = np.asarray(out.feedback, dtype=np.float64).copy()
        distance = float(np.linalg.norm(hit))
        clean = getattr(self.task, "noiseless", None)
        face = getattr(self.task, "face_radius", DEFAULT.face_radius)
        info = {
            "hit": hit.copy(),
            "distance": distance,
            "reached": bool(out.reached),
            "invalid": not bool(out.reached),
            "on_target": distance <= face,
            "success": distance < getattr(self.task, "success_radius", DEFAULT.success_radius),
            "noiseless_distance": float(clean(theta).distance) if callable(clean) else distance,
        }
        self._can_shoot = False
        obs = np.clip(hit, -OBS_LIMIT, OBS_LIMIT)
        return obs, float(np.exp(-distance)), True, False, info


def make_vec(
    num_envs: int, env_id: str = "archer/Archery-v0", **kwargs: Any
) -> gym.vector.VectorEnv:
    """``gym.make_vec`` with same-step autoreset, so that every ``step`` shoots in every env.

    With gymnasium's default (next-step autoreset) every second ``step`` would only reset the
    finished one-shot episodes, ignore the actions and return reward 0 (Gymnasium's autoreset
    modes, ``gymnasium.vector.AutoresetMode``).
    With same-step autoreset the returned observation is already the next episode's (zeros):
    the hits are in ``info["final_obs"]`` and ``info["final_info"]["hit"]``.

    Raises:
        ValueError: ``num_envs`` is not a positive integer.
    """
    at_least(num_envs, 1, "num_envs")
    return gym.make_vec(
        env_id,
        num_envs=num_envs,
        vectorization_mode="sync",
        vector_kwargs={"autoreset_mode": gym.vector.AutoresetMode.SAME_STEP},
        **kwargs,
    )


def rollout(env: gym.Env[np.ndarray, np.ndarray], theta: np.ndarray) -> tuple[np.ndarray, float]:
    """One trial through ``env``: reset, shoot θ, return (hit, reward): an ask/tell adapter."""
    env.reset()
    obs, reward, _, _, info = env.step(np.asarray(theta, dtype=np.float64))
    return np.asarray(info.get("hit", obs)), float(reward)
