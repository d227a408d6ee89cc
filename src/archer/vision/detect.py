"""Find the face and the arrow in a photo and return the hit in metres on the target plane.

Pipeline (after [RAS13 §7.4]; the adaptation and the geometry are ours):

1. Colours (:mod:`archer.vision.adapt`): the face is seeded by a broad hue prior, then one
   Gaussian per ring colour (YUV) is fitted to this photo's own pixels, so no calibration is
   needed for a standard face. A calibrated :class:`~archer.vision.colour.ColourModel` may be
   passed instead (an unusual face or tip).
2. Rings and perspective (:mod:`archer.vision.face`): the outlines of the discs of colours ≤ k
   fit the image → plane map G.
3. Orientation (:mod:`archer.vision.orientation`): a declared roll, an ArUco marker, or the
   boss's or paper's edges fix the plane's axes; else the camera is assumed level, which lowers
   the confidence, and the detection says so.
4. The arrow (:mod:`archer.vision.arrows`): a tip-coloured, tip-sized, round blob on the face
   (with a previous photo: one that is new since then). Several candidates raise
   :class:`MultipleArrows`; a coloured blob that is no tip (a coloured nock) is never reported
   as the hit.
5. Hit = tip centre in (lateral, vertical) metres, scaled by the known face diameter, with a
   confidence from the predicted error (:func:`predicted_error`, :func:`confidence_score`).

+lateral is the archer's left, +vertical is up (:mod:`archer.vision.render`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cache, cached_property
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from archer._validation import Array, finite_array, positive
from archer.vision.adapt import PhotoColours, Seed, fit_colours, seed_face
from archer.vision.arrows import Blob, changed, find_blobs, half_colour_blob, tip_pieces
from archer.vision.colour import ColourModel
from archer.vision.errors import (
    ArrowNotFound,
    ArrowOffFace,
    BlankImage,
    ImageError,
    MultipleArrows,
    TargetNotFound,
)
from archer.vision.face import (
    fit_face_dropping_outermost,
    orient,
    ring_outlines,
    rotate_plane,
    to_pixel,
    to_plane,
)
from archer.vision.orientation import Orientation, blank_face, from_edges, from_marker
from archer.vision.render import TIP
from archer.vision.shaft import (
    BAND_PX,
    ON_FACE,
    SMALL_TIP_PX,
    Entry,
    Region,
    Scene,
    anomalies,
    at_nock_end,
    caps_a_shaft,
    find_shaft_entry,
    off_face,
    predicted_ring,
    shaded_rings,
    strip,
    tip_coloured,
    zone_line,
)

WORK_SIZE = 700  # the orientation works on images at most this wide [ours]
SEED_SIZE = 400  # the seed works on images at most this wide [ours]
MAX_BLUR = 0.25  # largest edge spread, as a fraction of a ring's width [ours]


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
        tip_roundness: least minor/major axis ratio of a tip blob on the plane [ours: a disc
            seen through the fitted perspective is round; a nock is a cylinder twice as long as
            wide].
        tip_width: least width of a tip blob on the plane, relative to the tip's diameter, less
            one pixel [ours: a 3 cm tip's hull keeps ≥ 0.75 of its width when the shaft hides
            part of it; a nock, at most 1.3 shaft diameters (≤ 1.2 cm) wide and magnified by
            parallax at most 1.6× (a 0.7 m arrow, the camera 1.8 m away), stays below 0.65].
        min_tip_px: least tip diameter in pixels for a photo to show the tip.
        roll_deg: the camera's roll if known (the user or the camera mount), degrees; ``None``:
            measure it from the scene, or assume a level camera.
        low_confidence: detections below this confidence are flagged as unreliable.
    """

    face_diameter: float = 0.5
    tip_diameter: float = 0.03
    max_radius: float | None = None
    min_rings: int = 3
    max_ring_rms: float = 0.02
    tip_area_range: tuple[float, float] = (0.45, 2.0)
    tip_roundness: float = 0.6
    tip_width: float = 0.75
    min_tip_px: float = 4.0
    roll_deg: float | None = None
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
        if not 0 <= self.tip_roundness < 1:
            raise ValueError(f"tip_roundness must lie in [0, 1), got {self.tip_roundness}")
        if not 0 <= self.tip_width < 1:
            raise ValueError(f"tip_width must lie in [0, 1), got {self.tip_width}")
        positive(self.min_tip_px, "min_tip_px")
        if self.roll_deg is not None:
            finite_array(self.roll_deg, "roll_deg")
            if abs(self.roll_deg) > 45:
                raise ValueError(f"roll_deg must lie in [-45, 45], got {self.roll_deg}")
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
        orientation: where the plane's axes came from (``declared``, ``ArUco marker``,
            ``boss or paper edges``, ``assumed level``).
        predicted_error: the error the confidence was computed from, metres.
        notes: what lowered the confidence, for people.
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
    orientation: str = "assumed level"
    predicted_error: float = 0.0
    notes: tuple[str, ...] = ()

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


# ---------------------------------------------------------------------------------- together
@dataclass(frozen=True, eq=False)
class Face:
    """A found face: the image → plane map in face radii (not yet oriented), the fit's RMS and
    rings, the region worked on (x0, y0, x1, y1) with its YUV pixels and class map, and the
    photo's own colours (``None`` with a calibrated model)."""

    g: Array
    rms: float
    rings: int
    box: tuple[int, int, int, int]
    classes: NDArray[np.uint8]
    face_px: float
    yuv: NDArray[np.uint8]
    colours: PhotoColours | None

    @cached_property
    def tip_pieces(self) -> NDArray[np.uint8]:
        """The class map's tip-coloured pixels, specks removed (found once)."""
        return tip_pieces(self.classes)


def find_face(img: NDArray[np.uint8], model: ColourModel | None, config: DetectorConfig) -> Face:
    """Seed, adapt the colours, classify the face's region and fit the rings.

    Raises:
        TargetNotFound: no face, or its rings do not fit (with the reason, e.g. too blurred).
    """
    h, w = img.shape[:2]
    yuv = np.asarray(cv2.cvtColor(img, cv2.COLOR_BGR2YUV), np.uint8)
    k = max(1, int(np.ceil(max(w, h) / SEED_SIZE)))
    try:
        small = seed_face(np.ascontiguousarray(yuv[::k, ::k]))
    except TargetNotFound as exc:
        grey = np.asarray(cv2.cvtColor(img[::k, ::k], cv2.COLOR_BGR2GRAY), np.uint8)
        blur = _blur_px(grey) * k
        if blur > 0.01 * max(w, h) + 2:
            raise TargetNotFound(
                f"no archery face found, and the photo is too blurred for the rings: edges "
                f"spread over {blur:.1f} pixels"
            ) from exc
        raise
    seed = Seed(
        ((small.centre[0] + 0.5) * k - 0.5, (small.centre[1] + 0.5) * k - 0.5),
        (small.axes[0] * k, small.axes[1] * k),
        small.angle,
    )
    reach = seed.face_px * max(
        1.5, 1.15 * (config.accept_radius + config.tip_diameter) / config.face_radius
    )
    x0, y0 = max(int(seed.centre[0] - reach), 0), max(int(seed.centre[1] - reach), 0)
    x1, y1 = min(int(seed.centre[0] + reach) + 1, w), min(int(seed.centre[1] + reach) + 1, h)
    if x1 - x0 < 16 or y1 - y0 < 16:
        raise TargetNotFound("no archery face in the image: the candidate lies off the photo")
    region = np.ascontiguousarray(yuv[y0:y1, x0:x1])
    colours = None
    if model is not None:
        classes = model.classify(np.ascontiguousarray(img[y0:y1, x0:x1]))
    else:
        colours = fit_colours(region, seed, (x0, y0))
        classes = colours.classify(region)
    offset = np.array([x0, y0], float)
    outlines = ring_outlines(
        classes, seed.face_px, offset, image=np.ascontiguousarray(img[y0:y1, x0:x1])
    )
    blur = _blur_px(np.asarray(cv2.cvtColor(img[y0:y1, x0:x1], cv2.COLOR_BGR2GRAY), np.uint8))
    try:
        g, rms, rings = fit_face_dropping_outermost(outlines, config.min_rings, config.max_ring_rms)
    except TargetNotFound as exc:
        if blur > 0.02 * seed.face_px + 2:
            raise TargetNotFound(
                f"the photo is too blurred for the rings: edges spread over {blur:.1f} pixels "
                f"on a face of radius {seed.face_px:.0f} pixels ({exc})"
            ) from exc
        raise
    if blur > MAX_BLUR * 0.2 * seed.face_px:
        raise TargetNotFound(
            f"the photo is too blurred for the rings: edges spread over {blur:.1f} pixels, more "
            f"than {MAX_BLUR:.0%} of a ring's width ({0.2 * seed.face_px:.0f} pixels)"
        )
    return Face(g, rms, rings, (x0, y0, x1, y1), classes, seed.face_px, region, colours)


def _blur_px(gray: NDArray[np.uint8]) -> float:
    """Edge spread in pixels: contrast over the steepest gradients (a step blurred by a
    Gaussian of σ has a peak gradient of contrast / (σ √(2π))) [ours]."""
    g = gray.astype(np.float32)
    grad = cv2.magnitude(
        cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3), cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3)
    )
    counts = np.cumsum(np.bincount(gray.ravel(), minlength=256))
    lo, hi = (
        _quantile_sorted(lambda r: np.searchsorted(counts, r, "right"), g.size, q)
        for q in (0.05, 0.95)
    )
    peak = _quantile(grad.ravel(), 0.995) / 8
    return float((hi - lo) / max(peak, 1e-6) / np.sqrt(2 * np.pi))


def _quantile_sorted(at: Callable[[NDArray[np.intp]], NDArray[Any]], n: int, q: float) -> float:
    """The q-quantile (``np.percentile``'s linear rule) of n values, ``at(ranks)`` giving the
    values of the given ranks in sorted order."""
    pos = q * (n - 1)
    k = int(np.floor(pos))
    a, b = np.asarray(at(np.array([k, min(k + 1, n - 1)])), float)
    return float(a + (pos - k) * (b - a))


def _quantile(x: NDArray[Any], q: float) -> float:
    """The q-quantile of ``x`` as ``np.percentile`` gives it, by one partial sort of the values
    it can be (:func:`_top`)."""
    n = x.size
    k = int(np.floor(q * (n - 1)))
    top = _top(x, q, n - k)
    ranks = np.array([k, min(k + 1, n - 1)]) - (n - top.size)  # ranks within ``top``
    part = np.partition(top, ranks)
    return _quantile_sorted(lambda r: part[r - (n - top.size)], n, q)


def _top(x: NDArray[Any], q: float, m: int) -> NDArray[Any]:
    """The largest values of ``x``, at least ``m`` of them: those at or above the
    (1 − 4 (1 − q))-quantile of every 16th value when there are ``m`` such, else all."""
    sub = x[::16]
    j = int(max(0.0, 1 - 4 * (1 - q)) * (sub.size - 1))
    top = x[x >= np.partition(sub, j)[j]]
    return top if top.size >= m else x


def _orientation(
    img: NDArray[np.uint8], face: Face, config: DetectorConfig
) -> tuple[Array, Orientation]:
    """The face's map oriented by the declared roll, a marker, the boss's edges, or level."""
    h, w = img.shape[:2]
    principal = np.array([(w - 1) / 2, (h - 1) / 2])
    if config.roll_deg is not None:
        return orient(face.g, principal, config.roll_deg), Orientation(0.0, "declared", 0.3)
    level = orient(face.g, principal)
    k = max(1, int(np.ceil(max(w, h) / WORK_SIZE)))
    gray = np.asarray(cv2.cvtColor(img[::k, ::k], cv2.COLOR_BGR2GRAY), np.uint8)
    small = level @ np.diag([float(k), float(k), 1.0])
    reach = int(3 * face.face_px / k)
    cu, cv = to_pixel(np.linalg.solve(small, np.array([0.0, 0.0, 1.0])))
    x0, y0 = max(int(cu) - reach, 0), max(int(cv) - reach, 0)
    x1, y1 = min(int(cu) + reach, gray.shape[1]), min(int(cv) + reach, gray.shape[0])
    shift = np.array([[1.0, 0, x0], [0, 1.0, y0], [0, 0, 1.0]])
    roi = blank_face(np.ascontiguousarray(gray[y0:y1, x0:x1]), small @ shift)
    found = from_marker(roi, small @ shift)
    if found is None:  # the edges at most 400 pixels wide: long segments keep their angle
        j = max(1, int(np.ceil(max(roi.shape) / 400)))
        # averaged over j × j blocks, not sampled: a straw boss's grain sampled aliases into
        # specks that break its edges into short pieces [ours]; block (x, y) is centred on
        # pixel (j x + (j − 1)/2, j y + (j − 1)/2)
        size = (roi.shape[1] // j, roi.shape[0] // j)
        edges = (
            roi
            if j == 1
            else np.asarray(cv2.resize(roi, size, interpolation=cv2.INTER_AREA), np.uint8)
        )
        half = (j - 1) / 2
        blocks = np.array([[float(j), 0.0, half], [0.0, float(j), half], [0.0, 0.0, 1.0]])
        found = from_edges(edges, small @ shift @ blocks, face.face_px / (k * j))
    if found is None:
        return level, Orientation(0.0, "assumed level", ASSUMED_ROLL_SIGMA_DEG)
    return rotate_plane(level, found.rotation_deg), found


def detect(
    image: NDArray[np.uint8],
    model: ColourModel | None = None,
    config: DetectorConfig | None = None,
    *,
    previous: NDArray[np.uint8] | None = None,
) -> Detection:
    """Detect the hit of the arrow in ``image`` (BGR ``uint8``).

    Args:
        image: the photo.
        model: calibrated colour models; ``None`` (the default) adapts the colours to the photo.
        config: what the detector knows of the scene (default :class:`DetectorConfig`).
        previous: the photo taken before this arrow was shot (same camera): only an arrow new
            since then is reported.

    Raises:
        ImageError: not a usable colour image.
        BlankImage: a blank frame.
        TargetNotFound: no face found (or too blurred for its rings).
        ArrowNotFound: no arrow tip on the face (or the photo too small for the tip).
        MultipleArrows: more than one candidate arrow (and no previous photo to tell them apart).
        ArrowOffFace: the tip is farther than ``config.accept_radius`` from the centre.
    """
    config = config or DetectorConfig()
    img = check_image(image)
    face = find_face(img, model, config)
    g, orientation = _orientation(img, face, config)
    r = config.face_radius
    g_m = np.diag([r, r, 1.0]) @ g
    centre_px = to_pixel(np.linalg.solve(g_m, np.array([0.0, 0.0, 1.0])))
    tip_px_size = config.tip_diameter / _metres_per_pixel(g_m, centre_px)
    if tip_px_size < config.min_tip_px:
        raise ArrowNotFound(
            f"the photo is too small for the tip: a {100 * config.tip_diameter:.0f} cm tip spans "
            f"{tip_px_size:.1f} pixels, at least {config.min_tip_px:.0f} needed"
        )
    new = None
    if previous is not None:
        prev = check_image(previous)
        if prev.shape != img.shape:
            raise ImageError(f"the previous photo has shape {prev.shape}, this one {img.shape}")
        before = find_face(prev, model, config)
        principal = np.array([(img.shape[1] - 1) / 2, (img.shape[0] - 1) / 2])
        h_map = np.linalg.inv(orient(face.g, principal)) @ orient(before.g, principal)
        new = changed(img, prev, h_map, face.box)
    x0, y0 = face.box[:2]
    search = config.accept_radius + config.tip_diameter / 2
    blobs = find_blobs(
        face.classes,
        np.array([x0, y0], float),
        g_m,
        config.tip_diameter,
        search,
        new,
        pieces=face.tip_pieces,
    )
    corner = np.array([x0, y0], float)
    tips = [t for t in (_as_tip(b, face.yuv, corner, g_m, config) for b in blobs) if t is not None]
    scene = _scene(img, face, g_m, config) if face.colours is not None else None
    maps = cache(lambda: _shaft_maps(face, g_m, config, new))  # computed once, if at all
    if scene is not None:  # a coloured nock on a shaft's far end is no tip
        assert face.colours is not None
        region = Region(face.classes, face.yuv, np.array([x0, y0], float), _ring_yuv(face.colours))
        tip_px = [config.tip_diameter / max(b.pixel, 1e-9) for b in tips]
        tips = [
            b
            for b, n in zip(tips, tip_px, strict=True)
            if not caps_a_shaft(b.pixels, region, scene, n)
            and not _small_tip_on_a_nock(b, face, config, maps, scene)
        ]
    if len(tips) > 1:
        where = ", ".join(f"({b.centre[0]:+.3f}, {b.centre[1]:+.3f})" for b in tips)
        raise MultipleArrows(f"{len(tips)} arrow tips found, at {where} m; expected one")
    if not tips:
        if scene is None:
            _no_tip(blobs, search)
        assert scene is not None
        try:
            return _from_shaft(face, g_m, orientation, config, new is not None, maps(), scene)
        except (ArrowNotFound, MultipleArrows) as exc:
            raise type(exc)(
                f"no arrow tip on the face (searched within {search:.3f} m of the centre), and "
                f"no shaft's entry: {exc}"
            ) from exc
    tip = tips[0]
    radius = float(np.hypot(*tip.centre))
    if radius > config.accept_radius:
        raise ArrowOffFace(radius, config.accept_radius)
    sigma, notes = predicted_error(
        face.rms * r,
        tip,
        orientation,
        _metres_per_pixel(g_m, to_pixel(np.linalg.solve(g_m, [*tip.centre, 1.0]))),
        config,
    )
    confidence = confidence_score(sigma)
    inv = np.linalg.inv(g_m)
    return Detection(
        hit=tip.centre,
        confidence=confidence,
        reliable=confidence >= config.low_confidence,
        centre_px=centre_px,
        tip_px=to_pixel(inv @ [tip.centre[0], tip.centre[1], 1.0]),
        image_to_plane=g_m / np.linalg.norm(g_m),
        rings=face.rings,
        ring_rms=face.rms * r,
        tip_area_ratio=tip.area_ratio,
        orientation=orientation.source,
        predicted_error=sigma,
        notes=notes,
    )


ShaftMaps = tuple[NDArray[np.uint8], NDArray[np.bool_]]  # anomalies, shaded ring colours


def _from_shaft(
    face: Face,
    g_m: Array,
    orientation: Orientation,
    config: DetectorConfig,
    with_previous: bool,
    maps: ShaftMaps,
    scene: Scene,
) -> Detection:
    """The hit where the shaft enters the face (an arrow without a coloured tip); ``maps``
    are the face's :func:`_shaft_maps`, ``scene`` its :func:`_scene`."""
    r = config.face_radius
    anomaly, shaded = maps
    offset = np.array(face.box[:2], float)
    try:
        entry = find_shaft_entry(anomaly, shaded, face.yuv, offset, scene)
    except MultipleArrows as exc:
        why = "new since the previous photo" if with_previous else "and no previous photo"
        raise MultipleArrows(f"{exc}, {why}") from exc
    _check_entry_visible(face, entry, g_m, config)
    hit = entry.point
    radius_hit = float(np.hypot(*hit))
    if radius_hit > config.accept_radius:
        raise ArrowOffFace(radius_hit, config.accept_radius)
    here = _metres_per_pixel(g_m, entry.pixel)
    rings = RING_SHARE * face.rms * r * (1 + radius_hit / r)
    shaft = here * (1.0 + entry.width_px / 2)  # the silhouette's end: blur and its cap
    roll = radius_hit * np.radians(orientation.sigma_deg)
    shadow = _shadow_length(entry, g_m)
    sigma = float(np.sqrt(rings**2 + shaft**2 + roll**2 + SHAFT_SIGMA**2 + shadow**2))
    told = "; ".join(entry.cues)
    notes = [f"no coloured tip: the hit is where the shaft enters the face ({told})"]
    if shadow > 0:
        notes.append(
            f"the shaft's last {entry.shadow:.0f} pixels may be its shadow, in line with it: "
            f"the entry may lie {1000 * shadow:.1f} mm farther in"
        )
    confidence = confidence_score(sigma)
    if not entry.agreed:
        why = entry.doubt or "only one cue told the shaft's entry end from its nock end"
        notes.append(f"{why}: the confidence is capped below {config.low_confidence}")
        confidence = min(confidence, SHAFT_CONFIDENCE_CAP * config.low_confidence)
    if not orientation.measured:
        notes.append(_level_note(orientation, roll))
    return Detection(
        hit=hit,
        confidence=confidence,
        reliable=confidence >= config.low_confidence,
        centre_px=to_pixel(np.linalg.solve(g_m, np.array([0.0, 0.0, 1.0]))),
        tip_px=entry.pixel,
        image_to_plane=g_m / np.linalg.norm(g_m),
        rings=face.rings,
        ring_rms=face.rms * r,
        tip_area_ratio=0.0,
        orientation=orientation.source,
        predicted_error=sigma,
        notes=tuple(notes),
    )


def _shadow_length(entry: Entry, g_m: Array) -> float:
    """On the plane, metres: the stretch in from the entry end that may be the shaft's shadow
    (``entry.shadow`` pixels towards the far end), all of it one σ of the hit [ours]."""
    if entry.shadow <= 0:
        return 0.0
    span = entry.other_end - entry.pixel
    inner = entry.pixel + entry.shadow * span / max(float(np.linalg.norm(span)), 1e-9)
    return float(np.hypot(*(to_plane(g_m, inner[None])[0] - entry.point)))


def _shaft_maps(
    face: Face, g_m: Array, config: DetectorConfig, new: NDArray[np.bool_] | None
) -> ShaftMaps:
    """The face's region's anomalies (on the face and around it, only the changed pixels with a
    previous photo) and its shaded ring colours (:mod:`archer.vision.shaft`)."""
    assert face.colours is not None
    x0, y0, x1, y1 = face.box
    plane = to_plane(g_m, pixel_grid(face.box))
    radius = np.hypot(*plane.T).reshape(y1 - y0, x1 - x0)
    r = config.face_radius
    pixel = _metres_per_pixel(g_m, to_pixel(np.linalg.solve(g_m, np.array([0.0, 0.0, 1.0]))))
    band = np.abs(radius - zone_line(radius, r)) < BAND_PX * pixel  # zone lines and edges
    around, background = off_face(face.yuv, radius, band, r)
    anomaly = anomalies(face.classes, radius, band, r) | around
    if new is not None:
        anomaly &= new.astype(np.uint8)
    ring = predicted_ring(radius, r).astype(int)
    ring_yuv = _ring_yuv(face.colours).astype(np.float32)  # shaded_rings works in float32
    expected = np.where((radius < ON_FACE * r)[..., None], ring_yuv[ring - 1], background)
    return anomaly, shaded_rings(face.yuv, expected)


def pixel_grid(box: tuple[int, int, int, int]) -> Array:
    """The pixels (u, v) of the box (x0, y0, x1, y1), row by row, as floats ``(n, 2)``."""
    x0, y0, x1, y1 = box
    pts = np.empty((y1 - y0, x1 - x0, 2))
    pts[..., 0] = np.arange(x0, x1)
    pts[..., 1] = np.arange(y0, y1)[:, None]
    return pts.reshape(-1, 2)


def _small_tip_on_a_nock(
    blob: Blob, face: Face, config: DetectorConfig, maps: Callable[[], ShaftMaps], scene: Scene
) -> bool:
    """Whether a tip candidate too small to be told from a nock by its width (fewer than
    :data:`archer.vision.shaft.SMALL_TIP_PX` pixels across) sits at the end of the face's shaft
    that its cues other than colour call the nock end (``maps`` gives the face's
    :func:`_shaft_maps`, ``scene`` is its :func:`_scene`)."""
    if config.tip_diameter / max(blob.pixel, 1e-9) >= SMALL_TIP_PX:
        return False
    anomaly, shaded = maps()
    anomaly = anomaly & (face.classes != TIP).astype(np.uint8)  # not in place: maps are shared
    offset = np.array(face.box[:2], float)
    return at_nock_end(blob.pixels.mean(axis=0), anomaly, shaded, face.yuv, offset, scene)


def _ring_yuv(colours: PhotoColours) -> Array:
    """The five ring colours' means (YUV), gold … white."""
    return np.array([colours.means[colours.classes == k][0] for k in range(1, 6)])


def _scene(img: NDArray[np.uint8], face: Face, g_m: Array, config: DetectorConfig) -> Scene:
    """What the shaft's cues know of the photo (:class:`archer.vision.shaft.Scene`)."""
    offset = np.array(face.box[:2], float)
    size = (img.shape[1], img.shape[0])
    nocks = tip_coloured(face.classes, offset, face.tip_pieces)
    return Scene(g_m, config.face_radius, face.face_px, size, nocks)


SHAFT_SIGMA = 0.003  # where the silhouette ends vs. where the shaft's axis meets the face, m [ours]
# A shaft's entry told by one cue alone is reported below the answer bar: single cues pick the
# wrong end too often to answer on [ours, benchmarks/bench_vision.py].
SHAFT_CONFIDENCE_CAP = 0.9


HIDDEN_CHI2 = 25.0  # a colour this close (squared Mahalanobis) to a ring's may pass for it [ours]
HIDDEN_SHARE = 0.3  # a shaft whose pixels take a ring's class this often hides on it [ours]


def _check_entry_visible(face: Face, entry: Entry, g_m: Array, config: DetectorConfig) -> None:
    """Refuse when the shaft may go on unseen past its end (a shaft on a ring of its own colour
    is no anomaly): on a ring within a few pixels past the end (the boundary's band and a
    blurred edge) the shaft's pixels would pass for that ring's colour.

    A thin shaft's pixels mix its colour with the ring's behind it, so its colour measured on
    the ring it ends on (``entry.colour``) is not what it would show on the next ring. A shaft
    whose anomalies are w pixels wide is about w − 1 pixels wide (a pixel of blurred edge) and
    covers at least β = min(1, (w − 1)/2) of the pixel on its axis; the colour it shows on ring
    ``past`` is then c + (1 − β)(m_past − m_on) for some β between that and 1 (c its measured
    colour, m the rings' means) [ours]. The entry is hidden when any of these lies within
    :data:`HIDDEN_CHI2` of the ring's Gaussian, or when the shaft's own pixels on the other
    rings take that ring's class at least :data:`HIDDEN_SHARE` of the time (a measured colour
    skewed by a coloured fringe can look far from a ring the shaft's pixels are classed as)."""
    assert face.colours is not None
    direction = np.asarray(entry.pixel - entry.other_end, float)
    direction = direction / max(float(np.linalg.norm(direction)), 1e-9)
    steps = np.arange(-1.0, 5.0) * (2 + entry.width_px / 2)  # the first one inside the shaft
    where = to_plane(g_m, entry.pixel[None] + steps[:, None] * direction[None])
    rings = predicted_ring(np.hypot(*where.T), config.face_radius)
    index = {int(c): i for i, c in enumerate(face.colours.classes)}
    means = face.colours.means
    on = int(rings[0])
    least = float(np.clip((entry.width_px - 1) / 2, 0.25, 1.0))
    cover = np.linspace(least, 1.0, 8)
    own = _axis_classes(face, entry, g_m, config)
    for past in sorted(set(rings[1:].tolist())):
        if past not in index:
            continue
        shown = entry.colour[None].astype(float)
        if past != on and on in index:
            shown = shown + (1 - cover)[:, None] * (means[index[past]] - means[index[on]])[None]
        if face.colours.mahalanobis2(shown)[:, index[past]].min() < HIDDEN_CHI2:
            raise ArrowNotFound(
                "no arrow tip on the face, and the shaft's entry point may be hidden: the "
                f"shaft's colour is that of ring colour {past}, just past its end"
            )
        if own[past] >= HIDDEN_SHARE:
            raise ArrowNotFound(
                "no arrow tip on the face, and the shaft's entry point may be hidden: "
                f"{100 * own[past]:.0f} % of the shaft's pixels on other rings take ring colour "
                f"{past}'s class, which is just past its end"
            )


def _axis_classes(face: Face, entry: Entry, g_m: Array, config: DetectorConfig) -> Array:
    """The share of each class (0 … 6) among the pixels on the shaft's axis (within a pixel
    of it, its ends left out) that lie on a ring of another colour: the classes the shaft
    itself takes. On a ring whose class it takes this way, it is no anomaly [ours]."""
    span = entry.pixel - entry.other_end
    length = float(np.linalg.norm(span))
    t = np.arange(2.0, max(length - 2.0, 2.0))
    pts = strip(entry.other_end, span / max(length, 1e-9), t, np.array([-1.0, 0.0, 1.0]))
    pts = pts.reshape(-1, 2)
    x0, y0, x1, y1 = face.box
    x, y = np.rint(pts[:, 0]).astype(int), np.rint(pts[:, 1]).astype(int)
    inside = (x >= x0) & (x < x1) & (y >= y0) & (y < y1)
    radius = np.hypot(*to_plane(g_m, pts[inside]).T)
    ring = predicted_ring(radius, config.face_radius)
    cls = face.classes[y[inside] - y0, x[inside] - x0].astype(int)
    on = radius < ON_FACE * config.face_radius
    share = np.zeros(7)
    for k in range(1, 6):
        other = on & (ring != k)
        if other.sum() >= 5:
            share[k] = float((cls[other] == k).mean())
    return share


def _as_tip(
    blob: Blob, yuv: NDArray[np.uint8], corner: Array, g_m: Array, config: DetectorConfig
) -> Blob | None:
    """The blob if it has a tip's size and shape, else the blob grown to half its colour
    (:func:`archer.vision.arrows.half_colour_blob`) if that has them, else ``None``.

    The grown blob's hull of pixel squares spans the disc and half a pixel more on each side,
    so it must be a pixel wider than the tip's least width, where the classes' blob may be a
    pixel narrower: a coloured nock grown to its own width stays below it [ours]."""
    area, roundness = config.tip_area_range, config.tip_roundness
    least = config.tip_width * config.tip_diameter
    if blob.is_tip(area, roundness, least):
        return blob
    grown = half_colour_blob(blob, yuv, corner, g_m, config.tip_diameter)
    if grown is None or not grown.is_tip(area, roundness, least + 2 * grown.pixel):
        return None
    return grown


def _level_note(orientation: Orientation, roll: float) -> str:
    return (
        f"orientation not measured (no ArUco marker, no straight boss or paper edges, no "
        f"declared roll): a level camera is assumed, ±{orientation.sigma_deg:.1f}° adds "
        f"{1000 * roll:.1f} mm"
    )


def _no_tip(blobs: list[Blob], search: float) -> None:
    where = f"no arrow tip on the face (searched within {search:.3f} m of the centre)"
    if blobs:
        largest = max(blobs, key=lambda b: b.area_ratio)
        raise ArrowNotFound(
            f"{where}: {len(blobs)} tip-coloured blob(s), none a tip's size and shape (largest "
            f"{largest.area_ratio:.2f}× the tip's area, roundness {largest.roundness:.2f}, "
            f"{100 * largest.width:.1f} cm wide; a coloured nock is not the hit)"
        )
    raise ArrowNotFound(where)


def _metres_per_pixel(g_m: Array, px: Array) -> float:
    """Side of one pixel on the plane at pixel ``px``, metres (√|det| of the map's Jacobian)."""
    d = 0.5
    p = to_plane(g_m, np.asarray(px, float) + np.array([[0.0, 0.0], [d, 0.0], [0.0, d]]))
    (a, b), (c, e) = p[1] - p[0], p[2] - p[0]
    return float(np.sqrt(abs(a * e - b * c)) / d)


RING_SHARE = 0.4  # c: the fit's error over its points' RMS, hundreds of points [calibrated]
ASSUMED_ROLL_SIGMA_DEG = 3.0  # a hand-held camera: ±3° typical, 8° seen [ours]
HALF_CONFIDENCE_ERROR = 0.009  # predicted error at confidence 0.5, metres [calibrated, docs]


def predicted_error(
    ring_rms: float, tip: Blob, orientation: Orientation, pixel: float, config: DetectorConfig
) -> tuple[float, tuple[str, ...]]:
    """The hit's predicted error (metres, one σ) and notes on what made it large [ours].

    σ² = σ_rings² + σ_tip² + σ_roll² with σ_rings = c · ring_rms · (1 + |hit|/R) (the centre
    and the scale of the fit), σ_tip = 0.3 pixel + (tip radius) · |1 − ratio| / 2 (a part of the
    tip hidden or merged with a neighbour moves its centre), σ_roll = |hit| · σ_orientation
    (radians).
    """
    radius = float(np.hypot(*tip.centre))
    rings = RING_SHARE * ring_rms * (1 + radius / config.face_radius)
    tip_sigma = 0.3 * pixel + 0.5 * config.tip_diameter / 2 * abs(1 - tip.area_ratio)
    roll = radius * np.radians(orientation.sigma_deg)
    notes = []
    if not orientation.measured:
        notes.append(_level_note(orientation, roll))
    if tip_sigma > 0.003:
        notes.append(f"the tip's blob is {tip.area_ratio:.2f}× the tip's area")
    return float(np.sqrt(rings**2 + tip_sigma**2 + roll**2)), tuple(notes)


def confidence_score(sigma: float) -> float:
    """Confidence in (0, 1] from the predicted error σ (metres): 2^(−(σ/σ½)²) [ours].

    σ½ = :data:`HALF_CONFIDENCE_ERROR` is set from the renderer's hardest set so that answers at
    confidence ≥ 0.5 lie within 2 cm in at least 99 % of cases (docs/vision.md shows the curve).
    """
    return float(2.0 ** (-((sigma / HALF_CONFIDENCE_ERROR) ** 2)))
