"""The detector's errors: each a ``ValueError``, so the CLI prints one line and exits 1.

A detection either returns a hit with a confidence or raises one of these; it never makes up a
hit.
"""

from __future__ import annotations


class VisionError(ValueError):
    """Base class of every error of :mod:`archer.vision`."""


class ImageError(VisionError):
    """The file or array is not a usable colour image (unreadable, empty, not an image)."""


class TargetNotFound(VisionError):
    """No archery face in the image (its rings were not found or do not fit concentric circles)."""


class BlankImage(TargetNotFound):
    """The frame is blank: (nearly) one grey level everywhere, e.g. an all-black frame."""


class ArrowNotFound(VisionError):
    """The face was found but no arrow tip is on it."""


class MultipleArrows(VisionError):
    """More than one blob looks like an arrow tip; the detector will not guess which one is new."""


class ArrowOffFace(VisionError):
    """The arrow tip was found, but farther from the centre than the detector accepts.

    Attributes:
        radius: the tip's distance from the face centre on the target plane, metres.
        limit: the largest distance the detector accepts, metres.
    """

    def __init__(self, radius: float, limit: float) -> None:
        super().__init__(
            f"the arrow is off the face: its tip is {radius:.3f} m from the centre, "
            f"beyond the accepted {limit:.3f} m"
        )
        self.radius = radius
        self.limit = limit
