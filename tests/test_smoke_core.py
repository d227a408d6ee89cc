"""Smoke test of the public contract (design.md §2); the detailed tests live beside it."""

import numpy as np

from archer import ARCHER, ArcheryTask, PoWER, run_session


def test_public_contract_runs_a_session_for_each_learner():
    task = ArcheryTask()
    for learner in (ARCHER(task.theta0, seed=0), PoWER(task.theta0, seed=0)):
        result = run_session(task, learner, trials=10)
        assert result.thetas.shape == (10, 3)
        assert result.feedback.shape == (10, 2)
        assert np.all(np.isfinite(result.distances))
        assert learner.best is not None and learner.best.distance == result.distances.min()
