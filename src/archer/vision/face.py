"""The face's rings and the perspective that maps the image onto the target plane.

1. For each ring colour k = 1..5 (gold … white) the region of colours ≤ k is an image of the disc
   of radius 0.2·k·R; the outline of its large pieces is that disc's ellipse. Only outline
   points with colour k just inside and colour k + 1 just outside are kept (the rest are
   occlusions, scoring lines or the white ring merging into white paper).
2. The image → plane map G (rows g₁, g₂, g₃) sends every outline point p of disc k to radius
   0.2·k: with M = g₁g₁ᵀ + g₂g₂ᵀ and L = g₃g₃ᵀ this is pᵀ M p − r_k² pᵀ L p = 0, linear in (M, L):
   solved by linear least squares (Hartley-normalised points) with trimming of outliers, then
   refined by Gauss–Newton on the geometric residual. At least three rings are needed;
   when the fit fails the outermost outline is dropped and the fit tried again.
3. G is fixed up to a rotation of the plane (:func:`orient`): the plane's vertical is the image's
   vertical through the principal point turned by the camera's roll.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from archer._validation import Array
from archer.vision.errors import TargetNotFound


def _outline(mask: NDArray[np.uint8], keep: float = 0.2) -> tuple[Array, Array, float]:
    """Points of the outer outlines of ``mask`` (every piece of at least ``keep`` times the
    largest's area: a shaft across a ring may cut it in two), their outward normals (away from
    the largest piece's centre), and the largest piece's area."""
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return np.zeros((0, 2)), np.zeros((0, 2)), 0.0
    areas = np.array([cv2.contourArea(c) for c in contours])
    centre = contours[int(np.argmax(areas))][:, 0, :].mean(axis=0)
    pts_all, normals = [], []
    for contour, area in zip(contours, areas, strict=True):
        if area < keep * areas.max() or len(contour) < 8:
            continue
        pts = contour[:, 0, :].astype(float)
        tangent = np.roll(pts, -2, axis=0) - np.roll(pts, 2, axis=0)
        normal = np.column_stack([tangent[:, 1], -tangent[:, 0]])
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-9)
        normal *= np.sign(np.sum(normal * (pts - centre), axis=1, keepdims=True))
        pts_all.append(pts)
        normals.append(normal)
    if not pts_all:
        return np.zeros((0, 2)), np.zeros((0, 2)), float(areas.max())
    return np.vstack(pts_all), np.vstack(normals), float(areas.max())


def _class_at(classes: NDArray[np.uint8], pts: Array) -> NDArray[np.uint8]:
    h, w = classes.shape
    u = np.clip(np.rint(pts[:, 0]).astype(int), 0, w - 1)
    v = np.clip(np.rint(pts[:, 1]).astype(int), 0, h - 1)
    return classes[v, u]


def _probe(
    classes: NDArray[np.uint8], pts: Array, normal: Array, probe: float
) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
    """The classes ``probe`` and ``2 probe`` inwards (rows 0, 1 of the first array) and
    outwards (the second) of each point along its normal: a blurred or subsampled colour edge
    is wide."""
    steps = np.array([-probe, -2 * probe, probe, 2 * probe])
    at = pts[None] + steps[:, None, None] * normal[None]
    seen = _class_at(classes, at.reshape(-1, 2)).reshape(4, len(pts))
    return seen[:2], seen[2:]


def ring_outlines(
    classes: NDArray[np.uint8],
    face_px: float,
    offset: Array,
    max_points: int = 120,
    image: NDArray[np.uint8] | None = None,
) -> list[tuple[float, Array]]:
    """Edge points of the discs of colours ≤ k (k = 1..5) with their radii in face radii.

    ``classes`` is the class map of the face's region, whose corner is ``offset`` (x, y) in the
    photo, and ``face_px`` the face radius in pixels, roughly. Only points with colour k just
    inside and colour k + 1 (anything but a ring colour past white) just outside, a probe of
    3 % of the face radius (3 pixels at least) or twice that away along the normal, are kept:
    edges against the shaft, the fletching, the tip or a scoring line are occlusions, not
    rings. A 5×5 median filter first removes thin lines and specks from the class map. Contour
    pixels
    lie half a pixel inside the edge, so every point is moved half a pixel outwards. At most
    about ``max_points`` evenly spaced points are kept per ring.
    """
    probe = max(3.0, 0.03 * face_px)
    smooth = np.asarray(cv2.medianBlur(classes, 5), np.uint8)  # thin lines and specks go
    ring = (smooth >= 1) & (smooth <= 5)
    out = []
    for k in range(1, 6):
        pts, normal, area = _outline((ring & (smooth <= k)).astype(np.uint8))
        if area <= 30:
            continue
        within, beyond = _probe(classes, pts, normal, probe)
        inside = (within == k).any(axis=0)
        outside = (beyond == k + 1 if k < 5 else (beyond == 0) | (beyond > 5)).any(axis=0)
        pts, normal = pts[inside & outside], normal[inside & outside]
        if len(pts) < 12:
            continue
        every = max(1, len(pts) // max_points)  # refined one by one: thin out first
        pts, normal = pts[::every], normal[::every]
        pts = pts + 0.5 * normal if image is None else refine_edges(image, pts, normal, probe)
        out.append((0.2 * k, pts + offset))
    return out


def refine_edges(image: NDArray[np.uint8], pts: Array, normal: Array, reach: float) -> Array:
    """Move each outline point along its normal onto the colour edge, to a fraction of a pixel.

    The colour profile x(t) along the normal (bilinear, t ∈ [−reach, reach]) runs from A (its
    inner end) to B (its outer end); the edge is where the projection (x − A)·(B − A)/‖B − A‖²
    first reaches ½, interpolated linearly [ours]. Points whose ends differ by less than 20 grey
    levels keep the contour's position plus half a pixel.
    """
    if not len(pts):
        return pts
    steps = np.arange(-np.ceil(reach), np.ceil(reach) + 1)
    pos = pts[:, None, :] + steps[None, :, None] * normal[:, None, :]
    prof = cv2.remap(
        image, pos[..., 0].astype(np.float32), pos[..., 1].astype(np.float32), cv2.INTER_LINEAR
    ).astype(float)  # (n, T, 3)
    a, b = prof[:, :2].mean(axis=1), prof[:, -2:].mean(axis=1)
    d = b - a
    norm2 = np.sum(d * d, axis=1)
    frac = np.einsum("ntc,nc->nt", prof - a[:, None], d) / np.maximum(norm2, 1e-9)[:, None]
    above = frac >= 0.5
    first = np.argmax(above, axis=1)
    ok = (norm2 > 400) & above.any(axis=1) & (first > 0)
    i = np.clip(first, 1, len(steps) - 1)
    rows = np.arange(len(pts))
    f0, f1 = frac[rows, i - 1], frac[rows, i]
    t = steps[i - 1] + (0.5 - f0) / np.maximum(f1 - f0, 1e-9)
    out = pts + 0.5 * normal
    out[ok] = pts[ok] + t[ok, None] * normal[ok]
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
    quad = np.column_stack([x * x, 2 * x * y, y * y, 2 * x * w, 2 * y * w, w * w])
    rows = np.column_stack([quad, -(radii**2)[:, None] * quad]) / radii[:, None]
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


def _jacobian(g: Array, ph: Array) -> Array:
    """d(residual)/d(g) row by row: with q = G p, ρ = ‖(q₁, q₂)‖ and r = ρ/|q₃|,
    ∂r/∂g₁ = q₁/(ρ|q₃|) p, ∂r/∂g₂ = q₂/(ρ|q₃|) p, ∂r/∂g₃ = −sign(q₃) ρ/q₃² p."""
    q = ph @ g.T
    rho = np.maximum(np.hypot(q[:, 0], q[:, 1]), 1e-12)
    a = np.abs(q[:, 2])
    coef = np.column_stack(
        [q[:, 0] / (rho * a), q[:, 1] / (rho * a), -np.sign(q[:, 2]) * rho / a**2]
    )
    return (coef[:, :, None] * ph[:, None, :]).reshape(len(ph), 9)


def refine_fit(
    g: Array, ph: Array, radii: Array, max_iter: int = 30, tol: float = 1e-10
) -> tuple[Array, Array]:
    """Minimise Σ (‖(q₁, q₂)‖/|q₃| − r)² over G (q = G p) from the linear fit, and return G
    and the residuals.

    Gauss–Newton: the step δ = −J⁺ r (least squares through the SVD, whose minimum-norm step
    leaves G's free scale alone), halved until the sum of squares does not grow; stops when
    ‖δ‖ < ``tol`` ‖G‖ [ours; a small dense problem, 9 unknowns].
    """
    v = (g / np.linalg.norm(g)).ravel()
    res = _residuals(v.reshape(3, 3), ph, radii)
    cost = float(res @ res)
    for _ in range(max_iter):
        step = np.linalg.lstsq(_jacobian(v.reshape(3, 3), ph), -res, rcond=1e-10)[0]
        t = 1.0
        for _ in range(12):
            trial = v + t * step
            trial /= np.linalg.norm(trial)
            res_t = _residuals(trial.reshape(3, 3), ph, radii)
            if float(res_t @ res_t) <= cost:
                break
            t /= 2
        else:
            break  # no step lowers the cost: at the minimum to rounding
        moved = float(np.linalg.norm(trial - v))
        v, res, cost = trial, res_t, float(res_t @ res_t)
        if moved < tol:
            break
    return v.reshape(3, 3), res


def fit_face(
    outlines: list[tuple[float, Array]], min_rings: int = 3, max_rms: float = 0.02
) -> tuple[Array, float, int]:
    """The image → plane map G (in face radii), the RMS of the kept points, the rings used.

    Raises:
        TargetNotFound: fewer than ``min_rings`` outlines fit concentric circles.
    """
    if len(outlines) < min_rings:
        raise TargetNotFound(
            f"no archery face in the image: {len(outlines)} ring outline(s) found, "
            f"{min_rings} needed"
        )
    pts = np.concatenate([p for _, p in outlines])
    ring = np.concatenate([np.full(len(p), i) for i, (_, p) in enumerate(outlines)])
    radii = np.concatenate([np.full(len(p), r) for r, p in outlines])
    norm = _normaliser(pts)
    ph = np.column_stack([pts, np.ones(len(pts))]) @ norm.T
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
    if used < min_rings:
        raise TargetNotFound(
            f"no archery face in the image: only {used} ring outline(s) fit concentric circles"
        )
    g, fun = refine_fit(g, ph[keep], radii[keep])
    rms = float(np.sqrt(np.mean(fun**2)))
    if rms > max_rms:
        raise TargetNotFound(
            f"no archery face in the image: the ring outlines miss concentric circles by "
            f"{rms:.3f} face radii RMS (at most {max_rms} accepted)"
        )
    g = g @ norm
    return g / np.linalg.norm(g), rms, used


def fit_face_dropping_outermost(
    outlines: list[tuple[float, Array]], min_rings: int = 3, max_rms: float = 0.02
) -> tuple[Array, float, int]:
    """:func:`fit_face`, and again without the outermost outline if that fails (a white ring
    merging into white paper, a scoring line on the face's edge)."""
    try:
        return fit_face(outlines, min_rings, max_rms)
    except TargetNotFound:
        if len(outlines) <= min_rings:
            raise
        return fit_face(outlines[:-1], min_rings, max_rms)


def vertical_line(principal: Array, roll_deg: float) -> Array:
    """The image line (homogeneous) on which the world's vertical vanishing point lies.

    Through the principal point (cx, cy) in the direction (sin ρ, cos ρ) for a camera rolled by
    ρ (:class:`archer.vision.render.Camera`): cos ρ (u − cx) − sin ρ (v − cy) = 0.
    """
    c, s = np.cos(np.radians(roll_deg)), np.sin(np.radians(roll_deg))
    cx, cy = principal
    return np.array([c, -s, -c * cx + s * cy])


def orient(g: Array, principal: Array, roll_deg: float = 0.0) -> Array:
    """Rotate/mirror G's plane axes to (lateral = image left, vertical = up).

    The plane's vertical direction has its vanishing point where the vanishing line g₃ meets
    :func:`vertical_line`; lateral is perpendicular to it.
    """
    v_up = np.cross(g[2], vertical_line(principal, roll_deg))
    up = g[:2] @ v_up
    centre_px = to_pixel(np.linalg.solve(g, np.array([0.0, 0.0, 1.0])))

    def plane(p: Array) -> Array:
        q = g @ np.array([p[0], p[1], 1.0])
        return q[:2] / q[2]

    step = 5.0
    a = np.radians(roll_deg)
    down_img = np.array([-np.sin(a), np.cos(a)])  # the image's "down" turned by the roll
    if up @ (plane(centre_px - step * down_img) - plane(centre_px)) < 0:
        up = -up
    up /= np.linalg.norm(up)
    lateral = np.array([-up[1], up[0]])
    left_img = np.array([-np.cos(a), -np.sin(a)])
    if lateral @ (plane(centre_px + step * left_img) - plane(centre_px)) < 0:
        lateral = -lateral
    return np.vstack([lateral @ g[:2], up @ g[:2], g[2]])


def rotate_plane(g: Array, angle_deg: float) -> Array:
    """G followed by a rotation of the plane by ``angle_deg`` (counter-clockwise)."""
    c, s = np.cos(np.radians(angle_deg)), np.sin(np.radians(angle_deg))
    return np.vstack([c * g[0] - s * g[1], s * g[0] + c * g[1], g[2]])


def to_pixel(ph: Array) -> Array:
    """Pixel (u, v) of a homogeneous image point."""
    return np.asarray(ph[:2] / ph[2], float)


# Points mapped per matrix product: OpenBLAS runs a product this small on one thread (a larger
# one on several, whose start-up costs tens of milliseconds on a busy machine); the products'
# values are the same either way [ours].
PLANE_CHUNK = 32768


def to_plane(g: Array, pts: Array) -> Array:
    """Plane coordinates of pixels ``(n, 2)`` through the map ``g``."""
    pts = np.asarray(pts, float)
    q = np.empty((len(pts), 3))
    for i in range(0, len(pts), PLANE_CHUNK):
        np.matmul(pts[i : i + PLANE_CHUNK], g[:, :2].T, out=q[i : i + PLANE_CHUNK])
    q += g[:, 2]
    return q[:, :2] / q[:, 2:]
