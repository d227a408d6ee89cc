"""Test images: an archery face with arrows, seen by a pinhole camera, with exact truth.

World frame (as :mod:`archer.tasks.archery`): x forward towards the target, y lateral, z up,
right-handed, so **+y is the archer's left**. The face lies in the plane x = D with its centre at
(D, 0, h). A point of the face is written (lateral, vertical) = (y, z − h) in metres: the same
convention as the archery task's feedback. The camera stands near the archer and looks forward, so
+lateral appears to the *left* of the centre in the image and +vertical *above* it.

Pixel coordinates: (u, v) = (column, row) of the pixel centre, v downwards; the principal point
is the image centre ((w − 1)/2, (h − 1)/2) plus the camera's ``principal_offset`` (a cropped
photo), and a radial lens distortion ``k1`` bends straight lines.

The face follows World Archery's colours, from the centre out: gold, red, blue, black, white,
two zones each (10 zones of equal width), in the scene's (printer's) colours. Dividing lines are
drawn inside each colour and, optionally, on the colour boundaries. The face is printed on square
paper (or cut round) and pinned on a square straw or foam boss in front of a wall, with old holes,
pins, an optional ArUco marker and grass below. An arrow is a shaft sticking out of the plane at
the hit point with three vanes and a nock; its style says which part is coloured
(:data:`ARROW_STYLES`). The image is rendered with supersampling, then lit unevenly (with a
glare spot), blurred, mosaicked through a Bayer filter, given sensor noise and JPEG-compressed.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from archer._validation import Array, SeedLike, as_rng, finite_array, positive, vector

# Label ids of the label images (and class ids of the detector).
OTHER, GOLD, RED, BLUE, BLACK, WHITE, TIP = 0, 1, 2, 3, 4, 5, 6
RING_CLASSES = (GOLD, RED, BLUE, BLACK, WHITE)
IGNORE = 255
CLASS_NAMES = {
    OTHER: "other",
    GOLD: "gold",
    RED: "red",
    BLUE: "blue",
    BLACK: "black",
    WHITE: "white",
    TIP: "tip",
}
RGB = tuple[float, float, float]

# sRGB colours (0–255); World Archery's face colours, approximate [ours].
FACE_RGB: dict[int, RGB] = {
    GOLD: (253, 214, 0),
    RED: (227, 30, 36),
    BLUE: (0, 160, 223),
    BLACK: (35, 31, 32),
    WHITE: (246, 246, 242),
}
TIP_RGB: RGB = (40, 230, 60)
SHAFT_RGB: RGB = (55, 55, 60)
FLETCH_RGB: RGB = (150, 50, 190)
BOSS_RGB: RGB = (196, 164, 116)
WALL_RGB: RGB = (118, 126, 104)
PAPER_RGB: RGB = (244, 244, 238)
GRASS_RGB: RGB = (70, 140, 50)
# Which part of an arrow carries the bright colour: the flat tip on the face, the nock only, none.
ARROW_STYLES = ("tip", "nock", "plain")

# Paint ids of the plane (indices into the palette).
_BOSS, _WALL, _LINE_DARK, _LINE_LIGHT, _PAPER, _GRASS, _PIN, _HOLE, _MARK_K, _MARK_W = range(7, 17)


class OffPlaneView(ValueError):
    """Part of the image would see past the target plane (the camera is aimed too far off it)."""


@dataclass(frozen=True)
class Arrow:
    """How an arrow looks (metres, sRGB 0–255).

    Attributes:
        style: which part is coloured, one of :data:`ARROW_STYLES`.
        tip_rgb: colour of the flat tip (``tip``) or of the nock (``nock``).
        shaft_rgb: shaft colour.
        vane_rgb: colour of the three vanes.
        nock_rgb: nock colour when the style is not ``nock``.
        length: visible shaft length out of the face.
        diameter: shaft diameter.
        vane_length: length of the vanes along the shaft.
        vane_height: how far each vane stands off the shaft.
    """

    style: str = "tip"
    tip_rgb: RGB = TIP_RGB
    shaft_rgb: RGB = SHAFT_RGB
    vane_rgb: RGB = FLETCH_RGB
    nock_rgb: RGB = (230, 230, 230)
    length: float = 0.5
    diameter: float = 0.007
    vane_length: float = 0.08
    vane_height: float = 0.012

    def __post_init__(self) -> None:
        if self.style not in ARROW_STYLES:
            raise ValueError(f"arrow style must be one of {ARROW_STYLES}, got {self.style!r}")
        for name in ("length", "diameter", "vane_length", "vane_height"):
            positive(getattr(self, name), f"arrow {name}")


@dataclass(frozen=True)
class Scene:
    """What stands in front of the camera (metres, sRGB 0–255).

    Attributes:
        distance: D, the target plane is x = D (the archery task's 2.2 m).
        target_height: h, height of the face centre above the launch point.
        face_diameter: outer diameter of the face (0.5 m, [CE Fig. 4]; World Archery prints
            0.4, 0.6, 0.8 and 1.22 m).
        boss_size: side of the square boss behind the face.
        tip_diameter: diameter of the flat coloured arrow tip.
        shaft_length: visible length of the shaft out of the face (of the default arrow).
        shaft_diameter: shaft diameter (of the default arrow).
        line_width: width of the dividing lines inside each colour.
        boundary_line_width: width of the lines on the colour boundaries (0: none).
        face_rgb: the five ring colours, gold … white (a printer's rendering of them).
        paper_size: side of the square paper the face is printed on (0: a face cut round).
        paper_rgb: paper colour.
        boss_rgb: boss colour.
        boss_texture: relative amplitude of the boss's texture (straw ≈ 0.15, foam ≈ 0.03).
        wall_rgb: colour behind the boss.
        grass_level: vertical coordinate below which grass grows (``None``: no grass).
        pins: (lateral, vertical) of the pins holding the paper, metres.
        pin_rgb: colour of the pins' heads.
        holes: (lateral, vertical) of old arrow holes, metres.
        marker: ArUco marker (id, lateral, vertical, side) of the 4×4 dictionary, or ``None``.
        arrow: how the arrows look (default :class:`Arrow` with this scene's shaft sizes).
    """

    distance: float = 2.2
    target_height: float = 0.0
    face_diameter: float = 0.5
    boss_size: float = 1.5
    tip_diameter: float = 0.03
    shaft_length: float = 0.5
    shaft_diameter: float = 0.007
    line_width: float = 0.002
    boundary_line_width: float = 0.0
    face_rgb: tuple[RGB, RGB, RGB, RGB, RGB] = tuple(FACE_RGB[c] for c in RING_CLASSES)  # type: ignore[assignment]
    paper_size: float = 0.0
    paper_rgb: RGB = PAPER_RGB
    boss_rgb: RGB = BOSS_RGB
    boss_texture: float = 0.06
    wall_rgb: RGB = WALL_RGB
    grass_level: float | None = None
    pins: tuple[tuple[float, float], ...] = ()
    pin_rgb: RGB = (220, 40, 40)
    holes: tuple[tuple[float, float], ...] = ()
    marker: tuple[int, float, float, float] | None = None
    arrow: Arrow | None = None

    def __post_init__(self) -> None:
        for name in (
            "distance",
            "face_diameter",
            "boss_size",
            "tip_diameter",
            "shaft_length",
            "shaft_diameter",
        ):
            positive(getattr(self, name), name)
        for name in ("line_width", "boundary_line_width", "paper_size", "boss_texture"):
            positive(getattr(self, name), name, allow_zero=True)
        finite_array(self.target_height, "target_height")
        if np.shape(self.face_rgb) != (5, 3):
            raise ValueError(f"face_rgb must hold five RGB colours, got {self.face_rgb!r}")

    @property
    def centre(self) -> Array:
        """World position of the face centre."""
        return np.array([self.distance, 0.0, self.target_height])

    @property
    def arrow_look(self) -> Arrow:
        """The arrows' look: ``arrow``, or the default one with this scene's shaft sizes."""
        if self.arrow is not None:
            return self.arrow
        return Arrow(length=self.shaft_length, diameter=self.shaft_diameter)


@dataclass(frozen=True)
class Camera:
    """A pinhole camera with square pixels and an optional radial lens distortion.

    Attributes:
        position: world position (x, y, z), metres; near the archer (x ≈ 0).
        look_at: world point the optical axis goes through before ``pan_deg``/``tilt_deg``.
        focal_px: focal length in pixels.
        width: image width, pixels.
        height: image height, pixels.
        pan_deg: extra turn to the left about the vertical, degrees.
        tilt_deg: extra pitch upwards, degrees.
        roll_deg: roll about the optical axis, degrees (positive: the image turns clockwise).
        k1: radial distortion: a pixel at normalised radius r_d sees the ray of the undistorted
            point x_d (1 + k1 r_d²) (negative: pincushion, positive: barrel).
        principal_offset: the principal point's offset from the image centre, pixels (a crop).
    """

    position: tuple[float, float, float] = (0.2, -0.5, 0.3)
    look_at: tuple[float, float, float] = (2.2, 0.0, 0.0)
    focal_px: float = 1000.0
    width: int = 640
    height: int = 480
    pan_deg: float = 0.0
    tilt_deg: float = 0.0
    roll_deg: float = 0.0
    k1: float = 0.0
    principal_offset: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        vector(self.position, "camera position", size=3)
        vector(self.look_at, "camera look_at", size=3)
        positive(self.focal_px, "focal_px")
        for name in ("width", "height"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 16:
                raise ValueError(f"camera {name} must be an integer of at least 16, got {value!r}")
        finite_array([self.pan_deg, self.tilt_deg, self.roll_deg, self.k1], "camera angles")
        vector(self.principal_offset, "principal_offset", size=2)
        if abs(self.k1) > 0.5:
            raise ValueError(f"camera k1 must lie in [-0.5, 0.5], got {self.k1}")
        if np.linalg.norm(np.subtract(self.look_at, self.position)) == 0:
            raise ValueError("camera look_at must differ from its position")

    def rotation(self) -> Array:
        """World → camera rotation; rows are the camera's right, down and forward axes."""
        forward = np.subtract(self.look_at, self.position).astype(float)
        forward /= np.linalg.norm(forward)
        yaw = np.arctan2(forward[1], forward[0]) + np.radians(self.pan_deg)
        pitch = np.arcsin(np.clip(forward[2], -1, 1)) + np.radians(self.tilt_deg)
        forward = np.array(
            [np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), np.sin(pitch)]
        )
        right = np.array([np.sin(yaw), -np.cos(yaw), 0.0])  # horizontal, forward × up
        down = np.cross(forward, right)
        roll = np.radians(self.roll_deg)
        right, down = (
            np.cos(roll) * right + np.sin(roll) * down,
            -np.sin(roll) * right + np.cos(roll) * down,
        )
        return np.stack([right, down, forward])

    def intrinsics(self) -> Array:
        """The 3×3 matrix K."""
        return np.array(
            [
                [self.focal_px, 0.0, (self.width - 1) / 2 + self.principal_offset[0]],
                [0.0, self.focal_px, (self.height - 1) / 2 + self.principal_offset[1]],
                [0.0, 0.0, 1.0],
            ]
        )

    def distort(self, pixels: Array) -> Array:
        """Distorted pixel positions of ideal (pinhole) ones, shape ``(..., 2)``."""
        if self.k1 == 0:
            return np.asarray(pixels, float)
        c = self.intrinsics()[:2, 2]
        xu = (np.asarray(pixels, float) - c) / self.focal_px
        xd = xu.copy()
        for _ in range(20):  # fixed point of x_d = x_u / (1 + k1 |x_d|²)
            xd = xu / (1 + self.k1 * np.sum(xd**2, axis=-1, keepdims=True))
        return xd * self.focal_px + c

    def undistort(self, pixels: Array) -> Array:
        """Ideal (pinhole) pixel positions of distorted ones: inverse of :meth:`distort`."""
        c = self.intrinsics()[:2, 2]
        xd = (np.asarray(pixels, float) - c) / self.focal_px
        return xd * (1 + self.k1 * np.sum(xd**2, axis=-1, keepdims=True)) * self.focal_px + c

    def project(self, points: ArrayLike) -> Array:
        """Pixel coordinates (u, v) of world points, shape ``(..., 3) -> (..., 2)``."""
        cam = (np.asarray(points, dtype=float) - np.asarray(self.position)) @ self.rotation().T
        if np.any(cam[..., 2] <= 1e-6):
            raise ValueError("a point to project lies behind the camera")
        pix = cam @ self.intrinsics().T
        return self.distort(pix[..., :2] / pix[..., 2:])

    def plane_homography(self, scene: Scene) -> Array:
        """Homography from face coordinates (lateral, vertical, 1) metres to ideal pixels."""
        rot = self.rotation()
        columns = [rot[:, 1], rot[:, 2], rot @ (scene.centre - np.asarray(self.position))]
        return self.intrinsics() @ np.stack(columns, axis=1)


@dataclass(frozen=True)
class Conditions:
    """Imaging conditions.

    Attributes:
        gain: overall brightness factor.
        gradient: relative brightness change across the image, (left→right, top→bottom).
        vignetting: relative darkening at the corners.
        white_balance: gains of the (R, G, B) channels.
        noise_std: std of the additive Gaussian sensor noise, grey levels.
        blur_sigma: std of the Gaussian (defocus) blur, pixels (0: none).
        jpeg_quality: JPEG quality 1–100, or ``None`` for a lossless image.
        motion_blur: (length in pixels, angle in degrees) of a linear motion blur.
        glare: (strength 0–1, u, v as fractions of the image, radius as a fraction) of a
            bright spot added to the image, or ``None``.
        bayer: pass the image through an RGGB Bayer mosaic and OpenCV's demosaicing.
        light_direction: the light's direction (world, x > 0) that casts the arrows' shadows.
        shadow: how much light the shadow takes away (0: no shadow).
    """

    gain: float = 1.0
    gradient: tuple[float, float] = (0.0, 0.0)
    vignetting: float = 0.0
    white_balance: tuple[float, float, float] = (1.0, 1.0, 1.0)
    noise_std: float = 2.0
    blur_sigma: float = 0.6
    jpeg_quality: int | None = 90
    motion_blur: tuple[float, float] = (0.0, 0.0)
    glare: tuple[float, float, float, float] | None = None
    bayer: bool = False
    light_direction: tuple[float, float, float] = (1.0, -0.3, -0.5)
    shadow: float = 0.0

    def __post_init__(self) -> None:
        positive(self.gain, "gain")
        vector(self.gradient, "gradient", size=2)
        positive(self.vignetting, "vignetting", allow_zero=True)
        if np.any(vector(self.white_balance, "white_balance", size=3) <= 0):
            raise ValueError(f"white_balance gains must be positive, got {self.white_balance}")
        positive(self.noise_std, "noise_std", allow_zero=True)
        positive(self.blur_sigma, "blur_sigma", allow_zero=True)
        q = self.jpeg_quality
        if q is not None and (isinstance(q, bool) or not isinstance(q, int) or not 1 <= q <= 100):
            raise ValueError(f"jpeg_quality must be an integer in 1..100 or None, got {q!r}")
        positive(
            vector(self.motion_blur, "motion_blur", size=2)[0],
            "motion_blur length",
            allow_zero=True,
        )
        if vector(self.light_direction, "light_direction", size=3)[0] <= 0:
            raise ValueError(
                f"light_direction must point at the target (x > 0), got {self.light_direction}"
            )
        if not 0 <= self.shadow < 1:
            raise ValueError(f"shadow must lie in [0, 1), got {self.shadow}")


@dataclass(frozen=True, eq=False)  # array fields: compare by identity
class Rendering:
    """A rendered image and its exact ground truth.

    Attributes:
        image: the photo, ``uint8`` BGR (OpenCV's order), shape ``(h, w, 3)``.
        labels: per-pixel class before lighting and noise, ``uint8`` ``(h, w)``: 0 other,
            1 gold, 2 red, 3 blue, 4 black, 5 white, 6 arrow tip, 255 unlabelled (a dividing
            line, a coloured nock, or a pixel across a boundary). The label format read by
            :func:`archer.vision.colour.calibrate`.
        hits: the arrows' hit points (lateral, vertical), metres, shape ``(k, 2)``.
        centre_px: pixel position of the face centre.
        tips_px: pixel positions of the hit points, shape ``(k, 2)``.
        plane_to_image: homography from (lateral, vertical, 1) metres to ideal pixels (before
            the lens distortion).
    """

    image: NDArray[np.uint8]
    labels: NDArray[np.uint8]
    hits: Array
    centre_px: Array
    tips_px: Array
    plane_to_image: Array


def _zone_class(radius: Array, face_radius: float) -> NDArray[np.uint8]:
    """Colour class of each radius on the face: zones 1–2 gold … 9–10 white; 0 outside."""
    zone = np.ceil(radius * np.float32(10 / face_radius)).clip(1, 11).astype(np.uint8)
    cls = (zone + 1) // 2  # 1..5, 6 outside
    cls[radius > face_radius] = OTHER
    return cls


def _perpendiculars(axis: Array) -> tuple[Array, Array]:
    """Two unit vectors perpendicular to ``axis`` and to each other."""
    a = axis / np.linalg.norm(axis)
    e1 = np.cross(a, [0.0, 0.0, 1.0])
    if np.linalg.norm(e1) < 1e-6:
        e1 = np.cross(a, [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(a, e1)


Polygon = tuple[Array, RGB, int]


def _arrow_polygons(hit: Array, direction: Array, scene: Scene, camera: Camera) -> list[Polygon]:
    """Image polygons of one arrow (shaft in pieces, vanes, nock), far part first."""
    arrow = scene.arrow_look
    point = scene.centre + np.array([0.0, hit[0], hit[1]])
    back = -direction / np.linalg.norm(direction)
    rot = camera.rotation()

    def tube(start: float, stop: float, width: float, rgb: RGB, label: int) -> list[Polygon]:
        pieces = []
        edges = np.linspace(start, stop, max(2, int(np.ceil((stop - start) / 0.05)) + 1))
        for s0, s1 in itertools.pairwise(edges):
            a, b = point + s0 * back, point + s1 * back
            axis_img = camera.project(b) - camera.project(a)
            normal = np.array([-axis_img[1], axis_img[0]]) / max(np.linalg.norm(axis_img), 1e-9)
            corners = []
            for end in (a, b):
                depth = float(rot[2] @ (end - np.asarray(camera.position)))
                half = 0.5 * width * camera.focal_px / depth
                centre = camera.project(end)
                corners.append((centre + half * normal, centre - half * normal))
            (a1, a2), (b1, b2) = corners
            pieces.append((np.array([a1, b1, b2, a2]), rgb, label))
        return pieces

    length = arrow.length
    nock_len = min(0.02, 0.1 * length)
    vane_stop = length - nock_len - 0.01
    vane_start = max(vane_stop - arrow.vane_length, 0.3 * length)
    out = tube(0.0, length - nock_len, arrow.diameter, arrow.shaft_rgb, OTHER)
    e1, e2 = _perpendiculars(back)
    for k in range(3):  # three vanes at 120°, each a flat trapezoid off the shaft
        a = 2 * np.pi * k / 3 + 0.4
        off = np.cos(a) * e1 + np.sin(a) * e2
        r0 = arrow.diameter / 2
        corners = [
            point + vane_start * back + r0 * off,
            point + (vane_start + 0.35 * (vane_stop - vane_start)) * back + arrow.vane_height * off,
            point + vane_stop * back + arrow.vane_height * off,
            point + vane_stop * back + r0 * off,
        ]
        out.append((camera.project(np.array(corners)), arrow.vane_rgb, OTHER))
    nock = arrow.tip_rgb if arrow.style == "nock" else arrow.nock_rgb
    label = IGNORE if arrow.style == "nock" else OTHER
    out += tube(length - nock_len, length, 1.3 * arrow.diameter, nock, label)
    depth = np.array(
        [rot[2] @ (p - np.asarray(camera.position)) for p in (point, point + length * back)]
    )
    return out if depth[1] < depth[0] else out[::-1]


def _shadow_polygon(
    hit: Array, direction: Array, scene: Scene, camera: Camera, light: Array
) -> Array:
    """Image polygon of an arrow's shadow on the plane (a wedge from the entry point)."""
    arrow = scene.arrow_look
    point = scene.centre + np.array([0.0, hit[0], hit[1]])
    back = -direction / np.linalg.norm(direction)
    far = point + arrow.length * back
    s = (scene.distance - far[0]) / light[0]
    end = far + s * light  # the nock's shadow on the plane
    axis = end - point
    if np.linalg.norm(axis) < 1e-6:
        return np.zeros((0, 2))
    side = np.cross(axis, [1.0, 0.0, 0.0])
    side /= max(np.linalg.norm(side), 1e-9)
    w0, w1 = 0.5 * arrow.diameter, 1.5 * arrow.vane_height
    corners = [point + w0 * side, end + w1 * side, end - w1 * side, point - w0 * side]
    return camera.project(np.array(corners))


def render(
    hits: ArrayLike | None,
    *,
    scene: Scene | None = None,
    camera: Camera | None = None,
    conditions: Conditions | None = None,
    arrow_directions: ArrayLike | None = None,
    seed: SeedLike = None,
    supersample: int = 2,
    texture_seed: SeedLike = None,
) -> Rendering:
    """Render the face with arrows stuck at ``hits`` and return the image with its truth.

    Args:
        hits: hit points (lateral, vertical) in metres, shape ``(2,)`` or ``(k, 2)``; ``None``
            or an empty array for a face without an arrow. Later arrows are drawn over earlier
            ones.
        scene: the face, boss and arrow looks (default :class:`Scene`).
        camera: the camera (default :class:`Camera`).
        conditions: lighting, noise, blur and JPEG (default :class:`Conditions`).
        arrow_directions: each arrow's flight direction at impact, world (x, y, z), shape
            ``(3,)`` or ``(k, 3)``, x > 0; default (4, 0, −2.7), a descending arrow near the
            archery task's solution.
        seed: seed of the sensor noise, and of the textures unless ``texture_seed`` is given.
        supersample: samples per pixel along each axis.
        texture_seed: seed of the boss's and wall's textures (two photos of one scene share
            them).

    Returns:
        The :class:`Rendering`.
    """
    scene = scene or Scene()
    camera = camera or Camera()
    conditions = conditions or Conditions()
    rng = as_rng(seed)
    hit_arr = np.zeros((0, 2)) if hits is None else finite_array(hits, "hits").reshape(-1, 2)
    dirs = finite_array(
        (4.0, 0.0, -2.7) if arrow_directions is None else arrow_directions, "arrow_directions"
    ).reshape(-1, 3)
    dirs = np.broadcast_to(dirs, (hit_arr.shape[0], 3)) if len(dirs) == 1 else dirs
    if dirs.shape[0] != hit_arr.shape[0] or np.any(dirs[:, 0] <= 0):
        raise ValueError(
            f"arrow_directions must be one or one per hit, each with x > 0, got {dirs.tolist()}"
        )
    if isinstance(supersample, bool) or not isinstance(supersample, int) or supersample < 1:
        raise ValueError(f"supersample must be a positive integer, got {supersample!r}")

    s, w, h = supersample, camera.width, camera.height
    plane_to_image = camera.plane_homography(scene)
    tex_rng = rng if texture_seed is None else as_rng(texture_seed)
    colour, labels = _render_plane(plane_to_image, hit_arr, scene, camera, s, tex_rng)
    light = np.asarray(conditions.light_direction, float)
    light /= np.linalg.norm(light)
    if conditions.shadow > 0 and len(hit_arr):
        shade = np.zeros(labels.shape, np.float32)
        for hit, direction in zip(hit_arr, dirs, strict=True):
            poly = _shadow_polygon(hit, direction, scene, camera, light)
            if len(poly):
                cv2.fillConvexPoly(shade, _fixed(poly, s), 1.0, lineType=cv2.LINE_AA, shift=4)
        soft = np.asarray(cv2.GaussianBlur(shade, (0, 0), 1.0 * s), np.float32)
        colour *= (1 - conditions.shadow * np.clip(soft, 0, 1))[..., None]
    for hit, direction in zip(hit_arr, dirs, strict=True):
        for poly, rgb, label in _arrow_polygons(hit, direction, scene, camera):
            pts = _fixed(poly, s)
            cv2.fillPoly(colour, [pts], rgb, lineType=cv2.LINE_AA, shift=4)
            cv2.fillPoly(labels, [pts], label, shift=4)
    small = np.asarray(cv2.resize(colour, (w, h), interpolation=cv2.INTER_AREA), np.float32)
    image = _expose(small, conditions, rng)
    tips = camera.distort(_apply(plane_to_image, hit_arr)) if hit_arr.size else np.zeros((0, 2))
    return Rendering(
        image=image,
        labels=_downsample_labels(labels, s),
        hits=hit_arr.copy(),
        centre_px=camera.distort(_apply(plane_to_image, np.zeros((1, 2))))[0],
        tips_px=tips,
        plane_to_image=plane_to_image,
    )


def _fixed(poly: Array, s: int) -> NDArray[np.int32]:
    """Polygon corners in the supersampled image as OpenCV's 4-bit fixed point."""
    return np.round(((poly + 0.5) * s - 0.5) * 16).astype(np.int32)


def _apply(homography: Array, points: Array) -> Array:
    """Apply a homography to points of shape ``(n, 2)``."""
    p = np.c_[points, np.ones(len(points))] @ homography.T
    return p[:, :2] / p[:, 2:]


def _marker_bits(marker_id: int) -> NDArray[np.uint8]:
    """The 6×6 cells (border included) of marker ``marker_id`` of ArUco's 4×4_50 dictionary."""
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    return np.asarray(cv2.aruco.generateImageMarker(dictionary, marker_id, 6), np.uint8)


def _render_plane(
    plane_to_image: Array,
    hits: Array,
    scene: Scene,
    camera: Camera,
    s: int,
    rng: np.random.Generator,
) -> tuple[NDArray[np.float32], NDArray[np.uint8]]:
    """Colour and labels of the plane x = D at ``s``× resolution (every pixel sees the plane)."""
    w, h = camera.width * s, camera.height * s
    uu: NDArray[np.floating] = np.broadcast_to(
        ((np.arange(w, dtype=np.float32) + 0.5) / s - 0.5)[None, :], (h, w)
    )
    vv: NDArray[np.floating] = np.broadcast_to(
        ((np.arange(h, dtype=np.float32) + 0.5) / s - 0.5)[:, None], (h, w)
    )
    if camera.k1 != 0:
        ideal = camera.undistort(np.stack([uu, vv], -1)).astype(np.float32)
        uu, vv = ideal[..., 0], ideal[..., 1]
    inv = np.linalg.inv(plane_to_image).astype(np.float32)
    den = inv[2, 0] * uu + inv[2, 1] * vv + inv[2, 2]
    if np.any(den <= 0):  # den = 1/depth of the plane point seen by the pixel
        raise OffPlaneView("part of the image does not see the target plane; aim the camera at it")
    lat = (inv[0, 0] * uu + inv[0, 1] * vv + inv[0, 2]) / den
    ver = (inv[1, 0] * uu + inv[1, 1] * vv + inv[1, 2]) / den
    radius = np.hypot(lat, ver)
    face_r = scene.face_diameter / 2
    paint = _zone_class(radius, face_r)  # 0 outside, 1..5 colours; then 6 tip, 7.. scene
    outside = paint == OTHER
    half = scene.boss_size / 2
    on_boss = (np.abs(lat) <= half) & (np.abs(ver) <= half)
    paint[outside] = np.where(on_boss[outside], _BOSS, _WALL)
    if scene.grass_level is not None:
        paint[(ver < scene.grass_level) & (paint == _WALL)] = _GRASS
    if scene.paper_size > 0:
        p = scene.paper_size / 2
        paint[outside & (np.abs(lat) <= p) & (np.abs(ver) <= p)] = _PAPER
    zone = radius / (face_r / 10)
    k = np.rint(zone)
    if scene.line_width > 0:  # zone boundaries inside one colour: black line, white in black
        on_line = (
            (k % 2 == 1) & (k <= 9) & (np.abs(zone - k) < scene.line_width / 2 / (face_r / 10))
        )
        paint[on_line] = np.where(k[on_line] == 7, _LINE_LIGHT, _LINE_DARK)
    if scene.boundary_line_width > 0:  # colour boundaries: dark, light between black and white
        on_line = (k % 2 == 0) & (k >= 2) & (k <= 10)
        on_line &= np.abs(zone - k) < scene.boundary_line_width / 2 / (face_r / 10)
        paint[on_line] = np.where(k[on_line] == 8, _LINE_LIGHT, _LINE_DARK)
    if scene.marker is not None:
        mid, mx, my, side = scene.marker
        bits = _marker_bits(int(mid))
        a, b = ((mx + side / 2) - lat) / side, ((my + side / 2) - ver) / side  # +lat: image left
        inside = (a >= 0) & (a < 1) & (b >= 0) & (b < 1)
        cells = bits[(b[inside] * 6).astype(int), (a[inside] * 6).astype(int)]
        paint[inside] = np.where(cells > 127, _MARK_W, _MARK_K)
    dots = [(c, 0.0035, _HOLE) for c in scene.holes]  # old holes: dark dots 7 mm across
    dots += [(c, 0.006, _PIN) for c in scene.pins]
    if scene.arrow_look.style == "tip":
        dots += [(c, scene.tip_diameter / 2, TIP) for c in hits]
    for centre, r, value in dots:
        ring = np.asarray(centre) + r * np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]])
        corners = camera.distort(_apply(plane_to_image, ring)) * s
        (u0, v0), (u1, v1) = np.floor(corners.min(0)) - 2 * s, np.ceil(corners.max(0)) + 2 * s
        win = np.s_[max(int(v0), 0) : max(int(v1), 0), max(int(u0), 0) : max(int(u1), 0)]
        disc = np.hypot(lat[win] - centre[0], ver[win] - centre[1]) <= r
        paint[win][disc] = value
    palette = np.array(
        [
            (0, 0, 0),
            *scene.face_rgb,
            scene.arrow_look.tip_rgb,
            scene.boss_rgb,
            scene.wall_rgb,
            scene.face_rgb[3],
            scene.face_rgb[4],
            scene.paper_rgb,
            GRASS_RGB,
            scene.pin_rgb,
            (40, 30, 25),
            (20, 20, 20),
            (240, 240, 240),
        ],
        np.float32,
    )
    texture = cv2.resize(
        rng.standard_normal((12, 16), dtype=np.float32), (w, h), interpolation=cv2.INTER_CUBIC
    )
    grain = rng.standard_normal((h, w), dtype=np.float32)
    tex_amp = np.zeros(len(palette), np.float32)
    grain_amp = np.zeros(len(palette), np.float32)
    tex_amp[[_BOSS, _WALL, _GRASS]] = (scene.boss_texture, 0.12, 0.2)
    grain_amp[[_BOSS, _WALL, _GRASS]] = (2 * scene.boss_texture, 0.03, 0.25)
    shade = 1 + tex_amp[paint] * texture + grain_amp[paint] * grain
    colour = palette[paint] * shade[..., None]
    to_label = np.full(len(palette), OTHER, np.uint8)
    to_label[: TIP + 1] = np.arange(TIP + 1)
    to_label[[_LINE_DARK, _LINE_LIGHT, _HOLE]] = IGNORE  # not their zone's colour: unlabelled
    if scene.paper_size > 0:  # white paper around the face: the white ring's colour
        to_label[_PAPER] = IGNORE
    return np.ascontiguousarray(colour), to_label[paint]


def _downsample_labels(labels: NDArray[np.uint8], s: int) -> NDArray[np.uint8]:
    """One label per pixel: the label of all its samples, or ``IGNORE`` where they differ."""
    h, w = labels.shape[0] // s, labels.shape[1] // s
    blocks = labels.reshape(h, s, w, s)
    first = blocks[:, 0, :, 0]
    mixed = np.any(blocks != first[:, None, :, None], axis=(1, 3))
    return np.where(mixed, np.uint8(IGNORE), first).astype(np.uint8)


def _motion_kernel(length: float, angle_deg: float) -> NDArray[np.float32]:
    """A normalised line kernel of ``length`` pixels at ``angle_deg``."""
    size = int(np.ceil(length)) | 1
    kernel = np.zeros((size, size), np.float32)
    c = (size - 1) / 2
    d = 0.5 * length * np.array([np.cos(np.radians(angle_deg)), np.sin(np.radians(angle_deg))])
    p0 = np.round((np.array([c, c]) - d) * 16).astype(int)
    p1 = np.round((np.array([c, c]) + d) * 16).astype(int)
    cv2.line(kernel, tuple(p0), tuple(p1), 1.0, 1, cv2.LINE_AA, shift=4)
    return kernel / kernel.sum()


def _expose(
    image: NDArray[np.float32], conditions: Conditions, rng: np.random.Generator
) -> NDArray[np.uint8]:
    """Lighting, glare, blur, Bayer mosaic, sensor noise and JPEG: RGB float in, BGR out."""
    h, w = image.shape[:2]
    x = np.linspace(-1.0, 1.0, w, dtype=np.float32)[None, :]
    y = np.linspace(-1.0, 1.0, h, dtype=np.float32)[:, None]
    gx, gy = conditions.gradient
    light = conditions.gain * (1 + 0.5 * gx * x + 0.5 * gy * y)
    light = light * (1 - 0.5 * conditions.vignetting * (x**2 + y**2))
    out = image * light[..., None] * np.asarray(conditions.white_balance, np.float32)
    if conditions.glare is not None:
        strength, gu, gv, gr = conditions.glare
        d2 = ((x + 1) / 2 - gu) ** 2 * (w / h) ** 2 + ((y + 1) / 2 - gv) ** 2
        out = out + (255 * strength * np.exp(-d2 / (2 * gr**2)))[..., None]
    if conditions.blur_sigma > 0:
        out = np.asarray(cv2.GaussianBlur(out, (0, 0), conditions.blur_sigma), np.float32)
    length, angle = conditions.motion_blur
    if length >= 1.5:
        out = np.asarray(cv2.filter2D(out, -1, _motion_kernel(length, angle)), np.float32)
    if conditions.bayer:
        raw = np.empty((h, w), np.float32)  # RGGB: R at (even, even), B at (odd, odd)
        raw[0::2, 0::2], raw[0::2, 1::2] = out[0::2, 0::2, 0], out[0::2, 1::2, 1]
        raw[1::2, 0::2], raw[1::2, 1::2] = out[1::2, 0::2, 1], out[1::2, 1::2, 2]
        if conditions.noise_std > 0:
            raw += rng.normal(0.0, conditions.noise_std, raw.shape).astype(np.float32)
        mosaic = np.clip(np.rint(raw), 0, 255).astype(np.uint8)
        bgr = np.ascontiguousarray(cv2.cvtColor(mosaic, cv2.COLOR_BayerBG2BGR))
    else:
        if conditions.noise_std > 0:
            out = out + rng.normal(0.0, conditions.noise_std, out.shape).astype(np.float32)
        bgr = np.ascontiguousarray(np.clip(np.rint(out), 0, 255).astype(np.uint8)[..., ::-1])
    if conditions.jpeg_quality is not None:
        ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, conditions.jpeg_quality])
        assert ok
        bgr = np.asarray(cv2.imdecode(buf, cv2.IMREAD_COLOR), np.uint8)
    return np.asarray(bgr, np.uint8)
