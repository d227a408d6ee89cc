"""Noise wrappers: their statistics, their streams, the noiseless outcome and pass-through."""

import numpy as np
import pytest

from archer.tasks import (
    ArcheryTask,
    BowVariability,
    ControlNoise,
    DragArcheryTask,
    FunctionTask,
    ObservationNoise,
    noiseless_outcome,
)

THETA = np.array([4.0, 0.3, 2.2])


def test_observation_noise_adds_gaussian_noise_of_the_given_std_to_the_feedback():
    task = ArcheryTask()
    noisy = ObservationNoise(task, std=0.01, seed=0)
    out = noisy.evaluate(np.tile(THETA, (20000, 1)))
    errors = out.feedback - task.evaluate(THETA).feedback
    np.testing.assert_allclose(errors.std(axis=0), 0.01, rtol=0.03)
    np.testing.assert_allclose(errors.mean(axis=0), 0.0, atol=3e-4)
    np.testing.assert_allclose(out.distance, np.linalg.norm(out.feedback, axis=1))


def test_control_noise_perturbs_theta_before_execution():
    task = ArcheryTask()
    wrapper = ControlNoise(task, std=0.05, seed=1)
    out = wrapper.evaluate(THETA)
    executed = THETA + 0.05 * np.random.default_rng(1).standard_normal(3)
    np.testing.assert_array_equal(out.feedback, task.evaluate(executed).feedback)


def test_bow_variability_scales_the_launch_velocity_by_a_log_normal_gain():
    task = ArcheryTask()
    wrapper = BowVariability(task, gain_std=0.03, seed=2)
    thetas = wrapper.perturb(np.tile(THETA, (20000, 1)))
    gains = thetas / THETA
    np.testing.assert_allclose(gains, gains[:, :1] * np.ones(3), rtol=1e-12)  # direction kept
    assert gains.min() > 0
    np.testing.assert_allclose(np.log(gains[:, 0]).std(), 0.03, rtol=0.03)


@pytest.mark.parametrize(
    "make",
    [
        lambda t, s: ObservationNoise(t, 0.01, seed=s),
        lambda t, s: ControlNoise(t, 0.05, seed=s),
        lambda t, s: BowVariability(t, 0.02, seed=s),
    ],
)
def test_a_batch_draws_exactly_what_the_same_number_of_single_calls_draws(make):
    thetas = ArcheryTask().theta0 + np.random.default_rng(5).normal(0, 0.3, (7, 3))
    batch = make(ArcheryTask(), 11).evaluate(thetas)
    one_by_one = make(ArcheryTask(), 11)
    singles = np.stack([one_by_one.evaluate(row).feedback for row in thetas])
    np.testing.assert_array_equal(batch.feedback, singles)


def test_same_seed_same_numbers_and_different_seed_different_numbers():
    a = ObservationNoise(ArcheryTask(), 0.01, seed=3).evaluate(THETA).feedback
    b = ObservationNoise(ArcheryTask(), 0.01, seed=3).evaluate(THETA).feedback
    c = ObservationNoise(ArcheryTask(), 0.01, seed=4).evaluate(THETA).feedback
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_a_shared_generator_is_the_stream_the_noise_comes_from():
    rng = np.random.default_rng(9)
    wrapper = ControlNoise(ArcheryTask(), 0.1, seed=rng)
    assert wrapper.rng is rng
    wrapper.evaluate(THETA)
    assert rng.bit_generator.state != np.random.default_rng(9).bit_generator.state


def test_noiseless_goes_through_the_whole_chain_without_noise():
    base = DragArcheryTask()
    chain = ObservationNoise(
        ControlNoise(BowVariability(base, 0.05, seed=1), 0.1, seed=2), 0.02, seed=3
    )
    thetas = np.stack([THETA, THETA + 0.1])
    clean = chain.noiseless(thetas)
    np.testing.assert_array_equal(clean.feedback, base.evaluate(thetas).feedback)
    state = chain.rng.bit_generator.state
    chain.noiseless(THETA)
    assert chain.rng.bit_generator.state == state  # draws nothing
    assert not np.allclose(chain.evaluate(thetas).feedback, clean.feedback)
    np.testing.assert_array_equal(
        noiseless_outcome(chain, THETA).feedback, base.evaluate(THETA).feedback
    )
    np.testing.assert_array_equal(
        noiseless_outcome(base, THETA).feedback, base.evaluate(THETA).feedback
    )


def test_wrappers_pass_the_task_attributes_through():
    base = ArcheryTask(success_radius=0.03, hand_gain=10.0)
    chain = ObservationNoise(ControlNoise(base, 0.01, seed=0), 0.01, seed=1)
    np.testing.assert_array_equal(chain.theta0, base.theta0)
    assert (chain.theta_dim, chain.feedback_dim, chain.success_radius) == (3, 2, 0.03)
    assert chain.task.task is base


def test_wrappers_work_around_any_task_even_a_plain_function():
    task = FunctionTask(lambda theta: theta[:2] - 1.0)
    noisy = ObservationNoise(task, 0.1, seed=0)
    out = noisy.evaluate([1.0, 1.0, 5.0])
    assert out.feedback.shape == (2,) and not np.array_equal(out.feedback, [0.0, 0.0])
    np.testing.assert_array_equal(noisy.noiseless([1.0, 1.0, 5.0]).feedback, [0.0, 0.0])
    with pytest.raises(AttributeError, match="theta0"):
        _ = noisy.theta0


def test_misses_keep_their_penalty_under_observation_noise():
    task = ArcheryTask()
    out = ObservationNoise(task, 0.05, seed=0).evaluate([[0.0, 0.0, 1.0], [4.0, 0.0, 2.7]])
    np.testing.assert_array_equal(out.feedback[0], task.miss_feedback)
    assert out.reached.tolist() == [False, True]


def test_zero_noise_changes_nothing():
    task = ArcheryTask()
    for wrapper in (
        ObservationNoise(task, 0.0),
        ControlNoise(task, 0.0),
        BowVariability(task, 0.0),
    ):
        np.testing.assert_array_equal(
            wrapper.evaluate(THETA).feedback, task.evaluate(THETA).feedback
        )


@pytest.mark.parametrize("cls", [ObservationNoise, ControlNoise, BowVariability])
def test_bad_noise_levels_and_tasks_are_rejected(cls):
    with pytest.raises(ValueError, match="std"):
        cls(ArcheryTask(), -0.1)
    with pytest.raises(ValueError, match="std"):
        cls(ArcheryTask(), float("nan"))
    with pytest.raises(TypeError, match="evaluate"):
        cls(object(), 0.1)
    with pytest.raises(TypeError, match="seed"):
        cls(ArcheryTask(), 0.1, seed="abc")
    with pytest.raises(TypeError, match="std must be a number"):
        cls(ArcheryTask(), "0.1")


def test_evaluate_each_gives_what_each_task_gives_row_by_row():
    from archer.tasks import FunctionTask, evaluate_each

    thetas = ArcheryTask().theta0 + np.random.default_rng(0).normal(0, 0.2, (6, 3))

    def chains():
        return [
            ObservationNoise(BowVariability(ArcheryTask(), 0.02, seed=i), 0.01, seed=10 + i)
            for i in range(6)
        ]

    batched = evaluate_each(chains(), thetas)
    singles = [chain.evaluate(row) for chain, row in zip(chains(), thetas, strict=True)]
    np.testing.assert_array_equal(batched.feedback, np.stack([s.feedback for s in singles]))
    np.testing.assert_array_equal(batched.distance, [s.distance for s in singles])
    mixed = [ArcheryTask(), DragArcheryTask(), FunctionTask(lambda t: t[:2])] * 2
    out = evaluate_each(mixed, thetas)
    for i, task in enumerate(mixed):
        np.testing.assert_array_equal(out.feedback[i], task.evaluate(thetas[i]).feedback)
