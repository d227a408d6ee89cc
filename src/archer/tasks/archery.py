"""The paper's simulated archery task: a ballistic arrow aimed at a target plane.

Frame: x forward towards the target, y lateral, z up; the arrow leaves the
origin with velocity θ = (v_x, v_y, v_z) m/s. The target face lies in the plane x = D with its
centre at (D, 0, h). There is no drag and no wind [CE §4.1, "a simple ballistic trajectory"].

Closed form (no drag, launch at the origin):

    t* = D / v_x,        r = (v_y t*,  v_z t* − ½ g t*² − h),        d = ‖r‖

A shot with v_x ≤ ``min_forward_speed`` never reaches the plane: it gets ``reached=False`` and the
finite penalty feedback ``miss_feedback`` (default (0, −10) m, d = 10 m), so it is never among
the best trials and no NaN can appear.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from archer._validation import Array
from archer.tasks.base import Outcome
from archer.tasks.geometry import DEFAULT_THETA0, ArcheryGeometry

__all__ = ["DEFAULT_THETA0", "ArcheryTask", "ballistic_hit"]


def ballistic_hit(
    velocity: Array, distance: float, gravity: float, height: float = 0.0
) -> tuple[Array, Array]:
    """Hit point of drag-free shots on the plane x = ``distance``.

    Args:
        velocity: launch velocities, shape ``(..., 3)``; every ``v_x`` must be positive.
        distance: D, metres to the target plane.
        gravity: g, m/s².
        height: height of the target centre above the launch point, metres.

    Returns:
        ``(feedback, flight_time)``: feedback ``(..., 2)`` = (lateral, vertical) offset from the
        centre, ``r = (v_y t*, v_z t* − ½ g t*² − h)`` with ``t* = D / v_x``.
    """
    t = distance / velocity[..., 0]
    out = np.empty((*velocity.shape[:-1], 2))
    out[..., 0] = velocity[..., 1] * t
    out[..., 1] = (velocity[..., 2] - 0.5 * gravity * t) * t - height
    return out, t


@dataclass(frozen=True)
class ArcheryTask(ArcheryGeometry):
    """The simulated archery task of [CE §4.1].

    The fields (distance, gravity, target height, face, success radius, the finite miss
    penalty and the optional hand-vector gain), their checks, ``theta0``, ``velocity()`` and the
    sizes come from :class:`~archer.tasks.geometry.ArcheryGeometry`, shared with the drag task.
    """

    def evaluate(self, theta: ArrayLike) -> Outcome:
        """Shoot θ (shape ``(3,)``) or a batch of θ (shape ``(k, 3)``) and report the hits."""
        v = self.velocity(theta)
        reached = v[..., 0] > self.min_forward_speed
        # Shots that never reach the plane get a meaningless (maybe infinite) hit, then the penalty.
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            feedback, _ = ballistic_hit(v, self.distance, self.gravity, self.target_height)
        if not reached.all():
            feedback[~reached] = self.miss_feedback
        return Outcome(
            feedback=feedback,
            distance=np.hypot(feedback[..., 0], feedback[..., 1]),
            reached=np.asarray(reached),
        )

    def trajectory(self, theta: ArrayLike, n_points: int = 100) -> Array:
        """Points of one flight, shape ``(n_points, 3)`` in (forward, lateral, up) metres.

        The flight runs from launch to the target plane; a shot that never reaches the plane is
        drawn for the time the arrow would need at ``min_forward_speed``, capped at 2 s.
        """
        v = self.velocity(theta)
        if v.shape != (3,):
            raise ValueError(f"trajectory takes one theta of shape (3,), got {v.shape}")
        if v[0] > self.min_forward_speed:
            t_end = self.distance / v[0]
        else:
            t_end = self._miss_duration()
        t = np.linspace(0.0, t_end, n_points)[:, None]
        points = v[None, :] * t
        points[:, 2] -= 0.5 * self.gravity * t[:, 0] ** 2
        return points
