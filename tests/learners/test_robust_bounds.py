"""Robust ARCHER's bounds on θ: every proposal within them, the box-constrained solution found."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import lsq_linear

from archer.learners import RobustARCHER
from archer.learners.options import make_config
from archer.learners.registry import learner_entry
from archer.learners.robust import RobustARCHERConfig, bounded_step, lm_step
from archer.runs.seeds import session_seeds
from archer.runs.session import run_session
from archer.tasks.presets import make_task


def drive(learner, f, trials):
    """ask/tell ``trials`` times; the θ asked, in order."""
    asked = []
    for _ in range(trials):
        theta = learner.ask()
        asked.append(theta)
        learner.tell(theta, f(theta))
    return np.array(asked)


@settings(max_examples=60, deadline=None)
@given(
    st.integers(1, 4),
    st.integers(1, 5),
    st.floats(1e-2, 10.0),
    st.integers(0, 2**31 - 1),
)
def test_a_bounded_step_stays_in_the_box_and_the_region_and_never_predicts_worse(
    m, d, radius, seed
):
    rng = np.random.default_rng(seed)
    jac, residual = rng.standard_normal((m, d)), 3 * rng.standard_normal(m)
    lower, upper = -rng.uniform(0, 1, d), rng.uniform(0, 1, d)
    step = bounded_step(residual, jac, radius, lower, upper)
    assert np.all(step >= lower) and np.all(step <= upper)
    assert np.linalg.norm(step) <= radius * (1 + 1e-9)
    assert np.linalg.norm(residual + jac @ step) <= np.linalg.norm(residual) * (1 + 1e-12)
    free = bounded_step(residual, jac, radius, np.full(d, -np.inf), np.full(d, np.inf))
    assert np.array_equal(free, lm_step(residual, jac, radius)[0])


def test_the_bounded_step_uses_the_free_components_after_one_meets_its_bound():
    # the miss needs +2 in θ₀ and θ₁ alike; θ₀ may move by 0.5 only: θ₁ makes up the rest
    jac, residual = np.array([[1.0, 1.0]]), np.array([-2.0])
    step = bounded_step(residual, jac, 10.0, np.array([-1.0, -5.0]), np.array([0.5, 5.0]))
    assert step == pytest.approx([0.5, 1.5])
    cut = 0.25 * lm_step(residual, jac, 10.0)[0]  # the LM step cut where it meets the box
    assert abs(residual + jac @ step) < abs(residual + jac @ cut)


def test_every_proposal_lies_within_the_bounds_and_the_constrained_solution_is_found():
    a = np.array([[1.0, 0.4, 0.0], [0.2, 1.0, 0.3]])
    goal = a @ np.array([3.0, -2.0, 0.5])  # reachable only outside the box below
    lower, upper = np.array([-1.0, -1.0, -1.0]), np.array([1.0, 1.0, 1.0])
    learner = RobustARCHER(np.zeros(3), goal, seed=3, lower=tuple(lower), upper=tuple(upper))
    asked = drive(learner, lambda th: a @ th, 45)  # (later trials sample at rounding distance)
    assert np.all(asked >= lower) and np.all(asked <= upper)
    best = lsq_linear(a, goal, bounds=(lower, upper)).x
    assert learner.best.theta == pytest.approx(best, abs=1e-6)
    assert learner.stationary  # the projected gradient vanishes on the bound


def test_probes_from_a_start_on_the_bounds_go_the_other_way_and_still_span():
    upper = (1.0, 2.0, 3.0)
    learner = RobustARCHER(list(upper), [0.0, 0.0, 0.0], seed=5, upper=upper)
    asked = drive(learner, lambda th: th - np.array([0.5, 1.0, 2.0]), 4)
    assert np.all(asked <= np.array(upper))
    # each vertex of the simplex around θ₀ reflected through it: the full probe length kept
    lengths = np.linalg.norm((asked - np.array(upper)) / learner.scale, axis=1)
    assert lengths == pytest.approx(np.ones(4))
    assert np.linalg.matrix_rank(asked[1:] - asked[0], tol=1e-6) == 3


def test_a_bound_stops_the_far_start_runaway():
    # session 188 of the benchmark's far_start: the miss falls slowly as the arrow gets faster,
    # every step does as predicted, and unbounded the learner shoots at 54 m/s
    seeds = session_seeds(0, "far_start", 188)
    fastest, hits = [], []
    for options in ({}, {"lower": -30.0, "upper": 30.0}):
        task = make_task("far_start", seeds.task)
        learner = learner_entry("robust_archer").build(task.theta0, seed=seeds.learner, **options)
        result = run_session(task, learner, 60)
        fastest.append(float(np.abs(result.thetas).max()))
        hits.append(result.first_hit(0.05))
    assert fastest[0] > 50 and fastest[1] <= 30.0
    assert hits[1] is not None and hits[1] < hits[0]


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"lower": 1.0, "upper": 1.0}, r"lower\[0\] = 1 is not below upper\[0\] = 1"),
        ({"lower": (0.0, 2.0), "upper": (1.0, 1.0)}, r"lower\[1\] = 2 is not below upper\[1\]"),
        ({"upper": (1.0, -0.5)}, r"theta0\[1\] = 0 lies outside the bounds \[-inf, -0.5\]"),
        ({"lower": (0.0, 0.0, 0.0)}, "lower has 3 components but theta0 has 2"),
        ({"upper": float("nan")}, "upper must not hold NaN"),
        ({"lower": [[0.0]]}, "lower must be a number or a vector"),
    ],
)
def test_bad_bounds_are_named(options, match):
    with pytest.raises(ValueError, match=match):
        RobustARCHER([0.0, 0.0], **options)


def test_bounds_come_as_text_from_the_command_line_and_toml():
    config = make_config(RobustARCHERConfig, {"lower": "-inf,0", "upper": "30"})
    assert config.lower == (-np.inf, 0.0) and config.upper == 30.0
    with pytest.raises(TypeError, match="upper must be a number or a list of numbers, got 'abc'"):
        make_config(RobustARCHERConfig, {"upper": "abc"})
    learner = RobustARCHER([1.0, 1.0], [0.0, 0.0], config=config, seed=0)
    state = learner.state_dict()
    assert RobustARCHER.from_state(state).config == config


def test_no_proposal_rounds_past_a_bound():
    # bounds and scales that are not binary fractions: s ⊙ (bound / s) and a step to a bound
    # land a unit in the last place past the bound unless clipped in θ's own units
    for seed in range(20):
        rng = np.random.default_rng(seed)
        a = rng.standard_normal((2, 3))
        lower, upper = -rng.uniform(0.01, 1, 3) / 7, rng.uniform(0.01, 1, 3) / 3
        learner = RobustARCHER(
            np.zeros(3),
            a @ (3 * upper),
            seed=seed,
            lower=tuple(lower),
            upper=tuple(upper),
            scale=tuple(rng.uniform(0.1, 1, 3) / 3),
        )
        asked = drive(learner, lambda th, a=a: a @ th, 30)
        assert np.all(asked >= lower) and np.all(asked <= upper)
