"""The ``robot`` preset: hand-vector archery, control error, bow variability and camera noise."""

import numpy as np
import pytest

from archer import ARCHER, ArcheryTask, PoWER, run_session
from archer.tasks.robot import RobotPreset

K = 20.0
AIM = np.array([4.0, 0.0, 9.81 * 2.2 / (2 * 4.0)]) / K  # a hand vector that hits the centre


def _jacobian(task, theta, h=1e-7):
    base = task.evaluate(theta).feedback
    return np.stack([(task.evaluate(theta + h * e).feedback - base) / h for e in np.eye(3)], axis=1)


def test_without_noise_the_preset_is_the_hand_vector_task():
    task = RobotPreset(K, 0.0, 0.0, 0.0).task(seed=0)
    thetas = np.random.default_rng(0).normal(AIM, 0.01, size=(50, 3))
    assert np.array_equal(
        task.evaluate(thetas).feedback, ArcheryTask(hand_gain=K).evaluate(thetas).feedback
    )
    assert np.allclose(task.evaluate(AIM).feedback, 0.0, atol=1e-12)


def test_the_hit_spread_matches_the_three_noises_composed_in_order():
    """Linearised: cov = J (σ_h² I + σ_b² θθᵀ) Jᵀ + σ_o² I, J the Jacobian of the hit in θ."""
    preset = RobotPreset()
    task = preset.task(seed=1)
    hits = task.evaluate(np.tile(AIM, (40000, 1))).feedback
    jac = _jacobian(ArcheryTask(hand_gain=K), AIM)
    theta_cov = preset.hand_std**2 * np.eye(3) + preset.bow_std**2 * np.outer(AIM, AIM)
    predicted = jac @ theta_cov @ jac.T + preset.observation_std**2 * np.eye(2)
    # off the diagonal the sampling error of 40,000 hits is about 4.5e-6: allow four of it
    np.testing.assert_allclose(np.cov(hits.T), predicted, rtol=0.06, atol=2e-5)
    np.testing.assert_allclose(task.noiseless(AIM).feedback, 0.0, atol=1e-12)


def test_the_documented_magnitudes_move_the_hit_by_centimetres():
    preset = RobotPreset()
    for alone in (RobotPreset(K, preset.hand_std, 0, 0), RobotPreset(K, 0, preset.bow_std, 0)):
        spread = alone.task(seed=2).evaluate(np.tile(AIM, (20000, 1))).feedback.std(axis=0).max()
        assert 0.015 < spread < 0.03  # about 2 cm (module docstring)


def test_the_preset_is_reproducible_from_its_seed():
    a, b, c = (RobotPreset().task(seed=s) for s in (5, 5, 6))
    thetas = np.tile(AIM, (10, 1))
    assert np.array_equal(a.evaluate(thetas).feedback, b.evaluate(thetas).feedback)
    assert not np.array_equal(a.evaluate(thetas).feedback, c.evaluate(thetas).feedback)
    ss = np.random.SeedSequence(9)
    assert np.array_equal(
        RobotPreset().task(ss).evaluate(AIM).feedback,
        RobotPreset().task(np.random.SeedSequence(9)).evaluate(AIM).feedback,
    )


def test_bad_magnitudes_are_refused():
    with pytest.raises(ValueError, match="hand_std must be a finite non-negative"):
        RobotPreset(hand_std=-0.001)
    with pytest.raises(ValueError, match="hand_gain must be a finite positive"):
        RobotPreset(hand_gain=0.0)
    with pytest.raises(ValueError, match="non-negative"):
        RobotPreset().task(seed=-1)


def test_scaled_learner_options_make_the_hand_vector_sessions_those_of_the_velocity_task():
    """Same seeds: the hand-vector θ is the velocity θ divided by k, trial after trial."""
    options = RobotPreset(K, 0, 0, 0).learner_options()
    for cls, name in ((ARCHER, "archer"), (PoWER, "power")):
        for seed in range(3):
            hand_task = RobotPreset(K, 0, 0, 0).task(seed=0)
            hand = run_session(hand_task, cls(hand_task.theta0, seed=seed, **options[name]), 15)
            velocity = run_session(ArcheryTask(), cls(ArcheryTask().theta0, seed=seed), 15)
            np.testing.assert_allclose(hand.thetas * K, velocity.thetas, rtol=1e-6, atol=1e-9)
            assert hand.first_hit() == velocity.first_hit()
