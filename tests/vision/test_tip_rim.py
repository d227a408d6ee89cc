"""A small tip whose rim the colour classes lose to blur is measured at half its colour
(docs/vision.md, item 5 of "How it works"): its width comes back, a nock's stays a nock's,
and the growth stops at a neighbour of another colour. Each test fails without the rule it
names."""

import cv2
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from archer.vision import DetectorConfig
from archer.vision.arrows import find_blobs, half_colour_blob
from archer.vision.detect import _as_tip
from archer.vision.render import TIP

GREEN, WHITE, BLUE = (150, 60, 70), (230, 128, 128), (60, 200, 90)  # YUV
MM = np.diag([0.001, 0.001, 1.0])  # one pixel is a millimetre on the plane


def _photo(diameter_px, blur=1.2, beside=None, keep=0.8):
    """A blurred disc of tip colour on white at (40, 40), YUV; ``beside``: a blue block
    touching it on the right (a vane). Returns the photo and the classes' view of it: tip
    where the pixel is at least ``keep`` of the way to the tip's colour."""
    yuv = np.empty((80, 80, 3), np.float32)
    yuv[:] = WHITE
    disc = np.zeros((80, 80), np.float32)
    cv2.circle(disc, (40 * 16, 40 * 16), int(diameter_px / 2 * 16), 1.0, -1, cv2.LINE_AA, 4)
    if beside is not None:
        yuv[30:50, 40 + int(diameter_px / 2) : 60] = BLUE
    yuv = yuv * (1 - disc[..., None]) + np.array(GREEN, np.float32) * disc[..., None]
    yuv = cv2.GaussianBlur(yuv, (0, 0), blur)
    share = (yuv - WHITE) @ (np.subtract(GREEN, WHITE)) / np.sum(np.subtract(GREEN, WHITE) ** 2)
    classes = np.where(share >= keep, TIP, 5).astype(np.uint8)
    return np.clip(yuv, 0, 255).astype(np.uint8), classes


def _core(classes, tip_mm):
    blobs = find_blobs(classes, np.zeros(2), MM, tip_mm / 1000, 1.0)
    assert len(blobs) == 1
    return blobs[0]


@pytest.mark.parametrize("diameter", [6.0, 8.0, 11.0])
def test_a_blurred_tip_grown_to_half_its_colour_keeps_its_width(diameter):
    """The classes' blob is a pixel or more narrower than the disc; at half its colour the
    hull of its pixels spans the disc, within a pixel."""
    yuv, classes = _photo(diameter)
    core = _core(classes, diameter)
    grown = half_colour_blob(core, yuv, np.zeros(2), MM, diameter / 1000)
    assert grown is not None
    assert 1000 * core.width < diameter - 0.9
    assert abs(1000 * grown.width - (diameter + 1)) <= 1.0


def test_a_tip_shaved_by_blur_is_a_tip_a_nock_grown_alike_is_not():
    """A 7-pixel tip whose classes' blob fails the tip's width is accepted once grown; a nock
    5 pixels across (0.71 of the tip), grown the same way to a round blob, stays below the
    tip's width plus the hull's pixel. Without that pixel it passes for a tip."""
    config = DetectorConfig(face_diameter=0.5, tip_diameter=0.007)
    yuv, classes = _photo(7.0, blur=1.8)
    core = _core(classes, 7.0)
    assert not core.is_tip(config.tip_area_range, config.tip_roundness, 0.75 * 0.007)
    assert _as_tip(core, yuv, np.zeros(2), MM, config) is not None
    yuv, classes = _photo(5.0, blur=1.2, keep=0.6)
    nock = _core(classes, 7.0)
    grown = half_colour_blob(nock, yuv, np.zeros(2), MM, 0.007)
    assert grown is not None and grown.is_tip(config.tip_area_range, config.tip_roundness, 0.0)
    assert _as_tip(nock, yuv, np.zeros(2), MM, config) is None


def test_the_growth_stops_at_a_neighbour_of_another_colour():
    """A blue vane touching the tip is no mix of the tip's colour and white: the grown blob
    keeps the disc's width rather than taking the vane in."""
    yuv, classes = _photo(7.0, beside=True)
    grown = half_colour_blob(_core(classes, 7.0), yuv, np.zeros(2), MM, 0.007)
    assert grown is not None and 1000 * grown.width <= 9.0
    assert grown.pixels[:, 0].max() <= 40 + 5


@settings(max_examples=50, deadline=None)
@given(
    diameter=st.floats(6.0, 14.0),
    blur=st.floats(0.6, 1.6),
    keep=st.floats(0.7, 0.9),
)
def test_at_half_its_colour_a_blurred_disc_keeps_its_diameter(diameter, blur, keep):
    """Whatever the blur and however strict the classes (the share of the tip's colour a pixel
    needs to count), the grown hull spans the disc within a pixel short of it and two beyond
    (its squares' overhang, a pixel on average); the classes' own blob falls up to 4 pixels
    short (measured on 1,500 draws: grown −0.5 … +1.7 pixels, classes' −4.3 … +1.1)."""
    yuv, classes = _photo(diameter, blur=blur, keep=keep)
    blobs = find_blobs(classes, np.zeros(2), MM, diameter / 1000, 1.0)
    assume(len(blobs) == 1)  # classes this strict may leave no blob at all: nothing to grow
    grown = half_colour_blob(blobs[0], yuv, np.zeros(2), MM, diameter / 1000)
    assert grown is not None
    assert diameter - 1 <= 1000 * grown.width <= diameter + 2
