"""Robust ARCHER: its pure pieces, its safeguards, and that it solves the paper's task."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from archer import ARCHER, ArcheryTask, run_session
from archer.learners.robust import (
    RobustARCHER,
    error_model_weights,
    fit_affine,
    random_frame,
    simplex_probes,
    trust_region_step,
)
from archer.tasks import ObservationNoise

floats = st.floats(-3, 3, allow_nan=False)


@given(count=st.integers(2, 4), scale=st.floats(0.01, 10), seed=st.integers(0, 2**32 - 1))
@settings(max_examples=50, deadline=None)
def test_simplex_is_regular_centred_and_of_the_given_radius(count, scale, seed):
    probes = simplex_probes(3, count, scale, np.random.default_rng(seed))
    assert probes.shape == (count, 3)
    np.testing.assert_allclose(probes.sum(axis=0), 0, atol=1e-9 * scale)
    np.testing.assert_allclose(np.linalg.norm(probes, axis=1), scale, rtol=1e-9)
    gaps = [np.linalg.norm(probes[i] - probes[j]) for i in range(count) for j in range(i)]
    np.testing.assert_allclose(gaps, gaps[0], rtol=1e-9)


def test_simplex_rejects_too_many_vertices():
    with pytest.raises(ValueError, match="2 to 4 vertices, not 5"):
        simplex_probes(3, 5, 1.0, np.random.default_rng(0))


def test_random_frame_is_orthogonal_and_seeded():
    frame = random_frame(3, np.random.default_rng(4))
    np.testing.assert_allclose(frame.T @ frame, np.eye(3), atol=1e-12)
    np.testing.assert_array_equal(frame, random_frame(3, np.random.default_rng(4)))


@given(
    a=arrays(np.float64, (2, 3), elements=floats),
    b=arrays(np.float64, 2, elements=floats),
    seed=st.integers(0, 2**32 - 1),
)
@settings(max_examples=50, deadline=None)
def test_fit_recovers_an_affine_map_exactly(a, b, seed):
    rng = np.random.default_rng(seed)
    thetas = rng.normal(size=(8, 3))
    feedback = thetas @ a.T + b
    centre = thetas[2]
    intercept, jac = fit_affine(thetas, feedback, centre, rng.uniform(0.5, 2, 8), ridge=0.0)
    np.testing.assert_allclose(jac, a, atol=1e-8)
    np.testing.assert_allclose(intercept, a @ centre + b, atol=1e-8)


def test_ridge_pulls_the_map_towards_the_prior():
    thetas = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])  # z never explored
    feedback = thetas[:, :2] * 2.0
    prior = np.array([[0.0, 0, 5.0], [0, 0, -5.0]])
    _, jac = fit_affine(thetas, feedback, thetas[0], np.ones(3), ridge=1e-6, prior=prior)
    np.testing.assert_allclose(jac[:, 2], [5.0, -5.0], rtol=1e-6)  # unexplored: the prior
    np.testing.assert_allclose(jac[:, :2], 2 * np.eye(2), atol=1e-4)  # explored: the data


def test_error_model_weights_trust_near_trials_without_noise_and_flatten_with_it():
    rng = np.random.default_rng(0)
    gaps = np.linspace(0.0, 1.0, 12)
    support = np.ones(12, dtype=bool)
    curved = np.column_stack([gaps**2, np.zeros(12)])  # pure curvature residuals
    noisy = 0.05 * rng.normal(size=(12, 2))
    w_curved, _ = (error_model_weights(gaps, curved, support, 7), None)
    w_noisy = error_model_weights(gaps, noisy, support, 7)
    for w in (w_curved, w_noisy):
        assert np.all(w > 0) and np.isclose(w.mean(), 1.0)
    assert w_curved[1] / w_curved[-1] > 1e3  # the nearest decide
    assert w_noisy[1] / w_noisy[-1] < 10  # averaged


@given(
    jac=arrays(np.float64, (2, 3), elements=floats),
    a=arrays(np.float64, 2, elements=floats),
    radius=st.floats(1e-3, 10),
)
@settings(max_examples=100, deadline=None)
def test_trust_region_step_never_leaves_the_region(jac, a, radius):
    step = trust_region_step(a, jac, np.zeros(2), radius)
    assert np.all(np.isfinite(step))
    assert np.linalg.norm(step) <= radius * (1 + 1e-12)


def test_a_vanishing_map_still_gives_a_finite_step_of_the_trust_radius():
    """Found by hypothesis: a subnormal J made J⁺ overflow and the step NaN."""
    jac = np.full((2, 3), 2.2250738585e-313)
    step = trust_region_step(np.array([0.1, 0.0]), jac, np.zeros(2), 1.0)
    assert np.all(np.isfinite(step)) and np.linalg.norm(step) == pytest.approx(1.0)
    zero = trust_region_step(np.ones(2), np.zeros((2, 3)), np.zeros(2), 1.0)
    assert np.array_equal(zero, [0.0, 0.0, 0.0])


def test_first_model_step_hits_a_linear_maps_target_exactly():
    """On f(θ) = Aθ + b the simplex model is exact: trial 4 hits, unless the random plane is
    ill-conditioned and a geometry probe comes first (counted)."""
    a = np.array([[0.1, 0.5, 0.0], [0.4, 0.0, 0.5]])
    b = np.array([0.3, -0.2])
    exact = 0
    for seed in range(10):
        learner = RobustARCHER(np.zeros(3), seed=seed)
        result = run_session(lambda theta: a @ theta + b, learner, trials=4)
        if "geometry_probes" not in learner.counters:
            assert result.distances[3] < 1e-9
            exact += 1
    assert exact >= 5


def test_solves_the_paper_task_in_a_small_seeded_batch():
    task = ArcheryTask()
    firsts = []
    for seed in range(40):
        result = run_session(task, RobustARCHER(task.theta0, seed=seed), trials=20)
        firsts.append(result.first_hit(0.05))
    assert all(f is not None and f <= 10 for f in firsts)
    assert np.median(firsts) <= 5  # the published rule: 5 (paper-spec §6)
    assert np.quantile(firsts, 0.9, method="inverted_cdf") <= 6  # the published rule: 9–10


def test_beats_the_published_rule_where_it_stalls_or_flies_off():
    """The published rule's failure modes (paper-spec §3.2) on the same seeds."""
    task = ArcheryTask()
    robust, published = [], []
    for seed in range(40):
        for learner, speeds in ((RobustARCHER, robust), (ARCHER, published)):
            result = run_session(task, learner(task.theta0, seed=seed), trials=30)
            speeds.append(float(np.linalg.norm(result.thetas, axis=1).max()))
    assert max(robust) < 10.0 < max(published)


def test_noisy_session_counts_its_safeguards_and_stays_bounded():
    task = ObservationNoise(ArcheryTask(), 0.03, seed=5)
    learner = RobustARCHER(task.theta0, seed=5)
    result = run_session(task, learner, trials=40)
    assert result.counters == learner.counters
    assert sum(result.counters.values()) > 0
    steps = np.linalg.norm(np.diff(result.thetas, axis=0), axis=1)
    assert np.all(np.isfinite(result.thetas))
    assert steps.max() <= 2 * (learner.config.trust_bounds[1] + learner.config.probe_scale)
    assert result.first_hit(0.1) is not None


def test_recommendation_is_a_told_trial_and_theta0_before():
    learner = RobustARCHER([4.0, 0.3, 2.2], seed=0)
    np.testing.assert_array_equal(learner.recommendation, [4.0, 0.3, 2.2])
    run_session(ArcheryTask(), learner, trials=8)
    assert any(np.array_equal(learner.recommendation, t) for t in learner.history.thetas)


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"probe_scale": 0.0}, "probe_scale"),
        ({"trust_radius": 10.0}, "trust_bounds"),
        ({"shrink_below": 0.9}, "shrink_below"),
        ({"support": 1}, "support"),
        ({"ridge": -1.0}, "ridge"),
        ({"min_conditioning": float("nan")}, "min_conditioning"),
    ],
)
def test_bad_hyper_parameters_are_named(options, match):
    with pytest.raises(ValueError, match=match):
        RobustARCHER([4.0, 0.3, 2.2], **options)


def test_published_archer_is_still_the_default_rule():
    """Robust ARCHER is a separate learner: ARCHER's own defaults and numbers are untouched."""
    learner = ARCHER([4.0, 0.3, 2.2], seed=0)
    assert learner.config.n_best == 3 and learner.config.ridge == 0.0
    assert learner.name == "archer" and RobustARCHER.name == "robust_archer"
