"""Test images: a 10-zone archery face with arrows, seen by a pinhole camera, with exact truth.

World frame (as :mod:`archer.tasks.archery`): x forward towards the target, y lateral, z up,
right-handed, so **+y is the archer's left**. The face lies in the plane x = D with its centre at
(D, 0, h). A point of the face is written (lateral, vertical) = (y, z − h) in metres: the same
convention as the archery task's feedback. The camera stands near the archer and looks forward, so
+lateral appears to the *left* of the centre in the image and +vertical *above* it.

Pixel coordinates: (u, v) = (column, row) of the pixel centre, v downwards; the principal point
is the image centre ((w − 1)/2, (h − 1)/2).

The face follows World Archery's colours, from the centre out: gold, red, blue, black, white,
two zones each (10 zones of equal width). Dividing lines are drawn inside each colour (black,
white in the black zones); the colour boundaries themselves carry no line [ours]. The face is
pinned on a square boss in front of a wall. An arrow is a shaft sticking out of the plane at the
hit point, with purple fletching, and a fluorescent green flat tip (a suction-cup tip) on the face.
The image is rendered with 2×2 supersampling, then lit unevenly, blurred, given sensor noise and
JPEG-compressed.
"""

from __future__ import annotations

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

# sRGB colours (0–255); World Archery's face colours, approximate [ours].
FACE_RGB = {
    GOLD: (253, 214, 0),
    RED: (227, 30, 36),
    BLUE: (0, 160, 223),
    BLACK: (35, 31, 32),
    WHITE: (246, 246, 242),
}
TIP_RGB = (40, 230, 60)
SHAFT_RGB = (55, 55, 60)
FLETCH_RGB = (150, 50, 190)
BOSS_RGB = (196, 164, 116)
WALL_RGB = (118, 126, 104)


@dataclass(frozen=True)
class Scene:
    """What stands in front of the camera (metres).

    Attributes:
        distance: D, the target plane is x = D (the archery task's 2.2 m).
        target_height: h, height of the face centre above the launch point.
        face_diameter: outer diameter of the face (0.5 m, [CE Fig. 4]).
        boss_size: side of the square boss behind the face.
        tip_diameter: diameter of the flat coloured arrow tip.
        shaft_length: visible length of the shaft out of the face.
        shaft_diameter: shaft diameter.
        line_width: width of the dividing lines inside each colour.
    """

    distance: float = 2.2
    target_height: float = 0.0
    face_diameter: float = 0.5
    boss_size: float = 1.5
    tip_diameter: float = 0.03
    shaft_length: float = 0.5
    shaft_diameter: float = 0.007
    line_width: float = 0.002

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
        positive(self.line_width, "line_width", allow_zero=True)
        finite_array(self.target_height, "target_height")

    @property
    def centre(self) -> Array:
        """World position of the face centre."""
        return np.array([self.distance, 0.0, self.target_height])


@dataclass(frozen=True)
class Camera:
    """A pinhole camera: square pixels, principal point at the image centre, no distortion.

    Attributes:
        position: world position (x, y, z), metres; near the archer (x ≈ 0).
        look_at: world point the optical axis goes through before ``pan_deg``/``tilt_deg``.
        focal_px: focal length in pixels.
        width: image width, pixels.
        height: image height, pixels.
        pan_deg: extra turn to the left about the vertical, degrees.
        tilt_deg: extra pitch upwards, degrees.
        roll_deg: roll about the optical axis, degrees; the detector assumes 0 (a level camera).
    """

    position: tuple[float, float, float] = (0.2, -0.5, 0.3)
    look_at: tuple[float, float, float] = (2.2, 0.0, 0.0)
    focal_px: float = 1000.0
    width: int = 640
    height: int = 480
    pan_deg: float = 0.0
    tilt_deg: float = 0.0
    roll_deg: float = 0.0

    def __post_init__(self) -> None:
        vector(self.position, "camera position", size=3)
        vector(self.look_at, "camera look_at", size=3)
        positive(self.focal_px, "focal_px")
        for name in ("width", "height"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 16:
                raise ValueError(f"camera {name} must be an integer of at least 16, got {value!r}")
        finite_array([self.pan_deg, self.tilt_deg, self.roll_deg], "camera angles")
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
                [self.focal_px, 0.0, (self.width - 1) / 2],
                [0.0, self.focal_px, (self.height - 1) / 2],
                [0.0, 0.0, 1.0],
            ]
        )

    def project(self, points: ArrayLike) -> Array:
        """Pixel coordinates (u, v) of world points, shape ``(..., 3) -> (..., 2)``."""
        cam = (np.asarray(points, dtype=float) - np.asarray(self.position)) @ self.rotation().T
        if np.any(cam[..., 2] <= 1e-6):
            raise ValueError("a point to project lies behind the camera")
        pix = cam @ self.intrinsics().T
        return pix[..., :2] / pix[..., 2:]

    def plane_homography(self, scene: Scene) -> Array:
        """Homography from face coordinates (lateral, vertical, 1) metres to pixels."""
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
        blur_sigma: std of the Gaussian blur, pixels (0: none).
        jpeg_quality: JPEG quality 1–100, or ``None`` for a lossless image.
    """

    gain: float = 1.0
    gradient: tuple[float, float] = (0.0, 0.0)
    vignetting: float = 0.0
    white_balance: tuple[float, float, float] = (1.0, 1.0, 1.0)
    noise_std: float = 2.0
    blur_sigma: float = 0.6
    jpeg_quality: int | None = 90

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


@dataclass(frozen=True, eq=False)  # array fields: compare by identity
class Rendering:
    """A rendered image and its exact ground truth.

    Attributes:
        image: the photo, ``uint8`` BGR (OpenCV's order), shape ``(h, w, 3)``.
        labels: per-pixel class before lighting and noise, ``uint8`` ``(h, w)``: 0 other,
            1 gold, 2 red, 3 blue, 4 black, 5 white, 6 arrow tip, 255 unlabelled (a dividing
            line, or a pixel across a boundary). The label format read by
            :func:`archer.vision.colour.calibrate`.
        hits: the arrows' hit points (lateral, vertical), metres, shape ``(k, 2)``.
        centre_px: pixel position of the face centre.
        tips_px: pixel positions of the hit points, shape ``(k, 2)``.
        plane_to_image: homography from (lateral, vertical, 1) metres to pixels.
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


def _arrow_polygons(
    hit: Array, direction: Array, scene: Scene, camera: Camera
) -> list[tuple[Array, tuple[int, int, int], int]]:
    """Image polygons of one arrow's shaft and fletching, far part first, with colour and label."""
    point = scene.centre + np.array([0.0, hit[0], hit[1]])
    back = -direction / np.linalg.norm(direction)
    rot = camera.rotation()

    def quad(start: float, stop: float, width: float) -> Array:
        a, b = point + start * back, point + stop * back
        axis_img = camera.project(b) - camera.project(a)
        normal = np.array([-axis_img[1], axis_img[0]]) / max(np.linalg.norm(axis_img), 1e-9)
        corners = []
        for end in (a, b):
            depth = float(rot[2] @ (end - np.asarray(camera.position)))
            half = 0.5 * width * camera.focal_px / depth
            centre = camera.project(end)
            corners.append((centre + half * normal, centre - half * normal))
        (a1, a2), (b1, b2) = corners
        return np.array([a1, b1, b2, a2])

    length = scene.shaft_length
    fletch = min(0.12, 0.3 * length)
    return [
        (quad(0.0, length, scene.shaft_diameter), SHAFT_RGB, OTHER),
        (quad(length - fletch, length, 2.2 * scene.tip_diameter / 2), FLETCH_RGB, OTHER),
    ]


def render(
    hits: ArrayLike | None,
    *,
    scene: Scene | None = None,
    camera: Camera | None = None,
    conditions: Conditions | None = None,
    arrow_directions: ArrayLike | None = None,
    seed: SeedLike = None,
    supersample: int = 2,
) -> Rendering:
    """Render the face with arrows stuck at ``hits`` and return the image with its truth.

    Args:
        hits: hit points (lateral, vertical) in metres, shape ``(2,)`` or ``(k, 2)``; ``None``
            or an empty array for a face without an arrow.
        scene: the face, boss and arrow sizes (default :class:`Scene`).
        camera: the camera (default :class:`Camera`).
        conditions: lighting, noise, blur and JPEG (default :class:`Conditions`).
        arrow_directions: each arrow's flight direction at impact, world (x, y, z), shape
            ``(3,)`` or ``(k, 3)``, x > 0; default (4, 0, −2.7), a descending arrow near the
            archery task's solution.
        seed: seed of the textures and the sensor noise.
        supersample: samples per pixel along each axis.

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
    colour, labels = _render_plane(plane_to_image, hit_arr, scene, camera, s, rng)
    for hit, direction in zip(hit_arr, dirs, strict=True):
        for poly, rgb, label in _arrow_polygons(hit, direction, scene, camera):
            pts = np.round(((poly + 0.5) * s - 0.5) * 16).astype(np.int32)
            cv2.fillConvexPoly(colour, pts, rgb, lineType=cv2.LINE_AA, shift=4)
            cv2.fillConvexPoly(labels, pts, label, shift=4)
    small = np.asarray(cv2.resize(colour, (w, h), interpolation=cv2.INTER_AREA), np.float32)
    image = _expose(small, conditions, rng)
    tips = _apply(plane_to_image, hit_arr) if hit_arr.size else np.zeros((0, 2))
    return Rendering(
        image=image,
        labels=_downsample_labels(labels, s),
        hits=hit_arr.copy(),
        centre_px=_apply(plane_to_image, np.zeros((1, 2)))[0],
        tips_px=tips,
        plane_to_image=plane_to_image,
    )


def _apply(homography: Array, points: Array) -> Array:
    """Apply a homography to points of shape ``(n, 2)``."""
    p = np.c_[points, np.ones(len(points))] @ homography.T
    return p[:, :2] / p[:, 2:]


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
    uu = ((np.arange(w, dtype=np.float32) + 0.5) / s - 0.5)[None, :]
    vv = ((np.arange(h, dtype=np.float32) + 0.5) / s - 0.5)[:, None]
    inv = np.linalg.inv(plane_to_image).astype(np.float32)
    den = inv[2, 0] * uu + inv[2, 1] * vv + inv[2, 2]
    if np.any(den <= 0):  # den = 1/depth of the plane point seen by the pixel
        raise ValueError("part of the image does not see the target plane; aim the camera at it")
    lat = (inv[0, 0] * uu + inv[0, 1] * vv + inv[0, 2]) / den
    ver = (inv[1, 0] * uu + inv[1, 1] * vv + inv[1, 2]) / den
    radius = np.hypot(lat, ver)
    face_r = scene.face_diameter / 2
    paint = _zone_class(radius, face_r)  # 0 outside, 1..5 colours; then 6 tip, 7 boss, 8 wall
    on_boss = (np.abs(lat) <= scene.boss_size / 2) & (np.abs(ver) <= scene.boss_size / 2)
    paint[paint == OTHER] = np.where(on_boss[paint == OTHER], 7, 8)
    if scene.line_width > 0:  # zone boundaries inside one colour: 9 black line, 10 white line
        zone = radius / (face_r / 10)
        k = np.rint(zone)
        on_line = (
            (k % 2 == 1) & (k <= 9) & (np.abs(zone - k) < scene.line_width / 2 / (face_r / 10))
        )
        paint[on_line] = np.where(k[on_line] == 7, 10, 9)
    for hit in hits:
        paint[np.hypot(lat - hit[0], ver - hit[1]) <= scene.tip_diameter / 2] = TIP
    palette = np.array(
        [
            (0, 0, 0),
            *(FACE_RGB[c] for c in RING_CLASSES),
            TIP_RGB,
            BOSS_RGB,
            WALL_RGB,
            FACE_RGB[BLACK],
            FACE_RGB[WHITE],
        ],
        np.float32,
    )
    texture = cv2.resize(
        rng.standard_normal((12, 16), dtype=np.float32), (w, h), interpolation=cv2.INTER_CUBIC
    )
    grain = rng.standard_normal((h, w), dtype=np.float32)
    tex_amp = np.zeros(11, np.float32)
    grain_amp = np.zeros(11, np.float32)
    tex_amp[7:9], grain_amp[7:9] = (0.06, 0.12), (0.05, 0.03)  # boss, wall
    shade = 1 + tex_amp[paint] * texture + grain_amp[paint] * grain
    colour = palette[paint] * shade[..., None]
    to_label = np.array([OTHER, *RING_CLASSES, TIP, OTHER, OTHER, IGNORE, IGNORE], np.uint8)
    labels = to_label[paint]  # a dividing line is not its zone's colour: unlabelled
    return colour, labels


def _downsample_labels(labels: NDArray[np.uint8], s: int) -> NDArray[np.uint8]:
    """One label per pixel: the label of all its samples, or ``IGNORE`` where they differ."""
    h, w = labels.shape[0] // s, labels.shape[1] // s
    blocks = labels.reshape(h, s, w, s)
    first = blocks[:, 0, :, 0]
    mixed = np.any(blocks != first[:, None, :, None], axis=(1, 3))
    return np.where(mixed, np.uint8(IGNORE), first).astype(np.uint8)


def _expose(
    image: NDArray[np.float32], conditions: Conditions, rng: np.random.Generator
) -> NDArray[np.uint8]:
    """Lighting, blur, sensor noise and JPEG: RGB float in, BGR ``uint8`` out."""
    h, w = image.shape[:2]
    x = np.linspace(-1.0, 1.0, w, dtype=np.float32)[None, :]
    y = np.linspace(-1.0, 1.0, h, dtype=np.float32)[:, None]
    gx, gy = conditions.gradient
    light = conditions.gain * (1 + 0.5 * gx * x + 0.5 * gy * y)
    light = light * (1 - 0.5 * conditions.vignetting * (x**2 + y**2))
    out = image * light[..., None] * np.asarray(conditions.white_balance, np.float32)
    if conditions.blur_sigma > 0:
        out = np.asarray(cv2.GaussianBlur(out, (0, 0), conditions.blur_sigma), np.float32)
    if conditions.noise_std > 0:
        out = out + rng.normal(0.0, conditions.noise_std, out.shape).astype(np.float32)
    bgr = np.ascontiguousarray(np.clip(np.rint(out), 0, 255).astype(np.uint8)[..., ::-1])
    if conditions.jpeg_quality is not None:
        ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, conditions.jpeg_quality])
        assert ok
        bgr = np.asarray(cv2.imdecode(buf, cv2.IMREAD_COLOR), np.uint8)
    return bgr


def random_camera(
    rng: np.random.Generator,
    scene: Scene | None = None,
    *,
    face_fill: tuple[float, float] = (0.45, 0.75),
    width: int = 640,
    height: int = 480,
) -> Camera:
    """A random camera pose within the documented range.

    Range [ours]: position x ∈ [0, 0.5] m, y ∈ [−0.7, 0.7] m, z ∈ [−0.3, 0.5] m above the face
    centre (so the face is seen up to 27° off square-on); focal length such that the face diameter
    spans ``face_fill`` of the image height; aimed at a point within ±8 % of the view from the
    face centre; level (no roll).
    """
    scene = scene or Scene()
    pos = np.array(
        [
            rng.uniform(0.0, 0.5),
            rng.uniform(-0.7, 0.7),
            scene.target_height + rng.uniform(-0.3, 0.5),
        ]
    )
    dist = float(np.linalg.norm(scene.centre - pos))
    fill = rng.uniform(*face_fill)
    focal = fill * height * dist / scene.face_diameter
    view = height * dist / focal  # metres of the plane across the image height
    look = scene.centre + np.array([0.0, *rng.uniform(-0.08, 0.08, 2) * view])
    return Camera(
        position=tuple(pos),
        look_at=tuple(look),
        focal_px=float(focal),
        width=width,
        height=height,
    )


def random_conditions(rng: np.random.Generator) -> Conditions:
    """Random lighting and noise within the documented range [ours].

    gain ∈ [0.7, 1.15], gradient ∈ [−0.4, 0.4]², vignetting ∈ [0, 0.3], white balance
    ∈ [0.9, 1.1]³, noise std ∈ [1, 6], blur σ ∈ [0, 1.2] px, JPEG quality ∈ [70, 95].
    """
    return Conditions(
        gain=float(rng.uniform(0.7, 1.15)),
        gradient=tuple(rng.uniform(-0.4, 0.4, 2)),
        vignetting=float(rng.uniform(0.0, 0.3)),
        white_balance=tuple(rng.uniform(0.9, 1.1, 3)),
        noise_std=float(rng.uniform(1.0, 6.0)),
        blur_sigma=float(rng.uniform(0.0, 1.2)),
        jpeg_quality=int(rng.integers(70, 96)),
    )


def random_hit(rng: np.random.Generator, radius: float) -> Array:
    """A hit uniform on the disc of ``radius`` metres."""
    r = radius * np.sqrt(rng.uniform())
    a = rng.uniform(0, 2 * np.pi)
    return np.array([r * np.cos(a), r * np.sin(a)])


def random_direction(rng: np.random.Generator) -> Array:
    """A flight direction at impact: 10–40° descending, within ±15° sideways."""
    down = np.radians(rng.uniform(10, 40))
    side = np.radians(rng.uniform(-15, 15))
    return np.array([np.cos(down) * np.cos(side), np.cos(down) * np.sin(side), -np.sin(down)])


def random_rendering(
    seed: SeedLike, scene: Scene | None = None, *, hit_radius: float | None = None
) -> Rendering:
    """One image of the benchmark's distribution: random hit on the face, pose and lighting."""
    scene = scene or Scene()
    rng = as_rng(seed)
    radius = hit_radius if hit_radius is not None else scene.face_diameter / 2
    hit = random_hit(rng, radius)
    return render(
        hit,
        scene=scene,
        camera=random_camera(rng, scene),
        conditions=random_conditions(rng),
        arrow_directions=random_direction(rng),
        seed=rng,
    )
