"""Archery with quadratic air drag and wind, integrated for a whole batch of shots at once.

Equation of motion, after the nonlinearities [CE §3.2] names ("air friction, wind velocity"):

    a = −g ẑ − k ‖v − w‖ (v − w)

with k = k_d/m the drag constant per metre and w the wind velocity. There is no closed form, so
every shot is integrated up to the target plane x = D:

1. Classical RK4 in time, each shot with its own fixed step h = (D / v_x₀) / ``steps`` (so a
   slow, high shot gets as many steps as a fast, flat one), all shots advanced together as numpy
   vectors; a shot leaves the batch at the step that carries it past the plane.
2. From the state at the start of that step, one RK4 step with x as the independent variable
   (d/dx = (1/v_x) d/dt) over the remaining Δx = D − x lands it exactly on the plane.

With the default 20 steps this agrees with ``scipy.integrate.solve_ivp`` (DOP853, rtol 1e-10,
event at the plane) to better than 1 µm for k ∈ [0.01, 0.05] /m, winds up to 2 m/s from any
direction and v_x ≥ 2 m/s near the solution set (worst seen: 0.7 µm, k = 0.05 /m against a
2 m/s head wind; tests/tasks/test_drag.py checks < 0.1 mm on random shots).

A shot never reaches the plane (``reached=False``, feedback ``miss_feedback``) if it leaves at
v_x ≤ ``min_forward_speed``, if drag and head wind slow its forward speed to that value before
the plane, or if it is still short of the plane after ``max_flight_steps`` steps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from archer._validation import Array, at_least, positive, vector
from archer.tasks.base import Outcome
from archer.tasks.geometry import ArcheryGeometry

Vec3 = tuple[Array, Array, Array]
Mask = NDArray[np.bool_]


def drag_acceleration(velocity: Vec3, drag: float, wind: Array, gravity: float) -> Vec3:
    """a = −g ẑ − k ‖v − w‖ (v − w), component-wise on arrays (quadratic drag in the wind)."""
    rx, ry, rz = velocity[0] - wind[0], velocity[1] - wind[1], velocity[2] - wind[2]
    c = -drag * np.sqrt(rx * rx + ry * ry + rz * rz)
    return c * rx, c * ry, c * rz - gravity


def rk4_time_step(
    pos: Vec3, vel: Vec3, h: Array, drag: float, wind: Array, gravity: float
) -> tuple[Vec3, Vec3]:
    """One classical RK4 step of (ṗ, v̇) = (v, a(v)) with per-shot step ``h`` (seconds)."""
    a1 = drag_acceleration(vel, drag, wind, gravity)
    half = 0.5 * h
    v2 = (vel[0] + half * a1[0], vel[1] + half * a1[1], vel[2] + half * a1[2])
    a2 = drag_acceleration(v2, drag, wind, gravity)
    v3 = (vel[0] + half * a2[0], vel[1] + half * a2[1], vel[2] + half * a2[2])
    a3 = drag_acceleration(v3, drag, wind, gravity)
    v4 = (vel[0] + h * a3[0], vel[1] + h * a3[1], vel[2] + h * a3[2])
    a4 = drag_acceleration(v4, drag, wind, gravity)
    h6 = h / 6.0
    new_pos = tuple(pos[i] + h6 * (vel[i] + 2.0 * (v2[i] + v3[i]) + v4[i]) for i in range(3))
    new_vel = tuple(vel[i] + h6 * (a1[i] + 2.0 * (a2[i] + a3[i]) + a4[i]) for i in range(3))
    return new_pos, new_vel  # type: ignore[return-value]


def _slope(state: Array, drag: float, wind: Array, gravity: float) -> Array:
    """d/dx of (y, z, v_x, v_y, v_z, t): the time derivatives divided by v_x."""
    vel = (state[2], state[3], state[4])
    a = drag_acceleration(vel, drag, wind, gravity)
    inv = 1.0 / state[2]
    return np.stack([state[3] * inv, state[4] * inv, a[0] * inv, a[1] * inv, a[2] * inv, inv])


def rk4_space_step(state: Array, dx: Array, drag: float, wind: Array, gravity: float) -> Array:
    """One RK4 step over Δx of (y, z, v_x, v_y, v_z, t), x as the independent variable."""
    k1 = _slope(state, drag, wind, gravity)
    k2 = _slope(state + 0.5 * dx * k1, drag, wind, gravity)
    k3 = _slope(state + 0.5 * dx * k2, drag, wind, gravity)
    k4 = _slope(state + dx * k3, drag, wind, gravity)
    return state + dx / 6.0 * (k1 + 2.0 * (k2 + k3) + k4)


def drag_hit(
    velocity: Array,
    distance: float,
    gravity: float,
    drag: float,
    wind: Array,
    *,
    height: float = 0.0,
    steps: int = 20,
    min_forward_speed: float = 0.05,
    max_flight_steps: int = 1000,
) -> tuple[Array, Array, Mask]:
    """Hit points of shots under quadratic drag and wind on the plane x = ``distance``.

    Args:
        velocity: launch velocities, shape ``(k, 3)``.
        distance: D, metres to the target plane.
        gravity: g, m/s².
        drag: k = k_d/m, per metre.
        wind: wind velocity w, shape ``(3,)``, m/s.
        height: height of the target centre above the launch point, metres.
        steps: RK4 steps per nominal flight time D / v_x₀.
        min_forward_speed: a shot whose forward speed falls to this never reaches the plane.
        max_flight_steps: a shot still short of the plane after this many steps never reaches it.

    Returns:
        ``(feedback, flight_time, reached)``: feedback ``(k, 2)`` = (lateral, vertical) offset
        from the centre, flight time ``(k,)`` in seconds, and the ``reached`` mask. Rows that
        never reach the plane hold NaN in feedback and flight time.
    """
    n = velocity.shape[0]
    feedback = np.full((n, 2), np.nan)
    flight_time = np.full(n, np.nan)
    reached = np.zeros(n, dtype=bool)
    active = np.flatnonzero(velocity[:, 0] > min_forward_speed)
    vx0 = velocity[active, 0]
    h = (distance / vx0) / steps
    pos: Vec3 = (np.zeros(active.size), np.zeros(active.size), np.zeros(active.size))
    vel: Vec3 = (vx0.copy(), velocity[active, 1].copy(), velocity[active, 2].copy())
    t = np.zeros(active.size)
    for _ in range(max_flight_steps):
        if active.size == 0:
            break
        new_pos, new_vel = rk4_time_step(pos, vel, h, drag, wind, gravity)
        crossed = new_pos[0] >= distance
        if crossed.any():
            start = np.stack([p[crossed] for p in (pos[1], pos[2], *vel)] + [t[crossed]])
            end = rk4_space_step(start, distance - pos[0][crossed], drag, wind, gravity)
            rows = active[crossed]
            feedback[rows, 0] = end[0]
            feedback[rows, 1] = end[1] - height
            flight_time[rows] = end[5]
            reached[rows] = True
        keep = ~crossed & (new_vel[0] > min_forward_speed)
        if not keep.all():
            new_pos = (new_pos[0][keep], new_pos[1][keep], new_pos[2][keep])
            new_vel = (new_vel[0][keep], new_vel[1][keep], new_vel[2][keep])
            h, t, active = h[keep], t[keep], active[keep]
        pos, vel, t = new_pos, new_vel, t + h
    return feedback, flight_time, reached


def reference_hit(
    velocity: ArrayLike,
    drag: float,
    wind: ArrayLike,
    distance: float = 2.2,
    gravity: float = 9.81,
) -> tuple[Array, float]:
    """The slow, accurate reference for :func:`drag_hit`: one shot through ``solve_ivp``.

    Integrates a = −g ẑ − k‖v − w‖(v − w) with DOP853 (rtol 1e-10, atol 1e-12) up to the event
    x = D. The batched integrator is tested and benchmarked against it.

    Returns:
        ``(hit, flight_time)``: the (lateral, vertical) hit relative to launch height, metres,
        and the time of flight, seconds.

    Raises:
        ValueError: the shot does not reach the plane within 60 s.
    """
    from scipy.integrate import solve_ivp

    wind_arr = np.asarray(wind, dtype=float)

    def rhs(_t: float, u: Array) -> Array:
        # written out again, independent of drag_acceleration, so that it can check it
        rel = u[3:] - wind_arr
        a = -drag * np.linalg.norm(rel) * rel
        a[2] -= gravity
        return np.concatenate([u[3:], a])

    def plane(_t: float, u: Array) -> float:
        return float(u[0] - distance)

    plane.terminal, plane.direction = True, 1  # type: ignore[attr-defined]
    start = np.r_[0.0, 0.0, 0.0, np.asarray(velocity, dtype=float)]
    sol = solve_ivp(rhs, (0.0, 60.0), start, method="DOP853", rtol=1e-10, atol=1e-12, events=plane)
    if sol.status != 1:
        raise ValueError(
            f"the shot {velocity!r} does not reach the plane x = {distance} within 60 s"
        )
    return sol.y_events[0][0][1:3], float(sol.t_events[0][0])


@dataclass(frozen=True)
class DragArcheryTask(ArcheryGeometry):
    """The archery task with quadratic air drag and wind (module docstring).

    The geometry fields (``distance``, ``gravity``, ``target_height``, ``face_diameter``,
    ``success_radius``, ``min_forward_speed``, ``miss_feedback``, ``hand_gain``), ``theta0`` and
    ``velocity()`` are those of :class:`~archer.tasks.archery.ArcheryTask`.

    Attributes:
        drag: k = k_d/m, per metre; 0.03 [ours], the middle of 0.01–0.05 /m, the range of
            light arrows.
        wind: wind velocity (x, y, z), m/s; (0, 1.5, 0) [ours] is a light lateral breeze.
        steps: RK4 steps per nominal flight time (module docstring; 20 gives < 1 µm error).
        max_flight_steps: a shot still short of the plane after this many steps never reaches it.
    """

    drag: float = 0.03
    wind: tuple[float, float, float] = (0.0, 1.5, 0.0)
    steps: int = 20
    max_flight_steps: int = 1000

    def __post_init__(self) -> None:
        super().__post_init__()
        positive(self.drag, "drag", allow_zero=True)
        vector(self.wind, "wind", size=3)
        at_least(self.steps, 1, "steps")
        at_least(self.max_flight_steps, self.steps, "max_flight_steps")
        object.__setattr__(self, "wind", tuple(float(w) for w in self.wind))

    def _hit(self, velocity: Array) -> tuple[Array, Array, Mask]:
        return drag_hit(
            velocity,
            self.distance,
            self.gravity,
            self.drag,
            np.asarray(self.wind),
            height=self.target_height,
            steps=self.steps,
            min_forward_speed=self.min_forward_speed,
            max_flight_steps=self.max_flight_steps,
        )

    def evaluate(self, theta: ArrayLike) -> Outcome:
        """Shoot θ (shape ``(3,)``) or a batch of θ (shape ``(k, 3)``) and report the hits."""
        v = self.velocity(theta)
        feedback, _, reached = self._hit(v.reshape(-1, 3))
        feedback[~reached] = self.miss_feedback
        if v.ndim == 1:
            feedback, reached = feedback[0], reached[0]
        return Outcome(
            feedback=feedback,
            distance=np.hypot(feedback[..., 0], feedback[..., 1]),
            reached=np.asarray(reached),
        )

    def trajectory(self, theta: ArrayLike, n_points: int = 100) -> Array:
        """Points of one flight, shape ``(n_points, 3)`` in (forward, lateral, up) metres.

        The flight runs from launch to the target plane (RK4 with ``steps`` sub-steps between
        points); a shot that never reaches the plane is drawn for D / ``min_forward_speed``,
        capped at 2 s.
        """
        at_least(n_points, 2, "n_points")
        v = self.velocity(theta)
        if v.shape != (3,):
            raise ValueError(f"trajectory takes one theta of shape (3,), got {v.shape}")
        _, flight_time, reached = self._hit(v[None, :])
        t_end = float(flight_time[0]) if reached[0] else self._miss_duration()
        h = np.array([t_end / ((n_points - 1) * self.steps)])
        pos: Vec3 = (np.zeros(1), np.zeros(1), np.zeros(1))
        vel: Vec3 = (v[0:1].copy(), v[1:2].copy(), v[2:3].copy())
        wind = np.asarray(self.wind)
        points = np.zeros((n_points, 3))
        for i in range(1, n_points):
            for _ in range(self.steps):
                pos, vel = rk4_time_step(pos, vel, h, self.drag, wind, self.gravity)
            points[i] = [p[0] for p in pos]
        return points
