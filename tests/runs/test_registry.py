"""The registry of learner and task names that configs (and benchmarks) use."""

import numpy as np
import pytest

from archer import ARCHER, ArcheryTask
from archer.experiments.registry import (
    BATCH_RUNNERS,
    LEARNERS,
    TASKS,
    make_learner,
    make_task,
    register_learner,
    register_task,
    with_noise,
)
from archer.tasks import BowVariability, ControlNoise, DragArcheryTask, ObservationNoise


def test_the_built_in_names():
    assert {"archer", "power"} <= set(LEARNERS) and {"archer", "power"} <= set(BATCH_RUNNERS)
    assert {"paper", "drag"} <= set(TASKS)
    assert isinstance(make_learner("archer", [4.0, 0.3, 2.2], 0, {"n_best": 4}), ARCHER)
    assert make_task("drag", 0, {"wind": [0.0, 1.0, 0.0]}) == DragArcheryTask(wind=(0.0, 1.0, 0.0))
    assert make_task("paper", 0, {}) == ArcheryTask()


def test_noise_options_wrap_the_task_in_physical_order():
    task = make_task(
        "paper",
        np.random.SeedSequence(1),
        {"observation_std": 0.01, "control_std": 0.02, "gain_std": 0.03},
    )
    assert isinstance(task, ObservationNoise)
    assert isinstance(task.task, ControlNoise)
    assert isinstance(task.task.task, BowVariability)
    assert task.task.task.task == ArcheryTask()


def test_adding_one_kind_of_noise_leaves_the_others_draws_alone():
    theta = np.array([4.0, 0.3, 2.2])
    seed = np.random.SeedSequence(3, spawn_key=(5, 1))
    only_obs = with_noise(ArcheryTask(), seed, observation_std=0.01)
    both = with_noise(ArcheryTask(), seed, observation_std=0.01, control_std=0.0, gain_std=0.0)
    np.testing.assert_array_equal(only_obs.evaluate(theta).feedback, both.evaluate(theta).feedback)
    fresh = with_noise(ArcheryTask(), seed, observation_std=0.01)
    with_control = with_noise(ArcheryTask(), seed, observation_std=0.01, control_std=0.05)
    assert fresh.rng.bit_generator.state == with_control.rng.bit_generator.state
    assert with_control.task.rng.bit_generator.state != with_control.rng.bit_generator.state


def test_registering_new_names():
    register_task("far", lambda seed, **o: ArcheryTask(distance=5.0, **o), replace=True)
    assert make_task("far", 0, {}).distance == 5.0
    register_learner(
        "archer-n5", lambda theta0, seed, **o: ARCHER(theta0, seed=seed, n_best=5), replace=True
    )
    assert make_learner("archer-n5", [1.0, 2.0], 0, {}).config.n_best == 5
    assert "archer-n5" not in BATCH_RUNNERS
    with pytest.raises(ValueError, match="already registered"):
        register_task("far", lambda seed: ArcheryTask())
    with pytest.raises(TypeError, match="callable"):
        register_learner("x", "not a function", replace=True)
    with pytest.raises(ValueError, match=r"unknown learner 'nope'; known: .*archer"):
        make_learner("nope", [1.0], 0, {})
    with pytest.raises(ValueError, match="unknown task variant 'moon'"):
        make_task("moon", 0, {})
