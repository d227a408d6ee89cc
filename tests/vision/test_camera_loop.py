"""The closed loop: ARCHER is told only what the detector measured, never the simulator's hit."""

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from archer import ARCHER, ArcheryTask
from archer.learners.base import Learner
from archer.runs.camera import run_camera_session


def test_every_told_feedback_is_a_measurement_not_the_true_hit():
    task = ArcheryTask()
    learner = ARCHER(task.theta0, seed=3)
    result = run_camera_session(task, learner, trials=5, seed=0)
    told = [t for t in result.trials if t.told]
    history = learner.history
    assert len(told) == learner.n_told == history.feedback.shape[0] > 0
    for trial, fb, theta in zip(told, history.feedback, history.thetas, strict=True):
        np.testing.assert_array_equal(fb, trial.detected)
        np.testing.assert_array_equal(theta, trial.theta)
        assert not np.array_equal(fb, trial.true_hit)  # a measurement, with its error
        assert np.linalg.norm(fb - trial.true_hit) < 0.02
    for trial in result.trials:
        if not trial.told:
            assert trial.failure


@dataclass(frozen=True)
class _NoHyperParameters:
    pass


class _Scripted(Learner):
    """A learner that proposes a fixed list of θ, then repeats the last one (as ARCHER would)."""

    Config: ClassVar[type] = _NoHyperParameters
    name: ClassVar[str] = "scripted"
    plan: ClassVar[list] = []

    def _propose(self):
        return np.array(self.plan[min(self.n_told, len(self.plan) - 1)], float)


def test_an_unmeasured_shot_is_told_as_a_failure_and_the_learner_chooses_the_next():
    task = ArcheryTask()
    on_face = [(4.0, 0.05, 2.7), (4.0, -0.05, 2.6), (4.0, 0.0, 2.8)]
    _Scripted.plan = [*on_face, (4.0, 2.0, 2.7)]  # the last: 1.1 m to the side, off the boss
    learner = _Scripted(task.theta0)
    result = run_camera_session(task, learner, trials=5, seed=1)
    assert [t.told for t in result.trials[:3]] == [True, True, True]
    assert not result.trials[3].told and "no arrow tip on the face" in result.trials[3].failure
    assert learner.n_told == 3 and learner.counters["failed_trials"] == 2
    np.testing.assert_array_equal(learner.failures, [(4.0, 2.0, 2.7)] * 2)
    np.testing.assert_array_equal(result.trials[4].theta, (4.0, 2.0, 2.7))  # its own choice


def test_same_seed_same_session():
    task = ArcheryTask()
    a = run_camera_session(task, ARCHER(task.theta0, seed=1), trials=3, seed=2)
    b = run_camera_session(task, ARCHER(task.theta0, seed=1), trials=3, seed=2)
    for x, y in zip(a.trials, b.trials, strict=True):
        np.testing.assert_array_equal(x.theta, y.theta)
        assert (x.detected is None) == (y.detected is None)
        if x.detected is not None:
            np.testing.assert_array_equal(x.detected, y.detected)
