"""Where a shaft enters the face: the hit of an arrow without a coloured tip.

The shaft is a thin straight run of the face's *anomalies* (pixels whose colour is not the ring
their radius predicts) from the nock and vanes towards the face; one of its two ends is where it
enters the face. Which one is told by cues, each of which may abstain [ours]:

- **edge**: an end at the face's rim or the photo's edge is where the shaft leaves the picture
  of the face, not an end of the arrow;
- **nock**: a tip-coloured blob at one end is a coloured nock (the far end);
- **vanes**: the fletching makes the nock end markedly wider;
- **shadow**: a second line leaving one end at an angle is the shaft's shadow, which starts
  where the shaft enters the face;
- **geometry**: with the camera's pose from the face's homography (:mod:`archer.vision.pose`),
  a shaft leaning at most ~30° from the face's normal can be seen so from one end only.

Cues that disagree refuse the photo; one cue alone gives a hit of low confidence; two or more
that agree are needed for an answer (:attr:`Entry.agreed`).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from archer._validation import Array
from archer.vision.errors import ArrowNotFound, MultipleArrows
from archer.vision.face import to_plane
from archer.vision.pose import Pose, camera_pose, focal_from_plane, lean_angle

MAX_LEAN_DEG = 30.0  # a shaft leans at most this far from the face's normal [ours]
LEAN_MARGIN_DEG = 10.0  # the other end must need this much more lean to be ruled out [ours]
VANE_RATIO = 1.6  # the nock end's width over the entry end's, with the vanes [ours]
TANGENT_DEG = 30.0  # a shaft meeting the rings at less than this runs along them [ours]
BAND_PX = 2.5  # pixels either side of a zone line left out of the anomalies (its band) [ours]
BAND_REACH_PX = BAND_PX + 1.0  # the band and a blurred edge: where a shaft may hide in it
BAND_MARGIN = 8.0  # YUV levels beyond the band's own colours that a pixel in it must differ [ours]
REFITS = 3  # fits of the shaft's axis, each within half a strip of the last [ours]
SHADOW_SHARE = 0.6  # a line of mostly shaded ring colours is a shadow, not a shaft [ours]
# Focal lengths tried when the face is seen too square-on to measure f, in image widths: a
# phone's wide lens (0.8) to a long zoom (12) [ours].
FOCAL_RANGE = (0.6, 1.0, 2.0, 4.0, 8.0, 12.0)
SMALL_TIP_PX = 8.0  # a tip narrower than this, blurred, is as wide as a near nock [ours]
MIN_TILT_DEG = 8.0  # a face seen more square-on than this leaves the focal length loose [ours]


@dataclass(frozen=True)
class Entry:
    """Where a shaft enters the face.

    Attributes:
        point: the entry point on the plane, metres.
        pixel: the entry point in the photo.
        other_end: the shaft's far end (nock side) in the photo.
        width_px: the shaft's width, pixels (anomalies per pixel of its middle third).
        cues: the cues that told the entry end (:mod:`archer.vision.shaft`), in words.
        colour: the shaft's colour, the median YUV of its middle third.
        doubt: why the entry point itself is in doubt (the band along a ring's line may hide
            the rest of the shaft), or ``""``.
        shadow: how many pixels in from the entry end the shaft's anomalies may be its
            shadow, in line with it (0: none); the entry may lie that far in.
    """

    point: Array
    pixel: Array
    other_end: Array
    width_px: float
    cues: tuple[str, ...]
    colour: Array
    doubt: str = ""
    shadow: float = 0.0

    @property
    def agreed(self) -> bool:
        """Whether two or more cues told the entry end (and none the other end), and the entry
        point is not in doubt."""
        return len(self.cues) >= 2 and not self.doubt


@dataclass(frozen=True)
class Shaft:
    """The shaft's line in the photo.

    Attributes:
        ends: its two ends, pixels ``(2, 2)``.
        half: half the width of the strip searched along it, pixels.
        widths: anomaly pixels per pixel of length within a vane's reach of the line, in the
            third of the shaft at each end.
        shadow: whether another line leaves each end at an angle (the shaft's shadow).
        continues: whether the line picks up again past each end after a gap.
    """

    ends: Array
    half: float
    widths: Array
    shadow: NDArray[np.bool_]
    continues: NDArray[np.bool_]


ON_FACE = 0.985  # within this fraction of the face radius a pixel is judged by its ring [ours]


def predicted_ring(radius: Array, face_radius: float) -> NDArray[np.uint8]:
    """The ring colour (1 gold … 5 white) a plane radius predicts: zones 1–2 gold, … 9–10
    white; radii past the rim get white's."""
    return np.clip(np.ceil(radius / (0.2 * face_radius)), 1, 5).astype(np.uint8)


def zone_line(radius: Array, face_radius: float) -> Array:
    """The radius of the zone line nearest each radius (0.1 … 1.0 of ``face_radius``)."""
    zone = 0.1 * face_radius
    out: Array = zone * np.clip(np.rint(radius / zone), 1, 10)
    return out


def anomalies(
    classes: NDArray[np.uint8], radius: Array, band: Array, face_radius: float
) -> NDArray[np.uint8]:
    """Pixels of the face whose class is not the ring colour their plane radius predicts.

    ``radius`` is each pixel's distance from the centre on the plane and ``band`` marks the
    pixels near a ring boundary: left out where the colours mix there, unless anomalies lie on
    both sides (a shaft across the boundary, filled by a closing) [ours]. An arrow's shaft,
    vanes and nock are anomalies; a shaft of a ring's own colour is invisible on that ring.
    """
    predicted = predicted_ring(radius, face_radius)
    on_face = radius < ON_FACE * face_radius
    found = ((classes != predicted) & on_face & np.logical_not(band)).astype(np.uint8)
    closed = np.asarray(cv2.morphologyEx(found, cv2.MORPH_CLOSE, np.ones((7, 7), np.uint8)), bool)
    return found | (closed & band & on_face).astype(np.uint8)


def off_face(
    yuv: NDArray[np.uint8], radius: Array, band: Array, face_radius: float
) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
    """Anomalies around the face (paper, boss), where no ring predicts the colour: pixels
    that differ from the median of their 15×15 neighbourhood by more than five times the
    typical difference there (at least 24 grey levels) — thin things, not edges — in pieces at
    least 8 pixels long (not a straw boss's grain) [ours]; and that median, the colour a
    shadow there would darken."""
    median = np.asarray(cv2.medianBlur(yuv, 15), np.uint8)
    diff = np.asarray(cv2.absdiff(yuv, median), np.uint8).max(axis=2)
    around = (radius >= ON_FACE * face_radius) & (radius <= 1.6 * face_radius) & ~band.astype(bool)
    if not around.any():
        return np.zeros(radius.shape, np.uint8), median
    noise = float(np.median(diff[around]))
    found = (around & (diff > max(24.0, 5 * noise))).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(found, connectivity=8)
    size = np.maximum(stats[1:n, cv2.CC_STAT_WIDTH], stats[1:n, cv2.CC_STAT_HEIGHT])
    long = np.r_[False, size >= 8]
    return long[labels].astype(np.uint8), median


def _run(mask: NDArray[np.uint8], p0: Array, u: Array, half: float, gap: float) -> Array:
    """The longest run of ``mask`` along the line p0 + t·u within ±``half`` pixels, gaps of
    at most ``gap`` pixels bridged: its two ends (t, pixels along u)."""
    n = np.array([-u[1], u[0]])
    v, x = np.nonzero(mask)
    pts = np.c_[x, v].astype(float) - p0
    t = (pts @ u)[np.abs(pts @ n) <= half]
    if len(t) < 3:
        return np.zeros(2)
    bins = np.unique(np.floor(t).astype(int))
    breaks = np.flatnonzero(np.diff(bins) > gap)
    starts, stops = np.r_[0, breaks + 1], np.r_[breaks, len(bins) - 1]
    k = int(np.argmax(bins[stops] - bins[starts]))
    return np.array([bins[starts[k]], bins[stops[k]] + 1.0])


def _unit(seg: Array) -> Array:
    d = seg[2:] - seg[:2]
    return d / max(float(np.linalg.norm(d)), 1e-9)


def _segments(anomaly: NDArray[np.uint8], face_px: float) -> Array:
    """Straight segments of ``anomaly`` (probabilistic Hough), ring arcs not told apart yet."""
    length = max(int(0.08 * face_px), 10)
    lines = cv2.HoughLinesP(
        anomaly * 255,
        1,
        np.pi / 360,
        threshold=length,
        minLineLength=length,
        maxLineGap=max(4, int(0.03 * face_px)),
    )
    if lines is None:
        raise ArrowNotFound("no arrow on the face: no coloured tip and no shaft")
    return np.asarray(lines, float).reshape(-1, 4)


def _drop_arcs(seg: Array, to_face: Array) -> Array:
    """Segments that are not chords of a ring (both ends and the middle at one radius)."""
    a, b = to_plane(to_face, seg[:, :2]), to_plane(to_face, seg[:, 2:])
    m = to_plane(to_face, (seg[:, :2] + seg[:, 2:]) / 2)
    ra, rb, rm = np.hypot(*a.T), np.hypot(*b.T), np.hypot(*m.T)
    return seg[np.maximum(np.abs(ra - rm), np.abs(rb - rm)) >= 0.01]


def _clusters(seg: Array, half: float) -> list[Array]:
    """Segments grouped into lines: within 5° of and ``half`` + 2 pixels from the longest
    segment of their group (the two sides of a thick shaft, its pieces between ring lines)."""
    order = np.argsort(-np.hypot(seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1]))
    groups: list[list[int]] = []
    for i in order:
        for g in groups:
            lead = seg[g[0]]
            u = _unit(lead)
            n = np.array([-u[1], u[0]])
            off = np.abs((seg[i].reshape(2, 2) - lead[:2]) @ n)
            if abs(_unit(seg[i]) @ u) > np.cos(np.radians(5)) and off.max() <= half + 2:
                g.append(int(i))
                break
        else:
            groups.append([int(i)])
    return [seg[g] for g in groups]


@dataclass(frozen=True)
class _Line:
    """A line of anomalies: origin, unit direction, its longest run (t₀, t₁ along it) and the
    fraction of the run's anomalies that are shaded ring colours, on the surface where it is
    least (:func:`_shaded_share`)."""

    p0: Array
    u: Array
    run: Array
    shaded: float

    @property
    def length(self) -> float:
        """The run's length, pixels."""
        return float(self.run[1] - self.run[0])

    def ends(self) -> Array:
        """The run's two ends, pixels ``(2, 2)``."""
        return np.array([self.p0 + self.run[0] * self.u, self.p0 + self.run[1] * self.u])


def _lines(
    anomaly: NDArray[np.uint8],
    shaded: NDArray[np.bool_],
    to_face: Array,
    face_px: float,
    half: float,
    gap: float,
) -> list[_Line]:
    """The lines of anomalies (segments grouped), longest run first."""
    seg = _drop_arcs(_segments(anomaly, face_px), to_face)
    v, x = np.nonzero(anomaly)
    pts = np.c_[x, v].astype(float)
    dark = shaded[v, x]
    radius = np.hypot(*to_plane(to_face, pts).T) if len(pts) else np.zeros(0)
    surface = np.where(radius < ON_FACE, predicted_ring(radius, 1.0), 0)  # 0: around the face
    lines = []
    for group in _clusters(seg, half):
        p0, u = group[0, :2], _unit(group[0])
        run = _run(anomaly, p0, u, half, gap)
        rel = pts - p0
        t, d = rel @ u, np.abs(rel @ np.array([-u[1], u[0]]))
        on = (d <= half) & (t >= run[0]) & (t <= run[1])
        lines.append(_Line(p0, u, run, _shaded_share(dark[on], surface[on])))
    return sorted(lines, key=lambda line: -line.length)


def _shaded_share(dark: NDArray[np.bool_], surface: NDArray[np.integer]) -> float:
    """The share of a line's anomalies that are shaded ring colours, on the surface (a ring's
    colour, or the boss and paper around the face) where it is least: a shadow takes light
    from every surface it crosses, while a shaft keeps its own colour, which passes for a
    darkened surface on some (a grey shaft on white paper) but not on all. Surfaces holding
    fewer than a fifth of the line's pixels (and 5) are not judged alone [ours]."""
    if not dark.size:
        return 0.0
    counts = np.bincount(surface, minlength=6)
    shaded = np.bincount(surface, weights=dark.astype(float), minlength=6)
    judged = counts >= max(5.0, 0.2 * dark.size)
    if not judged.any():
        return float(dark.mean())
    return float((shaded[judged] / counts[judged]).min())


def _refine(
    anomaly: NDArray[np.uint8], shaded: NDArray[np.bool_], line: _Line, half: float, gap: float
) -> _Line:
    """The line fitted (least squares, OpenCV's ``fitLine``) to the anomalies that are not
    shaded within ``half`` of it in the middle 60 % of its run — the shaft's axis, not the edge
    a Hough segment may follow, its shadow or the vanes at its end — fitted again within
    ``half`` of the first fit (the first window, off the axis, clips the shaft unevenly), with
    its run of anomalies found again along it."""
    v, x = np.nonzero(anomaly.astype(bool) & ~shaded)
    pts = np.c_[x, v].astype(float)
    lo, hi = line.run[0] + 0.2 * line.length, line.run[1] - 0.2 * line.length
    p0, u = line.p0, line.u
    for _ in range(REFITS):
        rel = pts - p0
        t, d = rel @ u, np.abs(rel @ np.array([-u[1], u[0]]))
        core = pts[(d <= half) & (t >= lo) & (t <= hi)]
        if len(core) < 5:
            return line
        fit = cv2.fitLine(core.astype(np.float32), cv2.DIST_L2, 0, 0.01, 0.01).ravel()
        w, q0 = np.asarray(fit[:2], float), np.asarray(fit[2:], float)
        w = w if w @ u >= 0 else -w
        lo, hi = lo + (p0 - q0) @ w, hi + (p0 - q0) @ w  # the same stretch along the new line
        p0, u = q0, w
    return _Line(p0, u, _run(anomaly, p0, u, half, gap), line.shaded)


def find_shaft(
    anomaly: NDArray[np.uint8],
    shaded: NDArray[np.bool_],
    yuv: NDArray[np.uint8],
    to_face: Array,
    face_px: float,
) -> Shaft:
    """The one shaft on the face: the line of anomalies with the longest run (its pieces and
    sides grouped) that is not a shadow (mostly ``shaded`` pixels: ring colours, darker);
    another long line apart from it is a second arrow, a shadow leaving one of its ends at an
    angle its shadow. A line that is the edge between two surfaces (:func:`_step_edge`) or
    lies along the rim (:func:`_tangent`) is no second arrow.

    ``yuv`` is the region's colour (YUV) and ``to_face`` maps its pixels to the plane in face
    radii.

    Raises:
        ArrowNotFound: no line long enough.
        MultipleArrows: two shafts of similar length apart from each other.
    """
    half = max(3.0, 0.02 * face_px)
    gap = max(6.0, 0.04 * face_px)
    lines = _lines(anomaly, shaded, to_face, face_px, half, gap)
    shafts = [line for line in lines if line.shaded < SHADOW_SHARE]
    if not shafts:
        raise ArrowNotFound("no arrow on the face: no coloured tip and no shaft")
    best = shafts[0]
    if best.length < max(int(0.08 * face_px), 10):
        raise ArrowNotFound("no arrow on the face: the shaft's line is too short to follow")
    ends = _refine(anomaly, shaded, best, half, gap).ends()
    reach = max(0.06 * face_px, 3 * half)
    shadow = np.zeros(2, bool)
    for line in lines:
        if line is best:
            continue
        kind = _other_line(ends, line, reach)
        if kind is not None and kind >= 0:
            shadow[kind] |= line.shaded >= SHADOW_SHARE
        elif (
            kind is not None
            and line.shaded < SHADOW_SHARE
            and line.length >= 0.6 * best.length
            and not _beside(ends, line, face_px)
            and not _step_edge(yuv, line, half)
            and not _tangent(line, to_face)
        ):
            raise MultipleArrows("two shafts of similar length on or around the face")
    beyond = np.array(
        [_continues(anomaly, ends[k], ends[k] - ends[1 - k], half, gap, face_px) for k in (0, 1)]
    )
    return Shaft(ends, half, _widths(anomaly, ends, reach), shadow, beyond)


def _tangent(line: _Line, to_face: Array) -> bool:
    """Whether a line lies along a ring, as the straight pieces of a boundary's misfit do (a
    lens's distortion, the rim against the paper): its two ends within 5 % of the face's
    radius of one radius, at least 0.9, and the radius through its middle within 15° of
    square to it. A second arrow lying so along the rim is rare; such a piece is common [ours]."""
    a, b = to_plane(to_face, line.ends())
    m = (a + b) / 2
    ra, rb = float(np.hypot(*a)), float(np.hypot(*b))
    square = abs(float(_unit(np.r_[a, b]) @ (m / max(float(np.hypot(*m)), 1e-9))))
    return abs(ra - rb) < 0.05 and min(ra, rb) >= 0.9 and square < np.sin(np.radians(15))


def strip(p0: Array, u: Array, along: Array, across: Array) -> Array:
    """The points p0 + t·u + s·n of a strip around the line through ``p0`` along the unit
    ``u`` (n ⟂ u), for each t of ``along`` and s of ``across``: shape ``(len(along),
    len(across), 2)``."""
    n = np.array([-u[1], u[0]])
    out: Array = p0 + along[:, None, None] * u + across[None, :, None] * n
    return out


def _step_edge(yuv: NDArray[np.uint8], line: _Line, half: float) -> bool:
    """Whether a line of anomalies is the edge between two surfaces (a paper's or a boss's
    edge, a shadow's border) rather than a thin thing lying on one: across a shaft both sides
    show the surface it lies on, while across an edge the two sides differ by more than any
    pixel between them differs from their mean (median along the line's run) [ours]."""
    t = np.arange(line.run[0], line.run[1] + 1.0)
    pts = strip(line.p0, line.u, t, np.arange(-(half + 3.0), half + 4.0))
    x = np.clip(np.rint(pts[..., 0]).astype(int), 0, yuv.shape[1] - 1)
    y = np.clip(np.rint(pts[..., 1]).astype(int), 0, yuv.shape[0] - 1)
    colour = yuv[y, x].astype(float)
    left, right = colour[:, :2].mean(axis=1), colour[:, -2:].mean(axis=1)
    middle = (left + right) / 2
    lies = np.linalg.norm(colour[:, 2:-2] - middle[:, None], axis=2).max(axis=1)
    step = np.linalg.norm(left - right, axis=1)
    return bool(np.median(step) > np.median(lies))


def shaded_rings(yuv: NDArray[np.uint8], ring_yuv: Array) -> NDArray[np.bool_]:
    """Pixels whose colour is their predicted ring's, darker: α·(Y, U − 128, V − 128) of the
    ring's mean with 0.3 ≤ α ≤ 0.95, within 10 grey levels plus 8 % (a shadow takes light,
    not hue) [ours]. ``ring_yuv`` is each pixel's predicted ring colour (mean YUV)."""
    centre = np.array([0.0, 128.0, 128.0], np.float32)
    p = yuv.astype(np.float32) - centre
    m = ring_yuv.astype(np.float32) - centre
    mm = np.maximum(np.einsum("...i,...i->...", m, m), 1.0)
    alpha = np.einsum("...i,...i->...", p, m) / mm
    resid = np.linalg.norm(p - alpha[..., None] * m, axis=-1)
    return (alpha >= 0.3) & (alpha <= 0.95) & (resid <= 10 + 0.08 * np.sqrt(mm))


def _other_line(ends: Array, line: _Line, reach: float) -> int | None:
    """The shaft's end that another line leaves, or −1 when it leaves none (it stands apart);
    ``None`` for a line along the shaft from one end (a vane, the shaft's own edge). A line at
    more than 8° may be the shaft's shadow, which starts where the shaft enters the face: it
    ends near that end, or points at it from farther along its own direction (the start of a
    faint shadow lost) [ours]."""
    touching = np.linalg.norm(line.ends()[:, None] - ends[None], axis=2).min(axis=0)
    steep = abs(float(line.u @ _unit(ends.ravel()))) < np.cos(np.radians(8))
    if touching.min() < reach:
        return int(np.argmin(touching)) if steep else None
    rel = ends - line.p0
    off, t = np.abs(rel @ np.array([-line.u[1], line.u[0]])), rel @ line.u
    (s0, s1), span = line.run, line.length
    before = (t <= s0 + reach) & (t >= s0 - span)
    after = (t >= s1 - reach) & (t <= s1 + span)
    near = (off <= reach) & (before | after)
    return int(np.argmin(np.where(near, off, np.inf))) if steep and near.any() else -1


def _beside(ends: Array, line: _Line, face_px: float) -> bool:
    """Whether another line lies along the shaft (within 5° and 5 % of the face's radius: its
    other side, or its vanes)."""
    along = abs(float(line.u @ _unit(ends.ravel()))) > np.cos(np.radians(5))
    return bool(along) and _apart(line.ends(), ends) <= 0.05 * face_px


def _continues(
    anomaly: NDArray[np.uint8], end: Array, out: Array, half: float, gap: float, face_px: float
) -> bool:
    """Whether the shaft's line picks up again past ``end`` (direction ``out``) after a gap:
    anomalies along it in at least 3 % of the face's radius of the next 30 % (a piece of the
    shaft beyond a stretch where it had a ring's colour) [ours]."""
    u = out / max(float(np.linalg.norm(out)), 1e-9)
    n = np.array([-u[1], u[0]])
    v, x = np.nonzero(anomaly)
    rel = np.c_[x, v].astype(float) - end
    t = (rel @ u)[np.abs(rel @ n) <= half]
    bins = np.unique(np.floor(t[(t > gap) & (t <= 0.3 * face_px)]).astype(int))
    return len(bins) >= max(4, 0.03 * face_px)


def _apart(a: Array, b: Array) -> float:
    """Largest distance of the points ``a`` from the line through ``b``'s two points."""
    u = _unit(b.ravel())
    n = np.array([-u[1], u[0]])
    return float(np.abs((a - b[0]) @ n).max())


def _widths(anomaly: NDArray[np.uint8], ends: Array, reach: float) -> Array:
    """Anomaly pixels per pixel of length within ``reach`` of the line, in the third of the
    shaft at each end (the vanes widen the nock's)."""
    u = _unit(ends.ravel())
    span = float(np.linalg.norm(ends[1] - ends[0]))
    v, x = np.nonzero(anomaly)
    pts = np.c_[x, v].astype(float) - ends[0]
    t, d = pts @ u, np.abs(pts @ np.array([-u[1], u[0]]))
    near = d <= reach
    lo = np.sum(near & (t >= 0) & (t <= span / 3))
    hi = np.sum(near & (t >= 2 * span / 3) & (t <= span))
    return np.array([lo, hi], float) / max(span / 3, 1.0)


def tip_coloured(
    classes: NDArray[np.uint8], offset: Array, pieces: NDArray[np.uint8] | None = None
) -> Array:
    """Centres (photo pixels) of the tip-coloured pieces of a class map, specks removed
    (``pieces``: :func:`archer.vision.arrows.tip_pieces` of it, where already found)."""
    from archer.vision.arrows import tip_pieces

    pieces = tip_pieces(classes) if pieces is None else pieces
    n, _, _, centres = cv2.connectedComponentsWithStats(pieces, connectivity=8)
    return np.asarray(centres[1:n], float).reshape(-1, 2) + offset


@dataclass(frozen=True)
class Scene:
    """What the cues know of the photo besides the shaft.

    Attributes:
        g_m: photo pixels → plane metres (oriented).
        face_radius: R, metres.
        face_px: the face's radius in pixels (roughly).
        image_size: (width, height) of the photo.
        nocks: centres of the tip-coloured blobs (no tip among them), photo pixels ``(k, 2)``.
    """

    g_m: Array
    face_radius: float
    face_px: float
    image_size: tuple[int, int]
    nocks: Array


@dataclass(frozen=True, eq=False)
class Region:
    """The region of the photo the detector classified: its class map, YUV pixels, corner in
    the photo, and the five ring colours (mean YUV, gold … white)."""

    classes: NDArray[np.uint8]
    yuv: NDArray[np.uint8]
    offset: Array
    ring_yuv: Array


def _cut_ends(shaft: Shaft, scene: Scene) -> NDArray[np.bool_]:
    """Whether each end is at the face's rim or the photo's edge (where the shaft leaves the
    picture of the face)."""
    w, h = scene.image_size
    plane = to_plane(scene.g_m, shaft.ends)
    rim_gap = scene.face_radius - np.hypot(*plane.T)  # metres inside the rim
    mpp = scene.face_radius / scene.face_px
    at_rim = rim_gap < (shaft.half + 4) * mpp
    at_edge = np.min(np.c_[shaft.ends, w - 1 - shaft.ends[:, 0], h - 1 - shaft.ends[:, 1]], 1) < 3
    return np.asarray(at_rim | at_edge, bool)


def _edge_cue(shaft: Shaft, scene: Scene) -> int | None:
    """The end that is not at the face's rim or the photo's edge, when only one is and no
    tip-coloured blob is at it: a blob there (a tip that hit by the rim, or a nock) is an end
    of the arrow, not where the shaft leaves the picture [ours]."""
    cut = _cut_ends(shaft, scene)
    if cut.sum() != 1 or _blob_at_ends(shaft, scene, 2 * shaft.half + 2)[np.argmax(cut)]:
        return None
    return int(np.argmin(cut))


def _nock_cue(shaft: Shaft, scene: Scene) -> int | None:
    """The end away from a tip-coloured blob at the other end (or on the line just beyond it,
    where the shaft leaves the face's anomalies): that blob is a coloured nock."""
    at = _blob_at_ends(shaft, scene, 0.25 * scene.face_px)
    return int(np.argmin(at)) if at.sum() == 1 else None


def _blob_at_ends(shaft: Shaft, scene: Scene, beyond: float) -> NDArray[np.bool_]:
    """Whether a tip-coloured blob lies at each end of the shaft (within its last 15 %), or on
    its line up to ``beyond`` pixels past it."""
    if not len(scene.nocks):
        return np.zeros(2, bool)
    u = _unit(shaft.ends.ravel())
    n = np.array([-u[1], u[0]])
    span = float(np.linalg.norm(shaft.ends[1] - shaft.ends[0]))
    rel = scene.nocks - shaft.ends[0]
    t, d = rel @ u, np.abs(rel @ n)
    on_line = d <= 2 * shaft.half + 2
    return np.array(
        [
            np.any(on_line & (t >= -beyond) & (t <= 0.15 * span)),
            np.any(on_line & (t >= 0.85 * span) & (t <= span + beyond)),
        ]
    )


def _vane_cue(shaft: Shaft, scene: Scene) -> int | None:
    """The narrower end, when the other is :data:`VANE_RATIO` times wider (the vanes); no
    answer when an end is cut at the face's rim or the photo's edge: the run's end thirds are
    then not the arrow's two ends (the fletching may be out of view), and past the rim the
    anomalies come from another test (thin things on the boss) whose widths do not compare
    with the face's [ours]."""
    if _cut_ends(shaft, scene).any():
        return None
    lo, hi = shaft.widths
    if max(lo, hi) > VANE_RATIO * max(min(lo, hi), 1e-9):
        return int(np.argmin(shaft.widths))
    return None


def _shadow_cue(shaft: Shaft, scene: Scene) -> int | None:
    """The end another line leaves at an angle (the shadow starts at the entry). A line at an
    end cut at the face's rim or the photo's edge tells nothing: that end is no end of the
    arrow, and where the shaft leaves the face its shadow may leave it beside it [ours]."""
    shadow = shaft.shadow & ~_cut_ends(shaft, scene)
    return int(np.argmax(shadow)) if shadow.sum() == 1 else None


def poses(g_m: Array, image_size: tuple[int, int]) -> list[Pose]:
    """The camera poses the face allows: for its focal length estimate −20 % to +25 % where
    the face is seen at least :data:`MIN_TILT_DEG` off square-on (the estimate is then within
    ±6 % on the renderer's typical set, ±16 % at worst [ours]), else for each of
    :data:`FOCAL_RANGE`."""
    w, h = image_size
    principal = np.array([(w - 1) / 2, (h - 1) / 2])
    to_image = np.asarray(np.linalg.inv(g_m), float)
    f = focal_from_plane(to_image, principal)
    tilt = _tilt(camera_pose(to_image, principal, f)) if f is not None else 0.0
    if f is None or tilt < MIN_TILT_DEG:
        return [camera_pose(to_image, principal, k * w) for k in FOCAL_RANGE]
    spread = (0.9, 1.0, 1.1) if tilt >= 2 * MIN_TILT_DEG else (0.8, 1.0, 1.25)
    return [camera_pose(to_image, principal, k * f) for k in spread]


def _tilt(pose: Pose) -> float:
    """Angle between the face's normal and the camera's optical axis, degrees."""
    return float(np.degrees(np.arccos(min(abs(float(pose.rotation[2, 2])), 1.0))))


def _geometry_cue(shaft: Shaft, scene: Scene) -> int | None:
    """The end from which a shaft leaning at most :data:`MAX_LEAN_DEG` can reach the other
    end's pixel while from the other it needs :data:`LEAN_MARGIN_DEG` more, for every focal
    length the face allows (its estimate ±30 %, or :data:`FOCAL_RANGE` seen square-on)."""
    plane = to_plane(scene.g_m, shaft.ends)
    votes = set()
    for pose in poses(scene.g_m, scene.image_size):
        lean = [lean_angle(pose, plane[i], shaft.ends[1 - i]) for i in (0, 1)]
        best = int(np.argmin(lean))
        if lean[best] > MAX_LEAN_DEG or lean[1 - best] < lean[best] + LEAN_MARGIN_DEG:
            return None
        votes.add(best)
    return votes.pop() if len(votes) == 1 else None


def entry_cues(shaft: Shaft, scene: Scene) -> dict[str, int]:
    """Each cue that tells the entry end: its name → the entry end's index."""
    cues = {
        "the other end is off the face or the photo": _edge_cue(shaft, scene),
        "a coloured nock at the other end": _nock_cue(shaft, scene),
        "the vanes at the other end": _vane_cue(shaft, scene),
        "the shadow leaves this end": _shadow_cue(shaft, scene),
        "the camera's pose: a shaft can lean so from this end only": _geometry_cue(shaft, scene),
    }
    return {name: end for name, end in cues.items() if end is not None}


def find_shaft_entry(
    anomaly: NDArray[np.uint8],
    shaded: NDArray[np.bool_],
    yuv: NDArray[np.uint8],
    offset: Array,
    scene: Scene,
) -> Entry:
    """The entry point of the one shaft on the face (module docstring); ``anomaly``,
    ``shaded`` and ``yuv`` cover the region whose corner is ``offset`` in the photo.

    Raises:
        ArrowNotFound: no shaft, or its entry end cannot be told (no cue, or cues that
            disagree: the photo is refused), or the line goes on past the entry end.
        MultipleArrows: two shafts of similar length.
    """
    to_face = np.diag([1 / scene.face_radius, 1 / scene.face_radius, 1.0]) @ scene.g_m
    shift = np.array([[1.0, 0, offset[0]], [0, 1.0, offset[1]], [0, 0, 1.0]])
    found = find_shaft(anomaly, shaded, yuv, to_face @ shift, scene.face_px)
    shaft = Shaft(found.ends + offset, found.half, found.widths, found.shadow, found.continues)
    cues = entry_cues(shaft, scene)
    entry = _entry_end(cues)
    if shaft.continues[entry]:
        raise ArrowNotFound(
            "no arrow tip on the face, and the shaft's entry point may be hidden: its line goes "
            "on past the end after a gap (a stretch of a ring's colour)"
        )
    cut = _shaded_tail(anomaly, shaded, found, entry)
    doubt = ""
    pixel = found.ends[entry] + offset
    other = shaft.ends[1 - entry]
    if _along_a_ring_line(pixel, other, scene) and _band_may_hide(pixel, other, yuv, offset, scene):
        doubt = "the shaft ends along a ring's line, whose band may hide the rest of it"
    width, colour = _middle(anomaly, shaded, yuv, found)
    return Entry(
        to_plane(scene.g_m, pixel[None])[0],
        pixel,
        other,
        width,
        tuple(cues),
        colour,
        doubt,
        cut,
    )


def at_nock_end(
    centre: Array,
    anomaly: NDArray[np.uint8],
    shaded: NDArray[np.bool_],
    yuv: NDArray[np.uint8],
    offset: Array,
    scene: Scene,
) -> bool:
    """Whether ``centre`` (photo pixels) lies at an end of the face's shaft (one at least
    twice its reach long) that two or more of its cues other than colour (:func:`entry_cues`:
    edge, vanes, shadow, geometry), and none the other way, call the nock end; no shaft is no.
    ``anomaly`` should leave the tip-coloured pixels out (a blob's own width is not vanes)."""
    to_face = np.diag([1 / scene.face_radius, 1 / scene.face_radius, 1.0]) @ scene.g_m
    shift = np.array([[1.0, 0, offset[0]], [0, 1.0, offset[1]], [0, 0, 1.0]])
    try:
        found = find_shaft(anomaly, shaded, yuv, to_face @ shift, scene.face_px)
    except (ArrowNotFound, MultipleArrows):
        return False
    shaft = Shaft(found.ends + offset, found.half, found.widths, found.shadow, found.continues)
    near = np.linalg.norm(shaft.ends - centre, axis=1)
    end = int(np.argmin(near))
    reach = max(6.0, 3 * shaft.half)
    if near[end] > reach or near[1 - end] < 2 * reach:  # at one end of a shaft longer than it
        return False
    bare = Scene(scene.g_m, scene.face_radius, scene.face_px, scene.image_size, np.zeros((0, 2)))
    told = list(entry_cues(shaft, bare).values())
    return len(told) >= 2 and set(told) == {1 - end}


def _along_a_ring_line(end: Array, other: Array, scene: Scene) -> bool:
    """Whether the shaft ends on a zone line's band (within 3.5 pixels of it) and meets the
    rings there at less than :data:`TANGENT_DEG` (the bands left out along the lines may cut a
    shaft running along one short of its entry) [ours]."""
    u = (end - other) / max(float(np.linalg.norm(end - other)), 1e-9)
    radius = np.hypot(*to_plane(scene.g_m, np.array([end, end + u])).T) / scene.face_radius
    per_px = 1.0 / scene.face_px  # face radii per pixel, roughly
    zone = float(zone_line(radius[0], 1.0))
    near = abs(radius[0] - zone) <= BAND_REACH_PX * per_px
    return bool(near and abs(radius[1] - radius[0]) < np.sin(np.radians(TANGENT_DEG)) * per_px)


def _band_may_hide(
    end: Array, other: Array, yuv: NDArray[np.uint8], offset: Array, scene: Scene
) -> bool:
    """Whether the zone line's band past a shaft's ``end`` (photo pixels, ``other`` its far
    end) shows something other than the line: the band is left out of the anomalies, so a
    shaft running on along it would be seen only here [ours].

    The band's pixels (3.5 pixels of the line: the 2.5 the anomalies leave out and a blurred
    edge) ahead of the end, within :data:`TANGENT_DEG` of the shaft's direction (a short
    piece of shaft, the vanes, gives its direction only roughly) and 30 % of the face's
    radius, are compared with the band itself at the same radius elsewhere on the face
    (:func:`_band_around`; within half a pixel, as a radius bin may straddle the line's
    edge): the 2nd to 98th percentile of each YUV channel, widened by :data:`BAND_MARGIN`.
    Three pixels outside it in a channel may be the shaft; a band ahead of the end that looks
    like the band elsewhere hides nothing.
    """
    u = _unit(np.array([other, end]).ravel())
    r = scene.face_radius
    per_px = r / scene.face_px  # metres per pixel, roughly (as the anomalies' bands)
    reach = max(0.3 * scene.face_px, 2.0)
    height, width = yuv.shape[:2]
    x0, y0 = np.floor(end - offset - reach).astype(int)
    x1, y1 = np.ceil(end - offset + reach).astype(int)
    ys, xs = np.mgrid[max(y0, 0) : min(y1, height), max(x0, 0) : min(x1, width)]
    pts = np.c_[xs.ravel(), ys.ravel()].astype(float) + offset
    rel = pts - end
    t = rel @ u
    gap = np.hypot(*rel.T)
    ahead = (gap >= 2.0) & (gap <= reach) & (t >= np.cos(np.radians(TANGENT_DEG)) * gap)
    rho = np.hypot(*to_plane(scene.g_m, pts[ahead]).T)
    zone = float(zone_line(np.hypot(*to_plane(scene.g_m, end[None])[0]), r))
    band = np.abs(rho - zone) < BAND_REACH_PX * per_px
    if not band.any():
        return False
    pixels = pts[ahead][band]
    colours = yuv[(pixels[:, 1] - offset[1]).astype(int), (pixels[:, 0] - offset[0]).astype(int)]
    bins = np.rint((rho[band] - zone) / (0.5 * per_px))
    ref_px = _band_around(end, zone, per_px, reach, scene, offset, (width, height))
    ref_rho = np.hypot(*to_plane(scene.g_m, ref_px + offset).T)
    ref_bins = np.rint((ref_rho - zone) / (0.5 * per_px))
    ref_all = yuv[ref_px[:, 1], ref_px[:, 0]].astype(float)
    off = 0
    for k in np.unique(bins):
        ref = ref_all[np.abs(ref_bins - k) <= 1]  # (a bin may straddle the line's edge)
        if ref.shape[0] < 10:
            return True  # nothing to compare with: in doubt
        low, high = np.quantile(ref, [0.02, 0.98], axis=0)
        here = colours[bins == k].astype(float)
        outside = (here < low - BAND_MARGIN) | (here > high + BAND_MARGIN)
        off += int(np.sum(np.any(outside, axis=1)))
        if off >= 3:
            return True
    return False


def _band_around(
    end: Array,
    zone: float,
    per_px: float,
    reach: float,
    scene: Scene,
    offset: Array,
    size: tuple[int, int],
) -> NDArray[np.intp]:
    """Pixels (x, y, of the region whose corner is ``offset``) of the band of the zone line at
    radius ``zone`` (3.5 pixels either side), all around the face but farther than ``reach``
    from ``end``: 180 directions × the band's width in quarter pixels, each pixel once."""
    angles = np.linspace(0.0, 2 * np.pi, 180, endpoint=False)
    radii = zone + per_px * np.arange(-BAND_REACH_PX, BAND_REACH_PX + 0.25, 0.25)
    plane = (radii[:, None, None] * np.c_[np.cos(angles), np.sin(angles)][None]).reshape(-1, 2)
    pts = to_plane(np.asarray(np.linalg.inv(scene.g_m), float), plane)  # plane to pixels
    pts = pts[np.hypot(*(pts - end).T) > reach]
    px = np.unique(np.rint(pts - offset).astype(np.intp), axis=0)
    width, height = size
    keep = (px[:, 0] >= 0) & (px[:, 0] < width) & (px[:, 1] >= 0) & (px[:, 1] < height)
    out: NDArray[np.intp] = px[keep]
    return out


def _entry_end(cues: dict[str, int]) -> int:
    """The end the cues tell, or a refusal when none does or they disagree."""
    ends = set(cues.values())
    if len(ends) > 1:
        raise ArrowNotFound(
            "no arrow tip on the face, and the cues to the shaft's entry end disagree: "
            + "; ".join(f"end {end + 1}: {name}" for name, end in cues.items())
        )
    if not ends:
        raise ArrowNotFound(
            "no arrow tip on the face, and the shaft's entry point cannot be told from its nock "
            "end (no coloured nock, vanes, shadow or edge to tell it, and the shaft could lean "
            "either way)"
        )
    return ends.pop()


def _along(mask: NDArray[np.bool_], shaft: Shaft) -> tuple[Array, Array]:
    """Positions t (pixels from end 0 towards end 1) and distances from the line of the
    pixels of ``mask``."""
    u = _unit(shaft.ends.ravel())
    v, x = np.nonzero(mask)
    rel = np.c_[x, v].astype(float) - shaft.ends[0]
    return rel @ u, np.abs(rel @ np.array([-u[1], u[0]]))


def _shaded_tail(
    anomaly: NDArray[np.uint8], shaded: NDArray[np.bool_], shaft: Shaft, entry: int
) -> float:
    """How far in from the entry end the run's anomalies are shaded ring colours (a shadow in
    line with the shaft may have lengthened it), pixels: coming in from the entry end, the
    first stretch of ``2·half`` pixels whose anomalies are mostly not shaded; 0 when it starts
    at the end [ours]."""
    span = float(np.linalg.norm(shaft.ends[1] - shaft.ends[0]))
    t, d = _along(anomaly.astype(bool), shaft)
    on = (d <= shaft.half) & (t >= 0) & (t <= span)
    dark = shaded[np.nonzero(anomaly)][on]
    depth = (t[on] if entry == 0 else span - t[on]).astype(int)  # pixels in from the entry end
    n = int(np.ceil(span)) + 1
    lit = np.bincount(depth[~dark], minlength=n)[:n]
    every = np.bincount(depth, minlength=n)[:n]
    w = max(int(2 * shaft.half), 4)
    window = np.ones(w)
    lit_w, every_w = np.convolve(lit, window)[w - 1 :], np.convolve(every, window)[w - 1 :]
    shaft_here = np.flatnonzero((every_w > 0) & (lit_w >= 0.5 * every_w))
    cut = float(shaft_here[0]) if len(shaft_here) else span
    return cut if cut >= max(3.0, shaft.half) else 0.0


def _middle(
    anomaly: NDArray[np.uint8], shaded: NDArray[np.bool_], yuv: NDArray[np.uint8], shaft: Shaft
) -> tuple[float, Array]:
    """The shaft's width (anomaly pixels per pixel of length) and colour (median YUV of its
    anomalies within a pixel of its axis that are not shaded: the core, not the edges blurred
    into the ring) in its middle third, away from the vanes and the ends."""
    span = float(np.linalg.norm(shaft.ends[1] - shaft.ends[0]))
    mask = anomaly.astype(bool)
    t, d = _along(mask, shaft)
    on = (d <= shaft.half) & (t >= span / 3) & (t <= 2 * span / 3)
    v, x = np.nonzero(mask)
    lit = on & (d <= 1.0) & ~shaded[v, x]
    pick = lit if lit.any() else on
    colour = np.median(yuv[v[pick], x[pick]].astype(float), axis=0) if pick.any() else np.zeros(3)
    return float(on.sum()) / max(span / 3, 1.0), colour


def caps_a_shaft(contour: Array, region: Region, scene: Scene, tip_px: float) -> bool:
    """Whether a tip-coloured blob (its contour, photo pixels) is a coloured nock on the end of
    a shaft rather than a tip on the face [ours].

    A shaft leaves the blob when a straight line of non-tip anomalies near it (within 30 % of
    the face's radius, not a ring's arc, not shaded ring colours: the shadow leaves a tip
    too) ends at it and points at it. From a tip the shaft goes out towards the camera,
    leaning at most ~30° from the face's normal; a line that no shaft from the blob leaning up
    to :data:`MAX_LEAN_DEG` + :data:`LEAN_MARGIN_DEG` could make, for any focal length the
    face allows (:func:`poses`), runs the other way: from the entry to a nock. Where the tip
    spans fewer than :data:`SMALL_TIP_PX` pixels (``tip_px``) its width no longer tells it from
    a nock, and a line needing more than :data:`MAX_LEAN_DEG` already makes it one."""
    from archer.vision.render import TIP

    g_m, face_radius, face_px = scene.g_m, scene.face_radius, scene.face_px
    classes, offset = region.classes, region.offset
    centre = contour.mean(axis=0)
    size = float(np.ptp(contour, axis=0).max()) / 2 + 1  # the blob's radius, pixels
    reach = int(max(20, 0.3 * face_px))
    (x0, y0), (h, w) = (centre - offset).astype(int) - reach, classes.shape
    xa, ya, xb, yb = max(x0, 0), max(y0, 0), min(x0 + 2 * reach, w), min(y0 + 2 * reach, h)
    if xb - xa < 8 or yb - ya < 8:
        return False
    vv, uu = np.mgrid[ya:yb, xa:xb]
    corner = offset + np.array([xa, ya], float)
    plane = to_plane(g_m, np.c_[uu.ravel(), vv.ravel()] + offset)
    radius = np.hypot(*plane.T).reshape(uu.shape)
    ring = predicted_ring(radius, face_radius)
    band = np.abs(radius - zone_line(radius, face_radius)) < BAND_PX * face_radius / face_px
    window = classes[ya:yb, xa:xb]
    shade = shaded_rings(region.yuv[ya:yb, xa:xb], region.ring_yuv[ring - 1])
    keep = (window != ring) & (window != TIP) & (radius < ON_FACE * face_radius) & ~band & ~shade
    mask = keep.astype(np.uint8)
    to_face = np.diag([1 / face_radius, 1 / face_radius, 1.0]) @ g_m
    shift = np.array([[1.0, 0, corner[0]], [0, 1.0, corner[1]], [0, 0, 1.0]])
    u = _leaving(mask, centre - corner, size, face_px, to_face @ shift)
    if u is None:
        return False
    entry = to_plane(g_m, centre[None])[0]
    far = centre + reach * u
    lean = min(lean_angle(pose, entry, far) for pose in poses(g_m, scene.image_size))
    small = tip_px < SMALL_TIP_PX
    return lean > MAX_LEAN_DEG + LEAN_MARGIN_DEG or (small and lean > MAX_LEAN_DEG)


def _leaving(
    mask: NDArray[np.uint8], centre: Array, size: float, face_px: float, to_face: Array
) -> Array | None:
    """The direction (unit, away from ``centre``) of the longest straight line of ``mask``,
    not a ring's arc (``to_face``: its pixels → face radii), that ends within ``size`` + 4
    pixels of ``centre`` and points at it; ``None`` if none."""
    length = max(8, int(0.06 * face_px))
    lines = cv2.HoughLinesP(
        mask * 255, 1, np.pi / 360, threshold=length, minLineLength=length, maxLineGap=6
    )
    if lines is None:
        return None
    seg = _drop_arcs(np.asarray(lines, float).reshape(-1, 4), to_face)
    seg = seg[np.argsort(-np.hypot(seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1]))]
    for a, b in zip(seg[:, :2], seg[:, 2:], strict=True):
        near, far = (a, b) if np.linalg.norm(a - centre) < np.linalg.norm(b - centre) else (b, a)
        u = (far - near) / max(float(np.linalg.norm(far - near)), 1e-9)
        off = abs(float((centre - near) @ np.array([-u[1], u[0]])))
        if np.linalg.norm(near - centre) <= size + 4 and off <= size / 2 + 2:
            return u
    return None
