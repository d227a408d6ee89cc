"""Robust ARCHER: each rule of the learner pinned by a test that fails without it."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from archer.learners import ARCHER, RobustARCHER
from archer.learners.registry import learner_entry
from archer.learners.robust import (
    default_scale,
    default_scales,
    fit_affine,
    fit_weights,
    least_explored,
    lm_step,
    noise_level,
    noise_radius,
    random_frame,
    simplex_probes,
    step_scaling,
    update_radius,
)
from archer.runs.schedule import run_schedule
from archer.runs.seeds import session_seeds
from archer.runs.session import run_session
from archer.tasks.archery import ArcheryTask
from archer.tasks.changing import ChangingArchery
from archer.tasks.general.maps import smooth_map
from archer.tasks.general.mgh import mgh
from archer.tasks.noise import core_task
from archer.tasks.presets import make_task


def rosenbrock(x):
    return np.array([10 * (x[1] - x[0] ** 2), 1 - x[0]])


def beale(x):
    return np.array(
        [1.5 - x[0] * (1 - x[1]), 2.25 - x[0] * (1 - x[1] ** 2), 2.625 - x[0] * (1 - x[1] ** 3)]
    )


def drive(learner, f, trials):
    """ask/tell ``trials`` times; the radius after each trial."""
    radii = []
    for _ in range(trials):
        theta = learner.ask()
        learner.tell(theta, f(theta))
        radii.append(learner.radius)
    return np.array(radii)


# ---------------------------------------------------------------- the pure functions
def test_simplex_is_regular_centred_and_starts_on_the_frame():
    frame = random_frame(4, np.random.default_rng(0))
    for count in (2, 3, 5):
        v = simplex_probes(frame, count)
        gaps = np.linalg.norm(v[:, None] - v[None], axis=-1)[np.triu_indices(count, 1)]
        assert np.allclose(v.sum(axis=0), 0) and np.allclose(np.linalg.norm(v, axis=1), 1)
        assert np.allclose(gaps, gaps[0]) and np.allclose(v[0], frame[:, 0])
    with pytest.raises(ValueError, match="2 to 5 vertices"):
        simplex_probes(frame, 6)


def test_fit_interpolates_an_infinite_weight_and_is_exact_on_affine_data():
    rng = np.random.default_rng(1)
    x = rng.standard_normal((6, 3))
    jac_true = rng.standard_normal((2, 3))
    feedback = np.array([0.5, -1.0]) + x @ jac_true.T
    noisy = feedback + 0.1 * rng.standard_normal(feedback.shape)
    weights = fit_weights(np.linalg.norm(x, axis=1), 0.0, 1.0)
    a, jac = fit_affine(x, feedback, weights)
    assert np.allclose(a, [0.5, -1.0]) and np.allclose(jac, jac_true)
    x[0] = 0.0  # the centre; without noise its weight is infinite and the fit passes through it
    a, _ = fit_affine(x, noisy, fit_weights(np.linalg.norm(x, axis=1), 0.0, 1.0))
    assert np.array_equal(a, noisy[0])


def test_noise_level_reads_the_noise_and_not_the_curvature():
    rng = np.random.default_rng(2)
    steps = np.geomspace(1e-4, 1.0, 30)
    curvature = 0.3 * steps**4 + 0.1 * steps**2  # misses that shrink with the step
    assert noise_level(curvature, steps) == 0.0
    noise = 0.05**2 * rng.chisquare(2, 30) / 2
    sigma2 = noise_level(curvature + noise, steps)
    assert 0.3 * 0.05**2 < sigma2 < 3 * 0.05**2
    assert noise_level(noise[:5], steps[:5]) == 0.0  # too few steps to tell
    assert noise_level(noise, np.linspace(1.0, 2.0, 30)) == 0.0  # steps of one length: no test
    # a plateau at the long steps is not the noise: the short steps' level is
    assert noise_level(np.where(steps > 0.1, 1.0, 1e-12), steps) <= 1e-12


def test_the_first_steps_show_noise_only_over_a_decade_or_in_flat_misses():
    # misses that fall more slowly than the steps (e^2 ~ g^0.8) over a span of about 5 in 9
    # steps: the pattern of a noise-free session whose short steps came on better maps
    short_span = np.geomspace(0.5, 4.0, 9)
    g_s, g_l = np.median(short_span[:3]), np.median(short_span[-3:])
    assert 4 <= g_l / g_s < 10
    assert noise_level(0.2 * short_span**0.8, short_span) == 0.0
    # the same slope over a decade is noise, and so are flat misses over the short span
    long_span = np.geomspace(0.05, 4.0, 9)
    assert noise_level(0.2 * long_span**0.8, long_span) > 0.0
    assert noise_level(np.full(9, 0.01), short_span) == pytest.approx(0.01)
    rising = 0.01 * (4.0 / short_span) ** 0.1  # short steps that miss a little more: noise
    assert noise_level(rising, short_span) > 0.0
    assert noise_level(0.01 * (short_span / 4.0) ** 0.3, short_span) == 0.0  # falls a little
    # after 12 steps the slope test holds over the short span too
    many = np.geomspace(0.5, 4.0, 12)
    assert noise_level(0.2 * many**0.8, many) > 0.0


@settings(max_examples=30, deadline=None)
@given(
    st.integers(1, 4),
    st.integers(1, 4),
    st.floats(1e-3, 10.0),
    st.integers(0, 2**31 - 1),
)
def test_lm_step_stays_in_the_region_and_is_gauss_newton_inside(m, d, radius, seed):
    rng = np.random.default_rng(seed)
    jac, residual = rng.standard_normal((m, d)), rng.standard_normal(m)
    step, clipped = lm_step(residual, jac, radius)
    gauss_newton = -np.linalg.pinv(jac) @ residual
    assert np.linalg.norm(step) <= radius * (1 + 1e-9)
    if np.linalg.norm(gauss_newton) <= radius:
        assert not clipped and np.allclose(step, gauss_newton)
    else:
        assert clipped and np.linalg.norm(step) == pytest.approx(radius, rel=1e-8)
        # no shorter vector of that length does better: compare with the scaled GN direction
        scaled = gauss_newton * radius / np.linalg.norm(gauss_newton)
        assert (
            np.linalg.norm(residual + jac @ step) <= np.linalg.norm(residual + jac @ scaled) + 1e-12
        )


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 6), st.integers(1, 4), st.integers(0, 2**31 - 1))
def test_fit_affine_interpolates_every_trial_of_infinite_weight(d, m, seed):
    """The centre and a second exact trial (the newest, without noise) are both interpolated,
    J holds the secant between them; the other trials fit the remaining directions."""
    rng = np.random.default_rng(seed)
    n = d + 4
    x = rng.standard_normal((n, d))
    x[0] = 0.0  # the centre
    feedback = rng.standard_normal((n, m)) + np.sin(x @ rng.standard_normal((d, m)))
    weights = rng.uniform(0.1, 2.0, n)
    exact = int(rng.integers(1, n))
    weights[[0, exact]] = np.inf
    a, jac = fit_affine(x, feedback, weights)
    np.testing.assert_allclose(a, feedback[0], atol=1e-9)
    np.testing.assert_allclose(a + jac @ x[exact], feedback[exact], atol=1e-9)
    # with the second weight finite the fit misses that trial (a test that can fail)
    weights[exact] = 1.0
    a1, jac1 = fit_affine(x, feedback, weights)
    assert n > d + 1 and not np.allclose(a1 + jac1 @ x[exact], feedback[exact], atol=1e-9)


def test_radius_update_follows_the_step_as_dfols_does():
    assert update_radius(1.0, -3.0, 0.2) == 0.2  # a failed short step: Δ falls to the step
    assert update_radius(1.0, 0.09, 1.0) == 0.5  # a failed long one: Δ halves
    assert update_radius(1.0, 0.5, 0.3) == 0.5  # middling: max(Δ/2, ‖δ‖)
    assert update_radius(1.0, 0.5, 0.8) == 0.8
    assert update_radius(1.0, 0.9, 0.8) == 3.2  # good on the boundary: 4‖δ‖
    assert update_radius(1.0, 0.9, 0.1) == 2.0  # good and short: 2Δ


def test_noise_radius_is_the_step_that_moves_the_feedback_by_the_noise():
    jac = np.array([[2.0, 0.0], [0.0, 0.5]])
    assert noise_radius(0.04, jac) == pytest.approx(0.1)  # σ̂ = 0.2, ‖J‖ = 2
    assert noise_radius(0.0, jac) == 0.0  # no noise, no floor
    assert noise_radius(0.04, np.zeros((2, 2))) == 0.0


def test_least_explored_finds_the_missing_direction():
    x = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    direction = least_explored(x, 1.0)
    assert direction is not None and abs(direction[2]) == pytest.approx(1.0)
    assert least_explored(np.vstack([x, [0.0, 0.0, 1.0]]), 1.0) is None
    assert least_explored(np.vstack([x, [0.0, 0.0, 9.0]]), 1.0) is not None  # too far to count


# ---------------------------------------------------------------- the rules, in a session
@settings(max_examples=8, deadline=None)
@given(
    st.lists(st.floats(-3.0, 3.0), min_size=2, max_size=2),
    st.floats(-2.0, 2.0),
    st.integers(0, 1000),
)
def test_rescaling_theta_or_the_feedback_gives_the_same_trials(log_d, log_c, seed):
    """θ → D θ (and the scale with it), feedback → c·feedback: the same trials up to rounding."""
    d, c = 10.0 ** np.array(log_d), 10.0**log_c
    theta0 = np.array([-1.2, 1.0])
    plain = RobustARCHER(theta0, seed=seed, scale=[0.1, 0.1])
    scaled = RobustARCHER(theta0 * d, seed=seed, scale=list(0.1 * d))
    for _ in range(12):
        a, b = plain.ask(), scaled.ask()
        np.testing.assert_allclose(b / d, a, rtol=1e-9, atol=1e-9)
        plain.tell(a, rosenbrock(a))
        scaled.tell(b, c * rosenbrock(b / d))


@pytest.mark.parametrize(("f", "theta0"), [(rosenbrock, [-1.2, 1.0]), (beale, [1.0, 1.0])])
def test_noise_free_feedback_converges_to_rounding(f, theta0):
    learner = RobustARCHER(theta0, seed=0)
    radii = drive(learner, f, 80)
    start = np.linalg.norm(f(np.array(theta0)))
    assert learner.best.distance <= 1e-8 * start
    assert np.all(np.isfinite(radii))


def test_a_failed_step_shrinks_the_radius_to_the_step_but_not_below_the_resolution():
    a = np.array([[1.0, 0.3], [0.2, 1.0]])
    learner = RobustARCHER([0.0, 0.0], [0.3, -0.2], seed=0)
    first = learner.radius  # Δ₀
    drive(learner, lambda th: a @ th, 3)  # the simplex: three trials span the plane
    theta = learner.ask()
    step = learner._pending["step"]
    learner.tell(theta, [30.0, -20.0])  # much worse than predicted
    expected = max(min(0.5 * first, step), learner.rho)
    assert learner.radius == pytest.approx(expected if expected > 1.5 * learner.rho else 1.0)
    assert learner.counters["trust_shrink"] == 1


def test_the_resolution_falls_by_ten_only_when_steps_of_it_are_done():
    learner = RobustARCHER([-1.2, 1.0], seed=0)
    rhos = []
    for _ in range(60):
        theta = learner.ask()
        learner.tell(theta, rosenbrock(theta))
        rhos.append(learner.rho)
    rhos = np.array(rhos)
    falls = rhos[1:] / rhos[:-1]
    cuts = falls[falls < 1.0]
    tens = np.log10(cuts[:-1])  # by powers of ten (one or more cuts a trial), until a floor
    assert cuts.size >= 3 and np.allclose(tens, np.round(tens)) and np.all(tens <= -1 + 1e-9)
    assert np.all(falls <= 1.0)  # never raised without noise
    assert learner.counters["resolution_cuts"] >= cuts.size
    assert np.all(np.array(drive(learner, rosenbrock, 5)) >= learner.rho)  # Δ ≥ ρ


def test_the_first_step_may_go_eight_scale_lengths():
    """Δ₀ = 8 scales: on a linear map whose target lies 100 lengths away, the first step after
    the warm-up goes exactly 8 lengths towards it (a map good at the warm-up's radius is
    trusted that far), and doing as predicted it quadruples the region."""
    a = np.array([[1.0, 0.3], [0.2, 1.0]])
    target = a @ np.array([60.0, -80.0])  # θ* 100 away from θ₀ = 0, scale 1
    learner = RobustARCHER([0.0, 0.0], target, seed=0, scale=1.0)
    drive(learner, lambda th: a @ th, 3)
    theta = learner.ask()
    centre = learner.history.thetas[learner.centre]
    assert np.linalg.norm(theta - centre) == pytest.approx(8.0)
    learner.tell(theta, a @ theta)
    assert learner.radius == pytest.approx(32.0)


def test_radius_grows_after_a_step_that_did_what_was_predicted():
    a = np.array([[1.0, 0.3], [0.2, 1.0]])
    learner = RobustARCHER([0.0, 0.0], [300.0, -200.0], seed=0)  # a far target: clipped steps
    first = learner.radius  # Δ₀
    radii = drive(learner, lambda th: a @ th, 8)
    assert radii[-1] > first and learner.counters["trust_grow"] >= 1


def test_geometry_step_after_a_failed_step_explores_the_direction_the_warmup_left_out():
    """d = 3, m = 2: three probes span a plane; after a failed step the next trial leaves it."""
    a = np.array([[1.0, 0.4, 0.0], [0.0, 0.8, -0.5]])
    learner = RobustARCHER(np.zeros(3), [3.0, -2.0], seed=0)
    drive(learner, lambda th: a @ th, 3)
    plane = learner.history.thetas - learner.recommendation
    theta = learner.ask()
    assert learner.counters.get("geometry_steps", 0) == 0  # a well-conditioned plane: a step
    learner.tell(theta, learner.history.feedback[learner.centre])  # the step failed: no closer
    theta = learner.ask()
    normal = np.linalg.svd(plane)[2][-1]
    out_of_plane = abs((theta - learner.recommendation) @ normal)
    assert learner.counters["geometry_steps"] == 1
    assert out_of_plane == pytest.approx(learner.rho * learner.scale[0])  # ρ > g_far / 10 here
    assert learner.rho < learner.radius  # not as far as Δ: the step at Δ has just failed


def test_geometry_step_after_a_region_grew_goes_a_tenth_of_the_farthest_fitted_trial():
    """Good steps grow Δ far beyond the trials near the centre; after a failure the probe goes
    max(min(g_far / 10, Δ), ρ) (DFO-LS's geometry step), not Δ."""
    a = np.array([[1.0, 0.4, 0.0], [0.0, 0.8, -0.5]])
    learner = RobustARCHER(np.zeros(3), [3e3, -2e3], seed=0)
    drive(learner, lambda th: a @ th, 6)  # three probes, three steps that grow Δ
    plane = learner.history.thetas - learner.recommendation
    theta = learner.ask()
    learner.tell(theta, [3e6, -2e6])  # the step failed
    theta = learner.ask()
    x = learner.history.thetas / learner.scale
    far = np.max(np.linalg.norm(x - learner.recommendation / learner.scale, axis=1))
    length = max(min(0.1 * far, learner.radius), learner.rho)
    normal = np.linalg.svd(plane)[2][-1]
    out_of_plane = abs((theta - learner.recommendation) @ normal) / learner.scale[0]
    assert learner.counters["geometry_steps"] == 1
    assert learner.rho < length < learner.radius  # the rule's middle case
    assert out_of_plane == pytest.approx(length)


def test_whether_a_failed_step_calls_for_a_probe_is_judged_in_the_stretched_metric():
    """A weak second column stretches the region (D₂ ≈ 0.01): the failed step far along θ₂
    lies within the region's reach in its metric (Δ's), so the trials explore θ₂ and the next
    trial is a step; judged round, that trial lies beyond the reach, the warm-up's radius-1
    simplex spans too little, and a probe comes first."""
    a = np.array([[1.0, 1e-4], [0.5, -2e-4], [0.2, 1e-4]])
    learner = RobustARCHER([0.0, 0.0], [3.0, 5.0, 1.0], seed=0, scale=1.0)
    drive(learner, lambda th: a @ th, 4)  # three probes, one step stretched along θ₂
    theta = learner.ask()
    worse = learner.target + 1.2 * (learner.history.feedback[learner.centre] - learner.target)
    learner.tell(theta, worse)  # it failed
    learner.ask()
    stretch = step_scaling(learner._fit(learner.centre)[1])
    assert stretch[1] < 0.05 and stretch[0] == 1.0
    assert learner.counters["trust_shrink"] == 1
    assert learner.counters.get("geometry_steps", 0) == 0
    assert "prediction" in learner._pending  # a step, not a probe


def test_without_noise_the_fit_holds_the_secant_along_the_newest_trial():
    """A failed step's trial is interpolated exactly, however far it went, so the next model
    knows where the last one was wrong."""
    learner = RobustARCHER([-1.2, 1.0], seed=0)
    seen = 0
    for _ in range(40):
        theta = learner.ask()
        learner.tell(theta, rosenbrock(theta))
        newest = learner.n_told - 1
        if newest == learner.centre:
            continue
        seen += 1
        a, jac = learner._fit(learner.centre)
        x = learner.history.thetas / learner.scale
        predicted = a + jac @ (x[newest] - x[learner.centre])
        np.testing.assert_allclose(predicted, learner.history.feedback[newest], atol=1e-9)
    assert seen >= 5


def test_noise_read_from_a_slope_waits_for_12_steps_before_it_may_forget():
    """Misses that fall more slowly than the steps across a decade (noise by noise_level, but
    not flat): before 12 step predictions they weight the fit but do not switch on the change
    detector; from 12 on they do."""
    learner = RobustARCHER([-1.2, 1.0], seed=0)
    drive(learner, rosenbrock, 10)
    for count in (9, 12):
        steps = np.geomspace(0.05, 4.0, count)
        learner._errors = [(0.2 * g**0.8, g) for g in steps]
        learner._raw_sigma2, learner._check = noise_level(*np.array(learner._errors).T), "noisy"
        assert learner.sigma2 > 0 and not learner._misses_flat()
        assert learner._noisy() == (count >= 12)


def test_misses_that_do_not_shrink_at_all_switch_on_forgetting_before_12_steps():
    """A converged noise-free session whose face then moves: the shortest steps miss as much as
    the longest, which no curvature explains. The first trial after the move reads noise, the
    second checks it (a trial next to the centre, whose feedback now differs from the
    centre's), and the change is found there, with fewer than 12 step predictions told."""
    learner = RobustARCHER(ArcheryTask().theta0, seed=0)
    run_session(ArcheryTask(), learner, 30)
    moved = ArcheryTask(distance=3.0)
    for trial in range(2):
        theta = learner.ask()
        learner.tell(theta, moved.evaluate(theta).feedback)
        assert learner.counters.get("noise_checks", 0) == trial
    assert len(learner._errors) < 12
    assert learner.counters.get("changes_detected", 0) == 1 and learner.forgotten > 0


def test_a_nearly_blind_first_map_gets_a_probe_before_the_first_step():
    """The third direction moves the hit most: a plane without much of it is nearly blind."""
    a = np.array([[0.8, 0.0, 1.0], [0.0, 0.8, 1.0]])
    blind = 0
    for seed in range(10):
        learner = RobustARCHER(np.zeros(3), [3.0, -2.0], seed=seed)
        drive(learner, lambda th: a @ th, 3)
        jac = learner._fit(learner.centre)[1]
        sv = np.linalg.svd(jac, compute_uv=False)
        learner.ask()
        probed = learner.counters.get("geometry_steps", 0) == 1
        assert probed == (sv[-1] < sv[0] / 3)
        blind += probed
    assert 0 < blind < 10


def test_without_noise_the_centre_is_the_best_trial_and_no_noise_is_seen():
    learner = RobustARCHER([-1.2, 1.0], seed=3)
    for _ in range(60):
        theta = learner.ask()
        learner.tell(theta, rosenbrock(theta))
        assert learner.sigma2 == 0.0  # the misses shrink with the steps: no noise
        assert learner.centre == int(np.argmin(learner._distances))
    assert learner.best.distance < 1e-8


def test_with_noise_the_centre_is_truly_better_than_the_luckiest_shot():
    """The noise-aware centre (the fit's value, not one shot's) beats the raw best trial on
    the truth in most sessions; a rule that took the raw best would tie in every one. (Counted,
    not averaged: one unlucky session's distance would outweigh the other nine.)"""
    a = np.array([[1.0, 0.3], [0.2, 1.0]])
    centre, luckiest, seen = [], [], 0
    for seed in range(10):
        rng = np.random.default_rng(seed)
        learner = RobustARCHER([0.0, 0.0], [0.3, -0.2], seed=seed)
        drive(learner, lambda th, rng=rng: a @ th + 0.1 * rng.standard_normal(2), 60)
        seen += learner.sigma2 > 0
        centre.append(np.linalg.norm(a @ learner.recommendation - [0.3, -0.2]))
        luckiest.append(np.linalg.norm(a @ learner.best.theta - [0.3, -0.2]))
    assert seen >= 8  # the noise is seen
    closer = int(np.sum(np.array(centre) < np.array(luckiest)))
    farther = int(np.sum(np.array(centre) > np.array(luckiest)))
    assert closer > farther


def test_noise_stops_the_resolution_at_the_noise():
    """With noise σ the resolution stops at Δ_σ = σ̂ / ‖J‖; without, it falls to rounding."""
    a = np.array([[1.0, 0.3], [0.2, 1.0]])
    for seed in range(4):
        rng = np.random.default_rng(seed)
        noisy = RobustARCHER([0.0, 0.0], [0.3, -0.2], seed=seed)
        drive(noisy, lambda th, rng=rng: a @ th + 0.05 * rng.standard_normal(2), 60)
        floor = noise_radius(noisy.sigma2, noisy._fit(noisy.centre)[1])
        assert 0.5 * 0.05 < np.sqrt(noisy.sigma2) < 3 * 0.05  # σ̂ of ‖e‖, 2 components
        assert noisy.rho >= floor * (1 - 1e-9) and noisy.counters["noise_limited"] >= 1
        exact = RobustARCHER([0.0, 0.0], [0.3, -0.2], seed=seed)
        drive(exact, lambda th: a @ th + [0.0, 0.0], 60)
        assert exact.rho < 1e-6 * noisy.rho


def test_more_outputs_than_inputs_converges_to_a_stationary_point_and_says_so():
    def f(x):
        return np.array([x[0] - 1, x[1] - 2, x[0] + x[1] - 1, x[0] * x[1]])

    learner = RobustARCHER([0.0, 0.0], seed=0)
    drive(learner, f, 40)
    verdicts = []
    for _ in range(60):  # it keeps probing at the rounding scale: the verdict must hold
        drive(learner, f, 1)
        verdicts.append(learner.stationary)
    assert all(verdicts) and learner.best.distance > 1.0
    zero = RobustARCHER([-1.2, 1.0], seed=0)
    drive(zero, rosenbrock, 60)
    assert not zero.stationary


def test_a_failed_trial_halves_the_radius_and_the_next_step_is_shorter():
    a = np.array([[1.0, 0.3], [0.2, 1.0]])
    learner = RobustARCHER([0.0, 0.0], [3.0, -2.0], seed=0)
    drive(learner, lambda th: a @ th, 4)
    theta = learner.ask()
    centre = learner.recommendation
    gap = np.linalg.norm((theta - centre) / learner.scale)
    before = learner.radius
    learner.tell_failure(theta)
    assert learner.radius == pytest.approx(0.5 * min(before, gap))
    nxt = learner.ask()
    assert np.linalg.norm((nxt - centre) / learner.scale) <= learner.radius * (1 + 1e-9)
    assert learner.counters["failed_trials"] == 1 and learner.n_told == 4


def test_failed_warmup_probes_are_tried_again_closer():
    learner = RobustARCHER([0.0, 0.0], [0.0, 0.0], seed=0)
    first = [learner.ask()]
    learner.tell_failure(first[0])
    for _ in range(2):
        first.append(learner.ask())
        learner.tell_failure(first[-1])
    again = learner.ask()
    assert np.linalg.norm(again) == pytest.approx(0.5 * np.linalg.norm(first[0]))


def test_overflowing_feedback_is_refused_and_leaves_no_trace():
    for cls in (RobustARCHER, ARCHER):
        learner = cls([1.0, 2.0], seed=0)
        theta = learner.ask()
        with pytest.raises(ValueError, match="overflows"):
            learner.tell(theta, [1e300, 1e300])
        assert learner.n_told == 0


def test_state_round_trip_mid_session_continues_bit_for_bit():
    learner = RobustARCHER([-1.2, 1.0], seed=4)
    drive(learner, rosenbrock, 9)
    clone = RobustARCHER.from_state(learner.state_dict())
    for _ in range(6):
        a, b = learner.ask(), clone.ask()
        assert np.array_equal(a, b)
        learner.tell(a, rosenbrock(a))
        clone.tell(b, rosenbrock(b))


@pytest.mark.parametrize(
    ("scale", "match"),
    [
        (0.0, "scale must be finite and positive"),
        (-1.0, "scale must be finite and positive"),
        (float("nan"), "scale must be finite and positive"),
        (float("inf"), "scale must be finite and positive"),
        ([0.1, 0.0, 0.1], "scale must be finite and positive"),
        ([0.1, 0.1], "scale has 2 components but theta0 has 3"),
        ([[0.1]], "scale must be a number or a vector"),
    ],
)
def test_bad_scales_are_named(scale, match):
    with pytest.raises(ValueError, match=match):
        RobustARCHER([4.0, 0.3, 2.2], scale=scale)


def test_default_scale_is_dfols_s_within_a_factor_20_of_theta0s_largest():
    assert np.allclose(RobustARCHER([4.0, -0.3, 2.2]).scale, 0.4)
    assert np.allclose(RobustARCHER([0.01, 0.0]).scale, 0.1)
    assert np.allclose(RobustARCHER([0.0, 0.0]).scale, 0.1)


def test_a_component_far_below_theta0s_largest_gets_a_scale_of_its_own():
    """s_i = 0.1·max(‖θ₀‖∞, 1)·min(1, 20 |θ₀ᵢ| / ‖θ₀‖∞); zero (or rounding) says nothing."""
    scale = RobustARCHER([0.5, 1.5, -1.0, 0.01, 0.02, 0.0, 1e-12]).scale
    assert np.allclose(scale, [0.15, 0.15, 0.15, 0.02, 0.04, 0.15, 0.15])
    assert np.allclose(default_scales(np.array([-2e3, 1.0, 1e-3])), [200.0, 2.0, 2e-3])
    # continuous at the factor 20: a twentieth of the largest has the largest's scale
    assert np.allclose(default_scales(np.array([4.0, 0.2, 0.19])), [0.4, 0.4, 0.38])


def test_with_fewer_outputs_than_inputs_the_default_is_one_scale():
    """An aim whose lateral speed starts near zero (archery: 2 outputs, 3 parameters) keeps
    DFO-LS's one length: the region could not be stretched along that component. The
    feedback's size comes from the target, or from the first feedback; the state carries
    the switch."""
    theta0 = [4.0, 0.001, 2.2]
    assert np.allclose(RobustARCHER(theta0, [0.0, 0.0]).scale, 0.4)
    assert np.allclose(RobustARCHER(theta0, [0.0, 0.0, 0.0]).scale, [0.4, 0.002, 0.4])
    learner = RobustARCHER(theta0, seed=0)  # the feedback's size comes with the first tell
    assert np.allclose(learner.scale, [0.4, 0.002, 0.4])
    theta = learner.ask()
    learner.tell(theta, [0.3, -0.1])
    assert np.allclose(learner.scale, 0.4)
    clone = RobustARCHER.from_state(learner.state_dict())
    assert np.array_equal(clone.scale, learner.scale)
    assert np.array_equal(clone.ask(), learner.ask())


def test_the_default_scale_finds_a_rate_beside_amplitudes():
    """Osborne 1 (MGH81): decay rates 0.01, 0.02 beside amplitudes near 1. One scale for all
    (0.15) puts every warm-up vertex with a negative rate at exp(320 × 0.1) ≈ 10¹⁴ times the
    start's miss; with the rates' own scale every one of five sessions hits within 60 trials,
    at a mean below 40 (DFO-LS's mean, 10 sessions; 28.2 measured, 47.0 with one scale)."""
    task = mgh("mgh_osborne1")
    firsts = []
    for seed in range(5):
        learner = RobustARCHER(task.theta0, np.zeros(task.feedback_dim), seed=seed)
        result = run_session(task, learner, trials=60)
        firsts.append(result.first_hit(task.success_radius))
    assert all(f is not None for f in firsts) and np.mean(firsts) < 40


def test_solves_the_paper_task_in_a_small_seeded_batch():
    task = ArcheryTask()
    firsts = []
    for seed in range(30):
        result = run_session(task, RobustARCHER(task.theta0, seed=seed), trials=12)
        firsts.append(result.first_hit(0.05))
    assert all(f is not None and f <= 10 for f in firsts)
    assert np.mean(firsts) < 5.07  # DFO-LS's mean on 1,000 sessions (docs/benchmark.md)


def test_a_state_whose_columns_disagree_is_refused_naming_both_lengths():
    learner = RobustARCHER([-1.2, 1.0], seed=4)
    drive(learner, rosenbrock, 5)
    state = learner.state_dict()
    state["feedback"] = state["feedback"][:-1]
    with pytest.raises(ValueError, match="5 thetas but 4 feedback rows"):
        RobustARCHER.from_state(state)


# ---------------------------------------------------------------- a badly scaled θ


def test_step_scaling_stretches_only_columns_50_times_weaker_and_only_with_m_at_least_d():
    jac = np.array([[2.0, 0.5, 1e-3], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
    top = np.linalg.norm(jac[:, 0])
    assert np.allclose(step_scaling(jac), [1.0, 1.0, 50 * 1e-3 / top], rtol=1e-12)
    assert np.allclose(step_scaling(jac * 1e5), step_scaling(jac), rtol=1e-12)  # scale-free in r
    assert np.array_equal(step_scaling(jac[:2]), np.ones(3))  # m < d: the least-norm step
    assert np.array_equal(step_scaling(np.zeros((3, 3))), np.ones(3))


def test_the_region_reaches_farther_along_a_component_the_feedback_barely_sees():
    """r = A θ with a second column 10⁴ times weaker and a far target: the first step is cut
    at ‖D δ‖ = Δ, so it goes farther than Δ along the weak component (a round region would
    stop it at Δ)."""
    a = np.array([[1.0, 1e-4], [0.5, -2e-4]])
    learner = RobustARCHER([0.0, 0.0], [3.0, 5.0], seed=0, scale=1.0)
    drive(learner, lambda th: a @ th, 3)
    centre = learner.recommendation
    theta = learner.ask()
    stretch = step_scaling(learner._fit(learner.centre)[1])
    step = theta - centre
    assert stretch[1] < 1e-2 and stretch[0] == 1.0
    assert np.linalg.norm(step) > 10 * learner.radius
    assert np.linalg.norm(stretch * step) == pytest.approx(learner.radius)


def test_the_start_is_tried_when_the_first_step_shows_the_warmup_said_nothing_of_it():
    """map4x4_scaled with one scale for every component (DFO-LS's, as a user may give):
    components whose natural lengths differ by 10⁶ put every warm-up vertex some 10¹⁵ times
    worse than θ₀; the first step meets a curvature that alone explains the best vertex's
    miss, so θ₀ is the next trial. On Rosenbrock it never is."""
    task = smooth_map(4, 4, scales=(1e3, 1.0, 1e-3, 10.0))
    learner = RobustARCHER(task.theta0, seed=0, scale=default_scale(task.theta0))
    drive(learner, lambda th: task.evaluate(th).feedback, 6)  # 5 vertices and the first step
    clone = RobustARCHER.from_state(learner.state_dict())
    assert np.array_equal(learner.ask(), task.theta0)
    assert learner.counters["start_probes"] == 1
    assert np.array_equal(clone.ask(), task.theta0)  # the decision travels with the state
    plain = RobustARCHER([-1.2, 1.0], seed=0)
    drive(plain, rosenbrock, 30)
    assert plain.counters.get("start_probes", 0) == 0
    assert not any(np.array_equal(t, [-1.2, 1.0]) for t in plain.history.thetas)


def test_a_curvature_that_explains_less_than_twice_the_best_miss_does_not_call_for_the_start():
    """Jennrich–Sampson's exponential residuals: the first step's curvature explains a miss
    about as large as the best vertex's (ĉ / ‖F‖ up to about 1.9), with θ₀ no better than that
    vertex; θ₀ is tried in at most 4 of 10 sessions (in 7 with a factor 1 instead of 2)."""
    task = mgh("mgh_jennrich_sampson")
    tried = 0
    for seed in range(10):
        learner = RobustARCHER(task.theta0, target=np.zeros(task.feedback_dim), seed=seed)
        drive(learner, lambda th: task.evaluate(th).feedback, 8)
        tried += learner.counters.get("start_probes", 0)
    assert tried <= 4


def test_with_fewer_outputs_than_inputs_the_start_is_not_tried_again():
    """Archery (2 outputs, 3 parameters): in sessions 8, 53 and 56 the first step meets a
    curvature that would call for θ₀ by the rule above, but without the region's stretch
    (m ≥ d only) θ₀ alone rescues nothing, and the trial would be lost."""
    task = ArcheryTask()
    for seed in (8, 53, 56):
        learner = RobustARCHER(task.theta0, seed=seed)
        drive(learner, lambda th: task.evaluate(th).feedback, 8)
        assert learner.counters.get("start_probes", 0) == 0
        assert not any(np.array_equal(t, task.theta0) for t in learner.history.thetas)


def test_a_badly_scaled_theta_gets_within_a_tenth_of_the_start_miss():
    """Both rules together, with one scale for every component (DFO-LS's): from θ₀ (tried)
    with the region stretched along the components the scale misjudges, most sessions reach
    f ≤ 0.1 f(θ₀) in 200 trials (none without either)."""
    task = smooth_map(4, 4, scales=(1e3, 1.0, 1e-3, 10.0))
    reached = 0
    for seed in range(5):
        learner = RobustARCHER(task.theta0, seed=seed, scale=default_scale(task.theta0))
        best = np.inf
        for _ in range(200):
            theta = learner.ask()
            r = task.evaluate(theta).feedback
            learner.tell(theta, r)
            best = min(best, float(r @ r))
        reached += best <= 0.1 * task.f0
    assert reached >= 3


# ---------------------------------------------------------------- the noise check
def _meyer_until_check(seed=1, trials=100):
    """Robust ARCHER on Meyer's problem (noise-free, a pole) until its first noise check is
    asked; the learner, the residual task and the check's θ."""
    task = mgh("mgh_meyer")
    learner = RobustARCHER(task.theta0, seed=seed)
    for _ in range(trials):
        theta = learner.ask()
        if learner.counters.get("noise_checks", 0):
            return learner, task, theta
        learner.tell(theta, task.evaluate(theta).feedback)
    raise AssertionError("no noise check")


def test_misses_that_read_noise_on_a_smooth_map_are_checked_next_to_the_centre():
    """Meyer's misses read noise (a map far from affine at the steps' scale): the learner asks
    one trial next to the centre, where the feedback barely moves, and σ̂² stays 0."""
    learner, task, theta = _meyer_until_check()
    assert learner._raw_sigma2 > 0 and learner.sigma2 == 0
    centre = learner._thetas[learner.centre]
    gap = np.linalg.norm((theta - centre) / learner.scale)
    radius = noise_radius(learner._raw_sigma2, learner._fit(learner.centre)[1])
    assert 0 < gap <= 1e-3 * radius * (1 + 1e-9)
    learner.tell(theta, task.evaluate(theta).feedback)
    assert learner._check == "smooth" and learner.sigma2 == 0


def test_a_smooth_verdict_lapses_when_the_session_doubles():
    """A check that said smooth holds while the misses read noise, until the session has
    doubled its trials; then the misses are checked again (Osborne 1, noise-free: its misses
    read noise from trial 15 on)."""
    task = mgh("mgh_osborne1")
    learner = RobustARCHER(task.theta0, seed=22)
    reads, checks, verdicts = [], [], []
    for _ in range(40):
        before, told = learner.counters.get("noise_checks", 0), learner.n_told
        theta = learner.ask()
        checked = learner.counters.get("noise_checks", 0) > before
        learner.tell(theta, task.evaluate(theta).feedback)
        reads.append(learner._raw_sigma2 > 0)
        if checked:
            checks.append(told)
            verdicts.append(learner.n_told)
            assert learner._check == "smooth"
        assert learner.sigma2 == 0
    assert len(checks) == 2 and all(reads[verdicts[0] - 1 : checks[1]])
    assert checks[1] == 2 * verdicts[0]


def _hashed_noise(theta, size, level):
    """Noise that is a function of θ's bits: the same θ gives the same noise, any other θ new."""
    key = int.from_bytes(np.asarray(theta, dtype=float).tobytes()[:8], "little")
    return level * np.random.default_rng(key).standard_normal(size)


@pytest.mark.parametrize("kind", ["random", "a function of theta"])
def test_noise_is_confirmed_by_the_check_even_where_a_repeat_would_agree(kind):
    """Observation noise, drawn afresh or fixed per θ (a simulator whose roughness repeats
    exactly): the check next to the centre moves the feedback by about √2 σ, and the noise
    estimate stands."""
    a = np.array([[1.0, 0.3], [0.2, 1.0]])
    rng = np.random.default_rng(5)
    for seed in range(3):
        learner = RobustARCHER([0.0, 0.0], [0.3, -0.2], seed=seed)

        def f(th):
            if kind == "random":
                return a @ th + 0.05 * rng.standard_normal(2)
            return a @ th + _hashed_noise(th, 2, 0.05)

        drive(learner, f, 40)
        assert learner.counters.get("noise_checks", 0) == 1
        assert learner._check == "noisy" and learner.sigma2 > 0


def test_a_noise_check_survives_a_save_and_restore():
    learner, task, theta = _meyer_until_check()
    again = RobustARCHER.from_state(learner.state_dict())
    assert again._check == learner._check == "due"
    learner.tell(theta, task.evaluate(theta).feedback)
    again.tell(theta, task.evaluate(theta).feedback)
    assert again._check == learner._check == "smooth"
    assert np.array_equal(again.ask(), learner.ask())


# ---------------------------------------------------------------- trials off the model
def test_a_trial_a_million_times_beyond_the_others_is_left_out_of_the_fit():
    """Meyer's warm-up vertex that crosses the pole misses by 10¹¹⁷: off the model, out of the
    fit, whose map stays that of the other vertices."""
    task = mgh("mgh_meyer")
    learner = RobustARCHER(task.theta0, seed=2)
    for _ in range(4):
        theta = learner.ask()
        learner.tell(theta, task.evaluate(theta).feedback)
    misses = learner._distances.array
    assert misses[1] > 1e100 and np.all(np.delete(misses, 1) < 1e6)
    assert learner._off_model().tolist() == [False, True, False, False]
    feedback = learner._local(learner.centre)[1]
    assert np.all(np.linalg.norm(feedback, axis=1) < 1e6)
    assert np.linalg.norm(learner._fit(learner.centre)[1]) < 1e8


@pytest.mark.parametrize("name", ["map4x4", "mgh_helical_valley", "mgh_rosenbrock"])
def test_a_smooth_session_has_no_trial_off_the_model(name):
    """Converging to rounding, a smooth residual's misses span 10¹⁵ without a gap of 10⁶."""
    task = make_task(name)
    for seed in range(3):
        learner = RobustARCHER(task.theta0, seed=seed)
        for _ in range(120):
            theta = learner.ask()
            learner.tell(theta, task.evaluate(theta).feedback)
        assert learner.best.distance < 1e-8 * np.sqrt(task.f0)
        assert not learner._off_model().any()


def test_the_stretch_of_the_region_is_at_most_1e8():
    jac = np.array([[1.0, 0.0, 1e-300], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]])
    assert step_scaling(jac)[2] == pytest.approx(1e-8)


def test_a_converged_session_does_not_stretch_its_steps_out_to_overflow():
    """``map4x4`` converged to rounding: its fit finds a column near zero; unbounded, the
    stretched region sent trials 10¹¹⁹ scale lengths away, where the map overflows."""
    task = make_task("map4x4")
    for seed in range(3):
        learner = RobustARCHER(task.theta0, seed=seed)
        for _ in range(120):
            theta = learner.ask()
            learner.tell(theta, task.evaluate(theta).feedback)
        far = np.max(np.abs((np.array(learner._thetas) - task.theta0) / learner.scale))
        assert far < 100


def test_a_system_that_changed_after_the_session_converged_is_not_off_the_model():
    """Old trials converged to rounding, then the face moves (session 2 of the retargeting
    benchmark's moved face): the new trials miss by 10⁷⁰ times the converged ones that the
    change detector keeps at first, but by no more than the warm-up did, and stay in the fit."""
    seeds = session_seeds(2024, "retarget", 2)
    robust = learner_entry("robust_archer")
    old = robust.build(ChangingArchery().theta0, seed=seeds.learner)
    first = run_schedule(ChangingArchery(), robust, 30, seed=seeds.learner, learner=old)
    core = core_task(make_task("moved_face", seeds.task, every=30))
    moved = ChangingArchery(targets=[core.target_at(30)], distances=[core.distance_at(30)])
    learner = RobustARCHER.from_history(first.thetas, first.feedback, seed=seeds.learner)
    beside = 0
    for _ in range(3):
        theta = learner.ask()
        learner.tell(theta, moved.evaluate(theta).feedback)
        kept = learner._distances.array[learner.forgotten : 30]  # old trials still in memory
        beside += bool(kept.size) and learner._distances[-1] > 1e6 * kept.min()
        assert not learner._off_model().any()
    assert beside >= 1


def test_a_noise_check_that_fails_is_not_asked_again():
    """The system fails at the check's θ: the misses' estimate stands, and the next trial is
    a step, not the same check."""
    learner, _, theta = _meyer_until_check()
    learner.tell_failure(theta)
    assert learner._check == "noisy" and learner.sigma2 == learner._raw_sigma2 > 0
    before = learner.counters["noise_checks"]
    again = learner.ask()
    assert learner.counters["noise_checks"] == before and not np.array_equal(again, theta)


@pytest.mark.parametrize("c", [2.0**-30, 2.0**30])
def test_the_noise_check_and_trials_off_the_model_are_scale_free(c):
    """Meyer's problem (noise checks, trials off the model) with θ and its scale rescaled by
    powers of two (exact in floating point) and the feedback by c: the same trials and the
    same counts, so no rule of either kind holds a length of its own."""
    task = mgh("mgh_meyer")
    d = 2.0 ** np.array([-10.0, 5.0, 3.0])
    plain = RobustARCHER(task.theta0, seed=1, scale=[0.04, 400.0, 400.0])
    scaled = RobustARCHER(task.theta0 * d, seed=1, scale=list(np.array([0.04, 400.0, 400.0]) * d))
    for _ in range(60):
        a, b = plain.ask(), scaled.ask()
        np.testing.assert_allclose(b / d, a, rtol=1e-12)
        plain.tell(a, task.evaluate(a).feedback)
        scaled.tell(b, c * task.evaluate(b / d).feedback)
    assert plain.counters == scaled.counters
    assert plain.counters.get("noise_checks", 0) >= 1
    assert plain._off_model().any()
