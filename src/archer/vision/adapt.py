"""Colour models adapted to each photo: a standard face needs no calibration.

The colours of a World Archery face are standardised, so the face supplies its own training
pixels. After the robot's detector [RAS13 §7.4] (Gaussian mixtures in YUV), but fitted per
photo [ours]:

1. **Seed.** A broad prior on hue in the (U, V) plane finds gold, red and blue pixels whatever the
   printer, light or white balance; a region whose outline is an ellipse E with gold inside E/3,
   red between E/3 and 2E/3 and blue between 2E/3 and E is the image of the face's 0.6 R disc.
2. **Fit.** Pixels at each ring's normalised radius (away from the boundaries) initialise one
   Gaussian per ring colour and one for the background beyond the face; one step of
   expectation–maximisation over those pixels refits them (the *prior* is the geometry). A tip is
   a fluorescent green (a hue and chroma window) far from every ring colour.
3. **Classify.** Every pixel of the face's region gets the class of its most likely Gaussian, or
   *other* when its Mahalanobis distance to every Gaussian exceeds a χ² quantile. Only the
   quantised colours present in the region are evaluated (a lookup table over 6-bit YUV).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from archer._validation import Array
from archer.vision.errors import TargetNotFound
from archer.vision.render import OTHER, TIP

QUANT_BITS = 6
# Hue windows (degrees of atan2(V − 128, U − 128)) and chroma floors of the seed [ours]: the
# standard colours sit at gold 155°, red 102°, blue 296°, fluorescent green 230–250°.
GOLD_HUE, RED_HUE, BLUE_HUE, GREEN_HUE = (125, 215), (65, 125), (265, 335), (205, 275)
CHROMA_FLOOR = (35.0, 40.0, 30.0, 30.0)
# Normalised radii (face radii) of the seed's sampling bands, and the background band.
RING_BANDS = ((0.0, 0.15), (0.25, 0.35), (0.45, 0.55), (0.65, 0.75), (0.85, 0.95))
BACKGROUND_BAND = (1.15, 1.45)
OUTLIER_CHI2 = 16.3  # χ²(3) 0.999 quantile: farther from every Gaussian is "other"
TIP_CHI2 = 11.3  # χ²(3) 0.99 quantile: a green this far from every ring colour is a tip


@dataclass(frozen=True)
class Seed:
    """The seed ellipse: image of the face's 0.6 R circle (OpenCV's rotated rectangle)."""

    centre: tuple[float, float]
    axes: tuple[float, float]  # full axes, pixels
    angle: float  # degrees

    @property
    def face_px(self) -> float:
        """Rough face radius in pixels."""
        return float(np.sqrt(self.axes[0] * self.axes[1]) / 2 / 0.6)

    def radius(self, u: Array, v: Array) -> Array:
        """Normalised face radius (1 at the face's edge) of pixels, by the seed's affine."""
        a = np.radians(self.angle)
        du, dv = u - self.centre[0], v - self.centre[1]
        x = du * np.cos(a) + dv * np.sin(a)
        y = -du * np.sin(a) + dv * np.cos(a)
        return 0.6 * np.hypot(x / (self.axes[0] / 2), y / (self.axes[1] / 2))


def hue_chroma(yuv: NDArray[np.generic]) -> tuple[Array, Array]:
    """Hue (degrees, 0–360) and chroma of YUV pixels in the (U − 128, V − 128) plane."""
    u = yuv[..., 1].astype(np.float32) - 128
    v = yuv[..., 2].astype(np.float32) - 128
    mag, ang = cv2.cartToPolar(u, v, angleInDegrees=True)
    return np.asarray(ang, float), np.asarray(mag, float)


def _window(hue: Array, chroma: Array, window: tuple[int, int], floor: float) -> NDArray[np.bool_]:
    return (hue >= window[0]) & (hue < window[1]) & (chroma > floor)


def seed_face(yuv: NDArray[np.uint8]) -> Seed:
    """The seed ellipse of the face in a (small) YUV image.

    Raises:
        TargetNotFound: no region has the face's gold–red–blue layout.
    """
    hue, chroma = hue_chroma(yuv)
    gold = _window(hue, chroma, GOLD_HUE, CHROMA_FLOOR[0])
    red = _window(hue, chroma, RED_HUE, CHROMA_FLOOR[1])
    blue = _window(hue, chroma, BLUE_HUE, CHROMA_FLOOR[2])
    union = np.asarray(
        cv2.morphologyEx((gold | red | blue).astype(np.uint8), cv2.MORPH_CLOSE, np.ones((5, 5))),
        np.uint8,
    )
    best, best_score = _best_seed(union, (gold, red, blue))
    if best_score < 0.4:  # a coloured shaft or vane across the rings may join them to things
        # off the face and bend the outline: the union opened wider than a shaft [ours]
        opened = np.asarray(cv2.morphologyEx(union, cv2.MORPH_OPEN, _OPEN_SEED), np.uint8)
        best, best_score = _best_seed(opened, (gold, red, blue))
    if best is None or best_score < 0.4:
        raise TargetNotFound(
            "no archery face in the image: no gold, red and blue rings inside one another"
        )
    return best


_OPEN_SEED = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (7, 7))


def _best_seed(
    union: NDArray[np.uint8], rings: tuple[NDArray[np.bool_], ...]
) -> tuple[Seed | None, float]:
    """The ellipse fitted to one of the 20 largest outlines of ``union`` whose bands hold the
    most of the gold, red and blue pixels (``rings``), and that score: the least of the three
    fractions."""
    contours, _ = cv2.findContours(union, cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)  # also inside holes
    contours = sorted(contours, key=cv2.contourArea, reverse=True)[:20]
    best, best_score = None, 0.0
    h, w = union.shape
    for contour in contours:
        if cv2.contourArea(contour) < 60 or len(contour) < 12:
            continue
        (cu, cv), (au, av), angle = cv2.fitEllipse(contour)
        seed = Seed((float(cu), float(cv)), (float(au), float(av)), float(angle))
        if not np.isfinite(seed.face_px) or not 4 <= seed.face_px <= max(h, w):
            continue
        x0, y0 = (max(int(c - 1.1 * seed.face_px), 0) for c in seed.centre)
        x1, y1 = (
            int(seed.centre[0] + 1.1 * seed.face_px) + 1,
            int(seed.centre[1] + 1.1 * seed.face_px) + 1,
        )
        if min(y1, h) - y0 < 4 or min(x1, w) - x0 < 4:
            continue
        vv, uu = np.mgrid[y0 : min(y1, h) : 2, x0 : min(x1, w) : 2]
        r = seed.radius(uu.astype(float), vv.astype(float))
        box = np.s_[y0 : min(y1, h) : 2, x0 : min(x1, w) : 2]
        fractions = []
        for (lo, hi), mask in zip(RING_BANDS[:3], rings, strict=True):
            band = (r >= lo) & (r < hi)
            fractions.append(float(mask[box][band].mean()) if band.sum() > 4 else 0.0)
        score = min(fractions)
        if score > best_score:
            best, best_score = seed, score
    return best, best_score


@dataclass(frozen=True, eq=False)
class PhotoColours:
    """The Gaussians fitted to one photo: rings 1–5, background (0, optional), tip (6).

    Attributes:
        classes: class id of each Gaussian.
        means: shape ``(k, 3)``, YUV.
        covariances: shape ``(k, 3, 3)``.
    """

    classes: NDArray[np.int64]
    means: Array
    covariances: Array

    def mahalanobis2(self, yuv: Array) -> Array:
        """Squared Mahalanobis distance of points ``(n, 3)`` to each Gaussian, ``(n, k)``."""
        # Σ⁻¹ = L Lᵀ: dᵀ Σ⁻¹ d = ‖Lᵀ d‖², one Gaussian at a time (a 3-index einsum is slow).
        chol = np.linalg.cholesky(np.linalg.inv(self.covariances))
        out = np.empty((len(yuv), len(self.means)))
        for i, (mean, low) in enumerate(zip(self.means, chol, strict=True)):
            z = (yuv - mean) @ low
            out[:, i] = np.einsum("ij,ij->i", z, z)
        return out

    def classify_yuv(self, yuv: Array) -> NDArray[np.uint8]:
        """Class of YUV points: the most likely Gaussian's, or *other* (0) if none is close;
        *tip* (6) for a fluorescent green (hue and chroma window) far from every ring colour."""
        d2 = self.mahalanobis2(yuv)
        logdet = np.linalg.slogdet(self.covariances)[1]
        best = np.argmin(d2 + logdet[None], axis=1)
        out = self.classes[best].astype(np.uint8)
        out[d2[np.arange(len(yuv)), best] > OUTLIER_CHI2] = OTHER
        hue, chroma = hue_chroma(yuv.astype(np.float32)[None])
        rings = (self.classes >= 1) & (self.classes <= 5)
        green = _window(hue[0], chroma[0], GREEN_HUE, CHROMA_FLOOR[3]) & (yuv[:, 0] > 50)
        out[green & (d2[:, rings].min(axis=1) > TIP_CHI2)] = TIP
        return out

    def classify(self, yuv: NDArray[np.uint8]) -> NDArray[np.uint8]:
        """Class of every pixel of a YUV ``uint8`` image, through its present quantised colours."""
        shift = 8 - QUANT_BITS
        q = yuv >> shift
        # (Y << 2b) | (U << b) | V, in place; intp, which the scatter and gather below index by
        index = q[..., 0].astype(np.intp)
        index <<= QUANT_BITS
        index |= q[..., 1]
        index <<= QUANT_BITS
        index |= q[..., 2]
        seen = np.zeros(1 << 3 * QUANT_BITS, bool)
        seen[index.ravel()] = True
        present = np.flatnonzero(seen)
        codes = np.column_stack(
            [present >> 2 * QUANT_BITS, (present >> QUANT_BITS) & 63, present & 63]
        )
        lut = np.zeros(1 << 3 * QUANT_BITS, np.uint8)
        lut[present] = self.classify_yuv((codes + 0.5) * (1 << shift))
        return lut[index]


def _gaussian(x: Array) -> tuple[Array, Array] | None:
    """Mean and covariance of ``x`` (integer grey levels 0–255, as floats) after trimming
    points beyond 3σ of the median, σ from the median absolute deviation [ours]."""
    if len(x) < 8:
        return None
    xi = x.astype(np.intp)
    med = _channel_medians(xi, 256) / 2  # order statistics of integers, by counting
    dev2 = np.abs(2 * xi - np.rint(2 * med).astype(np.intp))  # twice |x − med|: integers
    mad = 1.4826 * _channel_medians(dev2, 511) / 4 + 2.0
    within = dev2 < 6 * mad
    x = x[within[:, 0] & within[:, 1] & within[:, 2]]  # all three channels (faster than np.all)
    if len(x) < 8:
        return None
    mean = x.mean(axis=0)
    d = x - mean
    return mean, d.T @ d / (len(x) - 1) + 4.0 * np.eye(3)


def _channel_medians(xi: NDArray[np.intp], levels: int) -> Array:
    """Twice the median of each column of non-negative integers below ``levels`` (twice: the
    mean of the two middle values of an even count is a half-integer)."""
    n, c = xi.shape
    counts = np.bincount((xi + levels * np.arange(c)).ravel(), minlength=c * levels)
    below = np.cumsum(counts.reshape(c, levels), axis=1)
    lo = np.sum(below <= (n - 1) // 2, axis=1)  # the ((n − 1) // 2)-th and (n // 2)-th values
    hi = np.sum(below <= n // 2, axis=1)
    return np.asarray(lo + hi, float)


def fit_colours(
    yuv: NDArray[np.uint8], seed: Seed, offset: tuple[int, int] = (0, 0), max_per_class: int = 1500
) -> PhotoColours:
    """Fit the photo's Gaussians from the seed's geometry and one EM step (module docstring).

    Args:
        yuv: the face's region of the photo, YUV ``uint8``.
        seed: the seed ellipse in the photo's pixels.
        offset: (x, y) of the region's corner in the photo.
        max_per_class: pixels per class used (an even subsample).

    Raises:
        TargetNotFound: a ring colour has (almost) no pixels where the seed puts it.
    """
    h, w = yuv.shape[:2]
    step = max(1, int(np.sqrt(h * w / (8 * max_per_class))))
    vv, uu = np.mgrid[0:h:step, 0:w:step]
    r = seed.radius(uu + float(offset[0]), vv + float(offset[1]))
    px = yuv[::step, ::step].reshape(-1, 3).astype(float)
    r = r.ravel()
    classes, means, covs = [], [], []
    bands = [*RING_BANDS, BACKGROUND_BAND]
    for cls, (lo, hi) in zip((1, 2, 3, 4, 5, OTHER), bands, strict=True):
        sel = px[(r >= lo) & (r < hi)]
        g = _gaussian(sel[:: max(1, len(sel) // max_per_class)])
        if g is None:
            if cls == OTHER:
                continue
            raise TargetNotFound(f"no archery face in the image: ring colour {cls} has no pixels")
        classes.append(cls)
        means.append(g[0])
        covs.append(g[1])
    model = PhotoColours(np.array(classes), np.array(means), np.array(covs))
    near = px[r < 1.0]
    near = near[:: max(1, len(near) // (5 * max_per_class))]
    got = model.classify_yuv(near)  # one EM step over the face's pixels (hard assignment)
    for i, cls in enumerate(model.classes):
        if cls == OTHER:
            continue
        g = _gaussian(near[got == cls])
        if g is not None:
            model.means[i], model.covariances[i] = g
    # White paper around the face is the white ring's colour: no separate background then.
    keep = np.ones(len(model.classes), bool)
    if OTHER in model.classes:
        b, wi = (
            int(np.flatnonzero(model.classes == OTHER)[0]),
            int(np.flatnonzero(model.classes == 5)[0]),
        )
        d = model.means[b] - model.means[wi]
        if d @ np.linalg.solve(model.covariances[wi], d) < OUTLIER_CHI2:
            keep[b] = False
    return PhotoColours(model.classes[keep], model.means[keep], model.covariances[keep])
