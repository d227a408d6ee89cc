"""Feedback from a camera: the hit of an arrow on an archery face, in metres, from a photo.

After the real robot's detector [RAS13 §7.4]: two Gaussian mixtures in YUV
space (face and arrow tip), pixel likelihoods → masks → the face's outline with its perspective
undone → hit = tip centre − face centre, scaled by the known face diameter. A renderer makes test
images with exact ground truth. Needs the ``vision`` extra (opencv-python-headless,
scikit-learn).
"""

from __future__ import annotations

try:
    import cv2  # noqa: F401
except ImportError as exc:  # pragma: no cover - depends on the installed extras
    raise ImportError(
        'archer.vision needs OpenCV: pip install "archer[vision]" (opencv-python-headless, '
        "scikit-learn)"
    ) from exc

from archer.vision.colour import ColourModel, calibrate, default_model
from archer.vision.detect import Detection, DetectorConfig, check_image, detect, read_image
from archer.vision.errors import (
    ArrowNotFound,
    ArrowOffFace,
    BlankImage,
    ImageError,
    MultipleArrows,
    TargetNotFound,
    VisionError,
)
from archer.vision.render import Arrow, Camera, Conditions, Rendering, Scene, render
from archer.vision.scenes import Sample, make_set, random_rendering

__all__ = [
    "Arrow",
    "ArrowNotFound",
    "ArrowOffFace",
    "BlankImage",
    "Camera",
    "ColourModel",
    "Conditions",
    "Detection",
    "DetectorConfig",
    "ImageError",
    "MultipleArrows",
    "Rendering",
    "Sample",
    "Scene",
    "TargetNotFound",
    "VisionError",
    "calibrate",
    "check_image",
    "default_model",
    "detect",
    "make_set",
    "random_rendering",
    "read_image",
    "render",
]
