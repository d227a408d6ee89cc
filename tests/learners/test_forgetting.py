"""The change detector: its pure pieces, and that robust ARCHER forgets only after a change."""

import numpy as np
import pytest

from archer import run_session
from archer.learners.forgetting import (
    change_threshold,
    memory_start,
    model_offsets,
    noise_variance,
    split_statistics,
)
from archer.learners.robust import RobustARCHER

A = np.array([[1.0, 0.4, 0.0], [0.0, 0.8, -0.5]])


def test_offsets_are_the_feedback_minus_the_linear_part():
    thetas = np.array([[1.0, 2.0, 3.0], [0.0, 1.0, 0.0]])
    np.testing.assert_allclose(model_offsets(thetas, thetas @ A.T + [0.5, -1], A), [[0.5, -1]] * 2)


def test_noise_variance_recovers_sigma_and_ignores_one_jump():
    rng = np.random.default_rng(0)
    z = 0.02 * rng.standard_normal((400, 2))
    z[200:] += 5.0
    assert noise_variance(z) == pytest.approx(0.02**2, rel=0.15)


def test_split_statistic_is_chi_square_without_a_change():
    rng = np.random.default_rng(1)
    stats = [split_statistics(rng.standard_normal((40, 2)))[1][10] for _ in range(2000)]
    assert np.mean(stats) == pytest.approx(2.0, rel=0.1)  # E χ²₂ = 2


def test_a_jump_is_found_where_it_happened():
    rng = np.random.default_rng(2)
    z = 0.01 * rng.standard_normal((60, 2))
    z[37:] += [0.0, 0.3]
    assert memory_start(z, 1e-3) == 37


def test_a_jump_on_the_last_trial_is_forgotten_at_once_if_far_beyond_the_noise():
    z = np.zeros((30, 2))
    z[-1] = [0.0, 0.5]
    assert memory_start(z, 1e-3) == 29


def test_a_modest_jump_needs_confirming_trials():
    rng = np.random.default_rng(3)
    z = 0.01 * rng.standard_normal((40, 2))
    z[-1] += [0.06, 0.0]  # 6 σ on one trial: beyond the threshold, not 5 times beyond it
    assert split_statistics(z)[1][-1] > change_threshold(2, 35, 1e-3)
    assert memory_start(z, 1e-3) == 0
    z[-5:] += [0.06, 0.0]  # five trials agree: forgotten
    assert memory_start(z, 1e-3) == 35


@pytest.mark.parametrize("seed", range(5))
def test_nothing_is_forgotten_on_stationary_noise(seed):
    z = 0.01 * np.random.default_rng(seed).standard_normal((300, 2))
    assert memory_start(z, 1e-3) == 0


def test_alpha_zero_never_forgets():
    z = np.zeros((20, 2))
    z[10:] = 1.0
    assert memory_start(z, 0.0) == 0


def linear_system(jump_at, noise, seed):
    """f(θ) = A θ + b(t) + noise, b jumping by (0.3, −0.2) at trial ``jump_at``."""
    rng = np.random.default_rng(seed)
    count = [0]

    def f(theta):
        count[0] += 1
        shift = np.array([0.3, -0.2]) if count[0] > jump_at else np.zeros(2)
        return A @ theta + shift + noise * rng.standard_normal(2)

    return f


def misses_after(jump_at, alpha, noise, trials=40):
    options = {} if alpha is None else {"change_alpha": alpha}
    learner = RobustARCHER(np.zeros(3), [0.3, -0.2], seed=0, **options)
    run_session(linear_system(jump_at, noise, 5), learner, trials)
    return learner


def test_robust_archer_recovers_from_a_jump_only_with_its_change_detector():
    """Fails if the detector is removed (or never fires, or is off by default): the old
    offsets keep the aim off. No flag is set: the learner sees the noise, so it can tell a
    change from curvature."""
    with_memory = misses_after(20, None, 0.005)
    without = misses_after(20, 0.0, 0.005)
    truth = A @ np.array(with_memory.history.thetas[-5:]).T + np.array([[0.3], [-0.2]])
    miss_with = np.linalg.norm(truth.T - [0.3, -0.2], axis=1).max()
    truth = A @ np.array(without.history.thetas[-5:]).T + np.array([[0.3], [-0.2]])
    miss_without = np.linalg.norm(truth.T - [0.3, -0.2], axis=1).max()
    assert with_memory.counters.get("changes_detected", 0) >= 1
    assert miss_with < miss_without / 5


def test_on_a_stationary_system_the_detector_changes_nothing():
    with_memory = misses_after(10**6, 1e-3, 0.005)
    without = misses_after(10**6, 0.0, 0.005)
    assert "changes_detected" not in with_memory.counters
    np.testing.assert_array_equal(with_memory.history.thetas, without.history.thetas)


def test_after_a_jump_the_old_map_with_the_new_offset_aims_the_next_trial():
    """A new session from an old one's trials, on a system whose offset has jumped: two trials
    after the one that showed it, the learner is exact, because the old trials' J is kept
    (corrected by the new trials) while too few new trials make a map. Trials from another
    session may come from another system, so the detector runs on them without noise too."""
    f = linear_system(20, 0.0, 5)
    old = RobustARCHER(np.zeros(3), [0.3, -0.2], seed=0)
    run_session(f, old, 20)
    assert "changes_detected" not in old.counters  # noise-free: the detector stays quiet
    history = old.history
    learner = RobustARCHER.from_history(history.thetas, history.feedback, [0.3, -0.2], seed=0)
    run_session(f, learner, 2)  # 2 on the new system
    assert learner.counters.get("changes_detected", 0) == 1
    theta = learner.ask()
    assert np.linalg.norm(A @ theta) < 1e-9  # A θ + shift = target


def test_without_noise_curvature_is_not_taken_for_a_change():
    """Fails if the detector runs without evidence of noise: on a noise-free nonlinear problem
    it takes the curvature of converging trials for a change and forgets trials the fit needs."""
    from archer.tasks.presets import make_task

    task = make_task("mgh_rosenbrock", 0)
    default = RobustARCHER(task.theta0, seed=0)
    never = RobustARCHER(task.theta0, seed=0, change_alpha=0.0)
    run_session(task, default, 60)
    run_session(task, never, 60)
    assert "changes_detected" not in default.counters
    np.testing.assert_array_equal(default.history.thetas, never.history.thetas)


def test_forgetting_on_a_steep_problem_stays_finite_and_quiet():
    """Residuals of 1e150 (the MGH Biggs problem far from its start) with forgetting on: no
    overflow, no warning, nothing non-finite proposed."""
    import warnings

    from archer.tasks.presets import make_task

    task = make_task("mgh_biggs_exp6", 0)
    learner = RobustARCHER(task.theta0, seed=0, change_alpha=1e-3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        result = run_session(task, learner, 120)
    assert np.all(np.isfinite(result.thetas)) and np.all(np.isfinite(learner.radius))


def test_the_rounding_of_a_noise_free_task_is_not_taken_for_noise():
    """Fails if any σ̂² > 0 opens the detector: a converged noise-free archery session's misses
    wobble at the rounding of its arithmetic, which is no evidence of a change."""
    from archer.tasks.archery import ArcheryTask

    for seed in range(12):
        learner = RobustARCHER([4.0, 0.3, 2.2], seed=seed)
        run_session(ArcheryTask(), learner, 60)
        assert "changes_detected" not in learner.counters, seed
