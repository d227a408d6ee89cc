"""What every archery task shares: the target plane, the launch frame and the checks on θ.

Frame: x forward towards the target, y lateral, z up; the arrow leaves the
origin with velocity θ = (v_x, v_y, v_z) m/s (or k·θ in the hand-vector mode). The target face
lies in the plane x = D with its centre at (D, 0, h). :class:`ArcheryTask` (no air) and
:class:`~archer.tasks.drag.DragArcheryTask` (quadratic drag and wind) differ only in the flight.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from archer._validation import Array, finite_array, positive, vector

DEFAULT_THETA0 = (4.0, 0.3, 2.2)  # m/s; misses the default target by 0.32 m [ours]


@dataclass(frozen=True)
class ArcheryGeometry:
    """Target geometry, launch parameterisation and start θ₀.

    The paper gives no numbers for its simulation; the defaults take the real setup's 2.2 m and
    0.5 m face [CE Fig. 4] and a start that misses by about 0.3 m [ours].

    Attributes:
        distance: D, metres from the launch point to the target plane (real setup: 2.2 m,
            [CE Fig. 4]).
        gravity: g, m/s².
        target_height: height of the target centre above the launch point, metres ([ours]: 0).
        face_diameter: target face diameter, metres ([CE Fig. 4]: 0.5 m); for display only.
        success_radius: a hit within this distance of the centre counts as a success
            ([CE §4.1]: 5 cm, "the innermost ring").
        min_forward_speed: shots with a forward speed at or below this never reach the plane.
        miss_feedback: the finite penalty feedback of a shot that never reaches the plane.
        hand_gain: ``None`` (default) for θ = launch velocity [CE §3.1]. A number k switches to
            the robot's hand-vector parameterisation [CE §3.2]: θ = p_bow − p_string in metres
            and the launch velocity is k·θ (direction from the hands, speed proportional to the
            draw) [ours]. The learning problem is the same up to the linear scale k.
        start: θ₀, the start every learner gets; ``None`` for (4.0, 0.3, 2.2) m/s (divided by
            k in hand-vector mode).
    """

    distance: float = 2.2
    gravity: float = 9.81
    target_height: float = 0.0
    face_diameter: float = 0.5
    success_radius: float = 0.05
    min_forward_speed: float = 0.05
    miss_feedback: tuple[float, float] = (0.0, -10.0)
    hand_gain: float | None = None
    start: tuple[float, float, float] | None = None
    theta0: Array = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        positive(self.distance, "distance")
        positive(self.gravity, "gravity", allow_zero=True)
        finite_array(self.target_height, "target_height")
        positive(self.face_diameter, "face_diameter")
        positive(self.success_radius, "success_radius")
        positive(self.min_forward_speed, "min_forward_speed")
        vector(self.miss_feedback, "miss_feedback", size=2)
        if self.hand_gain is not None:
            positive(self.hand_gain, "hand_gain")
        if self.start is None:
            theta0 = np.array(DEFAULT_THETA0) / (self.hand_gain or 1.0)
        else:
            theta0 = vector(self.start, "start", size=3).copy()
            object.__setattr__(self, "start", tuple(float(v) for v in theta0))
        theta0.setflags(write=False)
        object.__setattr__(self, "theta0", theta0)

    @property
    def theta_dim(self) -> int:
        """Size of θ (3)."""
        return 3

    @property
    def feedback_dim(self) -> int:
        """Size of the feedback vector (2)."""
        return 2

    @property
    def face_radius(self) -> float:
        """Radius of the target face, metres."""
        return self.face_diameter / 2

    def velocity(self, theta: ArrayLike) -> Array:
        """Launch velocity (m/s) for θ, shape ``(..., 3)``, after checking θ."""
        arr = _finite_theta(theta)
        if arr.ndim not in (1, 2) or arr.shape[-1] != 3:
            raise ValueError(f"theta must have shape (3,) or (k, 3), got {arr.shape}")
        return arr * self.hand_gain if self.hand_gain is not None else arr

    def _miss_duration(self) -> float:
        """How long a shot that never reaches the plane is drawn for: D / v_min, capped at 2 s."""
        return min(self.distance / self.min_forward_speed, 2.0)


def _finite_theta(theta: ArrayLike) -> Array:
    """θ as a float array; NaN or infinity raise ``ValueError`` (naming ``theta``).

    A finite sum proves every entry finite in one fast pass; only a non-finite sum (a bad
    entry, or an overflow of huge finite values) pays for the entry-by-entry check.
    """
    if isinstance(theta, np.ndarray) and theta.dtype == np.float64:
        if np.isfinite(theta.sum()):
            return theta
    return finite_array(theta, "theta")
