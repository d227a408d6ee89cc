"""Gymnasium: the registered ids pass check_env, seeding, one shot per episode, vector autoreset."""

from __future__ import annotations

import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import archer.envs  # noqa: E402
from archer import ARCHER, PoWER  # noqa: E402
from archer.envs import IDS, ArcheryEnv, make_vec, rollout  # noqa: E402

SRC = Path(__file__).resolve().parents[1] / "src"


@pytest.mark.parametrize("env_id", sorted(IDS))
def test_every_id_passes_check_env(env_id):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any checker warning fails the test ...
        warnings.filterwarnings("ignore", ".*symmetric and normalized")  # ... but θ is physical
        check_env(gym.make(env_id).unwrapped)


@pytest.mark.parametrize("env_id", sorted(IDS))
def test_one_shot_per_episode_with_the_hit_in_observation_and_info(env_id):
    env = gym.make(env_id)
    obs, info = env.reset(seed=0)
    assert np.array_equal(obs, [0.0, 0.0]) and env.observation_space.contains(obs)
    obs, reward, terminated, truncated, info = env.step(info["theta0"])
    assert terminated is True and truncated is False
    assert np.array_equal(obs, info["hit"]) and reward == pytest.approx(np.exp(-info["distance"]))
    assert info["distance"] == pytest.approx(np.linalg.norm(obs)) and info["reached"]
    with pytest.raises(RuntimeError, match="reset"):
        env.unwrapped.step([*info["hit"].tolist(), 0.0])


def test_the_clean_env_is_the_paper_task_and_the_hit_is_clipped_to_the_box():
    env = gym.make("archer/Archery-v0")
    env.reset(seed=0)
    obs, _, _, _, info = env.step(np.array([4.0, 0.3, 2.2]))
    np.testing.assert_allclose(obs, [0.165, -0.2737625])
    env.reset()
    obs, reward, _, _, info = env.step(np.array([0.01, 0.0, 0.0]))  # never reaches the plane
    assert (
        info["invalid"]
        and np.array_equal(obs, [0.0, -10.0])
        and env.observation_space.contains(obs)
    )
    env.reset()
    obs, _, _, _, info = env.step(np.array([0.6, 0.0, 0.0]))  # falls 65 m below the centre
    assert obs[1] == -10.0 and info["hit"][1] < -60 and reward > 0


def test_reset_seed_fixes_the_noise_and_different_seeds_differ():
    env = gym.make("archer/ArcheryNoisy-v0")
    theta = np.array([4.0, 0.0, 2.7])

    def shots(seed):
        env.reset(seed=seed)
        out = [env.step(theta)[0]]
        for _ in range(3):
            env.reset()
            out.append(env.step(theta)[0])
        return np.array(out)

    assert np.array_equal(shots(3), shots(3)) and not np.array_equal(shots(3), shots(4))
    assert np.unique(shots(3), axis=0).shape[0] == 4  # noise changes from shot to shot


def test_make_vec_shoots_in_every_env_at_every_step():
    envs = make_vec(4, "archer/ArcheryNoisy-v0")
    envs.reset(seed=0)
    thetas = np.tile([4.0, 0.0, 2.7], (4, 1))
    for _ in range(3):  # with next-step autoreset every second step would return reward 0
        _obs, rewards, terminated, truncated, info = envs.step(thetas)
        assert np.all(rewards > 0.8) and np.all(terminated) and not np.any(truncated)
        hits = np.stack(info["final_obs"])  # obs is already the next episode's reset
        assert np.array_equal(hits, info["final_info"]["hit"]) and np.all(hits != 0)
        np.testing.assert_allclose(rewards, np.exp(-np.linalg.norm(hits, axis=1)))
    envs.close()


def test_archer_and_power_learn_through_the_env():
    env = gym.make("archer/Archery-v0")
    env.reset(seed=0)
    firsts = {}
    for learner in (ARCHER(env.unwrapped.theta0, seed=0), PoWER(env.unwrapped.theta0, seed=0)):
        for trial in range(1, 61):
            theta = learner.ask()
            hit, _reward = rollout(env, theta)
            learner.tell(theta, hit)
            if np.linalg.norm(hit) < 0.05:
                firsts[learner.name] = trial
                break
    assert firsts["archer"] <= 10 and firsts["power"] <= 60 and firsts["archer"] < firsts["power"]


def test_archer_learns_through_the_robot_env_with_scaled_options():
    env = gym.make("archer/ArcheryRobot-v0")
    env.reset(seed=1)
    options = archer.tasks.robot.RobotPreset().learner_options()["archer"]
    learner = ARCHER(env.unwrapped.theta0, seed=1, **options)
    for _ in range(20):
        theta = learner.ask()
        learner.tell(theta, rollout(env, theta)[0])
    assert learner.best.distance < 0.05


def test_bad_actions_and_presets_are_refused():
    env = gym.make("archer/Archery-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action contains a non-finite value"):
        env.step(np.array([4.0, np.nan, 2.0]))
    with pytest.raises(ValueError, match="action must have 3 components"):
        env.step(np.array([4.0, 2.0]))
    with pytest.raises(ValueError, match="unknown preset 'foggy'"):
        ArcheryEnv("foggy")


def test_import_archer_does_not_import_gymnasium_and_make_can_import_lazily():
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    code = (
        "import sys, archer\n"
        "assert 'gymnasium' not in sys.modules and 'archer.envs' not in sys.modules\n"
        "import gymnasium as gym\n"
        "assert 'archer/Archery-v0' not in gym.registry\n"
        "e = gym.make('archer.envs:archer/Archery-v0')\n"
        "ids = sorted(i for i in gym.registry if i.startswith('archer/'))\n"
        "print(type(e.unwrapped).__name__, ids)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=60
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("ArcheryEnv") and "archer/ArcheryWindy-v0" in done.stdout


def test_without_gymnasium_archer_imports_and_archer_envs_names_the_extra():
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    code = (
        "import sys\n"
        "sys.modules['gymnasium'] = None  # as if it were not installed\n"
        "import archer\n"
        "try:\n"
        "    import archer.envs\n"
        "except ImportError as exc:\n"
        "    print(exc)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=60
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == 'archer.envs needs gymnasium: pip install "archer[gym]"'


def test_the_command_starts_without_the_heavy_scipy_modules():
    """scipy.optimize and scipy.stats cost seconds at every start of ``archer``: imported lazily."""
    heavy = "('scipy.optimize', 'scipy.stats')"
    code = f"import sys, archer.cli; print(sorted(m for m in {heavy} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
