"""Draw a detection on its image: the face's rings as found, the centre and the tip."""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from archer.vision.detect import Detection, DetectorConfig


def annotate(
    image: NDArray[np.uint8], detection: Detection, config: DetectorConfig | None = None
) -> NDArray[np.uint8]:
    """A copy of ``image`` with the detected outline, centre, tip and hit drawn on it.

    The outline is the face's outer circle and its colour boundaries mapped back into the image
    through the fitted perspective, so a good fit lies on the rings.
    """
    config = config or DetectorConfig()
    out = image.copy()
    to_image = np.linalg.inv(detection.image_to_plane)
    angle = np.linspace(0, 2 * np.pi, 180)
    for k in range(1, 6):
        r = 0.2 * k * config.face_radius
        pts = np.c_[r * np.cos(angle), r * np.sin(angle), np.ones_like(angle)] @ to_image.T
        px = np.round(pts[:, :2] / pts[:, 2:]).astype(np.int32)
        cv2.polylines(out, [px], True, (0, 255, 255) if k == 5 else (255, 255, 0), 1, cv2.LINE_AA)
    c = tuple(int(v) for v in np.round(detection.centre_px))
    t = tuple(int(v) for v in np.round(detection.tip_px))
    cv2.drawMarker(out, c, (255, 0, 255), cv2.MARKER_CROSS, 18, 2)
    cv2.line(out, c, t, (255, 0, 255), 1, cv2.LINE_AA)
    cv2.circle(out, t, 9, (0, 0, 255), 2, cv2.LINE_AA)
    lat, ver = detection.hit
    text = f"hit ({lat:+.3f}, {ver:+.3f}) m  conf {detection.confidence:.2f}"
    (w, h), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.6, 1)
    cv2.rectangle(out, (0, 0), (w + 16, h + 16), (0, 0, 0), -1)
    cv2.putText(
        out, text, (8, h + 8), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 1, cv2.LINE_AA
    )
    return out
