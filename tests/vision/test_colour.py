"""Colour models: the shipped defaults, calibration from labelled images, JSON round trip."""

import cv2
import numpy as np
import pytest

from archer.vision.colour import (
    CLASS_NAMES,
    ColourModel,
    calibrate,
    confusion,
    default_model,
    training_pixels,
)
from archer.vision.render import GOLD, Camera, render
from archer.vision.scenes import random_rendering


def _subsample(pixels, n=1500, seed=0):
    rng = np.random.default_rng(seed)
    return {c: x[rng.choice(len(x), min(n, len(x)), replace=False)] for c, x in pixels.items()}


def test_the_shipped_model_classifies_fresh_renders(seeded_set):
    model = default_model()
    for shot in seeded_set[:6]:
        got = model.classify(shot.image)  # through the lookup table
        for cls, name in CLASS_NAMES.items():  # away from the blurred boundaries
            mask = cv2.erode((shot.labels == cls).astype(np.uint8), np.ones((5, 5))) > 0
            if mask.sum() > 50:
                assert np.mean(got[mask] == cls) > 0.9, name


def test_the_lookup_table_agrees_with_the_mixtures():
    model = default_model()
    rng = np.random.default_rng(0)
    codes = rng.integers(0, 64, (500, 3))
    centres = (codes + 0.5) * 4.0
    index = (codes[:, 0] << 12) | (codes[:, 1] << 6) | codes[:, 2]
    assert np.array_equal(model.lookup_table[index], model.classify_yuv(centres))


def test_calibrate_fits_models_that_separate_the_labels_and_is_seeded():
    poses = [(0.2, -0.5, 0.3), (0.3, 0.5, -0.1), (0.1, 0.0, 0.5), (0.3, 0.3, 0.2)]
    shots = [
        render([0.05 * i, -0.1], camera=Camera(position=p), seed=i) for i, p in enumerate(poses)
    ]
    images, labels = [s.image for s in shots[:3]], [s.labels for s in shots[:3]]
    a = calibrate(images, labels, max_pixels=300, seed=1)
    b = calibrate(images, labels, max_pixels=300, seed=1)
    np.testing.assert_array_equal(a.face.means, b.face.means)
    held_out = shots[3]  # same light, another pose and hit
    table = confusion(a, _subsample(training_pixels([held_out.image], [held_out.labels])))
    for name in ("gold", "red", "blue", "black", "tip", "other"):
        assert table[name].get(name, 0.0) > 0.9, (name, table[name])


def test_json_round_trip_keeps_the_model(tmp_path):
    model = default_model()
    model.save(tmp_path / "m.json")
    again = ColourModel.load(tmp_path / "m.json")
    assert np.array_equal(again.lookup_table, model.lookup_table)
    (tmp_path / "bad.json").write_text('{"format": "something else"}')
    with pytest.raises(ValueError, match=r"bad\.json"):
        ColourModel.load(tmp_path / "bad.json")


def test_calibrate_rejects_labels_without_every_colour():
    shot = random_rendering(1)
    labels = shot.labels.copy()
    labels[labels == GOLD] = 255
    with pytest.raises(ValueError, match="gold"):
        calibrate([shot.image], [labels], max_pixels=100)
    with pytest.raises(ValueError, match="shape"):
        calibrate([shot.image], [labels[:10]], max_pixels=100)
    labels[0, 0] = 42
    with pytest.raises(ValueError, match="42"):
        calibrate([shot.image], [labels], max_pixels=100)
