"""A throw with other physics: a ball that bounces once on the floor before it reaches a cup.

θ = launch velocity (m/s) from the hand at height h; no drag. The ball falls to the floor
(z = 0) at t₁ = (v_z + √(v_z² + 2 g h)) / g, bounces with restitution e (the vertical speed
becomes e·|v_z − g t₁|, the horizontal speed is scaled by the friction factor μ) and lands
again after t₂ = 2 e |v_z − g t₁| / g. The feedback is the second landing point minus the
cup's position, (forward, lateral) metres: two outputs, three inputs.
"""

from __future__ import annotations

import numpy as np

from archer._validation import Array
from archer.tasks.general.base import ResidualTask

GRAVITY, HEIGHT, RESTITUTION, FRICTION = 9.81, 1.0, 0.6, 0.8
CUP = np.array([3.0, 0.5])


def bounce_landing(v: Array) -> Array:
    """Second landing point (k, 2) of launch velocities v (k, 3)."""
    vz = v[:, 2]
    t1 = (vz + np.sqrt(vz**2 + 2 * GRAVITY * HEIGHT)) / GRAVITY
    up = RESTITUTION * np.abs(vz - GRAVITY * t1)
    t2 = 2 * up / GRAVITY
    return v[:, :2] * (t1 + FRICTION * t2)[:, None]


def bounce_throw() -> ResidualTask:
    """The bounce throw from a lob that lands short; solved within 2 cm of the cup."""
    start = (1.0, 0.0, 1.0)
    task = ResidualTask("bounce", lambda v: bounce_landing(v) - CUP, start)
    return ResidualTask("bounce", task.residual, start, tau=0.02**2 / task.f0)
