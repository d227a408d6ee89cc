"""The schedule runner: retarget or restart at each change, judged on the truth, reproducibly."""

import numpy as np
import pytest

from archer.learners.base import History
from archer.learners.registry import learner_entry
from archer.runs.schedule import ScheduleResult, phase_seed, run_schedule
from archer.tasks.archery import ArcheryTask
from archer.tasks.changing import ChangingArchery
from archer.tasks.presets import make_task

TARGETS = [[0.0, 0.0], [0.15, -0.1]]


def play(policy="memory", learner="robust_archer", seed=4, **options):
    task = ChangingArchery(every=12, targets=TARGETS)
    return run_schedule(task, learner_entry(learner), 20, seed=seed, policy=policy, **options)


def test_the_same_seeds_give_the_same_bits():
    a = make_task("drift", np.random.SeedSequence(1))
    b = make_task("drift", np.random.SeedSequence(1))
    one = run_schedule(a, learner_entry("robust_archer"), 15, seed=2)
    two = run_schedule(b, learner_entry("robust_archer"), 15, seed=2)
    np.testing.assert_array_equal(one.thetas, two.thetas)
    np.testing.assert_array_equal(one.true_distances, two.true_distances)


def test_memory_retargets_the_same_learner_and_hits_at_once():
    result = play()
    assert result.changes == (0, 12)
    np.testing.assert_array_equal(result.targets[12], TARGETS[1])
    assert result.first_hits()[1] == 1


def test_restart_begins_a_new_learner_at_the_old_best():
    result = play("restart", learner="archer")
    # the published ARCHER's warm-up: three noisy trials around the old best before a regression
    assert result.first_hits()[1] >= 3
    old_best = result.thetas[np.argmin(result.true_distances[:12])]
    assert np.linalg.norm(result.thetas[12] - old_best) < 3.0


def test_truth_is_judged_without_noise_against_each_trials_target():
    task = make_task("moving_target", np.random.SeedSequence(0), every=5, observation_std=0.05)
    result = run_schedule(task, learner_entry("robust_archer"), 8, seed=1)
    core = task.task
    truth = [
        np.linalg.norm(core.outcome_at(t, theta).feedback - core.target_at(t))
        for t, theta in enumerate(result.thetas)
    ]
    np.testing.assert_allclose(result.true_distances, truth)
    assert not np.allclose(
        result.feedback, [core.outcome_at(t, th).feedback for t, th in enumerate(result.thetas)]
    )


def test_from_old_trials_and_stop_at_the_first_hit():
    old = run_schedule(ChangingArchery(), learner_entry("robust_archer"), 20, seed=0)
    prior = History(old.thetas, old.feedback)
    task = ChangingArchery(targets=[[0.1, 0.1]])
    result = run_schedule(
        task, learner_entry("robust_archer"), 10, seed=1, prior=prior, stop_within=0.05
    )
    assert result.true_distances.size == result.first_hits()[0] <= 10


def test_first_hits_and_share_within():
    result = ScheduleResult(
        "memory",
        np.zeros((6, 3)),
        np.zeros((6, 2)),
        np.zeros((6, 2)),
        np.array([0.3, 0.01, 0.2, 0.2, 0.2, 0.04]),
        (0, 3),
    )
    assert result.first_hits(0.05) == [2, 3]
    assert result.share_within(0.05, 2, 6) == pytest.approx(0.4)


def test_phase_seeds_are_children_and_phase_zero_is_the_seed():
    assert phase_seed(5, 0).entropy == 5 and phase_seed(5, 0).spawn_key == ()
    assert phase_seed(5, 12).spawn_key == (12,)


def test_bad_calls_are_refused():
    entry = learner_entry("robust_archer")
    with pytest.raises(TypeError, match="needs a ChangingArchery"):
        run_schedule(ArcheryTask(), entry, 5, seed=0)
    with pytest.raises(ValueError, match="policy must be one of"):
        run_schedule(ChangingArchery(), entry, 5, seed=0, policy="forget")
    task = ChangingArchery()
    task.evaluate([4.0, 0.3, 2.2])
    with pytest.raises(ValueError, match="already shot 1 trials"):
        run_schedule(task, entry, 5, seed=0)
    with pytest.raises(TypeError, match="'power' cannot be retargeted"):
        play(learner="power")
