"""The camera's pose from the face's homography, and how far a shaft must lean to be seen so.

A pinhole camera with square pixels and its principal point at the image centre sees the plane
through H = K [r₁ r₂ t] (plane metres → pixels, K = [[f, 0, c_u], [0, f, c_v], [0, 0, 1]]).
r₁ ⊥ r₂ and |r₁| = |r₂| give two equations in 1/f² [Z00 §2.3; one view, the principal point
known]; a face seen nearly square-on leaves f free (both equations vanish), so
the callers try a range of focal lengths then.

A shaft sticks out of the face at its entry point P and leans at most ~30° from the normal
[ours: the renderer's shafts lean 0–25°, a real arrow rarely more]; its far end N is seen at a
pixel q, so N lies on q's ray. :func:`lean_angle` is the least angle to the normal of N − P over
the points N of that ray in front of the face within an arrow's length of P: the hypothesis
"P is the entry, q the far end" is consistent only if it is small.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from archer._validation import Array

MAX_ARROW = 1.0  # longest shaft out of the face, metres (an 81 cm arrow, ours)
RAY_SAMPLES = 160  # points sampled along a ray (vectorised; the least angle varies slowly)


@dataclass(frozen=True)
class Pose:
    """A camera in the face's frame (x, y on the face, metres; z = x × y).

    Attributes:
        centre: the camera centre (its z is negative where the face's axes turn clockwise
            in the photo, as lateral and vertical do).
        rotation: plane → camera rotation (rows: the camera's axes in the plane's frame).
        focal: focal length, pixels.
        principal: the principal point, pixels.
    """

    centre: Array
    rotation: Array
    focal: float
    principal: Array

    def ray(self, pixels: Array) -> Array:
        """Unit directions (plane frame) of the rays through ``pixels`` ``(n, 2)``."""
        cam = np.column_stack(
            [(np.asarray(pixels, float) - self.principal) / self.focal, np.ones(len(pixels))]
        )
        d = cam @ self.rotation
        return d / np.linalg.norm(d, axis=1, keepdims=True)


def focal_from_plane(plane_to_image: Array, principal: Array) -> float | None:
    """The focal length (pixels) that makes the homography's first two columns orthonormal
    after K⁻¹, by least squares in 1/f²; ``None`` when no positive solution exists (a face seen
    square-on, or nearly: then any f fits)."""
    a = np.linalg.solve(_shift(principal), plane_to_image)
    (x1, y1, z1), (x2, y2, z2) = a[:, 0], a[:, 1]
    p = np.array([x1 * x2 + y1 * y2, x1**2 + y1**2 - x2**2 - y2**2])
    q = np.array([z1 * z2, z1**2 - z2**2])
    w = -(p @ q) / max(float(p @ p), 1e-300)
    return float(1 / np.sqrt(w)) if w > 0 else None


def _shift(principal: Array) -> Array:
    return np.array([[1.0, 0, principal[0]], [0, 1.0, principal[1]], [0, 0, 1.0]])


def camera_pose(plane_to_image: Array, principal: Array, focal: float) -> Pose:
    """The camera's pose for focal length ``focal`` (the rotation orthonormalised by SVD)."""
    k = _shift(principal) @ np.diag([focal, focal, 1.0])
    m = np.linalg.solve(k, plane_to_image)
    m = m / np.mean(np.linalg.norm(m[:, :2], axis=0))
    if m[2, 2] < 0:  # the face in front of the camera
        m = -m
    r = np.column_stack([m[:, 0], m[:, 1], np.cross(m[:, 0], m[:, 1])])
    u, _, vt = np.linalg.svd(r)
    rot = u @ vt
    return Pose(-rot.T @ m[:, 2], rot, float(focal), np.asarray(principal, float))


def lean_angle(pose: Pose, entry: Array, far_px: Array, max_length: float = MAX_ARROW) -> float:
    """Least angle (degrees) to the face's normal of a shaft from ``entry`` (a point of the
    face, metres) to a far end seen at pixel ``far_px``, the far end in front of the face within
    ``max_length`` of the entry; 90 when no such point exists."""
    d = pose.ray(np.asarray(far_px, float)[None])[0]
    side = np.sign(pose.centre[2])  # the normal towards the camera is side · z
    if d[2] * side >= 0:  # the ray never meets the face in front of the camera
        return 90.0
    reach = -pose.centre[2] / d[2]  # where the ray meets the face
    mu = reach * (np.arange(RAY_SAMPLES) + 0.5) / RAY_SAMPLES
    v = pose.centre[None] + mu[:, None] * d[None] - np.array([entry[0], entry[1], 0.0])[None]
    length = np.linalg.norm(v, axis=1)
    ok = length <= max_length
    if not ok.any():
        return 90.0
    cos = side * v[ok, 2] / length[ok]
    return float(np.degrees(np.arccos(np.clip(cos.max(), -1.0, 1.0))))
