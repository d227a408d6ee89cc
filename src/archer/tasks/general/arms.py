"""Reaching arms: joint angles θ (rad) in, the fingertip's miss of a goal point (m) out.

A planar arm of n links (lengths ``links``) with joint angles q has its fingertip at
p = Σ_i l_i (cos φ_i, sin φ_i), φ_i = q_1 + … + q_i (forward kinematics, Craig 2005, ch. 3);
fewer outputs (2) than joints, as in archery. The spatial arm turns the planar chain about the
vertical axis by a base joint q_0: p = (ρ cos q_0, ρ sin q_0, z) with (ρ, z) the planar tip.
"""

from __future__ import annotations

import numpy as np

from archer._validation import Array
from archer.tasks.general.base import ResidualTask


def planar_tip(q: Array, links: Array) -> Array:
    """Fingertip (x, y) of planar chains, q of shape (k, n), links (n,) → (k, 2)."""
    phi = np.cumsum(q, axis=1)
    return np.stack([np.cos(phi) @ links, np.sin(phi) @ links], axis=1)


def planar_arm(joints: int) -> ResidualTask:
    """A planar arm of ``joints`` links of total length 1 m reaching (0.45, 0.55) m from a
    slightly bent start; solved within 5 mm is about f ≤ 10⁻⁴·f₀."""
    links = np.linspace(1.0, 0.5, joints)
    links /= links.sum()
    goal = np.array([0.45, 0.55])
    start = tuple(np.full(joints, 0.6 / joints).tolist())
    return ResidualTask(
        f"arm{joints}", lambda q: planar_tip(q, links) - goal, start, tau=_tau(start, links, goal)
    )


def spatial_arm() -> ResidualTask:
    """A base yaw joint and a planar chain of 3 pitch joints reaching (0.3, 0.4, 0.35) m."""
    links = np.array([0.4, 0.35, 0.25])
    goal = np.array([0.3, 0.4, 0.35])

    def residual(theta: Array) -> Array:
        rho_z = planar_tip(theta[:, 1:], links)
        yaw = theta[:, 0]
        tip = np.stack([rho_z[:, 0] * np.cos(yaw), rho_z[:, 0] * np.sin(yaw), rho_z[:, 1]], 1)
        return tip - goal

    start = (0.2, 0.3, 0.3, 0.3)
    task = ResidualTask("arm_spatial", residual, start)
    return ResidualTask("arm_spatial", residual, start, tau=(0.005**2) / task.f0)


def _tau(start: tuple[float, ...], links: Array, goal: Array) -> float:
    """τ such that the success radius is 5 mm."""
    miss = planar_tip(np.array([start]), links)[0] - goal
    return float(0.005**2 / (miss @ miss))
