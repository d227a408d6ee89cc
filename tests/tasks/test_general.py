"""The general tasks: shapes, known solutions, f_L, success radii, noise, finite feedback."""

from __future__ import annotations

import numpy as np
import pytest

from archer.tasks.general import (
    HELD_OUT,
    PROBLEMS,
    bounce_throw,
    mgh,
    planar_arm,
    smooth_map,
    spatial_arm,
)
from archer.tasks.general.arms import planar_tip
from archer.tasks.noise import NoiseWrapper, core_task, noiseless_outcome
from archer.tasks.presets import make_task, task_names

GENERAL = [n for n in task_names() if n.startswith(("arm", "map", "mgh_", "bounce"))]


def test_at_least_twelve_general_tasks_that_are_not_archery():
    assert len([n for n in GENERAL if not n.startswith("mgh_")]) >= 12
    assert len([n for n in GENERAL if n.startswith("mgh_")]) >= 12


@pytest.mark.parametrize("name", GENERAL)
def test_every_general_preset_evaluates_one_and_many(name):
    task = make_task(name, 0)
    core = core_task(task)
    rows = core.theta0 + 0.01 * np.arange(3)[:, None]
    batch = core.evaluate(rows).feedback
    assert batch.shape == (3, core.feedback_dim)
    assert np.allclose(core.evaluate(rows[1]).feedback, batch[1])
    assert core.f_least <= core.f0 and core.success_radius > 0
    assert np.linalg.norm(core.evaluate(core.theta0).feedback) > core.success_radius


@pytest.mark.parametrize(
    ("name", "solution"),
    [
        ("mgh_rosenbrock", [1.0, 1.0]),
        ("mgh_freudenstein_roth", [5.0, 4.0]),
        ("mgh_beale", [3.0, 0.5]),
        ("mgh_helical_valley", [1.0, 0.0, 0.0]),
        ("mgh_box3", [1.0, 10.0, 1.0]),
        ("mgh_powell_singular", [0.0, 0.0, 0.0, 0.0]),
        ("mgh_wood", [1.0, 1.0, 1.0, 1.0]),
        ("mgh_biggs_exp6", [1.0, 10.0, 1.0, 5.0, 4.0, 3.0]),
        ("mgh_ext_rosenbrock", [1.0] * 8),
        ("mgh_brown_badly_scaled", [1e6, 2e-6]),
    ],
)
def test_mgh_problems_vanish_at_their_published_solutions(name, solution):
    assert np.allclose(mgh(name).evaluate(solution).feedback, 0.0, atol=1e-12)


def test_mgh_starting_values_match_the_published_f0():
    """f(x₀) from Moré, Garbow & Hillstrom (1981) for a few problems."""
    assert mgh("mgh_rosenbrock").f0 == pytest.approx(24.2)
    assert mgh("mgh_wood").f0 == pytest.approx(19192.0)
    assert mgh("mgh_powell_singular").f0 == pytest.approx(215.0)
    assert mgh("mgh_helical_valley").f0 == pytest.approx(2500.0)
    assert mgh("mgh_brown_badly_scaled").f0 == pytest.approx(0.999998e12)
    assert mgh("mgh_meyer").f0 == pytest.approx(1.69361e9, rel=1e-5)
    assert mgh("mgh_osborne1").f0 == pytest.approx(0.879026, rel=1e-5)
    assert set(PROBLEMS) >= {"mgh_bard", "mgh_brown_dennis", "mgh_kowalik_osborne"}


@pytest.mark.parametrize(
    ("name", "solution"),
    [
        ("mgh_meyer", [5.6096364710e-3, 6.1813463463e3, 3.4522363462e2]),  # NIST StRD MGH10
        ("mgh_osborne1", [0.37541, 1.93585, -1.46469, 0.0128675, 0.0221227]),
    ],
)
def test_mgh_least_values_hold_at_the_published_minimisers(name, solution):
    """f at the published minimiser (MGH81; Meyer's to NIST StRD's certified digits, as it is
    too sensitive for MGH81's six) is their f_L."""
    task = mgh(name)
    r = task.evaluate(solution).feedback
    assert r @ r == pytest.approx(task.f_least, rel=1e-3)


def test_held_out_problems_match_their_published_starts():
    """f(x₀) as [MGH81] and Moré & Wild (2009) list them."""
    published = {
        "mgh_gaussian": 3.88810699e-6,
        "mgh_penalty1": 885.063,
        "mgh_variably_dimensioned10": 2.19855e6,
        "mgh_brown_almost_linear10": 273.248,
        "mgh_watson6": 30.0,
        "mgh_watson9": 30.0,
        "mgh_chebyquad8": 3.86177e-2,
        "mgh_broyden_tridiagonal10": 21.0,
        "mgh_broyden_banded10": 360.0,
    }
    for name, f0 in published.items():
        assert mgh(name).f0 == pytest.approx(f0, rel=1e-5), name
    assert set(HELD_OUT).isdisjoint(PROBLEMS)


@pytest.mark.parametrize(
    ("name", "solution"),
    [
        ("mgh_gulf", [50.0, 25.0, 1.5]),
        ("mgh_variably_dimensioned6", [1.0] * 6),
        ("mgh_brown_almost_linear10", [1.0] * 10),
        ("mgh_linear_full_rank", [-1.0] * 5),  # f = m − n there
        ("mgh_linear_rank1", [1 / 7, 0.0, 0.0, 0.0, 0.0]),  # Σ j x_j = Σ i / Σ i² = 1/7
    ],
)
def test_held_out_problems_reach_their_least_values_at_known_minimisers(name, solution):
    task = mgh(name)
    r = task.evaluate(solution).feedback
    assert r @ r == pytest.approx(task.f_least, abs=1e-12, rel=1e-9)


@pytest.mark.parametrize(
    "name",
    ["mgh_gaussian", "mgh_penalty1", "mgh_watson6", "mgh_chebyquad8", "mgh_powell_badly_scaled"],
)
def test_held_out_least_values_are_what_a_solver_finds_from_the_start(name):
    """scipy's Levenberg–Marquardt from x₀ ends at the published f_L (a wrong residual would
    end elsewhere)."""
    from scipy.optimize import least_squares

    task = mgh(name)
    fit = least_squares(
        lambda x: task.evaluate(x).feedback, task.theta0, method="lm", xtol=1e-15, ftol=1e-15
    )
    assert 2 * fit.cost == pytest.approx(task.f_least, rel=1e-3, abs=1e-12)


def test_the_helical_valley_is_smooth_at_its_start_as_published():
    """MGH81's θ = arctan(x₂/x₁)/2π (+½ for x₁ < 0) has no cut at x₂ = 0, x₁ < 0 (the start
    (−1, 0, 0) lies on it); arctan2 has one there, a jump of 100 in the first residual."""
    task = mgh("mgh_helical_valley")
    below, above = (task.evaluate([-1.0, h, 0.0]).feedback for h in (-1e-6, 1e-6))
    assert np.allclose(below, above, atol=1e-4)
    # θ = ¼ on the positive x₂ axis, ⅛ at (1, 1): r₁ = 10 (x₃ − 10 θ)
    assert task.evaluate([0.0, 1.0, 2.5]).feedback[0] == pytest.approx(0.0)
    assert task.evaluate([1.0, 1.0, 0.0]).feedback[0] == pytest.approx(-12.5)


def test_arm_kinematics_and_five_millimetre_radius():
    assert np.allclose(planar_tip(np.zeros((1, 3)), np.array([0.5, 0.3, 0.2])), [[1.0, 0.0]])
    assert np.allclose(planar_tip(np.array([[np.pi / 2, 0.0]]), np.ones(2)), [[0.0, 2.0]])
    for task in (planar_arm(3), planar_arm(7), spatial_arm()):
        assert task.success_radius == pytest.approx(0.005)
    assert bounce_throw().success_radius == pytest.approx(0.02)


def test_more_outputs_than_inputs_has_a_positive_least_value():
    task = smooth_map(3, 6)
    assert task.f_least > 0.1 and task.feedback_dim == 6
    assert smooth_map(6, 3).f_least == 0.0


def test_badly_scaled_map_is_the_same_map_in_other_units():
    plain, scaled = smooth_map(4, 4), smooth_map(4, 4, scales=(1e3, 1.0, 1e-3, 10.0))
    d = np.array([1e3, 1.0, 1e-3, 10.0])
    assert np.allclose(
        scaled.evaluate(plain.theta0 * d).feedback, plain.evaluate(plain.theta0).feedback
    )


def test_noisy_variants_wrap_the_noise_and_are_judged_on_the_truth():
    for name in ("arm3_obs", "arm5_ctrl", "map6x3_obs"):
        task = make_task(name, 3)
        assert isinstance(task, NoiseWrapper)
        theta = task.theta0
        assert not np.allclose(
            task.evaluate(theta).feedback, noiseless_outcome(task, theta).feedback
        )


def test_overflowing_residuals_are_capped_finite():
    out = mgh("mgh_jennrich_sampson").evaluate([30.0, 30.0]).feedback
    assert np.all(np.isfinite(out)) and np.isfinite(np.linalg.norm(out))
