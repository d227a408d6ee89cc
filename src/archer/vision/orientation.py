"""Which way is up on the target plane: declared, or measured from the scene.

The rings alone cannot show the camera's roll (the face is round), so the plane's axes come from
one of [ours]:

- a **declared** roll (the user's word or the camera mount's level), passed to the detector;
- an **ArUco marker** (OpenCV's ``aruco``, 4×4_50 dictionary) fixed square to the boss: its
  edges are the plane's horizontal and vertical;
- the **boss or paper edges**: straight edges outside the face, mapped to the plane by the
  rings' perspective, are horizontal or vertical there; their angle modulo 90° is the roll
  left over after assuming a level camera (:func:`from_edges`).

Without either the camera is assumed level, and the detector lowers its confidence and says so.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from archer._validation import Array
from archer.vision.face import to_plane


@dataclass(frozen=True)
class Orientation:
    """A correction of the plane's axes and where it came from.

    Attributes:
        rotation_deg: the rotation to apply to the plane's axes after a level orientation.
        source: ``"declared"``, ``"ArUco marker"``, ``"boss or paper edges"`` or
            ``"assumed level"``.
        sigma_deg: its uncertainty (one standard deviation), degrees.
    """

    rotation_deg: float
    source: str
    sigma_deg: float

    @property
    def measured(self) -> bool:
        """Whether the orientation was declared or measured (not assumed)."""
        return self.source != "assumed level"


_ARUCO = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50))
_LSD = cv2.createLineSegmentDetector()


def _angle(d: Array) -> float:
    return float(np.degrees(np.arctan2(d[1], d[0])))


def _wrap(angle: float, period: float) -> float:
    return float((angle + period / 2) % period - period / 2)


def _apart(angles: Array, mids: Array, gap: float = 0.3) -> bool:
    """Whether agreeing segments come from two edges of the boss or paper, not one object:
    two of them perpendicular, or parallel lines ``gap`` face radii or more apart (the two
    edges of a shaft are parallel and close) [ours]."""
    vertical = np.abs(angles % 180 - 90) < 45  # within 45° of the plane's vertical
    for group, coord in ((vertical, 0), (~vertical, 1)):
        if group.sum() >= 2 and np.ptp(mids[group, coord]) >= gap:
            return True
    return bool(vertical.any() and (~vertical).any())


def blank_face(gray: NDArray[np.uint8], g: Array, radius: float = 0.97) -> NDArray[np.uint8]:
    """``gray`` with the face (the plane's disc of ``radius`` face radii through the map ``g``)
    filled with the image's median grey: the marker and the edges are looked for outside the
    face, where the rings would only cost the detectors time [ours]."""
    t = np.linspace(0.0, 2 * np.pi, 72, endpoint=False)
    ph = np.linalg.solve(g, np.stack([radius * np.cos(t), radius * np.sin(t), np.ones_like(t)]))
    outline = np.rint((ph[:2] / ph[2]).T).astype(np.int32)
    out = gray.copy()
    cv2.fillPoly(out, [outline], int(np.median(gray[::4, ::4])))
    return out


def from_marker(gray: NDArray[np.uint8], g: Array) -> Orientation | None:
    """The rotation that makes a visible ArUco marker's edges the plane's axes, or ``None``.

    The marker's top edge (corner 0 → 1) runs to the archer's right (−lateral), its left edge
    (corner 0 → 3) downwards.
    """
    corners, ids, _ = _ARUCO.detectMarkers(gray)
    if ids is None or not len(ids):
        return None
    angles = []
    for quad in corners:
        p = to_plane(g, np.asarray(quad, float).reshape(4, 2))
        for a, b, want in ((0, 1, 180.0), (3, 2, 180.0), (0, 3, -90.0), (1, 2, -90.0)):
            angles.append(_wrap(want - _angle(p[b] - p[a]), 360.0))
    return Orientation(float(np.median(angles)), "ArUco marker", 0.3)


PIECE_ANGLE_DEG = 3.0  # pieces of one edge point within this of each other [ours]
PIECE_OFFSET = 0.02  # and lie within this of one line, face radii [ours]


def join_pieces(a: Array, b: Array) -> tuple[Array, Array, Array]:
    """Segments (ends ``a`` → ``b`` on the plane, face radii) joined into the straight edges
    they are pieces of: each edge's direction (a vector as long as its pieces together), its
    middle and that length.

    A line segment detector breaks an edge wherever a boss's straw or a printer's grain
    interrupts it, and a piece a few tens of pixels long has its angle only to a degree or two;
    the edge is one straight line, so its pieces are fitted together. An edge grows from its
    longest piece, the nearest piece first: a piece joins it when it lies along the line fitted
    to the edge's pieces so far (their ends weighted by their lengths: total least squares),
    within :data:`PIECE_ANGLE_DEG` and :data:`PIECE_OFFSET`; each piece is short next to the
    gap it bridges, so the line it is held to is already that of the pieces beside it [ours]."""
    d = b - a
    length = np.hypot(*d.T)
    unit = d / np.maximum(length, 1e-12)[:, None]
    mid = (a + b) / 2
    left = [int(i) for i in np.argsort(-length)]
    dirs, mids, lengths = [], [], []
    while left:
        group = [left.pop(0)]
        centre, u = mid[group[0]], unit[group[0]]
        grown = True
        while grown and left:
            rest = np.array(left)
            normal = np.array([-u[1], u[0]])
            off = np.maximum(
                np.abs((a[rest] - centre) @ normal), np.abs((b[rest] - centre) @ normal)
            )
            aligned = np.abs(unit[rest] @ u) >= np.cos(np.radians(PIECE_ANGLE_DEG))
            fit = aligned & (off <= PIECE_OFFSET)
            grown = bool(fit.any())
            if grown:  # the nearest piece that fits joins first
                near = np.linalg.norm(mid[rest][:, None] - mid[group][None], axis=2).min(axis=1)
                order = np.argsort(near)
                group.append(left.pop(int(order[fit[order]][0])))
                centre, u = _fit_line(a[group], b[group], d[group[0]])
        total = float(length[group].sum())
        dirs.append(total * u)
        mids.append(centre)
        lengths.append(total)
    return np.reshape(dirs, (-1, 2)), np.reshape(mids, (-1, 2)), np.asarray(lengths, float)


def _fit_line(a: Array, b: Array, lead: Array) -> tuple[Array, Array]:
    """The line through segments' ends weighted by the segments' lengths (total least
    squares): its centre and unit direction, pointing along ``lead``."""
    ends = np.concatenate([a, b])
    length = np.hypot(*(b - a).T)
    weight = np.concatenate([length, length])
    centre = np.average(ends, axis=0, weights=weight)
    rel = ends - centre
    u = np.linalg.eigh((rel * weight[:, None]).T @ rel)[1][:, -1]
    return centre, (u if u @ lead >= 0 else -u)


def from_edges(
    gray: NDArray[np.uint8],
    g: Array,
    face_px: float,
    *,
    min_length: float = 1.5,
    tolerance_deg: float = 0.6,
    max_deg: float = 10.0,
) -> Orientation | None:
    """The rotation that makes the straight edges around the face axis-aligned, or ``None``.

    Line segments (OpenCV's line segment detector) outside the face, within three face radii,
    mapped to the plane and joined into the edges they are pieces of (:func:`join_pieces`),
    give their directions modulo 90°; the direction with the most plane length within
    ±``tolerance_deg`` wins if it lies within ±``max_deg``, holds at least ``min_length`` face
    radii of edges and half the length of all edges in that range, and comes from two edges
    (:func:`_apart`) [ours].

    Args:
        gray: the photo, grey.
        g: the image → plane map in face radii, oriented for a level camera, in ``gray``'s
            pixels.
        face_px: the face radius in pixels, roughly.
    """
    lines = _LSD.detect(gray)[0]
    if lines is None:
        return None
    seg = np.asarray(lines, float).reshape(-1, 4)
    seg = seg[np.hypot(seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1]) >= max(0.15 * face_px, 8)]
    if not len(seg):
        return None
    a, b = to_plane(g, seg[:, :2]), to_plane(g, seg[:, 2:])
    ra, rb = np.hypot(*a.T), np.hypot(*b.T)
    keep = (ra > 1.03) & (rb > 1.03) & (ra < 3) & (rb < 3)
    d, mid, length = join_pieces(a[keep], b[keep])
    raw = np.degrees(np.arctan2(d[:, 1], d[:, 0]))
    dev = (raw + 45) % 90 - 45
    ok = np.abs(dev) <= max_deg
    dev, length, mid, raw = dev[ok], length[ok], mid[ok], raw[ok]
    if length.sum() < min_length:
        return None
    support = np.array([length[np.abs(dev - x) <= tolerance_deg].sum() for x in dev])
    best = dev[int(np.argmax(support))]
    near = np.abs(dev - best) <= tolerance_deg
    if length[near].sum() < max(min_length, 0.5 * length.sum()) or not _apart(raw[near], mid[near]):
        return None
    angle = -float(np.average(dev[near], weights=length[near]))
    return Orientation(angle, "boss or paper edges", 0.4)
