"""Find the face and the arrow tip in a photo and return the hit in metres on the target plane.

Pipeline (after [RAS13 §7.4]; the geometry is ours):

1. Classify every pixel with the colour models (:mod:`archer.vision.colour`).
2. Around the gold-red-blue region (the face's chromatic part, which locates it), for each ring
   colour k = 1..5 (gold … white) take the region of colours ≤ k: an image of the disc of radius
   0.2·k·R. Closing and opening with a disc kernel fill the notches the shaft cuts and remove the
   spurs it adds; the outline of the largest region is that disc's ellipse. Only outline points
   with colour k just inside and colour k + 1 just outside are kept (the rest are occlusions).
3. Undo the perspective: find the image → plane map G (rows g₁, g₂, g₃) such that every outline
   point p of disc k satisfies ‖(g₁·p, g₂·p)‖ / (g₃·p) = 0.2·k. Writing M = g₁g₁ᵀ + g₂g₂ᵀ and
   L = g₃g₃ᵀ this is pᵀ M p − r_k² pᵀ L p = 0, linear in (M, L): solved by linear least squares
   (Hartley-normalised points) with trimming of outliers, then refined by Levenberg–Marquardt
   on the geometric residual. At least three rings are needed. G is fixed up to a
   rotation of the plane; it is set so that the plane's vertical is the image's vertical through
   the principal point (a level camera: its vertical vanishing point lies on the column u = cx).
4. The tip: the blob of tip-coloured pixels; its convex hull mapped to the plane gives its centre
   (the hull undoes the notch the shaft cuts), and its area checks that it is a tip.
5. Hit = tip centre in (lateral, vertical) metres, scaled by the known face diameter.

+lateral is the archer's left, +vertical is up (:mod:`archer.vision.render`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from archer._validation import Array, positive
from archer.vision.colour import ColourModel, default_model
from archer.vision.errors import (
    ArrowNotFound,
    ArrowOffFace,
    BlankImage,
    ImageError,
    MultipleArrows,
    TargetNotFound,
)
from archer.vision.render import TIP


@dataclass(frozen=True)
class DetectorConfig:
    """What the detector knows of the scene, and its tolerances.

    Attributes:
        face_diameter: outer diameter of the face, metres (the scale of every hit; 0.5 m,
            [CE Fig. 4]).
        tip_diameter: diameter of the coloured arrow tip, metres (to tell a tip from a speck).
        max_radius: hits farther than this from the centre raise :class:`ArrowOffFace`;
            ``None`` means the face radius. A larger value measures arrows on the boss around
            the face by extending the plane's perspective map beyond the rings [ours].
        min_rings: ring outlines needed for the perspective fit (3 at least: two concentric
            circles leave the scale along the pencil free).
        max_ring_rms: largest RMS distance of the kept outline points to their circles, as a
            fraction of the face radius, for a face to count as found.
        tip_area_range: accepted area of a tip blob on the plane, relative to the tip's disc.
        low_confidence: detections below this confidence are flagged as unreliable.
    """

    face_diameter: float = 0.5
    tip_diameter: float = 0.03
    max_radius: float | None = None
    min_rings: int = 3
    max_ring_rms: float = 0.02
    tip_area_range: tuple[float, float] = (0.3, 3.0)
    low_confidence: float = 0.5

    def __post_init__(self) -> None:
        positive(self.face_diameter, "face_diameter")
        positive(self.tip_diameter, "tip_diameter")
        if self.max_radius is not None:
            positive(self.max_radius, "max_radius")
        if not 3 <= self.min_rings <= 5:
            raise ValueError(f"min_rings must be 3, 4 or 5, got {self.min_rings}")
        positive(self.max_ring_rms, "max_ring_rms")
        lo, hi = self.tip_area_range
        if not 0 < lo < 1 < hi:
            raise ValueError(f"tip_area_range must satisfy 0 < low < 1 < high, got {(lo, hi)}")
        if not 0 < self.low_confidence < 1:
            raise ValueError(f"low_confidence must lie in (0, 1), got {self.low_confidence}")

    @property
    def face_radius(self) -> float:
        """R, metres."""
        return self.face_diameter / 2

    @property
    def accept_radius(self) -> float:
        """Largest accepted hit distance from the centre, metres."""
        return self.max_radius if self.max_radius is not None else self.face_radius


@dataclass(frozen=True, eq=False)  # array fields: compare by identity
class Detection:
    """A detected hit.

    Attributes:
        hit: (lateral, vertical) offset of the tip from the face centre, metres.
        confidence: in (0, 1]; below ``low_confidence`` of the config the result is unreliable.
        reliable: ``confidence >= low_confidence``.
        centre_px: the face centre in the image (u, v).
        tip_px: the tip centre in the image (u, v).
        image_to_plane: homography from pixels (u, v, 1) to (lateral, vertical, 1) metres.
        rings: how many ring outlines the fit used (3–5).
        ring_rms: RMS distance of the kept outline points to their circles, metres.
        tip_area_ratio: the tip blob's area on the plane over the tip disc's area.
    """

    hit: Array
    confidence: float
    reliable: bool
    centre_px: Array
    tip_px: Array
    image_to_plane: Array
    rings: int
    ring_rms: float
    tip_area_ratio: float

    @property
    def distance(self) -> float:
        """Distance of the hit from the centre, metres."""
        return float(np.hypot(*self.hit))


# ---------------------------------------------------------------------------------- image input
def read_image(path: str | Path) -> NDArray[np.uint8]:
    """Read a colour photo as BGR ``uint8``.

    Raises:
        FileNotFoundError: no such file.
        ImageError: the file is empty or not an image OpenCV can decode.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no such image file: {path}")
    data = np.fromfile(path, dtype=np.uint8)
    if data.size == 0:
        raise ImageError(f"{path} is empty (0 bytes)")
    image = cv2.imdecode(data, cv2.IMREAD_COLOR)
    if image is None:
        raise ImageError(f"{path} is not an image OpenCV can read")
    return np.asarray(image, np.uint8)


def check_image(image: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """Return ``image`` as a BGR ``uint8`` array, or raise a clear error.

    Raises:
        ImageError: not a 3-channel (or BGRA) ``uint8`` array of at least 16×16 pixels.
        BlankImage: (nearly) one grey level everywhere, e.g. an all-black frame.
    """
    arr = np.asarray(image)
    if arr.dtype != np.uint8:
        raise ImageError(f"the image must be uint8, got {arr.dtype}")
    if arr.ndim == 3 and arr.shape[2] == 4:
        arr = np.asarray(cv2.cvtColor(arr, cv2.COLOR_BGRA2BGR), np.uint8)
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise ImageError(f"the image must be a colour image (h, w, 3), got shape {arr.shape}")
    if min(arr.shape[:2]) < 16:
        raise ImageError(f"the image is too small: {arr.shape[1]}×{arr.shape[0]} pixels")
    grey = cv2.cvtColor(arr, cv2.COLOR_BGR2GRAY)
    lo, hi = np.percentile(grey[::4, ::4], [1, 99])
    if hi - lo < 8:
        what = "all black" if hi < 16 else f"one flat grey level ≈ {np.median(grey):.0f}"
        raise BlankImage(f"the image is blank ({what}): no target to find")
    return np.ascontiguousarray(arr)


# ---------------------------------------------------------------------------------- face
def _outline(mask: NDArray[np.uint8]) -> tuple[Array, Array, float]:
    """Points of the largest outer outline of ``mask``, their outward normals, and its area."""
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return np.zeros((0, 2)), np.zeros((0, 2)), 0.0
    best = max(contours, key=cv2.contourArea)
    area = float(cv2.contourArea(best))
    pts = best[:, 0, :].astype(float)
    if len(pts) < 8:
        return np.zeros((0, 2)), np.zeros((0, 2)), area
    tangent = np.roll(pts, -2, axis=0) - np.roll(pts, 2, axis=0)
    normal = np.c_[tangent[:, 1], -tangent[:, 0]]
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-9)
    normal *= np.sign(np.sum(normal * (pts - pts.mean(axis=0)), axis=1, keepdims=True))
    return pts, normal, area


def _class_at(classes: NDArray[np.uint8], pts: Array) -> NDArray[np.uint8]:
    h, w = classes.shape
    u = np.clip(np.rint(pts[:, 0]).astype(int), 0, w - 1)
    v = np.clip(np.rint(pts[:, 1]).astype(int), 0, h - 1)
    return classes[v, u]


def ring_outlines(
    classes: NDArray[np.uint8], probe: float = 3.0, max_points: int = 200
) -> list[tuple[float, Array]]:
    """Edge points of the discs of colours ≤ k (k = 1..5) with their radii in face radii.

    Only points with colour k just inside and colour k + 1 (background past white) just
    outside, ``probe`` pixels away along the normal, are kept: edges against the shaft, the
    fletching or the tip are occlusions, not rings. Contour pixels lie half a pixel inside the
    edge, so every point is moved half a pixel outwards. At most about ``max_points`` evenly
    spaced points are kept per ring.
    """
    # Gold, red and blue are the face's chromatic colours: their disc (0.6 R) locates the face.
    inner = ((classes >= 1) & (classes <= 3)).astype(np.uint8)
    contours, _ = cv2.findContours(inner, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        raise TargetNotFound("no archery face in the image: no gold, red or blue region")
    x, y, w, h = cv2.boundingRect(max(contours, key=cv2.contourArea))
    pad = int(0.5 * max(w, h)) + 8  # the face is 1/0.6 times that disc
    x0, y0 = max(x - pad, 0), max(y - pad, 0)
    classes = classes[y0 : y + h + pad, x0 : x + w + pad]  # work on the face's region only
    offset = np.array([x0, y0], float)
    raw = [((classes >= 1) & (classes <= k)).astype(np.uint8) for k in range(1, 6)]
    areas = [_outline(m)[2] for m in raw]
    sizes = [np.sqrt(a / np.pi) / (0.2 * k) for k, a in enumerate(areas, 1) if a > 20]
    if not sizes:
        raise TargetNotFound("no archery face in the image: none of its ring colours found")
    face_px = float(np.median(sizes))  # face radius in pixels, roughly
    size = int(np.clip(2 * round(0.04 * face_px) + 1, 3, 41))
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
    out = []
    for k, mask in enumerate(raw, 1):
        closed = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, kernel)
        pts, normal, area = _outline(np.asarray(cv2.morphologyEx(closed, cv2.MORPH_OPEN, kernel)))
        if area <= 30:
            continue
        inside = _class_at(classes, pts - probe * normal) == k
        outside = _class_at(classes, pts + probe * normal) == (k + 1 if k < 5 else 0)
        pts = pts[inside & outside] + 0.5 * normal[inside & outside]
        if len(pts) >= 12:
            out.append((0.2 * k, pts[:: max(1, len(pts) // max_points)] + offset))
    return out


def _normaliser(pts: Array) -> Array:
    """Similarity taking points to zero mean and unit RMS radius (Hartley normalisation)."""
    mean = pts.mean(axis=0)
    scale = 1.0 / max(np.sqrt(np.mean(np.sum((pts - mean) ** 2, axis=1))), 1e-9)
    return np.array([[scale, 0, -scale * mean[0]], [0, scale, -scale * mean[1]], [0, 0, 1]])


def _sym(c: Array) -> Array:
    a, b, cc, d, e, f = c
    return np.array([[a, b, d], [b, cc, e], [d, e, f]])


def linear_face_fit(ph: Array, radii: Array) -> Array:
    """G from pᵀMp − r²pᵀLp = 0 over homogeneous points ``ph`` (n, 3); see the module docstring."""
    x, y, w = ph.T
    quad = np.c_[x * x, 2 * x * y, y * y, 2 * x * w, 2 * y * w, w * w]
    rows = np.c_[quad, -(radii**2)[:, None] * quad] / radii[:, None]
    sol = np.linalg.eigh(rows.T @ rows)[1][:, 0]  # the least-squares null vector
    m, lmat = _sym(sol[:6]), _sym(sol[6:])
    lv, lvec = np.linalg.eigh(lmat)
    i = int(np.argmax(np.abs(lv)))
    if lv[i] < 0:
        m, lv = -m, -lv
    g3 = np.sqrt(max(lv[i], 1e-12)) * lvec[:, i]
    mv, mvec = np.linalg.eigh(m)
    g1 = np.sqrt(max(mv[2], 1e-12)) * mvec[:, 2]
    g2 = np.sqrt(max(mv[1], 1e-12)) * mvec[:, 1]
    g = np.stack([g1, g2, g3])
    return g if np.mean(ph @ g3) > 0 else g * np.array([[1.0], [1.0], [-1.0]])


def _residuals(g: Array, ph: Array, radii: Array) -> Array:
    q = ph @ g.T
    return np.hypot(q[:, 0], q[:, 1]) / np.abs(q[:, 2]) - radii


def fit_face(
    outlines: list[tuple[float, Array]], config: DetectorConfig
) -> tuple[Array, float, int]:
    """The image → plane map G (in face radii), the RMS of the kept points, the rings used.

    Raises:
        TargetNotFound: fewer than ``min_rings`` outlines fit concentric circles.
    """
    if len(outlines) < config.min_rings:
        raise TargetNotFound(
            f"no archery face in the image: {len(outlines)} ring outline(s) found, "
            f"{config.min_rings} needed"
        )
    pts = np.concatenate([p for _, p in outlines])
    ring = np.concatenate([np.full(len(p), i) for i, (_, p) in enumerate(outlines)])
    radii = np.concatenate([np.full(len(p), r) for r, p in outlines])
    norm = _normaliser(pts)
    ph = np.c_[pts, np.ones(len(pts))] @ norm.T
    keep = radii < 0.9 if len({r for r, _ in outlines if r < 0.9}) >= 3 else radii > 0
    for _ in range(4):  # start from the coloured rings: the white one may merge with the boss
        g = linear_face_fit(ph[keep], radii[keep])
        res = np.abs(_residuals(g, ph, radii))
        sigma = 1.4826 * np.median(res[keep])
        keep = res < max(4 * sigma, 0.004)
        for i in range(len(outlines)):  # a ring mostly off its circle is not a ring
            if np.mean(keep[ring == i]) < 0.5:
                keep[ring == i] = False
        if keep.sum() < 12:
            raise TargetNotFound("no archery face in the image: no outline fits the rings")
    used = len(np.unique(ring[keep]))
    if used < config.min_rings:
        raise TargetNotFound(
            f"no archery face in the image: only {used} ring outline(s) fit concentric circles"
        )
    fit = least_squares(
        lambda v: _residuals(v.reshape(3, 3), ph[keep], radii[keep]),
        (g / np.linalg.norm(g)).ravel(),
        method="lm",
        xtol=1e-10,
    )
    g = fit.x.reshape(3, 3)
    rms = float(np.sqrt(np.mean(fit.fun**2)))
    if rms > config.max_ring_rms:
        raise TargetNotFound(
            f"no archery face in the image: the ring outlines miss concentric circles by "
            f"{rms:.3f} face radii RMS (at most {config.max_ring_rms} accepted)"
        )
    g = g @ norm
    return g / np.linalg.norm(g), rms, used


def orient(g: Array, width: int, height: int) -> Array:
    """Rotate/mirror G's plane axes to (lateral = image left, vertical = up), level camera.

    The plane's vertical direction has its vanishing point where the vanishing line g₃ meets
    the column u = cx through the principal point (zero roll); lateral is perpendicular to it.
    """
    cx = (width - 1) / 2
    v_up = np.cross(g[2], np.array([1.0, 0.0, -cx]))
    up = g[:2] @ v_up
    centre_px = _to_pixel(np.linalg.solve(g, np.array([0.0, 0.0, 1.0])))

    def plane(p: Array) -> Array:
        q = g @ np.array([p[0], p[1], 1.0])
        return q[:2] / q[2]

    step = 0.02 * min(width, height)
    if up @ plane(centre_px + np.array([0.0, -step])) < 0:
        up = -up
    up /= np.linalg.norm(up)
    lateral = np.array([-up[1], up[0]])
    if lateral @ plane(centre_px + np.array([-step, 0.0])) < 0:
        lateral = -lateral
    return np.vstack([lateral @ g[:2], up @ g[:2], g[2]])


def _to_pixel(ph: Array) -> Array:
    return np.asarray(ph[:2] / ph[2], float)


def _to_plane(g: Array, pts: Array) -> Array:
    q = np.c_[pts, np.ones(len(pts))] @ g.T
    return q[:, :2] / q[:, 2:]


# ---------------------------------------------------------------------------------- tip
def _polygon(points: Array) -> tuple[float, Array]:
    """Area and centroid of a simple polygon (shoelace)."""
    x, y = points.T
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = cross.sum() / 2
    if abs(area) < 1e-15:
        return 0.0, points.mean(axis=0)
    cxy = np.array([((x + xn) * cross).sum(), ((y + yn) * cross).sum()]) / (6 * area)
    return float(abs(area)), cxy


def find_tips(
    classes: NDArray[np.uint8], g_m: Array, config: DetectorConfig
) -> list[tuple[Array, float]]:
    """Tip-sized blobs as (centre on the plane in metres, area ratio to the tip's disc).

    Blobs closer than a tip diameter on the plane are one tip (a shaft or fletching drawn
    across it may cut it in two); the convex hull of their pixels is measured.
    """
    mask = (classes == TIP).astype(np.uint8)
    cross = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))  # symmetric: no shift
    mask = np.asarray(cv2.morphologyEx(mask, cv2.MORPH_OPEN, cross), np.uint8)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    groups: list[tuple[Array, Array]] = []  # (plane centre, image points)
    for contour in contours:
        pts = contour[:, 0, :].astype(float)
        centre = _to_plane(g_m, pts).mean(axis=0)
        for i, (c, p) in enumerate(groups):
            if np.hypot(*(c - centre)) < config.tip_diameter:
                groups[i] = (c, np.vstack([p, pts]))
                break
        else:
            groups.append((centre, pts))
    disc = np.pi * (config.tip_diameter / 2) ** 2
    lo, hi = config.tip_area_range
    tips, largest = [], 0.0
    for _, pts in groups:
        hull = cv2.convexHull(pts.astype(np.float32))[:, 0, :].astype(float)
        if len(hull) < 3:
            continue
        area, centre = _polygon(_to_plane(g_m, hull))
        largest = max(largest, area / disc)
        if lo <= area / disc <= hi:
            tips.append((centre, area / disc))
    if not tips:
        if contours:
            raise ArrowNotFound(
                f"no arrow tip found: tip-coloured blobs exist, but none has a tip's size "
                f"(largest {largest:.2f}× the tip's area, {lo}–{hi}× accepted)"
            )
        raise ArrowNotFound("no arrow tip found in the image")
    return tips


# ---------------------------------------------------------------------------------- together
def detect(
    image: NDArray[np.uint8],
    model: ColourModel | None = None,
    config: DetectorConfig | None = None,
) -> Detection:
    """Detect the hit of the arrow in ``image`` (BGR ``uint8``).

    Raises:
        ImageError: not a usable colour image.
        BlankImage: a blank frame.
        TargetNotFound: no face found.
        ArrowNotFound: no arrow tip on the image.
        MultipleArrows: more than one tip-sized blob.
        ArrowOffFace: the tip is farther than ``config.accept_radius`` from the centre.
    """
    config = config or DetectorConfig()
    model = model or default_model()
    img = check_image(image)
    h, w = img.shape[:2]
    classes = model.classify(img)
    g, rms, rings = fit_face(ring_outlines(classes), config)
    g = orient(g, w, h)
    g_m = np.diag([config.face_radius, config.face_radius, 1.0]) @ g
    tips = find_tips(classes, g_m, config)
    if len(tips) > 1:
        where = ", ".join(f"({c[0]:+.3f}, {c[1]:+.3f})" for c, _ in tips)
        raise MultipleArrows(f"{len(tips)} arrow tips found, at {where} m; expected one")
    hit, ratio = tips[0]
    radius = float(np.hypot(*hit))
    if radius > config.accept_radius:
        raise ArrowOffFace(radius, config.accept_radius)
    confidence = confidence_score(rms, ratio)
    inv = np.linalg.inv(g_m)
    return Detection(
        hit=hit,
        confidence=confidence,
        reliable=confidence >= config.low_confidence,
        centre_px=_to_pixel(inv @ [0.0, 0.0, 1.0]),
        tip_px=_to_pixel(inv @ [hit[0], hit[1], 1.0]),
        image_to_plane=g_m / np.linalg.norm(g_m),
        rings=rings,
        ring_rms=rms * config.face_radius,
        tip_area_ratio=ratio,
    )


def confidence_score(ring_rms: float, tip_area_ratio: float) -> float:
    """Confidence in (0, 1] from the ring fit's RMS (face radii) and the tip's area ratio [ours].

    exp(−(rms/0.015)²) · exp(−(ln(ratio/0.75)/0.8)²). Scales from the renderer's images: a good
    fit leaves an RMS of about 0.005 face radii (about half a pixel), and a whole tip measures
    about 0.75 of its disc (its outline runs through the centres of its edge pixels and the shaft
    hides part of it). Confidence falls below 0.5 at an RMS of 0.0125 face radii, or a tip under
    0.39 or over 1.46 times its disc.
    """
    fit = (ring_rms / 0.015) ** 2
    tip = (np.log(tip_area_ratio / 0.75) / 0.8) ** 2
    return float(np.exp(-fit - tip))
