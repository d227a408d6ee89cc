"""PoWER: the importance-sampled update of Eqs. 2–4, exploration, rewards, the contract."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from archer import ArcheryTask, PoWER, run_session
from archer.learners import exp_distance_reward, kober_variance, power_update


@given(
    mean=arrays(np.float64, 3, elements=st.floats(-5, 5)),
    thetas=arrays(np.float64, (12, 3), elements=st.floats(-5, 5)),
    returns=arrays(np.float64, 12, elements=st.floats(1e-3, 1.0), unique=True),
    sigma=st.integers(1, 15),
)
@settings(max_examples=100, deadline=None)
def test_mean_is_the_return_weighted_centroid_of_the_sigma_best(mean, thetas, returns, sigma):
    top = np.argsort(returns)[::-1][:sigma]
    centroid = (returns[top, None] * thetas[top]).sum(axis=0) / returns[top].sum()
    np.testing.assert_allclose(power_update(mean, thetas, returns, sigma), centroid, atol=1e-9)


def test_update_ignores_everything_but_the_sigma_best():
    thetas = np.array([[0.0, 0, 0], [1.0, 0, 0], [100.0, 0, 0]])
    returns = np.array([0.9, 0.8, 0.1])
    np.testing.assert_allclose(power_update(np.zeros(3), thetas, returns, 2), [0.8 / 1.7, 0, 0])


def test_update_rejects_non_positive_returns():
    with pytest.raises(ValueError, match="positive returns"):
        power_update(np.zeros(1), np.zeros((2, 1)), np.array([0.5, 0.0]), 2)


def test_learner_mean_after_each_tell_is_the_centroid_of_its_history():
    task = ArcheryTask()
    learner = PoWER(task.theta0, seed=4)
    for _ in range(9):
        theta = learner.ask()
        learner.tell(theta, task.evaluate(theta).feedback)
        h = learner.history
        returns = np.exp(-np.linalg.norm(h.feedback, axis=1))
        np.testing.assert_allclose(learner.mean, power_update(task.theta0, h.thetas, returns, 4))


def test_exploration_has_the_configured_scale():
    learner = PoWER(np.zeros(3), seed=0, exploration_std=0.2)
    samples = learner.ask(4000)
    np.testing.assert_allclose(samples.std(axis=0), 0.2, rtol=0.05)
    np.testing.assert_allclose(samples.mean(axis=0), 0.0, atol=0.02)


def test_custom_reward_changes_the_ranking():
    # A reward that prefers hits far to the right: the mean moves towards the right-hand trial.
    def rightward(feedback, target):
        return float(np.exp(feedback[0]))

    learner = PoWER(np.zeros(3), seed=0, n_best=1, reward=rightward)
    learner.tell([1.0, 0, 0], [-0.1, 0.0])
    learner.tell([2.0, 0, 0], [0.5, 0.0])
    np.testing.assert_allclose(learner.mean, [2.0, 0, 0])
    default = PoWER(np.zeros(3), seed=0, n_best=1)
    default.tell([1.0, 0, 0], [-0.1, 0.0])
    default.tell([2.0, 0, 0], [0.5, 0.0])
    np.testing.assert_allclose(default.mean, [1.0, 0, 0])
    assert exp_distance_reward(np.array([0.3, 0.4]), np.zeros(2)) == pytest.approx(np.exp(-0.5))


def test_bad_reward_values_are_rejected():
    learner = PoWER(np.zeros(3), seed=0, reward=lambda fb, t: -1.0)
    with pytest.raises(ValueError, match="finite positive"):
        learner.tell([0.0, 0, 0], [0.0, 0.0])


def test_variance_adaptation_stays_within_its_clip():
    task = ArcheryTask()
    learner = PoWER(task.theta0, seed=1, adapt_variance=True)
    run_session(task, learner, trials=40)
    s0 = learner.config.exploration_std
    assert np.all(learner.std >= np.sqrt(0.1) * s0 - 1e-12)
    assert np.all(learner.std <= np.sqrt(10) * s0 + 1e-12)
    assert not np.allclose(learner.std, s0)


def test_kober_variance_is_the_weighted_second_moment():
    thetas = np.array([[1.0], [3.0]])
    np.testing.assert_allclose(kober_variance(np.zeros(1), thetas, np.array([1.0, 1.0]), 2), [5.0])


@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("n_best", 0),
        ("exploration_std", 0.0),
        ("exploration_std", -0.1),
        ("exploration_std", np.nan),
    ],
)
def test_invalid_hyper_parameters_name_the_field(option, value):
    with pytest.raises(ValueError, match=option):
        PoWER(np.zeros(3), **{option: value})


def test_state_round_trip_continues_bit_identically():
    task = ArcheryTask()
    learner = PoWER(task.theta0, seed=5, adapt_variance=True)
    run_session(task, learner, trials=7)
    clone = PoWER.from_state(learner.state_dict())
    np.testing.assert_array_equal(clone.mean, learner.mean)
    a, b = run_session(task, learner, 10), run_session(task, clone, 10)
    np.testing.assert_array_equal(a.thetas, b.thetas)


def test_state_of_another_learner_is_refused():
    from archer import ARCHER

    with pytest.raises(ValueError, match="'archer', not 'power'"):
        PoWER.from_state(ARCHER(np.zeros(3), seed=0).state_dict())
