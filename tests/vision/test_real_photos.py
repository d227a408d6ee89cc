"""The detector on photos it did not make: printer colours, roll, clutter, a second arrow, nocks.

Small images (320×240) rendered with one nuisance at a time, so that each safeguard is tested
alone: every test fails when its safeguard is removed (the comments say which).
"""

import cv2
import numpy as np
import pytest
from benchmark_photos import photo

from archer.vision import ArrowNotFound, MultipleArrows, TargetNotFound, detect
from archer.vision.detect import DetectorConfig
from archer.vision.render import Camera, Conditions, Scene, render
from archer.vision.scenes import make_set

SMALL = {"width": 320, "height": 240}
SQUARE_ON = Camera(position=(8.0, -0.3, 0.2), look_at=(10.0, 0.0, 0.0), focal_px=560.0, **SMALL)


def _scene(**kw):
    return Scene(distance=10.0, face_diameter=0.6, **kw)


def _typical(i):
    """Photo i of the renderer's ``typical`` set, as the benchmark draws it."""
    return photo("typical", i)


def _error(found, hit):
    return float(np.linalg.norm(found.hit - np.asarray(hit)))


def test_a_printer_and_white_balance_the_shipped_colours_never_saw():
    """Adapted colours: the face supplies its own training pixels."""
    face = ((235, 190, 40), (200, 45, 60), (30, 120, 200), (50, 50, 55), (235, 235, 225))
    shot = render(
        [0.1, -0.05],
        scene=_scene(face_rgb=face, tip_diameter=0.03, paper_size=0.66),
        camera=SQUARE_ON,
        conditions=Conditions(white_balance=(1.2, 1.0, 0.8), gain=0.8),
        seed=1,
    )
    found = detect(shot.image, config=DetectorConfig(face_diameter=0.6))
    assert _error(found, [0.1, -0.05]) < 0.005 and found.reliable


def test_green_clutter_off_the_face_is_not_an_arrow():
    """Tips are searched on the face only: green pins, grass and a tip on the boss are ignored."""
    scene = _scene(
        paper_size=0.66,
        pins=((0.3, 0.3), (-0.3, 0.3), (0.3, -0.3), (-0.3, -0.3)),
        pin_rgb=(40, 230, 60),
        grass_level=-0.45,
    )
    hits = [[0.4, 0.25], [0.05, 0.12]]  # the first in the boss, off the face
    shot = render(hits, scene=scene, camera=SQUARE_ON, seed=2)
    found = detect(shot.image, config=DetectorConfig(face_diameter=0.6))
    assert _error(found, hits[1]) < 0.005


def test_a_second_arrow_is_refused_without_the_previous_photo_and_told_apart_with_it():
    scene = _scene(paper_size=0.66)
    hits = np.array([[-0.12, 0.08], [0.1, -0.1]])  # the older one first
    shot = render(hits, scene=scene, camera=SQUARE_ON, seed=3, texture_seed=9)
    before = render(hits[:1], scene=scene, camera=SQUARE_ON, seed=4, texture_seed=9)
    config = DetectorConfig(face_diameter=0.6)
    with pytest.raises(MultipleArrows):
        detect(shot.image, config=config)
    found = detect(shot.image, config=config, previous=before.image)
    assert _error(found, hits[1]) < 0.005


@pytest.mark.parametrize("with_paper", [True, False])
def test_camera_roll_is_measured_or_lowers_the_confidence(with_paper):
    """8° of roll: measured from the paper's edges; without them the hit comes back rotated,
    and the confidence says so (the assumed-level σ)."""
    camera = Camera(
        position=(8.0, -0.3, 0.2), look_at=(10.0, 0.0, 0.0), focal_px=520, roll_deg=8.0, **SMALL
    )
    scene = _scene(paper_size=0.7 if with_paper else 0.0, boss_size=3.0)
    hit = [0.2, 0.1]
    shot = render(hit, scene=scene, camera=camera, seed=5)
    found = detect(shot.image, config=DetectorConfig(face_diameter=0.6))
    if with_paper:
        assert found.orientation == "boss or paper edges" and _error(found, hit) < 0.006
    else:
        assert found.orientation == "assumed level" and _error(found, hit) > 0.02
        assert not found.reliable and any("level camera" in n for n in found.notes)
    declared = detect(shot.image, config=DetectorConfig(face_diameter=0.6, roll_deg=8.0))
    assert declared.orientation == "declared" and _error(declared, hit) < 0.006


def test_an_aruco_marker_on_the_boss_gives_the_orientation():
    camera = Camera(
        position=(8.0, -0.3, 0.2), look_at=(10.0, 0.0, 0.0), focal_px=480, roll_deg=-6.0, **SMALL
    )
    scene = _scene(boss_size=3.0, marker=(7, 0.42, -0.3, 0.14))
    shot = render([-0.15, 0.15], scene=scene, camera=camera, seed=6)
    found = detect(shot.image, config=DetectorConfig(face_diameter=0.6))
    assert found.orientation == "ArUco marker" and _error(found, [-0.15, 0.15]) < 0.006


def test_lines_on_the_colour_boundaries_and_white_paper_around_the_white_ring():
    scene = _scene(boundary_line_width=0.003, paper_size=0.64, paper_rgb=(246, 246, 242))
    shot = render([0.0, 0.2], scene=scene, camera=SQUARE_ON, seed=7)
    found = detect(shot.image, config=DetectorConfig(face_diameter=0.6))
    assert _error(found, [0.0, 0.2]) < 0.005


def test_a_coloured_nock_is_not_a_tip():
    """A tip is a disc on the plane; a nock (a cylinder twice as long as wide, magnified by
    parallax to a tip's area) or a speck is not, whatever its colour: roundness and area."""
    from archer.vision.arrows import find_blobs
    from archer.vision.render import TIP

    classes = np.zeros((200, 300), np.uint8)
    cv2.circle(classes, (60, 100), 15, TIP, -1)  # 1 px = 1 mm: the 3 cm tip
    cv2.rectangle(classes, (150, 92), (185, 107), TIP, -1)  # a near nock, 3.6 × 1.6 cm
    cv2.circle(classes, (250, 100), 4, TIP, -1)  # a speck (a pin's head)
    g_m = np.array([[0.001, 0, -0.15], [0, -0.001, 0.1], [0, 0, 1.0]])  # pixels → metres
    blobs = find_blobs(classes, np.zeros(2), g_m, 0.03, 1.0)
    config = DetectorConfig()
    tips = [b for b in blobs if b.is_tip(config.tip_area_range, config.tip_roundness)]
    assert len(blobs) == 3 and len(tips) == 1
    np.testing.assert_allclose(tips[0].centre, [-0.09, 0.0], atol=0.001)


@pytest.mark.parametrize(("seed", "hit"), [(0, [0.1, -0.15]), (3, [-0.05, -0.4])])
def test_a_tip_a_few_pixels_across_keeps_its_area(seed, hit):
    """A 3 cm tip on a 122 cm face, 6 pixels across: the pieces that survive the opening are
    kept whole and the hull is of the pixels' squares, so its area is not lost to its rim
    (with the opened pieces' centres it measured under half the tip's area: no tip)."""
    camera = Camera(position=(8.0, -0.3, 0.2), look_at=(10.0, 0.0, 0.0), focal_px=400, **SMALL)
    scene = Scene(distance=10.0, face_diameter=1.22, paper_size=1.3, boss_size=1.5)
    shot = render(hit, scene=scene, camera=camera, seed=seed)
    found = detect(shot.image, config=DetectorConfig(face_diameter=1.22))
    assert found.reliable and _error(found, hit) < 0.005 and found.tip_area_ratio > 0.45


def test_a_round_enough_nock_is_too_narrow_for_a_tip():
    """A nock seen obliquely, 2.8 × 1.8 cm on the plane (parallax-magnified): round enough and
    half a tip's area, but narrower than a 3 cm tip hidden in part can be (the width rule)."""
    from archer.vision.arrows import find_blobs
    from archer.vision.render import TIP

    classes = np.zeros((200, 300), np.uint8)
    cv2.circle(classes, (60, 100), 15, TIP, -1)  # 1 px = 1 mm: the 3 cm tip
    cv2.ellipse(classes, (200, 100), (14, 9), 30.0, 0.0, 360.0, TIP, -1)
    g_m = np.array([[0.001, 0, -0.15], [0, -0.001, 0.1], [0, 0, 1.0]])
    config = DetectorConfig()
    blobs = find_blobs(classes, np.zeros(2), g_m, 0.03, 1.0)
    nock = next(b for b in blobs if b.centre[0] > 0)
    assert nock.area_ratio > 0.45 and nock.roundness > 0.6  # area and roundness pass
    assert nock.width < 0.02 and nock.pixel == pytest.approx(0.001)
    tips = [
        b
        for b in blobs
        if b.is_tip(
            config.tip_area_range, config.tip_roundness, config.tip_width * config.tip_diameter
        )
    ]
    assert len(tips) == 1 and tips[0].width == pytest.approx(0.031, abs=0.0015)


def test_too_small_for_the_tip_and_too_blurred_for_the_rings_say_which():
    far = Camera(position=(6.0, -0.3, 0.2), look_at=(10.0, 0.0, 0.0), focal_px=270, **SMALL)
    shot = render(
        [0.05, 0.0], scene=_scene(), camera=far, conditions=Conditions(noise_std=1), seed=8
    )
    with pytest.raises(ArrowNotFound, match="too small for the tip"):
        detect(shot.image, config=DetectorConfig(face_diameter=0.6))
    blurred = render(
        [0.05, 0.0], scene=_scene(), camera=SQUARE_ON, conditions=Conditions(blur_sigma=9.0), seed=9
    )
    with pytest.raises(TargetNotFound, match="too blurred"):
        detect(blurred.image, config=DetectorConfig(face_diameter=0.6))


def test_the_named_sets_are_seeded():
    a = make_set("hard", 2, seed=3, size=(160, 120))
    b = make_set("hard", 2, seed=3, size=(160, 120))
    for x, y in zip(a, b, strict=True):
        assert np.array_equal(x.image, y.image) and np.array_equal(x.hit, y.hit)
    assert not np.array_equal(a[0].image, make_set("hard", 1, seed=4, size=(160, 120))[0].image)
    with pytest.raises(ValueError, match="unknown set"):
        make_set("easy", 1)


def test_the_bayer_mosaic_keeps_colours_and_the_lens_model_inverts():
    red = render(
        None,
        scene=Scene(distance=10.0, face_diameter=0.01, boss_size=0.01, wall_rgb=(200, 30, 20)),
        camera=SQUARE_ON,
        conditions=Conditions(bayer=True, noise_std=0, blur_sigma=0, jpeg_quality=None),
        seed=0,
    )
    b, _, r = np.median(red.image.reshape(-1, 3), axis=0)
    assert r > 150 and b < 60  # RGGB demosaiced as RGGB: red stays red
    cam = Camera(k1=0.08)
    pts = np.array([[10.0, 20.0], [600.0, 400.0], [320.0, 240.0]])
    np.testing.assert_allclose(cam.undistort(cam.distort(pts)), pts, atol=1e-6)


def test_the_marker_is_drawn_so_that_opencv_reads_it():
    scene = _scene(marker=(11, 0.0, 0.0, 0.4))
    shot = render(None, scene=scene, camera=SQUARE_ON, seed=0)
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    _, ids, _ = cv2.aruco.ArucoDetector(dictionary).detectMarkers(
        cv2.cvtColor(shot.image, cv2.COLOR_BGR2GRAY)
    )
    assert ids is not None and ids.ravel().tolist() == [11]


def test_a_shafts_two_edges_do_not_make_an_orientation():
    """The boss's or paper's edges are two edges apart; a shaft's two sides are one object."""
    from archer.vision.orientation import _apart

    shaft = np.array([[1.3, 0.0], [1.3, 0.03]])  # midpoints of two parallel, close segments
    assert not _apart(np.array([0.5, 180.4]), shaft)
    assert _apart(np.array([0.5, 180.4]), np.array([[0.0, 1.3], [0.0, -1.3]]))  # top, bottom
    assert _apart(np.array([0.5, 90.3]), np.array([[0.0, 1.3], [1.3, 0.0]]))  # a corner


def test_the_pieces_of_one_edge_are_fitted_together():
    """A boss's edge broken into short pieces whose own angles scatter by a degree or two
    (straw, pixels) comes back as one edge with the edge's angle; two parallel edges stay
    two (join_pieces)."""
    from archer.vision.orientation import join_pieces

    rng = np.random.default_rng(7)
    angle = np.radians(1.0)
    u, n = np.array([np.cos(angle), np.sin(angle)]), np.array([-np.sin(angle), np.cos(angle)])
    starts = np.arange(8) * 0.25 - 1.0
    origin = np.array([0.0, 1.4])
    a = origin + starts[:, None] * u + rng.uniform(-0.004, 0.004, 8)[:, None] * n
    b = origin + (starts + 0.2)[:, None] * u + rng.uniform(-0.004, 0.004, 8)[:, None] * n
    pieces = np.degrees(np.arctan2(*(b - a)[:, ::-1].T))
    assert np.abs(pieces - 1.0).max() > 0.6  # the tolerance of from_edges
    d, mid, length = join_pieces(a, b)
    assert len(d) == 1 and abs(np.degrees(np.arctan2(d[0, 1], d[0, 0])) - 1.0) < 0.2
    assert length[0] == pytest.approx(np.hypot(*(b - a).T).sum())
    assert abs(float((mid[0] - origin) @ n)) < 0.004  # on the edge
    other = a - 0.3 * n, b - 0.3 * n  # a parallel edge 0.3 face radii away
    d2, _, _ = join_pieces(np.r_[a, other[0]], np.r_[b, other[1]])
    assert len(d2) == 2


def test_a_straw_boss_edge_in_pieces_gives_the_orientation():
    """Photo 61 of the typical set: the straw boss's edges come out of the line segment
    detector in pieces 0.2–0.6 face radii long, 0.5–2.6° off the plane's axes; the camera's
    roll is 1.7°. Joined, the edges give it (the hit within 5 mm, an answer); piece by piece
    no direction won and a level camera was assumed (confidence 0.06, 1 cm off)."""
    shot = _typical(61)
    config = DetectorConfig(face_diameter=shot.face_diameter)
    found = detect(shot.image, config=config, previous=shot.previous)
    assert found.orientation == "boss or paper edges"
    assert found.reliable and _error(found, shot.hit) < 0.005


def test_a_straw_boss_seen_at_half_size_keeps_its_edges():
    """Photo 93 of the typical set (roll −2.5°): the edges are looked for in the boss's region
    reduced to at most 400 pixels. Averaged over 2 × 2 blocks its straw keeps the edges whole
    (the roll within 0.1°, the hit an answer within 5 mm); sampled every second pixel, the
    grain aliased into specks that cut the edges into pieces scattering by 1–6°, no
    direction won and a level camera was assumed (confidence 0.00, 2 cm off)."""
    from archer.vision.detect import _orientation, check_image, find_face

    shot = _typical(93)
    config = DetectorConfig(face_diameter=shot.face_diameter)
    image = check_image(shot.image)
    _, orientation = _orientation(image, find_face(image, None, config), config)
    assert orientation.source == "boss or paper edges"
    assert abs(orientation.rotation_deg - shot.roll_deg) < 0.1
    found = detect(shot.image, config=config, previous=shot.previous)
    assert found.reliable and _error(found, shot.hit) < 0.005
