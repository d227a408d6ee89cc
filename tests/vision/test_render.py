"""The renderer's ground truth: a known hit renders where it should, with the task's signs."""

import numpy as np
import pytest

from archer.vision.render import (
    BLUE,
    GOLD,
    OTHER,
    RED,
    TIP,
    WHITE,
    Camera,
    Conditions,
    Scene,
    render,
)

CLEAN = Conditions(noise_std=0.0, blur_sigma=0.0, jpeg_quality=None)


def _tip_centroid(labels):
    v, u = np.nonzero(labels == TIP)
    return np.array([u.mean(), v.mean()])


@pytest.mark.parametrize("position", [(0.0, 0.0, 0.0), (0.3, -0.6, 0.4), (0.1, 0.7, -0.2)])
def test_a_known_hit_renders_at_its_projection(position):
    camera = Camera(position=position, focal_px=900.0)
    scene = Scene(shaft_length=0.3)
    hit = np.array([0.08, -0.12])
    shot = render(hit, scene=scene, camera=camera, conditions=CLEAN, seed=0)
    expected = camera.project(scene.centre + np.array([0.0, hit[0], hit[1]]))
    np.testing.assert_allclose(shot.tips_px[0], expected, atol=1e-9)
    np.testing.assert_allclose(shot.centre_px, camera.project(scene.centre), atol=1e-9)
    # the visible tip pixels (the shaft hides a sliver) sit on the projected hit
    assert np.linalg.norm(_tip_centroid(shot.labels) - expected) < 1.5


def test_lateral_is_image_left_and_vertical_is_image_up():
    camera = Camera(position=(0.0, -0.3, 0.2))
    left = render([0.1, 0.0], camera=camera, conditions=CLEAN, seed=0)
    up = render([0.0, 0.1], camera=camera, conditions=CLEAN, seed=0)
    assert left.tips_px[0, 0] < left.centre_px[0] - 20  # +lateral (archer's left): image left
    assert abs(left.tips_px[0, 1] - left.centre_px[1]) < 10
    assert up.tips_px[0, 1] < up.centre_px[1] - 20  # +vertical: image up (v grows downwards)
    assert _tip_centroid(left.labels)[0] < left.centre_px[0] - 20
    assert _tip_centroid(up.labels)[1] < up.centre_px[1] - 20


def test_labels_follow_the_world_archery_zones():
    scene = Scene()
    camera = Camera(position=(0.0, 0.0, 0.0), focal_px=900.0)
    shot = render(None, scene=scene, camera=camera, conditions=CLEAN, seed=0)
    r = scene.face_diameter / 2
    for radius, cls in [(0.05 * r, GOLD), (0.35 * r, RED), (0.55 * r, BLUE), (0.95 * r, WHITE)]:
        u, v = np.rint(camera.project(scene.centre + np.array([0.0, radius, 0.0]))).astype(int)
        assert shot.labels[v, u] == cls
    u, v = np.rint(camera.project(scene.centre + np.array([0.0, 0.0, 1.2 * r]))).astype(int)
    assert shot.labels[v, u] == OTHER
    assert not np.any(shot.labels == TIP)


def test_the_homography_maps_the_face_as_the_camera_projects_it():
    camera = Camera(position=(0.2, 0.5, 0.3), look_at=(2.2, 0.05, -0.02))
    scene = Scene()
    shot = render([0.0, 0.0], scene=scene, camera=camera, conditions=CLEAN, seed=0)
    pts = np.array([[0.1, 0.2], [-0.25, 0.0], [0.0, -0.2]])
    ph = np.c_[pts, np.ones(3)] @ shot.plane_to_image.T
    world = scene.centre + np.c_[np.zeros(3), pts]
    np.testing.assert_allclose(ph[:, :2] / ph[:, 2:], camera.project(world), atol=1e-9)


def test_same_seed_same_image_and_another_seed_another_noise():
    a = render([0.1, 0.1], seed=3)
    b = render([0.1, 0.1], seed=3)
    c = render([0.1, 0.1], seed=4)
    assert np.array_equal(a.image, b.image)
    assert not np.array_equal(a.image, c.image)


def test_bad_inputs_name_the_value():
    with pytest.raises(ValueError, match="arrow_directions"):
        render([0.0, 0.0], arrow_directions=(-1.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="width"):
        Camera(width=8)
    with pytest.raises(ValueError, match="jpeg_quality"):
        Conditions(jpeg_quality=0)
    with pytest.raises(ValueError, match="face_diameter"):
        Scene(face_diameter=-0.5)
    with pytest.raises(ValueError, match="does not see the target plane"):
        render(None, camera=Camera(look_at=(-1.0, 0.0, 0.3)))


def test_pan_and_tilt_turn_the_camera_left_and_up():
    base = Camera(position=(0.0, 0.0, 0.0))
    panned = Camera(position=(0.0, 0.0, 0.0), pan_deg=5.0)
    tilted = Camera(position=(0.0, 0.0, 0.0), tilt_deg=5.0)
    centre = Scene().centre
    u0, v0 = base.project(centre)
    assert panned.project(centre)[0] > u0 + 50  # turned left: the face moves right in the image
    assert tilted.project(centre)[1] > v0 + 50  # pitched up: the face moves down
    assert abs(base.rotation()[0, 2]) < 1e-12  # level: the image's x axis is horizontal


def test_a_set_draws_another_camera_when_one_sees_past_the_plane():
    """Photo 77 of the hard set: its first camera (45° oblique, a wide view) sees past the
    target plane; the set aims a new one instead of failing."""
    import zlib

    from archer.vision.scenes import SETS, make_sample

    key = np.random.SeedSequence(2026, spawn_key=(zlib.crc32(b"hard"), 77))
    shot = make_sample(SETS["hard"], key, (160, 120))
    assert shot.image.shape == (120, 160, 3) and np.isfinite(shot.hit).all()
