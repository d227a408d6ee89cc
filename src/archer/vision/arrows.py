"""Where the arrow is: its coloured tip on the face, or else where its shaft enters the face.

Tips are searched **on the face only** (within the accepted radius): green clutter around it,
pins or grass, is never a candidate. With the photo taken before this arrow was shot, only
what changed since then counts: the previous photo is mapped onto this one through the two
photos' ring fits and every candidate must lie where the two photos differ.

A candidate blob is a **tip** if, mapped to the plane, its convex hull (which undoes the notch
the shaft cuts) has about the tip disc's area and is round; a coloured blob that is not (a
coloured nock, seen off the plane and magnified by parallax, or end-on) is no tip. Without a tip
the hit is where the **shaft** enters the face (:mod:`archer.vision.shaft`).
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
    labels = np.asarray(cv2.connectedComponents(mask, connectivity=8)[1], np.intp)
    kept = np.zeros(int(labels.max()) + 1, np.uint8)
    kept[labels[opened > 0]] = 1
    kept[0] = 0
    return kept[labels]


def tip_pieces(classes: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """The tip-coloured pixels of a class map, specks removed (:func:`_despeckle`)."""
    return _despeckle((classes == TIP).astype(np.uint8))


def find_blobs(
    classes: NDArray[np.uint8],
    offset: Array,
    g_m: Array,
    tip_diameter: float,
    search_radius: float,
    new: NDArray[np.bool_] | None = None,
    *,
    pieces: NDArray[np.uint8] | None = None,
) -> list[Blob]:
    """Tip-coloured blobs within ``search_radius`` metres of the centre on the plane.

    ``classes`` is the class map of a region whose corner is ``offset`` in the photo. Blobs
    closer than a tip diameter on the plane are one (a shaft or vane drawn across a tip may cut
    it in two). With ``new`` (a mask of the region: where the photo changed since the previous
    one), only blobs mostly on changed pixels are kept. ``pieces`` is ``tip_pieces(classes)``
    where already found.
    """
    pieces = tip_pieces(classes) if pieces is None else pieces
    # every piece's outer boundary, also of a piece inside another's hole (a tip on a face
    # whose paper or boss has the tip's colour): the top level of the two-level hierarchy
    found, hierarchy = cv2.findContours(pieces, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    outer = [] if hierarchy is None else np.flatnonzero(hierarchy[0][:, 3] < 0)
    contours = [found[int(i)] for i in outer]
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
    blobs = []
    for _, pts in groups:
        blob = _blob(pts, g_m, tip_diameter)
        if blob is not None and np.hypot(*blob.centre) <= search_radius:
            blobs.append(blob)
    return blobs


def _blob(pts: Array, g_m: Array, tip_diameter: float) -> Blob | None:
    """The blob of the pixels ``pts`` (photo, ``(n, 2)``): the hull of their squares mapped
    to the plane; ``None`` if it has no area."""
    squares = (pts[:, None, :] + PIXEL_CORNERS[None]).reshape(-1, 2)
    hull = cv2.convexHull(squares.astype(np.float32))[:, 0, :].astype(float)
    if len(hull) < 3:
        return None
    plane = to_plane(g_m, hull)
    area, centre = _polygon(plane)
    pixel = float(np.sqrt(area / max(_polygon(hull)[0], 1e-9)))
    disc = np.pi * (tip_diameter / 2) ** 2
    return Blob(centre, area / disc, _roundness(plane), pts, _width(plane), pixel)


# A blurred rim's colour (a mix of the tip's and its surround's) lies this near the segment
# between them, as a fraction of its length [ours].
MIX_OFF = 0.25


def half_colour_blob(
    blob: Blob, yuv: NDArray[np.uint8], offset: Array, g_m: Array, tip_diameter: float
) -> Blob | None:
    """The blob grown to where its colour is at least halfway from its surround's: the
    classes keep only the pixels nearly of the tip's colour, so blur and JPEG shave a small
    blob's rim (a pixel or two all round), and its width and area come out short by as much,
    a tip's and a nock's alike; at half the colour a blurred disc keeps its diameter [ours].
    ``yuv`` is the region whose corner is ``offset`` in the photo; ``None`` without a
    surround to compare with."""
    core = np.rint(blob.pixels - offset).astype(int)
    h, w = yuv.shape[:2]
    pad = int(np.ptp(core, axis=0).max()) + 4
    x0, y0 = np.maximum(core.min(axis=0) - pad, 0)
    x1, y1 = np.minimum(core.max(axis=0) + pad + 1, [w, h])
    window = yuv[y0:y1, x0:x1].astype(float)
    mask = np.zeros(window.shape[:2], np.uint8)  # the blob's hull, filled: its outline's
    cv2.fillConvexPoly(mask, cv2.convexHull((core - [x0, y0]).astype(np.int32)), 1)  # points
    hull = mask.astype(bool)
    near = cv2.dilate(mask, np.ones((5, 5), np.uint8)).astype(bool)
    if near.all() or not hull.any():
        return None
    surround = np.median(window[~near], axis=0)
    d = np.median(window[hull], axis=0) - surround  # from the surround's colour to the tip's
    d2 = float(d @ d)
    if d2 < 1.0:
        return None
    rel = window - surround
    share = rel @ d / d2
    off = np.linalg.norm(rel - share[..., None] * d, axis=-1)  # a mix lies on the segment
    grown = ((share >= 0.5) & (off <= MIX_OFF * np.sqrt(d2))).astype(np.uint8)
    labels = np.asarray(cv2.connectedComponents(grown, connectivity=8)[1], np.intp)
    keep = np.unique(labels[hull & (grown > 0)])
    keep = keep[keep > 0]
    if not len(keep):
        return None
    v, u = np.nonzero(np.isin(labels, keep))
    return _blob(np.c_[u + x0, v + y0].astype(float) + offset, g_m, tip_diameter)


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
