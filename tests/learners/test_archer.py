"""ARCHER: the regression step, the plane confinement, the tie-break, the contract."""

import pickle

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from archer import ARCHER, ArcheryTask, run_session
from archer.learners import archer_step

floats = st.floats(-3, 3, allow_nan=False)


@given(
    a=arrays(np.float64, (2, 3), elements=floats),
    b=arrays(np.float64, 2, elements=floats),
    target=arrays(np.float64, 2, elements=floats),
    seed=st.integers(0, 2**32 - 1),
)
@settings(max_examples=100, deadline=None)
def test_first_regression_step_hits_a_linear_maps_target_exactly(a, b, target, seed):
    """paper-spec §3.2: on f(θ) = Aθ + b, trial 4 lands exactly on r_T (N = 3)."""
    assume(np.linalg.svd(a, compute_uv=False)[-1] > 0.2)  # A has full rank 2

    def f(theta):
        return a @ theta + b

    learner = ARCHER(np.zeros(3), target, seed=seed)
    for _ in range(3):
        theta = learner.ask()
        learner.tell(theta, f(theta))
    r = learner.history.feedback
    assume(abs(np.linalg.det(np.stack([r[1] - r[0], r[2] - r[0]]))) > 1e-3)  # affinely independent
    theta4 = learner.ask()
    np.testing.assert_allclose(f(theta4), target, atol=1e-6 * (1 + np.abs(target).max()))


def test_step_reproduces_equations_5_and_6_by_hand():
    thetas = np.array([[1.0, 0, 0], [2.0, 1, 0], [1.0, 0, 3]])
    feedback = np.array([[0.5, 0.5], [1.5, 0.5], [0.5, 2.5]])
    # r_{1,T} = (−0.5, −0.5) = w1 (1, 0) + w2 (0, 2)  ->  w = (−0.5, −0.25)
    expected = thetas[0] - 0.5 * (thetas[1] - thetas[0]) - 0.25 * (thetas[2] - thetas[0])
    np.testing.assert_allclose(archer_step(thetas, feedback, np.zeros(2)), expected)


def test_step_is_batched_over_leading_axes():
    rng = np.random.default_rng(1)
    thetas, feedback = rng.normal(size=(5, 3, 3)), rng.normal(size=(5, 3, 2))
    batched = archer_step(thetas, feedback, np.zeros(2))
    for i in range(5):
        np.testing.assert_allclose(batched[i], archer_step(thetas[i], feedback[i], np.zeros(2)))


def test_ridge_zero_limit_matches_pinv_and_ridge_shrinks_the_step():
    rng = np.random.default_rng(2)
    thetas, feedback = rng.normal(size=(3, 3)), rng.normal(size=(3, 2))
    plain = archer_step(thetas, feedback, np.zeros(2))
    np.testing.assert_allclose(
        archer_step(thetas, feedback, np.zeros(2), ridge=1e-12), plain, atol=1e-6
    )
    big = archer_step(thetas, feedback, np.zeros(2), ridge=1e6)
    np.testing.assert_allclose(big, thetas[0], atol=1e-4)


def test_with_n3_every_later_trial_lies_in_the_plane_of_the_warmup():
    task = ArcheryTask()
    learner = ARCHER(task.theta0, seed=3, tie_break=False)
    result = run_session(task, learner, trials=25)
    base = result.thetas[:3]
    normal = np.cross(base[1] - base[0], base[2] - base[0])
    normal /= np.linalg.norm(normal)
    offsets = (result.thetas[3:] - base[0]) @ normal
    np.testing.assert_allclose(offsets, 0.0, atol=1e-9 * np.abs(result.thetas).max())


def _stalling_seed():
    task = ArcheryTask()
    for seed in range(100):
        plain = run_session(task, ARCHER(task.theta0, seed=seed, tie_break=False), trials=30)
        if plain.first_hit() is None:
            return seed
    raise AssertionError("no stalling session among 100 seeds")


def test_tie_break_rescues_a_session_the_published_rule_stalls_in():
    task = ArcheryTask()
    seed = _stalling_seed()
    plain = run_session(task, ARCHER(task.theta0, seed=seed, tie_break=False), trials=30)
    assert np.ptp(plain.thetas[-5:], axis=0).max() == 0.0  # the same θ forever
    rescued = run_session(task, ARCHER(task.theta0, seed=seed), trials=30)
    assert rescued.first_hit() is not None
    assert rescued.counters["tie_breaks"] >= 1
    assert rescued.fired_before_first_hit("tie_breaks")


def test_warmup_is_noisy_and_clean_first_trial_is_theta0():
    theta0 = np.array([4.0, 0.3, 2.2])
    noisy = ARCHER(theta0, seed=0).ask(3)
    assert noisy.shape == (3, 3) and not np.any(np.all(noisy == theta0, axis=1))
    clean = ARCHER(theta0, seed=0, clean_first_trial=True)
    np.testing.assert_array_equal(clean.ask(), theta0)


def test_batch_ask_past_the_warmup_is_refused():
    learner = ARCHER(np.zeros(3), seed=0)
    with pytest.raises(ValueError, match="one trial at a time"):
        learner.ask(4)


@pytest.mark.parametrize(
    ("option", "value"),
    [("n_best", 1), ("warmup_std", 0.0), ("warmup_std", -1.0), ("ridge", -1e-3), ("warmup", 1)],
)
def test_invalid_hyper_parameters_name_the_field(option, value):
    with pytest.raises(ValueError, match=option):
        ARCHER(np.zeros(3), **{option: value})


def test_unknown_option_is_a_type_error():
    with pytest.raises(TypeError, match="n_bset"):
        ARCHER(np.zeros(3), n_bset=3)


@pytest.mark.parametrize(
    ("theta", "feedback", "message"),
    [
        ([0.0, 0, 0], [np.nan, 0.0], "feedback contains a non-finite"),
        ([0.0, 0, 0], [0.0, 0.0, 1.0], "3 components but the target has 2"),
        ([0.0, np.inf, 0], [0.0, 0.0], "theta contains a non-finite"),
        ([0.0, 0.0], [0.0, 0.0], "theta must have 3 components"),
    ],
)
def test_bad_tell_is_rejected_and_nothing_is_recorded(theta, feedback, message):
    learner = ARCHER(np.zeros(3), target=[0.0, 0.0], seed=0)
    with pytest.raises(ValueError, match=message):
        learner.tell(theta, feedback)
    assert learner.n_told == 0


def test_state_round_trip_continues_bit_identically():
    task = ArcheryTask()
    learner = ARCHER(task.theta0, seed=11)
    run_session(task, learner, trials=8)
    clone = ARCHER.from_state(learner.state_dict())
    unpickled = pickle.loads(pickle.dumps(learner))
    for other in (clone, unpickled):
        a, b = run_session(task, learner_copy(learner), 10), run_session(task, other, 10)
        np.testing.assert_array_equal(a.thetas, b.thetas)


def learner_copy(learner):
    return pickle.loads(pickle.dumps(learner))


def test_best_is_the_closest_told_trial():
    learner = ARCHER(np.zeros(3), seed=0)
    assert learner.best is None
    for fb in ([0.3, 0.0], [0.1, 0.1], [0.0, 0.5]):
        learner.tell(learner.ask(), fb)
    assert learner.best.trial == 2
    assert learner.best.distance == pytest.approx(np.hypot(0.1, 0.1))


def test_a_proposal_that_repeats_a_failed_trial_takes_the_tie_break():
    learner = ARCHER([0.0, 0.0], target=[0.0, 0.0], seed=0, warmup=2, n_best=2)
    f = lambda th: np.array([th[0] + 0.3, th[1] - 0.2])  # noqa: E731 - a linear map
    for _ in range(2):
        theta = learner.ask()
        learner.tell(theta, f(theta))
    planned = learner.ask()  # the regression step, with no tie-break yet
    assert learner.counters.get("tie_breaks", 0) == 0
    again = ARCHER.from_state(learner.state_dict())
    again.tell_failure(planned)  # the system gave nothing for it
    moved = again.ask()
    assert again.counters["tie_breaks"] == 1 and again.counters["failed_trials"] == 1
    assert not np.allclose(moved, planned)
    np.testing.assert_array_equal(again.failures, [planned])


def test_a_failed_trial_survives_the_state_round_trip():
    learner = ARCHER([4.0, 0.3, 2.2], seed=2)
    learner.tell_failure(learner.ask())
    restored = ARCHER.from_state(learner.state_dict())
    np.testing.assert_array_equal(restored.failures, learner.failures)
    np.testing.assert_array_equal(restored.ask(), learner.ask())


def test_none_feedback_points_to_tell_failure():
    learner = ARCHER([4.0, 0.3, 2.2], seed=2)
    with pytest.raises(TypeError, match="tell_failure"):
        learner.tell(learner.ask(), None)
    assert learner.n_told == 0
