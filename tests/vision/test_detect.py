"""The detector: accuracy on seeded renders, the task's signs, and every error case."""

import numpy as np
import pytest
from benchmark_photos import detect_photo, photo
from hypothesis import given, settings
from hypothesis import strategies as st

from archer.vision import (
    ArrowNotFound,
    ArrowOffFace,
    BlankImage,
    DetectorConfig,
    ImageError,
    MultipleArrows,
    TargetNotFound,
    VisionError,
    detect,
    read_image,
)
from archer.vision.face import fit_face, orient
from archer.vision.render import Camera, Scene, render


def test_accuracy_on_a_seeded_set_of_renders(seeded_set):
    errors, confidences = [], []
    for shot in seeded_set:
        found = detect(shot.image)
        errors.append(np.linalg.norm(found.hit - shot.hits[0]))
        confidences.append(found.confidence)
    errors = np.array(errors)
    assert np.median(errors) < 0.003  # the bar is 5 mm over 1,000 images
    assert errors.max() < 0.015
    assert np.median(confidences) > 0.5


@pytest.mark.parametrize("position", [(0.2, -0.6, 0.3), (0.4, 0.6, -0.2)])
@pytest.mark.parametrize("hit", [(0.12, 0.0), (0.0, 0.12), (-0.1, -0.08)])
def test_a_known_hit_is_detected_back_with_the_tasks_signs(position, hit):
    shot = render(hit, camera=Camera(position=position), seed=1)
    found = detect(shot.image)
    np.testing.assert_allclose(found.hit, hit, atol=0.005)
    assert np.linalg.norm(found.centre_px - shot.centre_px) < 1.0
    assert np.linalg.norm(found.tip_px - shot.tips_px[0]) < 2.0


@settings(max_examples=25, deadline=None)
@given(
    y=st.floats(-0.8, 0.8),
    z=st.floats(-0.4, 0.6),
    look=st.tuples(st.floats(-0.1, 0.1), st.floats(-0.1, 0.1)),
    focal=st.floats(600, 1500),
)
def test_exact_ring_points_give_back_the_exact_plane_map(y, z, look, focal):
    """Circles of radius 0.2k seen through any level camera: the fit inverts the homography."""
    camera = Camera(position=(0.2, y, z), look_at=(2.2, *look), focal_px=focal)
    h = camera.plane_homography(Scene(face_diameter=2.0))  # face radius 1: plane units = radii
    angles = np.linspace(0, 2 * np.pi, 60, endpoint=False)
    outlines = []
    for k in (1, 2, 3, 4, 5):
        plane = 0.2 * k * np.c_[np.cos(angles), np.sin(angles), np.ones_like(angles) / (0.2 * k)]
        img = plane @ h.T
        outlines.append((0.2 * k, img[:, :2] / img[:, 2:]))
    g, rms, rings = fit_face(outlines)
    g = orient(g, camera.intrinsics()[:2, 2])
    assert rms < 1e-6 and rings == 5
    test = np.array([[0.3, 0.1, 1.0], [-0.5, 0.6, 1.0], [0.0, -0.9, 1.0]])
    back = (test @ h.T) @ g.T
    np.testing.assert_allclose(back[:, :2] / back[:, 2:], test[:, :2], atol=1e-6)


def test_the_error_classes_are_value_errors():
    for cls in (ImageError, TargetNotFound, BlankImage, ArrowNotFound, MultipleArrows):
        assert issubclass(cls, VisionError) and issubclass(cls, ValueError)
    assert issubclass(ArrowOffFace, ValueError) and issubclass(BlankImage, TargetNotFound)


def test_blank_frames_raise_blank_image():
    with pytest.raises(BlankImage, match="all black"):
        detect(np.zeros((480, 640, 3), np.uint8))
    with pytest.raises(BlankImage, match="grey level"):
        detect(np.full((480, 640, 3), 128, np.uint8))


def test_a_photo_without_a_target_raises_target_not_found():
    wall = render(None, scene=Scene(face_diameter=0.002, tip_diameter=0.001), seed=0)
    with pytest.raises(TargetNotFound):
        detect(wall.image)
    noise = np.random.default_rng(0).integers(0, 256, (480, 640, 3), dtype=np.uint8)
    with pytest.raises(TargetNotFound):
        detect(noise)


def test_no_arrow_several_arrows_and_an_arrow_off_the_face():
    with pytest.raises(ArrowNotFound):
        detect(render(None, seed=0).image)
    with pytest.raises(MultipleArrows, match="2 arrow tips"):
        detect(render([[0.1, 0.0], [-0.1, 0.05]], seed=0).image)
    off = render([0.4, 0.0], seed=0).image
    with pytest.raises(
        ArrowNotFound, match="no arrow on the face"
    ):  # tips are searched on the face
        detect(off)
    with pytest.raises(ArrowOffFace) as info:  # a tip across the accepted radius
        detect(render([0.258, 0.0], seed=0).image)
    assert info.value.radius == pytest.approx(0.258, abs=0.003) and info.value.limit == 0.25
    found = detect(off, config=DetectorConfig(max_radius=0.6))  # measured on the boss
    np.testing.assert_allclose(found.hit, [0.4, 0.0], atol=0.01)


def test_arrays_that_are_not_colour_images_raise_image_error():
    with pytest.raises(ImageError, match="colour image"):
        detect(np.zeros((480, 640), np.uint8))
    with pytest.raises(ImageError, match="uint8"):
        detect(np.zeros((480, 640, 3), np.float32))
    with pytest.raises(ImageError, match="too small"):
        detect(np.zeros((8, 8, 3), np.uint8))


def test_files_that_are_not_images(tmp_path):
    (tmp_path / "empty.jpg").write_bytes(b"")
    (tmp_path / "text.png").write_text("not an image")
    with pytest.raises(ImageError, match="empty"):
        read_image(tmp_path / "empty.jpg")
    with pytest.raises(ImageError, match="not an image"):
        read_image(tmp_path / "text.png")
    with pytest.raises(FileNotFoundError, match=r"missing\.png"):
        read_image(tmp_path / "missing.png")


def test_config_checks_name_the_field():
    with pytest.raises(ValueError, match="min_rings"):
        DetectorConfig(min_rings=2)
    with pytest.raises(ValueError, match="tip_area_range"):
        DetectorConfig(tip_area_range=(0.5, 0.9))
    with pytest.raises(ValueError, match="face_diameter"):
        DetectorConfig(face_diameter=0.0)


def test_a_tip_inside_a_tip_coloured_surround_is_a_blob():
    """Green paper or a green boss around the face makes one tip-coloured piece with the face
    in its hole; the tip on the face, inside that hole, is a piece of its own (every piece's
    outer boundary is searched, not only the outermost ones)."""
    from archer.vision.arrows import find_blobs
    from archer.vision.render import TIP

    v, u = np.mgrid[0:200, 0:200]
    r = np.hypot(u - 100, v - 100)
    classes = np.zeros((200, 200), np.uint8)
    classes[(r >= 80) & (r <= 95)] = TIP  # the surround, 1 mm pixels
    classes[np.hypot(u - 130, v - 100) <= 15] = TIP  # a 3 cm tip 3 cm right of the centre
    g_m = np.array([[0.001, 0.0, -0.1], [0.0, 0.001, -0.1], [0.0, 0.0, 1.0]])
    blobs = find_blobs(classes, np.zeros(2), g_m, 0.03, 0.07)
    tips = [b for b in blobs if np.allclose(b.centre, [0.03, 0.0], atol=0.001)]
    assert len(tips) == 1 and tips[0].area_ratio == pytest.approx(1.0, abs=0.1)
    assert len(blobs) == 2  # and the surround, centred on the face, far larger than a tip


@pytest.mark.parametrize("i", [356, 361])
def test_a_face_whose_rings_a_coloured_shaft_joins_to_the_boss_is_found(i):
    """``typical`` photos 356 and 361: blue shafts and vanes run from the rings out over the
    paper and the boss, and the outline of the gold, red and blue pixels follows them, so no
    ellipse fitted to it matches the rings. Opened wider than a shaft it does: answered within
    a centimetre. Without the second try both raised ``TargetNotFound``."""
    shot = photo("typical", i)
    found = detect_photo(shot)
    assert found.reliable and np.linalg.norm(found.hit - shot.hit) < 0.01
