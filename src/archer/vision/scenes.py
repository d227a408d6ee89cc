"""Random scenes for tests and benchmarks, and the named sets ``clean``, ``typical``, ``hard``
and ``real_arrow`` (:func:`make_set`).

Every draw comes from the generator passed in, so a set is a pure function of its name, size and
seed. The ranges [ours] cover what photos of a real boss show: World Archery faces of 0.4–1.22 m
printed with a printer's colours, lines on the colour boundaries, square paper or a face cut
round, straw or foam bosses with pins and old holes, cameras 1.8–6 m away and up to 45° off
square-on with a few degrees of roll and a little lens distortion, fluorescent tips in several
greens, shafts at 0–25° to the face's normal with vanes and shadows, uneven light, glare, blur,
Bayer noise, white-balance error, JPEG 60–95, grass, crops and a second arrow.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from archer._validation import Array, SeedLike, as_rng, at_least
from archer.vision.render import (
    FACE_RGB,
    RGB,
    RING_CLASSES,
    Arrow,
    Camera,
    Conditions,
    OffPlaneView,
    Rendering,
    Scene,
    render,
)

FACE_SIZES = (0.4, 0.6, 0.8, 1.22)  # World Archery face diameters, metres
SET_NAMES = ("clean", "typical", "hard", "real_arrow")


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


def random_camera(
    rng: np.random.Generator,
    scene: Scene | None = None,
    *,
    face_fill: tuple[float, float] = (0.45, 0.75),
    width: int = 640,
    height: int = 480,
) -> Camera:
    """A random camera pose near the archer (the demo's and the session tests' range).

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
        position=tuple(pos), look_at=tuple(look), focal_px=float(focal), width=width, height=height
    )


def random_conditions(rng: np.random.Generator) -> Conditions:
    """Random lighting and noise of the demo's range [ours].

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


def random_rendering(
    seed: SeedLike, scene: Scene | None = None, *, hit_radius: float | None = None
) -> Rendering:
    """One image of the demo's distribution: random hit on the face, pose and lighting."""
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


@dataclass(frozen=True)
class SetSpec:
    """The ranges of one named set (each a (low, high) drawn uniformly, or a probability).

    Attributes:
        distance: camera distance from the face centre, metres.
        oblique_deg: angle between the view and the face's normal, degrees.
        roll_deg: largest camera roll, degrees (drawn in ±).
        fill: fraction of the image height the face's diameter spans.
        k1: radial distortion coefficient.
        crop: largest principal-point offset as a fraction of the image (a cropped photo).
        off_frame: probability that the face is aimed off-centre so a part may leave the frame.
        gain, white_balance, noise, blur, jpeg: exposure ranges (white balance: ± per channel).
        gradient, vignetting: uneven light.
        motion, glare, bayer, grass, marker, second_arrow, boundary_lines, paper: probabilities.
        shadow: range of the shadows' depth.
        styles: probabilities of the arrow styles ``tip``, ``nock``, ``plain``.
        printer: ± per channel of the printer's colour variation, grey levels.
    """

    distance: tuple[float, float] = (1.8, 6.0)
    oblique_deg: tuple[float, float] = (0.0, 35.0)
    roll_deg: float = 3.0
    fill: tuple[float, float] = (0.35, 0.8)
    k1: tuple[float, float] = (-0.05, 0.05)
    crop: float = 0.0
    off_frame: float = 0.0
    gain: tuple[float, float] = (0.7, 1.15)
    white_balance: float = 0.15
    noise: tuple[float, float] = (1.0, 5.0)
    blur: tuple[float, float] = (0.0, 1.0)
    jpeg: tuple[int, int] = (70, 95)
    gradient: float = 0.4
    vignetting: float = 0.3
    motion: float = 0.0
    glare: float = 0.0
    bayer: float = 0.3
    grass: float = 0.3
    marker: float = 0.0
    second_arrow: float = 0.2
    boundary_lines: float = 0.5
    paper: float = 0.6
    shadow: tuple[float, float] = (0.0, 0.35)
    styles: tuple[float, float, float] = (1.0, 0.0, 0.0)
    printer: float = 12.0


SETS: dict[str, SetSpec] = {
    "clean": SetSpec(
        distance=(1.8, 4.0),
        oblique_deg=(0.0, 20.0),
        roll_deg=1.0,
        fill=(0.45, 0.8),
        k1=(-0.02, 0.02),
        white_balance=0.08,
        noise=(0.5, 2.0),
        blur=(0.0, 0.5),
        jpeg=(85, 95),
        gradient=0.2,
        vignetting=0.1,
        bayer=0.0,
        grass=0.0,
        second_arrow=0.0,
        shadow=(0.0, 0.2),
        printer=6.0,
    ),
    "typical": SetSpec(),
    "hard": SetSpec(
        oblique_deg=(0.0, 45.0),
        fill=(0.3, 0.8),
        crop=0.1,
        off_frame=0.2,
        gain=(0.5, 1.25),
        white_balance=0.25,
        noise=(2.0, 8.0),
        blur=(0.0, 1.8),
        jpeg=(60, 95),
        gradient=0.6,
        vignetting=0.4,
        motion=0.3,
        glare=0.3,
        bayer=0.6,
        grass=0.6,
        second_arrow=0.3,
        shadow=(0.0, 0.45),
        printer=18.0,
    ),
    "real_arrow": SetSpec(styles=(0.0, 0.6, 0.4), shadow=(0.1, 0.4)),
}


@dataclass(frozen=True, eq=False)  # array fields: compare by identity
class Sample:
    """One photo of a named set, with what the detector may be told and the truth.

    Attributes:
        rendering: the photo and its truth (``rendering.hits[-1]`` is the newest arrow).
        previous: the photo taken before the newest arrow was shot (the same scene with the
            older arrows), or ``None`` when there is no older arrow.
        face_diameter: the face's diameter (the user knows the face they shot at), metres.
        tip_diameter: the coloured tip's diameter, metres.
        roll_deg: the camera's true roll (for tests of a declared roll), degrees.
        style: the arrow's style.
    """

    rendering: Rendering
    previous: NDArray[np.uint8] | None
    face_diameter: float
    tip_diameter: float
    roll_deg: float
    style: str

    @property
    def image(self) -> NDArray[np.uint8]:
        """The photo."""
        return self.rendering.image

    @property
    def hit(self) -> Array:
        """The newest arrow's hit (lateral, vertical), metres."""
        return self.rendering.hits[-1]


def _jitter(rng: np.random.Generator, rgb: RGB, amount: float) -> RGB:
    return tuple(
        float(c) for c in np.clip(np.asarray(rgb) + rng.uniform(-amount, amount, 3), 0, 255)
    )  # type: ignore[return-value]


def _green(rng: np.random.Generator) -> RGB:
    """A fluorescent green: hue 95–150°, bright and saturated."""
    hue = rng.uniform(95, 150)
    sat, val = rng.uniform(0.65, 0.95), rng.uniform(0.8, 1.0)
    import colorsys

    r, g, b = colorsys.hsv_to_rgb(hue / 360, sat, val)
    return (255 * r, 255 * g, 255 * b)


def _scene(rng: np.random.Generator, spec: SetSpec, style: str) -> Scene:
    face_d = float(rng.choice(FACE_SIZES))
    r = face_d / 2
    paper = face_d * rng.uniform(1.02, 1.15) if rng.uniform() < spec.paper else 0.0
    boss = max(face_d * rng.uniform(1.15, 1.6), paper + 0.05)
    straw = rng.uniform() < 0.5
    boss_rgb = _jitter(rng, (196, 164, 116) if straw else (215, 215, 205), 20)
    corner = max(paper, face_d) / 2 * 0.92
    pins = tuple(
        (sx * corner * rng.uniform(0.85, 1.0), sy * corner * rng.uniform(0.85, 1.0))
        for sx in (-1, 1)
        for sy in (-1, 1)
        if rng.uniform() < 0.6
    )
    holes = tuple(tuple(random_hit(rng, 0.95 * boss / 2)) for _ in range(int(rng.integers(0, 12))))
    marker = None
    if rng.uniform() < spec.marker:
        side = 0.25 * r
        marker = (
            int(rng.integers(0, 50)),
            (r + 0.6 * (boss / 2 - r)),
            -(r + 0.5 * (boss / 2 - r)),
            side,
        )
    arrow = Arrow(
        style=style,
        tip_rgb=_green(rng),
        shaft_rgb=_jitter(
            rng, [(40, 40, 45), (170, 170, 175), (150, 110, 70)][int(rng.integers(3))], 10
        ),
        vane_rgb=_jitter(
            rng,
            [(230, 60, 30), (250, 250, 250), (40, 40, 200), (250, 200, 30)][int(rng.integers(4))],
            10,
        ),
        nock_rgb=_jitter(rng, (230, 230, 230), 20),
        length=float(rng.uniform(0.45, 0.7)),
        diameter=float(rng.uniform(0.006, 0.009)),
    )
    return Scene(
        distance=10.0,
        face_diameter=face_d,
        boss_size=boss,
        tip_diameter=0.03,
        line_width=0.001 * face_d / 0.4,
        boundary_line_width=0.001 * face_d / 0.4 if rng.uniform() < spec.boundary_lines else 0.0,
        face_rgb=tuple(_jitter(rng, FACE_RGB[c], spec.printer) for c in RING_CLASSES),  # type: ignore[arg-type]
        paper_size=paper,
        boss_rgb=boss_rgb,
        boss_texture=0.15 if straw else 0.03,
        wall_rgb=_jitter(rng, (118, 126, 104), 30),
        grass_level=-boss / 2 - rng.uniform(0.0, 0.3) if rng.uniform() < spec.grass else None,
        pins=pins,
        pin_rgb=_jitter(
            rng, [(220, 40, 40), (40, 200, 60), (240, 240, 240)][int(rng.integers(3))], 15
        ),
        holes=holes,
        marker=marker,
        arrow=arrow,
    )


def _camera(rng: np.random.Generator, spec: SetSpec, scene: Scene, size: tuple[int, int]) -> Camera:
    w, h = size
    d = rng.uniform(*spec.distance)
    oblique = np.radians(rng.uniform(*spec.oblique_deg))
    azimuth = rng.uniform(-np.pi, np.pi)
    vertical = np.clip(
        np.sin(oblique) * np.sin(azimuth), -np.sin(np.radians(20)), np.sin(np.radians(25))
    )
    lateral = np.sign(np.cos(azimuth) or 1.0) * np.sqrt(
        max(np.sin(oblique) ** 2 - vertical**2, 0.0)
    )
    view = np.array([-np.sqrt(1 - lateral**2 - vertical**2), lateral, vertical])
    pos = scene.centre + d * view  # in front of the plane (x < D)
    focal = rng.uniform(*spec.fill) * h * d / scene.face_diameter
    span = h * d / focal  # metres of the plane across the image height
    aim = 0.08 if rng.uniform() >= spec.off_frame else 0.3
    look = scene.centre + np.array([0.0, *rng.uniform(-aim, aim, 2) * span])
    crop = spec.crop * rng.uniform(-1, 1, 2) * np.array([w, h])
    return Camera(
        position=tuple(pos),
        look_at=tuple(look),
        focal_px=float(focal),
        width=w,
        height=h,
        roll_deg=float(rng.uniform(-spec.roll_deg, spec.roll_deg)),
        k1=float(rng.uniform(*spec.k1)),
        principal_offset=(float(crop[0]), float(crop[1])),
    )


def _conditions(rng: np.random.Generator, spec: SetSpec) -> Conditions:
    wb = spec.white_balance
    return Conditions(
        gain=float(rng.uniform(*spec.gain)),
        gradient=tuple(rng.uniform(-spec.gradient, spec.gradient, 2)),
        vignetting=float(rng.uniform(0.0, spec.vignetting)),
        white_balance=tuple(rng.uniform(1 - wb, 1 + wb, 3)),
        noise_std=float(rng.uniform(*spec.noise)),
        blur_sigma=float(rng.uniform(*spec.blur)),
        jpeg_quality=int(rng.integers(spec.jpeg[0], spec.jpeg[1] + 1)),
        motion_blur=(float(rng.uniform(1.5, 4.0)), float(rng.uniform(0, 180)))
        if rng.uniform() < spec.motion
        else (0.0, 0.0),
        glare=(
            float(rng.uniform(0.15, 0.5)),
            float(rng.uniform(0.2, 0.8)),
            float(rng.uniform(0.2, 0.8)),
            float(rng.uniform(0.05, 0.15)),
        )
        if rng.uniform() < spec.glare
        else None,
        bayer=bool(rng.uniform() < spec.bayer),
        light_direction=(1.0, float(rng.uniform(-0.6, 0.6)), float(rng.uniform(-0.8, 0.2))),
        shadow=float(rng.uniform(*spec.shadow)),
    )


def _shaft_direction(rng: np.random.Generator) -> Array:
    """A flight direction at 0–25° to the face's normal, any way round."""
    angle = np.radians(rng.uniform(0, 25))
    turn = rng.uniform(-np.pi, np.pi)
    return np.array([np.cos(angle), np.sin(angle) * np.cos(turn), np.sin(angle) * np.sin(turn)])


MAX_CAMERA_DRAWS = 20


def make_sample(spec: SetSpec, seed: SeedLike, size: tuple[int, int] = (640, 480)) -> Sample:
    """One photo drawn from ``spec`` (and its previous photo when a second arrow is in it)."""
    rng = as_rng(seed)
    style = str(rng.choice(("tip", "nock", "plain"), p=np.asarray(spec.styles) / sum(spec.styles)))
    scene = _scene(rng, spec, style)
    camera = _camera(rng, spec, scene, size)
    r = scene.face_diameter / 2
    hits = [random_hit(rng, 0.95 * r)]
    dirs = [_shaft_direction(rng)]
    if rng.uniform() < spec.second_arrow:  # an older arrow, shot before the newest one
        for _ in range(20):
            old = random_hit(rng, 0.95 * r)
            if np.hypot(*(old - hits[0])) > 0.15 * r:
                break
        hits.insert(0, old)
        dirs.insert(0, _shaft_direction(rng))
    texture = int(rng.integers(2**31))
    conditions = _conditions(rng, spec)
    for _ in range(MAX_CAMERA_DRAWS):
        try:
            shot = render(
                np.array(hits),
                scene=scene,
                camera=camera,
                conditions=conditions,
                arrow_directions=np.array(dirs),
                seed=rng,
                texture_seed=texture,
            )
            break
        except OffPlaneView:  # a wide, oblique view sees past the plane: aim the camera anew
            camera = _camera(rng, spec, scene, size)
    else:
        raise OffPlaneView(f"no camera of {MAX_CAMERA_DRAWS} drawn sees only the target plane")
    previous = None
    if len(hits) > 1:
        previous = render(
            np.array(hits[:-1]),
            scene=scene,
            camera=camera,
            conditions=conditions,
            arrow_directions=np.array(dirs[:-1]),
            seed=rng,
            texture_seed=texture,
        ).image
    return Sample(shot, previous, scene.face_diameter, scene.tip_diameter, camera.roll_deg, style)


def make_set(name: str, n: int, seed: int = 0, size: tuple[int, int] = (640, 480)) -> list[Sample]:
    """``n`` photos of the named set (:data:`SET_NAMES`); photo i from
    ``SeedSequence(seed, spawn_key=(crc32(name), i))``."""
    if name not in SETS:
        raise ValueError(f"unknown set {name!r}; the sets are {', '.join(SET_NAMES)}")
    at_least(n, 1, "n")
    key = zlib.crc32(name.encode())
    return [
        make_sample(SETS[name], np.random.SeedSequence(seed, spawn_key=(key, i)), size)
        for i in range(n)
    ]
