"""The detector's fast paths give what the plain formulas give (they replaced them for speed)."""

import importlib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import least_squares

from archer.vision.adapt import PhotoColours, _channel_medians, _gaussian
from archer.vision.face import _jacobian, _residuals, refine_fit

detect_module = importlib.import_module("archer.vision.detect")


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 400), st.floats(0.0, 1.0))
def test_quantiles_by_counting_and_partial_sort_are_numpys(seed, n, q):
    rng = np.random.default_rng(seed)
    grey = rng.integers(0, 256, n).astype(np.uint8)
    counts = np.cumsum(np.bincount(grey, minlength=256))
    by_counting = detect_module._quantile_sorted(
        lambda r: np.searchsorted(counts, r, "right"), n, q
    )
    assert by_counting == pytest.approx(np.percentile(grey, 100 * q), abs=1e-9)
    x = rng.normal(size=n).astype(np.float32)
    assert detect_module._quantile(x, q) == pytest.approx(np.percentile(x, 100 * q), rel=1e-6)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 3000))
def test_the_trimmed_gaussian_by_counting_is_the_median_rule(seed, n):
    """Median, MAD and 3σ trim of integer grey levels, as with np.median."""
    rng = np.random.default_rng(seed)
    x = np.clip(rng.normal(rng.uniform(0, 255, 3), rng.uniform(0.3, 40, 3), (n, 3)), 0, 255)
    x = x.round()
    x[: n // 4] = rng.integers(0, 256, (n // 4, 3))  # outliers
    med = np.median(x, axis=0)
    mad = 1.4826 * np.median(np.abs(x - med), axis=0) + 2.0
    kept = x[np.all(np.abs(x - med) < 3 * mad, axis=1)]
    got = _gaussian(x)
    if len(kept) < 8 or n < 8:
        assert got is None
        return
    assert got is not None
    np.testing.assert_allclose(got[0], kept.mean(axis=0), atol=1e-9)
    np.testing.assert_allclose(got[1], np.cov(kept.T) + 4 * np.eye(3), atol=1e-8)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 200))
def test_column_medians_by_counting_are_numpys(seed, n):
    xi = np.random.default_rng(seed).integers(0, 256, (n, 3))
    np.testing.assert_array_equal(_channel_medians(xi, 256), 2 * np.median(xi, axis=0))


def test_mahalanobis_one_gaussian_at_a_time_is_the_quadratic_form():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(4, 3, 3))
    colours = PhotoColours(
        np.arange(1, 5), rng.uniform(0, 255, (4, 3)), a @ a.transpose(0, 2, 1) + np.eye(3)
    )
    x = rng.uniform(0, 255, (50, 3))
    d = x[:, None, :] - colours.means[None]
    want = np.einsum("nki,kij,nkj->nk", d, np.linalg.inv(colours.covariances), d)
    np.testing.assert_allclose(colours.mahalanobis2(x), want, rtol=1e-10)


def test_gauss_newton_reaches_the_least_squares_minimum_of_the_ring_fit():
    """Points of three concentric circles seen in perspective, with noise: the refined map's
    residuals are scipy's Levenberg–Marquardt ones."""
    rng = np.random.default_rng(1)
    h = np.array([[1.0, 0.1, 0.0], [0.05, 0.9, 0.0], [0.2, -0.1, 1.0]])  # plane → image
    pts, radii = [], []
    for r in (0.2, 0.4, 0.6):
        t = rng.uniform(0, 2 * np.pi, 60)
        q = np.c_[r * np.cos(t), r * np.sin(t), np.ones(60)] @ h.T
        pts.append(q[:, :2] / q[:, 2:] + rng.normal(0, 0.002, (60, 2)))
        radii.append(np.full(60, r))
    ph = np.c_[np.vstack(pts), np.ones(180)]
    radii_all = np.concatenate(radii)
    start = np.linalg.inv(h) + rng.normal(0, 0.02, (3, 3))  # a rough linear fit
    g, res = refine_fit(start, ph, radii_all)
    lm = least_squares(
        lambda v: _residuals(v.reshape(3, 3), ph, radii_all),
        (start / np.linalg.norm(start)).ravel(),
        jac=lambda v: _jacobian(v.reshape(3, 3), ph),
        method="lm",
        xtol=1e-12,
    )
    np.testing.assert_allclose(res, lm.fun, atol=1e-7)
    np.testing.assert_allclose(res, _residuals(g, ph, radii_all), atol=1e-12)
    assert np.sqrt(np.mean(res**2)) < np.sqrt(np.mean(_residuals(start, ph, radii_all) ** 2))
