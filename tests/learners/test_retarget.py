"""Learner.retarget and Learner.from_history: validation, what they keep, the state round trip."""

import numpy as np
import pytest

from archer import ARCHER, ArcheryTask, run_session
from archer.learners.power import PoWER
from archer.learners.robust import RobustARCHER


def converged(cls=RobustARCHER, trials=25, seed=0):
    learner = cls(ArcheryTask().theta0, seed=seed)
    run_session(ArcheryTask(), learner, trials)
    return learner


@pytest.mark.parametrize("bad", [[0.1], [0.1, 0.2, 0.3], [np.nan, 0.0], [np.inf, 0.0]])
def test_retarget_refuses_a_bad_target_naming_it_and_changes_nothing(bad):
    learner = converged(trials=6)
    before = learner.state_dict()
    with pytest.raises(ValueError, match="new_target"):
        learner.retarget(bad)
    assert learner.state_dict() == before


def test_retarget_keeps_every_trial_and_recomputes_distances_and_best():
    learner = converged(ARCHER, trials=8)
    history = learner.history
    goal = np.array([0.1, -0.05])
    learner.retarget(goal)
    np.testing.assert_array_equal(learner.history.thetas, history.thetas)
    distances = np.linalg.norm(history.feedback - goal, axis=1)
    assert learner.best is not None
    assert learner.best.distance == distances.min()
    assert learner.best.trial == int(np.argmin(distances)) + 1
    assert learner.counters["retargets"] == 1


def test_a_converged_learner_retargeted_hits_a_new_point_on_the_first_trial():
    learner = converged()
    goal = np.array([0.15, -0.12])
    learner.retarget(goal)
    theta = learner.ask()
    assert np.linalg.norm(ArcheryTask().evaluate(theta).feedback - goal) < 0.05


def test_retarget_opens_the_trust_radius_to_the_step_to_the_new_target():
    learner = converged()
    learner.radius = 0.01  # as a converged session may leave it
    learner.retarget([0.2, 0.0])
    a, jac = learner._fit(learner.centre)
    step = np.linalg.pinv(jac) @ (learner.target - a)
    assert learner.radius >= np.linalg.norm(step)


@pytest.mark.parametrize("cls", [RobustARCHER, ARCHER])
def test_state_round_trips_after_retarget_and_from_history(cls):
    learner = converged(cls, trials=10)
    learner.retarget([0.05, 0.1])
    clone = cls.from_state(learner.state_dict())
    np.testing.assert_array_equal(clone.ask(), learner.ask())
    history = learner.history
    fresh = cls.from_history(history.thetas, history.feedback, [0.0, 0.1], seed=3)
    assert fresh.n_prior == 10
    again = cls.from_state(fresh.state_dict())
    assert again.n_prior == 10
    np.testing.assert_array_equal(again.ask(), fresh.ask())


def test_from_history_marks_the_old_trials_and_starts_at_the_closest():
    history = converged(trials=12).history
    goal = [0.1, 0.1]
    learner = RobustARCHER.from_history(history.thetas, history.feedback, goal, seed=1)
    closest = np.argmin(np.linalg.norm(history.feedback - goal, axis=1))
    np.testing.assert_array_equal(learner.theta0, history.thetas[closest])
    assert learner.n_prior == learner.n_told == 12
    assert learner.centre == closest


def test_from_history_notices_that_the_face_has_moved():
    history = converged(trials=30, seed=3).history
    learner = RobustARCHER.from_history(history.thetas, history.feedback, seed=1, change_alpha=1e-3)
    run_session(ArcheryTask(distance=3.0), learner, 2)
    assert learner.counters["changes_detected"] >= 1
    assert learner.forgotten == 30


@pytest.mark.parametrize(
    ("thetas", "feedback", "target", "match"),
    [
        (np.ones((3, 3)), np.ones((2, 2)), None, "3 rows but feedback has 2"),
        (np.ones((3, 2)), np.ones((3, 2)), None, "2 columns but theta0 has 3"),
        (np.ones(3), np.ones((1, 2)), None, "thetas must be a non-empty 2-D array"),
        (np.ones((2, 3)), [[0.0, np.nan], [0, 0]], None, "feedback contains a non-finite"),
        (np.ones((2, 3)), np.ones((2, 2)), [0.0, 0.0, 0.0], "target must have 2 components"),
    ],
)
def test_from_history_refuses_bad_trials(thetas, feedback, target, match):
    with pytest.raises(ValueError, match=match):
        RobustARCHER.from_history(thetas, feedback, target, theta0=[4.0, 0.3, 2.2])


def test_a_learner_whose_state_depends_on_the_old_target_refuses():
    learner = PoWER([4.0, 0.3, 2.2], seed=0)
    with pytest.raises(TypeError, match="'power' cannot be retargeted"):
        learner.retarget([0.1, 0.0])
    with pytest.raises(TypeError, match="'power' cannot be started from old trials"):
        PoWER.from_history(np.ones((2, 3)), np.ones((2, 2)))


def test_the_first_aim_after_a_retarget_uses_the_secant_of_the_trials():
    """A converged session knows the tangent only at its finest scale; a new point 20 cm away is
    hit at the first trial when the step uses the secant over the session's trials."""
    rng = np.random.default_rng(7)
    hits = 0
    for seed in range(10):
        learner = converged(trials=30, seed=seed)
        goal = rng.uniform(-0.2, 0.2, 2)
        learner.retarget(goal)
        hits += np.linalg.norm(ArcheryTask().evaluate(learner.ask()).feedback - goal) < 0.05
    assert hits >= 9
