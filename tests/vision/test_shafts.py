"""Arrows without a coloured tip: the shaft's entry, the cues that tell it from the nock end,
and the nocks that must not pass for tips (docs/vision.md, item 6 of "How it works").

Each rule has a test that fails when the rule is taken out (the comments say which)."""

import numpy as np
import pytest
from benchmark_photos import detect_photo, photo

from archer.vision import ArrowNotFound, DetectorConfig, MultipleArrows, detect
from archer.vision.render import Arrow, Camera, Conditions, Scene, render
from archer.vision.shaft import (
    Entry,
    Shaft,
    _other_line,
    _shaded_tail,
    entry_cues,
    find_shaft,
    off_face,
    poses,
    shaded_rings,
)
from archer.vision.shaft import Scene as Cues
from archer.vision.shaft import _Line as Line

BROWN, BLACK, BLUE = (150, 110, 70), (40, 40, 45), (40, 40, 200)
LIGHT = Conditions(shadow=0.3, light_direction=(1.0, 0.4, -0.6))


def _shot(style, position, direction, hit, seed, shaft_rgb=BROWN):
    """A 0.6 m face on paper, a 55 cm arrow leaning ~18° from the normal, with its shadow."""
    scene = Scene(
        distance=10.0,
        face_diameter=0.6,
        paper_size=0.66,
        arrow=Arrow(style=style, length=0.55, shaft_rgb=shaft_rgb, vane_rgb=BLUE),
    )
    camera = Camera(position=position, look_at=(10.0, 0.0, 0.0), focal_px=900.0)
    return render(
        hit, scene=scene, camera=camera, conditions=LIGHT, arrow_directions=direction, seed=seed
    )


@pytest.mark.parametrize(
    ("style", "position", "direction", "hit", "seed"),
    [
        ("nock", (8.3, 0.7, -0.2), (1.0, 0.25, -0.2), (0.2, 0.1), 1),
        ("plain", (8.3, 0.7, -0.2), (1.0, 0.25, -0.2), (0.2, 0.1), 2),
        ("plain", (8.0, -0.6, 0.4), (1.0, -0.3, 0.1), (-0.08, 0.03), 3),
        ("nock", (8.0, -0.6, 0.4), (1.0, -0.3, 0.1), (0.05, -0.06), 4),
    ],
)
def test_a_shaft_without_a_coloured_tip_is_answered_where_it_enters(
    style, position, direction, hit, seed
):
    """Cameras left and right of the face, shafts leaning either way, nock-coloured or plain:
    two cues or more agree, so the entry is an answer, and within 1 cm."""
    found = detect(
        _shot(style, position, direction, hit, seed).image, config=DetectorConfig(face_diameter=0.6)
    )
    assert found.reliable and np.linalg.norm(found.hit - hit) < 0.01
    assert "shaft enters the face" in found.notes[0] and found.tip_area_ratio == 0.0


@pytest.mark.parametrize(
    ("hit", "direction", "seed", "why"),
    [
        ((0.19, 0.03), (1.0, -0.3, 0.1), 5, "colour is that of ring colour 4"),
        ((-0.12, -0.16), (1.0, 0.25, -0.2), 6, "goes on past the end after a gap"),
    ],
)
def test_a_black_shaft_whose_entry_the_black_ring_hides_is_refused(hit, direction, seed, why):
    """A black shaft is no anomaly on the black ring: its visible run ends at the ring, not
    where it enters. Refused by the ring-colour check (first case: the entry on the black
    ring) and by the run going on past its end (second: the shaft picks up again beyond)."""
    position = (8.0, -0.6, 0.4) if seed == 5 else (8.3, 0.7, -0.2)
    shot = _shot("nock" if seed == 5 else "plain", position, direction, hit, seed, BLACK)
    with pytest.raises(ArrowNotFound, match=why):
        detect(shot.image, config=DetectorConfig(face_diameter=0.6))


def _real_arrow(i):
    """Photo i of the renderer's ``real_arrow`` set, as the benchmark draws it."""
    return photo("real_arrow", i)


def _assert_answered(shot):
    """The shot is answered (confidence ≥ 0.5) within 1 cm, told only the face's diameter."""
    found = detect_photo(shot)
    assert found.reliable and np.linalg.norm(found.hit - shot.hit) < 0.01


def test_a_thin_shaft_that_would_blend_into_the_next_ring_is_refused():
    """Photo 8: a grey shaft 2.2 pixels wide on the black ring, its visible run ending at the
    white ring. Its colour measured on black (mixed with black) is 6.4σ from white, but on
    white it would mix with white and pass for it: the shaft goes on unseen, 3 cm further.
    Without the mixing (its measured colour alone) it was answered 3 cm off at 0.54."""
    shot = _real_arrow(8)
    with pytest.raises(ArrowNotFound, match="colour is that of ring colour 5"):
        detect_photo(shot)


@pytest.mark.parametrize("i", [4, 47])
def test_a_shaft_whose_colour_stands_out_on_the_next_ring_is_answered(i):
    """Photos 4 and 47: shafts 6.9 and 6.5 pixels wide (their cores unmixed), far from the
    colour of the ring past their end (24σ and 12σ). Refused while any ring past the end that
    was nearer their colour than the ring they end on counted as hiding them."""
    _assert_answered(_real_arrow(i))


@pytest.mark.parametrize("i", [66, 181])
def test_a_coloured_nock_on_a_shaft_is_not_taken_for_the_tip(i):
    """Green nocks a few pixels across that pass the tip's size tests (a 3 cm tip spans 5.8
    and 4.2 pixels here): photo 66's shaft leaves it the way no shaft from a tip could lean
    (caps_a_shaft); photo 181's shaft cues call its end the nock end (_small_tip_on_a_nock).
    Taken for tips they were 32 and 27 cm off at confidence 0.76 and 0.75."""
    shot = _real_arrow(i)
    config = DetectorConfig(face_diameter=shot.face_diameter)
    try:
        found = detect(shot.image, config=config, previous=shot.previous)
    except ArrowNotFound:
        return
    assert found.tip_area_ratio == 0.0  # the shaft's entry, not a tip
    assert not found.reliable or np.linalg.norm(found.hit - shot.hit) < 0.02


def _stubbed_entry_photo(monkeypatch):
    """A rendered face whose shaft search the test replaces: detect's module (to stub
    ``find_shaft_entry`` in), the photo, a hit on the plane, its pixel and the config."""
    import importlib

    module = importlib.import_module("archer.vision.detect")
    camera = Camera(position=(8.0, -0.3, 0.2), look_at=(10.0, 0.0, 0.0), focal_px=1120.0)
    shot = render(None, scene=Scene(distance=10.0, face_diameter=0.6), camera=camera, seed=1)
    truth = np.array([0.05, 0.02])
    pixel = shot.plane_to_image @ np.array([*truth, 1.0])
    monkeypatch.setattr(module, "_check_entry_visible", lambda *a, **k: None)
    return (
        module,
        shot,
        truth,
        pixel[:2] / pixel[2],
        DetectorConfig(face_diameter=0.6, roll_deg=0.0),
    )


def test_one_cue_alone_caps_the_confidence_two_lift_it(monkeypatch):
    """The entry told by one cue is reported below 0.5; by two it may be an answer."""
    module, shot, truth, px, config = _stubbed_entry_photo(monkeypatch)
    for cues, reliable in ((("edge",), False), (("edge", "vanes"), True)):
        entry = Entry(truth, px, px + np.array([40.0, 30.0]), 2.0, cues, np.zeros(3))
        monkeypatch.setattr(module, "find_shaft_entry", lambda *a, e=entry, **k: e)
        found = detect(shot.image, config=config)
        np.testing.assert_allclose(found.hit, truth)
        assert found.reliable is reliable
    doubtful = Entry(
        truth, px, px + np.array([40.0, 30.0]), 2.0, ("a", "b"), np.zeros(3), "a shadow"
    )
    monkeypatch.setattr(module, "find_shaft_entry", lambda *a, **k: doubtful)
    assert not detect(shot.image, config=config).reliable  # doubt caps it too


# ------------------------------------------------------------------ the cues, one at a time
FACE_PX = 200.0
G_M = np.array([[0.3 / FACE_PX, 0, -0.3], [0, -0.3 / FACE_PX, 0.3], [0, 0, 1.0]])  # square-on


def _shaft(ends, widths=(1.0, 1.0), shadow=(False, False)):
    return Shaft(
        np.asarray(ends, float), 3.0, np.asarray(widths, float), np.array(shadow), np.zeros(2, bool)
    )


def _cues(shaft, nocks=np.zeros((0, 2)), g_m=G_M, size=(400, 400)):
    return entry_cues(shaft, Cues(g_m, 0.3, FACE_PX, size, nocks))


def test_an_end_at_the_rim_or_the_photo_edge_is_not_the_entry():
    # face centre at pixel (200, 200), radius 200 pixels: end 1 lies on the rim
    assert _cues(_shaft([[220, 230], [200, 399.0]])) == {
        "the other end is off the face or the photo": 0
    }
    assert _cues(_shaft([[220, 230], [260, 250]])) == {}


def test_an_end_at_the_rim_with_a_tip_coloured_blob_on_it_is_an_end_of_the_arrow():
    """A blob at the end on the rim is a tip that hit by the rim or a nock, not where the
    shaft leaves the face: the rim tells nothing, the blob alone (one cue) calls it the nock
    end. Without the rule the two agreed, and a lost tip at the rim was answered 17.6 cm off
    at 0.61 (``typical`` photo 554), on the vanes' end."""
    at_rim = _cues(_shaft([[220, 230], [200, 399.0]]), nocks=np.array([[200.0, 398.0]]))
    assert at_rim == {"a coloured nock at the other end": 0}
    beyond = _cues(_shaft([[220, 230], [200, 360.0]]), nocks=np.array([[200.0, 399.0]]))
    assert beyond == {"a coloured nock at the other end": 0}  # not at the end: no rim cut
    leaves = _cues(_shaft([[220, 230], [200, 399.0]]), nocks=np.array([[200.0, 440.0]]))
    assert leaves == {  # a nock beyond the rim, past the end: the shaft leaves the face there
        "the other end is off the face or the photo": 0,
        "a coloured nock at the other end": 0,
    }
    shot = photo("typical", 554)
    found = detect_photo(shot)
    assert not found.reliable and np.linalg.norm(found.hit - shot.hit) > 0.1


def test_a_tip_coloured_blob_at_one_end_is_the_nock():
    cues = _cues(_shaft([[220, 230], [260, 250]]), nocks=np.array([[263.0, 251.5]]))
    assert cues == {"a coloured nock at the other end": 0}
    far = _cues(_shaft([[220, 230], [260, 250]]), nocks=np.array([[240.0, 300.0]]))
    assert far == {}  # a green blob off the line is no nock of this shaft


def test_the_wider_end_has_the_vanes_and_the_shadow_leaves_the_entry():
    assert _cues(_shaft([[220, 230], [260, 250]], widths=(1.0, 2.0))) == {
        "the vanes at the other end": 0
    }
    assert _cues(_shaft([[220, 230], [260, 250]], widths=(1.0, 1.4))) == {}
    assert _cues(_shaft([[220, 230], [260, 250]], shadow=(False, True))) == {
        "the shadow leaves this end": 1
    }


def test_the_vanes_tell_nothing_when_an_end_is_cut_at_the_rim():
    """With one end on the rim the run's end thirds are not the arrow's ends (the fletching
    may be out of view) and past the rim anomalies come from another test: a wider end there
    is no vane cue (it was; on real_arrow photos 21, 32 and 52 it called the true entry the
    nock end against the edge, the nock and the pose)."""
    cut = _cues(_shaft([[220, 230], [200, 399.0]], widths=(2.0, 1.0)))
    assert cut == {"the other end is off the face or the photo": 0}
    uncut = _cues(_shaft([[220, 230], [200, 330.0]], widths=(2.0, 1.0)))
    assert uncut == {"the vanes at the other end": 1}


def test_a_shadow_at_an_end_cut_at_the_rim_tells_nothing():
    """Where the shaft leaves the face its shadow may leave it beside it: a line at the cut
    end is no shadow cue (it was; on real_arrow photos 18 and 71 it called the cut end the
    entry against the edge and the pose). At an uncut end it still is."""
    cut = _cues(_shaft([[220, 230], [200, 399.0]], shadow=(False, True)))
    assert cut == {"the other end is off the face or the photo": 0}
    uncut = _cues(_shaft([[220, 230], [200, 330.0]], shadow=(False, True)))
    assert uncut == {"the shadow leaves this end": 1}


def test_a_line_from_a_shafts_end_at_an_angle_is_its_shadow():
    ends = np.array([[100.0, 100.0], [160.0, 100.0]])
    shadow = Line(np.array([100.0, 104.0]), np.array([0.0, 1.0]), np.array([8.0, 60.0]), 0.9)
    assert _other_line(ends, shadow, 12.0) == 0  # points at end 0 from below
    apart = Line(np.array([300.0, 0.0]), np.array([0.0, 1.0]), np.array([0.0, 60.0]), 0.0)
    assert _other_line(ends, apart, 12.0) == -1
    along = Line(np.array([150.0, 103.0]), np.array([1.0, 0.0]), np.array([0.0, 20.0]), 0.0)
    assert _other_line(ends, along, 12.0) is None  # a vane along the shaft


def test_the_camera_pose_tells_which_way_a_shaft_can_lean():
    """An oblique camera and a shaft leaning 15°: seen from its true entry it needs ≤ 15°,
    from the other end far more; the focal length comes back from the face's homography."""
    camera = Camera(position=(7.5, -2.0, 0.8), look_at=(10.0, 0.0, 0.0), focal_px=1400.0)
    scene = Scene(distance=10.0, face_diameter=0.6)
    to_image = camera.plane_homography(scene)
    g_m = np.linalg.inv(to_image)
    entry = scene.centre + np.array([0.0, 0.1, -0.05])
    lean = np.radians(15)
    nock = entry + 0.6 * np.array([-np.cos(lean), np.sin(lean), 0.0])
    ends = camera.project(np.array([entry, nock]))
    found = poses(g_m, (camera.width, camera.height))
    assert len(found) == 3 and abs(found[1].focal - 1400.0) < 14.0
    cues = _cues(_shaft(ends), g_m=g_m, size=(camera.width, camera.height))
    assert cues["the camera's pose: a shaft can lean so from this end only"] == 0
    swapped = _cues(_shaft(ends[::-1]), g_m=g_m, size=(camera.width, camera.height))
    assert swapped["the camera's pose: a shaft can lean so from this end only"] == 1


def test_shadows_are_shaded_ring_colours_and_a_shaft_is_not():
    gold = np.array([[[200, 100, 160]]], np.uint8)  # YUV
    shadowed = np.array([[[140, 128 - 20, 128 + 22]]], np.uint8)  # 0.7 × gold's offsets
    shaft = np.array([[[90, 160, 110]]], np.uint8)  # a blue shaft
    ring = gold.astype(float)
    assert shaded_rings(shadowed, ring)[0, 0] and not shaded_rings(shaft, ring)[0, 0]
    assert not shaded_rings(gold, ring)[0, 0]  # the ring itself, lit, is no shadow


def test_the_longest_line_that_is_not_a_shadow_is_the_shaft():
    """Two lines from one point: the longer is all shaded (the shadow), the shorter is the
    shaft; the shadow leaves the shaft's end (the shadow flag), it is no second arrow."""
    mask = np.zeros((300, 300), np.uint8)
    shaded = np.zeros((300, 300), bool)
    mask[150:153, 60:150] = 1  # the shaft, 90 pixels
    mask[150:270, 150:153] = 1  # the shadow, 120 pixels, downwards from the shaft's end
    shaded[150:270, 150:153] = True
    to_face = np.array([[1 / 150, 0, -1.0], [0, 1 / 150, -1.0], [0, 0, 1.0]])
    shaft = find_shaft(mask, shaded, np.full((300, 300, 3), 150, np.uint8), to_face, 150.0)
    assert abs(shaft.ends[:, 1] - 151).max() < 2 and np.ptp(shaft.ends[:, 0]) > 80
    entry = int(np.argmax(shaft.ends[:, 0]))
    assert shaft.shadow[entry] and not shaft.shadow[1 - entry]


def test_a_shadow_in_line_with_the_shaft_puts_its_end_in_doubt():
    mask = np.zeros((100, 200), np.uint8)
    shaded = np.zeros((100, 200), bool)
    mask[50:53, 20:180] = 1
    shaded[50:53, 140:180] = True  # the last 40 pixels towards end 1 are shadow
    shaft = _shaft([[20.0, 51.0], [180.0, 51.0]])
    assert _shaded_tail(mask, shaded, shaft, 1) == pytest.approx(40, abs=2)
    assert _shaded_tail(mask, shaded, shaft, 0) == 0.0


def test_thin_things_around_the_face_are_anomalies_texture_is_not():
    rng = np.random.default_rng(0)
    yuv = np.clip(rng.normal(150, 6, (200, 200, 3)), 0, 255).astype(np.uint8)  # grainy boss
    yuv[100:102, 20:180] = (60, 128, 128)  # a dark shaft across it
    specks = rng.integers(0, 90, (2, 300))
    yuv[specks[0], specks[1]] = 255  # bright single pixels: grain, not a shaft
    radius = np.full((200, 200), 1.2)  # all off the face
    found, _ = off_face(yuv, radius, np.zeros((200, 200), bool), 1.0)
    assert found[100:102, 30:170].mean() > 0.9 and found[:90].mean() < 0.01


def test_cues_that_disagree_refuse_the_photo():
    from archer.vision.shaft import _entry_end

    assert _entry_end({"edge": 1, "vanes": 1}) == 1
    with pytest.raises(ArrowNotFound, match="disagree"):
        _entry_end({"edge": 1, "vanes": 0})
    with pytest.raises(ArrowNotFound, match="cannot be told"):
        _entry_end({})


def test_the_shafts_line_is_refitted_to_its_axis():
    """A Hough segment along a 5-pixel shaft's edge (2 pixels off its axis, slanted by
    0.6°) is refitted to the axis."""
    from archer.vision.shaft import _refine

    mask = np.zeros((120, 300), np.uint8)
    mask[58:63, 30:270] = 1  # axis: row 60
    edge = Line(np.array([30.0, 58.0]), np.array([1.0, 0.01]), np.array([0.0, 240.0]), 0.0)
    line = _refine(mask, np.zeros(mask.shape, bool), edge, 3.0, 6.0)
    ends = line.ends()
    assert np.abs(ends[:, 1] - 60.0).max() < 0.3 and np.ptp(ends[:, 0]) > 230


def test_a_shaft_ending_along_a_ring_line_is_in_doubt():
    """The bands left out along the zone lines can cut a shaft that runs along one short of
    its entry: such an end is in doubt; one crossing the line is not."""
    from archer.vision.shaft import _along_a_ring_line

    scene = Cues(G_M, 0.3, FACE_PX, (400, 400), np.zeros((0, 2)))
    end = np.array([200.0 + 0.9 * FACE_PX, 200.0])  # on the 0.9 R line, right of the centre
    assert _along_a_ring_line(end, end + np.array([0.0, 60.0]), scene)  # along the line
    assert not _along_a_ring_line(end, end + np.array([60.0, 0.0]), scene)  # across it
    off_line = end - np.array([10.0, 0.0])  # midway between two lines, 20 pixels apart
    assert not _along_a_ring_line(off_line, off_line + np.array([0.0, 60.0]), scene)


def test_a_band_past_the_end_is_in_doubt_only_if_it_does_not_look_like_the_band():
    """A shaft along the 0.9 R line, ending on it: the band past the end, printed line and
    ring colour as all around the circle, hides nothing; the same band with the shaft's colour
    running on along it (where the anomalies leave the band out) may hide the rest."""
    from archer.vision.shaft import _band_may_hide

    rng = np.random.default_rng(5)
    v, u = np.mgrid[0:400, 0:400]
    radius = np.hypot(u - 200.0, v - 200.0)
    ring = np.clip(np.ceil(radius / 40.0), 1, 5).astype(int)
    palette = np.array(
        [[200, 60, 170], [90, 170, 70], [120, 90, 200], [40, 128, 128], [235, 128, 128]]
    )
    yuv = palette[ring - 1].astype(float)
    line = np.abs(radius - 20.0 * np.clip(np.rint(radius / 20.0), 1, 10)) < 1.0
    yuv[line] = [30, 128, 128]
    yuv[200:261, 379:382] = [150, 110, 150]  # the shaft, from y = 260 up to its end at y = 200
    scene = Cues(G_M, 0.3, FACE_PX, (400, 400), np.zeros((0, 2)))
    end, other = np.array([380.0, 200.0]), np.array([380.0, 260.0])
    clean = np.clip(yuv + rng.normal(0, 2, yuv.shape), 0, 255).astype(np.uint8)
    assert not _band_may_hide(end, other, clean, np.zeros(2), scene)
    yuv[170:200, 379:382] = [150, 110, 150]  # the shaft runs on, within the band
    hidden = np.clip(yuv + rng.normal(0, 2, yuv.shape), 0, 255).astype(np.uint8)
    assert _band_may_hide(end, other, hidden, np.zeros(2), scene)


def test_two_shafts_are_refused_saying_whether_a_previous_photo_was_given():
    """Two plain shafts: refused; the message says what the previous photo could not do (the
    anomalies are the changed pixels only when one is given)."""
    scene = Scene(
        distance=10.0,
        face_diameter=0.6,
        paper_size=0.66,
        arrow=Arrow(style="plain", length=0.55, shaft_rgb=BROWN, vane_rgb=BLUE),
    )
    camera = Camera(position=(8.3, 0.7, -0.2), look_at=(10.0, 0.0, 0.0), focal_px=900.0)
    hits = [(0.2, 0.1), (-0.12, -0.1)]
    ways = [(1.0, 0.25, -0.2), (1.0, 0.25, -0.2)]
    both = render(hits, scene=scene, camera=camera, arrow_directions=ways, seed=6, texture_seed=2)
    empty = render(None, scene=scene, camera=camera, seed=7, texture_seed=2)
    config = DetectorConfig(face_diameter=0.6)
    with pytest.raises(MultipleArrows, match=r"two shafts .*, and no previous photo"):
        detect(both.image, config=config)
    with pytest.raises(MultipleArrows, match=r"two shafts .*, new since the previous photo"):
        detect(both.image, config=config, previous=empty.image)


def test_a_line_is_a_shadow_only_if_every_surface_it_crosses_is_darkened():
    """A grey shaft on white paper passes for darkened paper, but on the ring it crosses it
    keeps its own colour: the line's shaded share is that of the surface where it is least
    (0 here), not of all its pixels (0.75). A shadow darkens both (1.0)."""
    from archer.vision.shaft import _shaded_share

    surface = np.r_[np.zeros(30, int), np.full(10, 5)]  # 30 pixels off the face, 10 on white
    shaft = np.r_[np.ones(30, bool), np.zeros(10, bool)]
    assert _shaded_share(shaft, surface) == 0.0
    assert _shaded_share(np.ones(40, bool), surface) == 1.0
    few = np.r_[np.zeros(38, int), np.full(2, 5)]  # 2 pixels on the ring are not judged alone
    assert _shaded_share(np.r_[np.ones(38, bool), np.zeros(2, bool)], few) == 1.0


@pytest.mark.parametrize("i", [5, 74])
def test_a_shaft_mostly_over_the_paper_is_not_taken_for_a_shadow(i):
    """Photos 5 and 74: grey-blue shafts whose pixels over the white paper pass for darkened
    paper (63 % and 62 % of their lines' anomalies) while on the face they do not. Refused as
    "no shaft" while a line of mostly shaded pixels counted as a shadow."""
    _assert_answered(_real_arrow(i))


@pytest.mark.parametrize("i", [49, 132])
def test_a_shaft_ending_on_a_zone_line_whose_band_looks_clean_is_answered(i):
    """Photos 49 and 132: shafts ending along a zone line, two or more cues agreeing; the band
    ahead of the end shows only the band's own colours. Capped below 0.5 while every shaft
    ending along a line counted as possibly hidden by its band."""
    _assert_answered(_real_arrow(i))


def test_a_shaft_running_inside_a_zone_lines_band_stays_in_doubt():
    """Photo 286: only the vanes' short piece is found, the brown shaft running on inside the
    outer line's band at 15° to it (the anomalies leave the band out). The band ahead of the
    found end shows the shaft, so the answer, the wrong end 10 cm off, stays below 0.5; a band
    check along the piece's own line missed it (0.78)."""
    shot = _real_arrow(286)
    config = DetectorConfig(face_diameter=shot.face_diameter)
    found = detect(shot.image, config=config, previous=shot.previous)
    assert not found.reliable
    assert any("band may hide" in note for note in found.notes)


def _shaft_and_rival(rival_rows, rival_cols, step=False):
    """A dark shaft 90 pixels long (row 150) and a second line of anomalies; with ``step`` the
    surface right of the second line is darker (an edge between two surfaces)."""
    mask = np.zeros((300, 300), np.uint8)
    mask[150:153, 60:150] = 1
    mask[rival_rows, rival_cols] = 1
    yuv = np.full((300, 300, 3), (150, 128, 128), np.uint8)
    yuv[150:153, 60:150] = (60, 128, 128)
    if step:
        yuv[:, rival_cols.stop :] = (60, 128, 128)
    else:
        yuv[rival_rows, rival_cols] = (60, 128, 128)
    to_face = np.array([[1 / 150, 0, -1.0], [0, 1 / 150, -1.0], [0, 0, 1.0]])
    return mask, np.zeros((300, 300), bool), yuv, to_face


def test_the_edge_between_two_surfaces_is_no_second_arrow():
    """A vertical line of anomalies 70 pixels long apart from the shaft: as a thin dark line
    on one surface it is a second shaft; as the edge between a light and a dark surface (a
    paper's edge on a boss) it is not. Without the edge rule both are refused."""
    thin = _shaft_and_rival(slice(40, 110), slice(249, 252))
    with pytest.raises(MultipleArrows):
        find_shaft(*thin, 150.0)
    edge = _shaft_and_rival(slice(40, 110), slice(249, 252), step=True)
    shaft = find_shaft(*edge, 150.0)
    assert abs(shaft.ends[:, 1] - 151).max() < 2


def test_a_line_along_the_rim_is_no_second_arrow():
    """A thin chord 76 pixels long at the rim (plane y ≈ −0.97, both ends at radius ≈ 1.0,
    square to the radius through its middle): the straight piece of a boundary's misfit, not
    a second arrow. Without the rim rule it is refused as one."""
    shaft = find_shaft(*_shaft_and_rival(slice(4, 7), slice(112, 188)), 150.0)
    assert abs(shaft.ends[:, 1] - 151).max() < 2
    from archer.vision.shaft import _tangent

    to_face = np.array([[1 / 150, 0, -1.0], [0, 1 / 150, -1.0], [0, 0, 1.0]])
    radial = Line(np.array([150.0, 5.0]), np.array([0.0, 1.0]), np.array([0.0, 20.0]), 0.0)
    assert not _tangent(radial, to_face)  # along the radius at the rim: may be a shaft


def test_a_paper_edge_on_a_small_face_is_no_second_arrow():
    """Photo 36 of ``real_arrow``: the paper's top edge, just outside the rim and along it, is
    a line 0.7 of the shaft's length; refused as two shafts without both the edge and the rim
    rule (either alone lets it through), answered now."""
    _assert_answered(_real_arrow(36))


def test_a_shaft_hidden_on_the_ring_whose_class_its_pixels_take_is_refused():
    """Photo 366 of ``real_arrow``: a dark purple shaft whose pixels on the white ring are
    classed black (33 %); on the black ring past its visible end it is no anomaly, and its
    entry lies 13 cm further on. Its median colour (a purple fringe in it) is 8σ from black,
    so the colour check passes it: answered 13.5 cm off at confidence 0.61 without the class
    rule."""
    shot = _real_arrow(366)
    with pytest.raises(ArrowNotFound, match="take ring colour 4's class"):
        detect_photo(shot)


def test_a_shadow_in_line_with_the_shaft_widens_the_error_by_its_length(monkeypatch):
    """The stretch in from the entry end that may be the shaft's shadow is one σ of the hit:
    two agreeing cues with a short one may still answer, a long one brings the confidence
    below 0.5, and either way the note gives the length on the face."""
    module, shot, truth, px, config = _stubbed_entry_photo(monkeypatch)
    far = px + np.array([40.0, 30.0])  # the nock end, 50 pixels away
    confidence = {}
    for shadow in (0.0, 1.0, 20.0):
        entry = Entry(truth, px, far, 2.0, ("edge", "vanes"), np.zeros(3), "", shadow)
        monkeypatch.setattr(module, "find_shaft_entry", lambda *a, e=entry, **k: e)
        found = detect(shot.image, config=config)
        confidence[shadow] = found.confidence
        if shadow:
            inner = px + shadow * (far - px) / 50.0
            plane = np.linalg.solve(shot.plane_to_image, [*inner, 1.0])
            length = 1000 * np.hypot(*(plane[:2] / plane[2] - truth))
            (note,) = [n for n in found.notes if "may be its shadow" in n]
            said = float(note.split("may lie ")[1].split(" mm")[0])
            assert said == pytest.approx(length, rel=0.05)  # the face's fit, not the truth
    assert confidence[0.0] > confidence[1.0] >= 0.5 > confidence[20.0]
