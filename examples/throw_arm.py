"""Aim your own system: a two-joint arm on a turntable throws a ball at a point on the floor.

Not archery, and not linear: θ = (ω_base, ω_shoulder, ω_elbow), the three joint speeds (rad/s)
at the moment of release, from a fixed release posture. The ball leaves the hand with the
hand's velocity J(q)·ω and flies ballistically to the floor; the feedback is where it lands,
(forward, lateral) in metres. ARCHER needs the target (the goal point), a decomposable feedback
(the landing point has two components) and a smooth f (it is), and nothing else:

    result = archer.optimize(arm.landing, arm.theta0, target=GOAL, stop_within=0.02)

Run it: ``python examples/throw_arm.py`` (``--sessions N`` for the comparison with PoWER).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np

import archer


@dataclass(frozen=True)
class ThrowingArm:
    """A planar two-link arm (shoulder, elbow) on a base that turns about the vertical axis.

    Attributes:
        upper: upper-arm length, m.
        fore: forearm length (shoulder to hand), m.
        shoulder_height: height of the shoulder above the floor, m.
        shoulder_angle: upper-arm angle at release, rad above the forward horizontal (90°:
            pointing up).
        elbow_angle: elbow angle at release, rad, relative to the upper arm (45°: the
            forearm points up and back, cocked for an overhand throw).

    A positive joint speed swings the arm forward (its angle decreases); a positive base speed
    turns the arm anticlockwise seen from above (the cocked hand, behind the axis, moves right).
        gravity: m/s².
    """

    upper: float = 0.35
    fore: float = 0.30
    shoulder_height: float = 1.0
    shoulder_angle: float = np.deg2rad(90.0)
    elbow_angle: float = np.deg2rad(45.0)
    gravity: float = 9.81

    @property
    def theta0(self) -> np.ndarray:
        """A first guess: a slow lob straight ahead (rad/s); it lands about 1.7 m short."""
        return np.array([0.0, 2.0, 2.0])

    def release(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Hand position p(q) and velocity J(q)·ω at release (x forward, y left, z up)."""
        w_base, w_shoulder, w_elbow = theta
        q1, q12 = self.shoulder_angle, self.shoulder_angle + self.elbow_angle
        reach = self.upper * np.cos(q1) + self.fore * np.cos(q12)
        height = self.shoulder_height + self.upper * np.sin(q1) + self.fore * np.sin(q12)
        w_fore = w_shoulder + w_elbow  # the forearm's absolute angular speed
        v_reach = self.upper * np.sin(q1) * w_shoulder + self.fore * np.sin(q12) * w_fore
        v_up = -self.upper * np.cos(q1) * w_shoulder - self.fore * np.cos(q12) * w_fore
        return np.array([reach, 0.0, height]), np.array([v_reach, reach * w_base, v_up])

    def landing(self, theta: np.ndarray) -> np.ndarray:
        """Where the ball lands on the floor, (forward, lateral) metres: the feedback f(θ)."""
        p, v = self.release(np.asarray(theta, dtype=float))
        t = (v[2] + np.sqrt(v[2] ** 2 + 2 * self.gravity * p[2])) / self.gravity  # z(t) = 0
        return p[:2] + v[:2] * t


GOAL = np.array([2.5, 0.4])  # the point on the floor to hit, metres


# PoWER explores with the same 0.5 rad/s that ARCHER's warm-up uses (its archery default,
# 0.15 m/s, is far too timid for a goal 1.7 m away).
LEARNERS = {"archer": {}, "power": {"exploration_std": 0.5}}


def compare(sessions: int, radius: float = 0.02, trials: int = 60) -> dict[str, np.ndarray]:
    """First trial within ``radius`` of the goal (``inf``: never) for each learner and seed."""
    arm = ThrowingArm()
    out = {}
    for learner, options in LEARNERS.items():
        firsts = []
        for seed in range(sessions):
            res = archer.optimize(arm.landing, arm.theta0, GOAL, learner, trials,
                                  stop_within=radius, seed=seed, **options)  # fmt: skip
            firsts.append(res.trial if res.stop_reason == "within" else np.inf)
        out[learner] = np.array(firsts)
    return out


def main(argv: list[str] | None = None) -> None:
    """Run one ARCHER session and print it, then compare with PoWER."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", type=int, default=100, help="seeds for the comparison")
    args = parser.parse_args(argv)

    arm = ThrowingArm()
    result = archer.optimize(arm.landing, arm.theta0, target=GOAL, stop_within=0.02, seed=0)
    print(f"goal {GOAL} m; start lands at {np.round(arm.landing(arm.theta0), 3)} m")
    print(f"{'trial':>5}  {'joint speeds (rad/s)':>26}  {'lands at (m)':>16}  {'miss (m)':>8}")
    h = result.history
    for i, (theta, fb, d) in enumerate(zip(h.thetas, h.feedback, h.distances, strict=True), 1):
        print(f"{i:>5}  {np.array2string(theta, precision=3):>26}  "
              f"{np.array2string(fb, precision=3):>16}  {d:8.4f}")  # fmt: skip
    print(f"stop: {result.stop_reason}; best θ {np.round(result.theta, 4)} at trial {result.trial}")

    firsts = compare(args.sessions)
    print(f"\nfirst trial within 2 cm of the goal, {args.sessions} seeds, budget 60:")
    print(f"{'learner':>8}  {'median':>6}  {'90th pct':>8}  {'solved':>6}")
    for name, f in firsts.items():
        print(f"{name:>8}  {np.median(f):6.1f}  {np.percentile(f, 90, method='higher'):8.1f}  "
              f"{np.isfinite(f).mean():6.0%}")  # fmt: skip


if __name__ == "__main__":
    main()
