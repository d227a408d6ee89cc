"""The one table of task presets, and the one way noise wrappers are stacked."""

import numpy as np
import pytest

from archer import ArcheryTask
from archer.tasks import (
    BowVariability,
    ControlNoise,
    DragArcheryTask,
    ObservationNoise,
    make_task,
    register_task,
    task_names,
    task_preset,
    with_noise,
)
from archer.tasks.general import ResidualTask
from archer.tasks.noise import core_task
from archer.tasks.robot import RobotPreset


def test_the_shipped_presets_and_their_options():
    names = task_names()
    for name in ("paper", "drag", "obs_1cm", "drag_wind", "far_start", "robot", "robot_velocity"):
        assert name in names
    assert make_task("paper") == ArcheryTask()
    assert make_task("drag", wind=[0.0, 1.0, 0.0]) == DragArcheryTask(wind=(0.0, 1.0, 0.0))
    assert make_task("drag_wind") == DragArcheryTask(drag=0.03, wind=(0.0, 1.5, 0.0), steps=10)
    np.testing.assert_array_equal(make_task("far_start").theta0, [4.0, 1.5, 4.0])
    ten = make_task("target_10m")
    assert ten.distance == 10.0 and ten.theta0.tolist() == [8.0, 0.3, 6.5]
    assert task_preset("obs_1cm").options == {"observation_std": 0.01}


ARCHERY = [n for n in task_names() if not isinstance(core_task(make_task(n)), ResidualTask)]


@pytest.mark.parametrize("name", [n for n in ARCHERY if n != "drag"])
def test_every_archery_preset_builds_a_task_whose_start_misses(name):
    task = make_task(name, np.random.SeedSequence(0))
    out = task.noiseless(task.theta0) if hasattr(task, "noiseless") else task.evaluate(task.theta0)
    assert 0.05 < float(out.distance) < 2.0


def test_call_time_options_override_the_presets_own():
    assert make_task("obs_1cm", observation_std=0.0) == ArcheryTask()
    assert make_task("far_start", start=[4.0, 0.3, 2.2]).theta0.tolist() == [4.0, 0.3, 2.2]


def test_noise_options_wrap_the_task_in_physical_order():
    task = make_task(
        "paper",
        np.random.SeedSequence(1),
        observation_std=0.01,
        control_std=0.02,
        gain_std=0.03,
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


def test_the_robot_preset_is_the_robot_magnitudes_through_with_noise():
    seed = np.random.SeedSequence(4)
    preset = make_task("robot", seed)
    direct = RobotPreset().task(np.random.SeedSequence(4))
    theta = preset.theta0 + 0.01
    np.testing.assert_array_equal(preset.evaluate(theta).feedback, direct.evaluate(theta).feedback)
    assert make_task("robot", bow_std=0.0, hand_std=0.0, observation_std=0.0) == ArcheryTask(
        hand_gain=20.0
    )


def test_registering_and_bad_names():
    register_task("far-test", lambda seed, **o: ArcheryTask(distance=5.0, **o), replace=True)
    assert make_task("far-test").distance == 5.0
    with pytest.raises(ValueError, match="already registered"):
        register_task("far-test", lambda seed: ArcheryTask())
    with pytest.raises(TypeError, match="callable"):
        register_task("x", "not a function", replace=True)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="unknown task 'moon'; choose one of paper, "):
        make_task("moon")
    with pytest.raises(ValueError, match="distance"):
        make_task("paper", distance=-1.0)
