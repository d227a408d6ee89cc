"""Where the arrow is: its coloured tip on the face, or else where its shaft enters the face.

Tips are searched **on the face only** (within the accepted radius): green clutter around it,
pins or grass, is never a candidate. With the photo taken before this arrow was shot, only
what changed since then counts: the previous photo is mapped onto this one through the two
photos' ring fits and every candidate must lie where the two photos differ.

A candidate blob is a **tip** if, mapped to the plane, its convex hull (which undoes the notch
the shaft cuts) has about the tip disc's area and is round; a coloured blob that is not (a
coloured nock, seen off the plane and magnified by parallax, or end-on) is no tip. Without a tip
the hit is where the **shaft** enters the face (:func:`find_shaft_entry`).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from archer._validation import Array
from archer.vision.face import to_plane
from archer.vision.render import TIP


@dataclass(frozen=True)
class Blob:
    """A tip-coloured blob.

    Attributes:
        centre: centre of its hull on the plane, metres.
        area_ratio: hull area on the plane over the tip disc's area.
        roundness: minor over major axis of the hull on the plane (1: a disc).
        pixels: its contour points in the photo.
        width: the hull's least width on the plane, metres (4 √λ_min of its area moments: a
            disc's diameter).
        pixel: the side of one pixel on the plane there, metres.
    """

    centre: Array
    area_ratio: float
    roundness: float
    pixels: Array
    width: float = np.inf
    pixel: float = 0.0

    def is_tip(
        self,
        area_range: tuple[float, float],
        min_roundness: float,
        min_width: float = 0.0,
    ) -> bool:
        """Whether the blob has a flat tip's size and shape on the plane: its area, its
        roundness, and a width of at least ``min_width`` metres less one pixel (the rim of
        mixed colour lost to the classes)."""
        return (
            area_range[0] <= self.area_ratio <= area_range[1]
            and self.roundness >= min_roundness
            and self.width >= min_width - self.pixel
        )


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


def _width(points: Array) -> float:
    """Least width of a simple polygon: 4 √λ_min of its area's second central moments per unit
    area (a disc's diameter, an ellipse's minor axis)."""
    x, y = points.T
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = cross.sum() / 2
    if abs(area) < 1e-15:
        return 0.0
    cx, cy = ((x + xn) * cross).sum() / (6 * area), ((y + yn) * cross).sum() / (6 * area)
    ixx = ((x * x + x * xn + xn * xn) * cross).sum() / (12 * area) - cx * cx
    iyy = ((y * y + y * yn + yn * yn) * cross).sum() / (12 * area) - cy * cy
    ixy = ((x * yn + 2 * x * y + 2 * xn * yn + xn * y) * cross).sum() / (24 * area) - cx * cy
    return float(4 * np.sqrt(max(np.linalg.eigvalsh([[ixx, ixy], [ixy, iyy]])[0], 0.0)))


def _roundness(points: Array) -> float:
    """Ratio of the principal axes' spreads of a polygon's vertices (1 for a disc)."""
    if len(points) < 3:
        return 0.0
    ev = np.linalg.eigvalsh(np.cov((points - points.mean(axis=0)).T))
    return float(np.sqrt(max(ev[0], 0.0) / max(ev[1], 1e-30)))


# A pixel is a unit square: the hull of the squares, not of their centres, has the blob's area
# (the centres' hull of a disc d pixels across spans only d − 1) [ours].
PIXEL_CORNERS = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])


def _despeckle(mask: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """The pieces (8-connected) of ``mask`` that survive an opening by a 3×3 cross, whole.

    The opening removes specks and one-pixel lines; keeping the surviving pieces whole (not
    eroded) keeps a small tip's area, a few pixels across, from shrinking by its rim [ours].
    """
    cross = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))  # symmetric: no shift
    opened = cv2.morphologyEx(mask, cv2.MORPH_OPEN, cross)
    _, labels = cv2.connectedComponents(mask, connectivity=8)
    kept = np.zeros(int(labels.max()) + 1, np.uint8)
    kept[labels[opened > 0]] = 1
    kept[0] = 0
    return kept[labels]


def find_blobs(
    classes: NDArray[np.uint8],
    offset: Array,
    g_m: Array,
    tip_diameter: float,
    search_radius: float,
    new: NDArray[np.bool_] | None = None,
) -> list[Blob]:
    """Tip-coloured blobs within ``search_radius`` metres of the centre on the plane.

    ``classes`` is the class map of a region whose corner is ``offset`` in the photo. Blobs
    closer than a tip diameter on the plane are one (a shaft or vane drawn across a tip may cut
    it in two). With ``new`` (a mask of the region: where the photo changed since the previous
    one), only blobs mostly on changed pixels are kept.
    """
    contours, _ = cv2.findContours(
        _despeckle((classes == TIP).astype(np.uint8)), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE
    )
    groups: list[tuple[Array, Array]] = []  # (plane centre, image points)
    for contour in contours:
        pts = contour[:, 0, :].astype(float)
        if new is not None:
            inside = new[pts[:, 1].astype(int), pts[:, 0].astype(int)]
            if inside.mean() < 0.5:
                continue
        pts = pts + offset
        centre = to_plane(g_m, pts).mean(axis=0)
        if np.hypot(*centre) > search_radius:
            continue
        for i, (c, p) in enumerate(groups):
            if np.hypot(*(c - centre)) < tip_diameter:
                groups[i] = (c, np.vstack([p, pts]))
                break
        else:
            groups.append((centre, pts))
    disc = np.pi * (tip_diameter / 2) ** 2
    blobs = []
    for _, pts in groups:
        squares = (pts[:, None, :] + PIXEL_CORNERS[None]).reshape(-1, 2)
        hull = cv2.convexHull(squares.astype(np.float32))[:, 0, :].astype(float)
        if len(hull) < 3:
            continue
        plane = to_plane(g_m, hull)
        area, centre = _polygon(plane)
        pixel = float(np.sqrt(area / max(_polygon(hull)[0], 1e-9)))
        if np.hypot(*centre) <= search_radius:
            blobs.append(Blob(centre, area / disc, _roundness(plane), pts, _width(plane), pixel))
    return blobs


def changed(
    image: NDArray[np.uint8],
    previous: NDArray[np.uint8],
    previous_to_image: Array,
    box: tuple[int, int, int, int],
    threshold: float = 40.0,
) -> NDArray[np.bool_]:
    """Where ``image`` differs from ``previous`` mapped onto it, within ``box`` (x0, y0, x1, y1).

    A pixel has changed if any channel differs by more than ``threshold`` grey levels after both
    are smoothed a little (sensor noise and JPEG are not a change) [ours]; the mask is dilated by
    2 pixels so that a tip's edge counts with its inside.
    """
    x0, y0, x1, y1 = box
    shift = np.array([[1.0, 0, -x0], [0, 1.0, -y0], [0, 0, 1.0]])
    warped = cv2.warpPerspective(previous, shift @ previous_to_image, (x1 - x0, y1 - y0))
    a = cv2.GaussianBlur(image[y0:y1, x0:x1], (5, 5), 0).astype(np.int16)
    b = cv2.GaussianBlur(warped, (5, 5), 0).astype(np.int16)
    diff = (np.abs(a - b).max(axis=2) > threshold).astype(np.uint8)
    return np.asarray(cv2.dilate(diff, np.ones((5, 5), np.uint8)), bool)


@dataclass(frozen=True)
class Entry:
    """Where a shaft enters the face.

    Attributes:
        point: the entry point on the plane, metres.
        pixel: the entry point in the photo.
        other_end: the shaft's far end (nock side) in the photo.
        width_px: the shaft's width, pixels.
        reason: how the entry end was told from the nock end.
    """

    point: Array
    pixel: Array
    other_end: Array
    width_px: float
    reason: str


def anomalies(
    classes: NDArray[np.uint8], radius: Array, band: Array, face_radius: float
) -> NDArray[np.uint8]:
    """Pixels of the face whose class is not the ring colour their plane radius predicts.

    ``radius`` is each pixel's distance from the centre on the plane and ``band`` marks the
    pixels near a ring boundary (left out: the colours mix there). An arrow's shaft, vanes and
    nock are anomalies; a shaft of a ring's own colour is invisible on that ring.
    """
    predicted = np.clip(np.ceil(radius / (0.2 * face_radius)), 1, 5).astype(np.uint8)
    on_face = radius < 0.985 * face_radius
    return ((classes != predicted) & on_face & np.logical_not(band)).astype(np.uint8)


def _ends(
    mask: NDArray[np.uint8], line: Array, half: float, gap: float
) -> tuple[float, float, Array, Array]:
    """The longest run of ``mask`` along ``line`` (x0, y0, x1, y1) within ±``half`` pixels:
    its two ends (parameters in pixels along the unit direction), the direction and origin."""
    p0, p1 = line[:2], line[2:]
    u = (p1 - p0) / max(float(np.linalg.norm(p1 - p0)), 1e-9)
    n = np.array([-u[1], u[0]])
    v, x = np.nonzero(mask)
    pts = np.c_[x, v].astype(float) - p0
    t, d = pts @ u, pts @ n
    t = t[np.abs(d) <= half]
    if len(t) < 3:
        return 0.0, 0.0, u, p0
    bins = np.unique(np.floor(t).astype(int))
    breaks = np.flatnonzero(np.diff(bins) > gap)
    starts, stops = np.r_[0, breaks + 1], np.r_[breaks, len(bins) - 1]
    k = int(np.argmax(bins[stops] - bins[starts]))
    return float(bins[starts[k]]), float(bins[stops[k]] + 1), u, p0


def find_shaft_entry(
    anomaly: NDArray[np.uint8],
    offset: Array,
    g_m: Array,
    face_px: float,
    face_radius: float,
    image_size: tuple[int, int],
) -> Entry:
    """The entry point of the one shaft on the face (module docstring).

    The shaft is the strongest straight line of ``anomaly`` pixels (a probabilistic Hough
    transform; a line starting at one of its ends is its shadow or a vane, another strong line
    is a second arrow); its ends are the longest run of anomalies along it. The entry end is
    told from the nock end by, in order: an end off the face or at the photo's edge cannot
    enter it; the vanes (and a nock) make the nock end wider [ours]. Not by colour: a green end
    may be a half-hidden tip (the entry) or a coloured nock.

    Raises:
        ArrowNotFound: no shaft, or its entry end cannot be told (the photo is refused).
        MultipleArrows: two shafts of similar strength.
    """
    from archer.vision.errors import ArrowNotFound, MultipleArrows

    length = max(int(0.12 * face_px), 10)
    lines = cv2.HoughLinesP(
        anomaly * 255,
        1,
        np.pi / 360,
        threshold=length,
        minLineLength=length,
        maxLineGap=max(3, int(0.03 * face_px)),
    )
    if lines is None:
        raise ArrowNotFound("no arrow on the face: no coloured tip and no shaft")
    seg = np.asarray(lines, float).reshape(-1, 4)
    a, b = to_plane(g_m, seg[:, :2] + offset), to_plane(g_m, seg[:, 2:] + offset)
    m = to_plane(g_m, (seg[:, :2] + seg[:, 2:]) / 2 + offset)
    ra, rb, rm = np.hypot(*a.T), np.hypot(*b.T), np.hypot(*m.T)
    chord = np.maximum(np.abs(ra - rm), np.abs(rb - rm)) < 0.01 * face_radius  # a ring's arc
    seg = seg[~chord]
    if not len(seg):
        raise ArrowNotFound("no arrow on the face: no coloured tip and no shaft")
    seg = seg[np.argsort(-np.hypot(seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1]))]
    best = seg[0]
    u = (best[2:] - best[:2]) / np.linalg.norm(best[2:] - best[:2])
    n = np.array([-u[1], u[0]])
    for other in seg[1:]:
        w = (other[2:] - other[:2]) / max(np.linalg.norm(other[2:] - other[:2]), 1e-9)
        apart = max(abs((other[:2] - best[:2]) @ n), abs((other[2:] - best[:2]) @ n))
        if np.hypot(*(other[2:] - other[:2])) < 0.6 * np.hypot(*(best[2:] - best[:2])):
            break
        touching = min(
            np.hypot(*(p - q)) for p in (other[:2], other[2:]) for q in (best[:2], best[2:])
        )
        if touching < 0.06 * face_px:  # the shaft's own shadow or vanes, from one of its ends
            continue
        if abs(w @ u) < np.cos(np.radians(5)) or apart > 0.05 * face_px:
            raise MultipleArrows("two shafts on the face and no previous photo to tell the new one")
    half = max(3.0, 0.02 * face_px)
    t0, t1, u, p0 = _ends(anomaly, best, half, max(4.0, 0.04 * face_px))
    if t1 - t0 < length:
        raise ArrowNotFound("no arrow on the face: the shaft's line is too short to follow")
    ends = [p0 + t0 * u, p0 + t1 * u]
    vane = max(3 * half, 0.06 * face_px)
    width = []
    span = t1 - t0
    for lo, hi in ((t0, t0 + 0.3 * span), (t1 - 0.3 * span, t1)):
        v, x = np.nonzero(anomaly)
        pts = np.c_[x, v].astype(float) - p0
        t, d = pts @ u, np.abs(pts @ np.array([-u[1], u[0]]))
        sel = (t >= lo) & (t <= hi) & (d <= vane)
        width.append(sel.sum() / max(hi - lo, 1.0))
    full = [e + offset for e in ends]
    plane = to_plane(g_m, np.array(full))
    on_face = np.hypot(*plane.T) < face_radius
    w_img, h_img = image_size
    at_edge = [min(p[0], p[1], w_img - 1 - p[0], h_img - 1 - p[1]) < 3 for p in full]
    can_enter = on_face & ~np.array(at_edge)
    reason = ""
    entry = -1
    if can_enter.sum() == 1:
        entry, reason = int(np.argmax(can_enter)), "the other end is off the face"
    elif can_enter.sum() == 2 and max(width) > 1.6 * max(min(width), 1e-9):
        # Not the colour: a green end may be a half-hidden tip (the entry) or a nock (not).
        entry, reason = int(np.argmin(width)), "the vanes are at the other end"
    if entry < 0:
        raise ArrowNotFound(
            "no arrow tip on the face, and the shaft's entry point cannot be told from its nock "
            "end (hidden, or the shaft points at the camera)"
        )
    return Entry(plane[entry], full[entry], full[1 - entry], 2 * half, reason)
