"""ARCHER's tie-break radius in θ units: ``tie_break_scale`` (hand-vector θ is k times smaller)."""

import numpy as np
import pytest

from archer import ARCHER


def test_the_tie_break_radius_scales_with_tie_break_scale():
    """A repeat is forced by feeding a constant feedback; the jump is c·‖r₁‖·N(0, I)."""
    steps = {}
    for scale in (1.0, 0.05):
        learner = ARCHER([0.0, 0.0, 0.0], seed=3, tie_break_scale=scale, warmup=2, n_best=2)
        for _ in range(2):
            learner.tell(learner.ask(), [0.2, 0.0])  # U = 0: the regression proposes θ₁ again
        before = learner.best.theta
        steps[scale] = learner.ask() - before
        assert learner.counters["tie_breaks"] == 1
    np.testing.assert_allclose(steps[0.05], 0.05 * steps[1.0])


def test_tie_break_scale_must_be_positive():
    with pytest.raises(ValueError, match="tie_break_scale must be a finite positive"):
        ARCHER([0.0], tie_break_scale=0.0)
