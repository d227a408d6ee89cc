"""DragArcheryTask: the batched integrator against scipy's solve_ivp, limits and edge cases."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from archer.tasks import ArcheryTask, DragArcheryTask, drag_hit
from archer.tasks.drag import reference_hit


def random_shots(rng, n):
    """Shots near the solution set v_z = gD/(2 v_x), v_y = 0 (paper-spec §1.5)."""
    vx = rng.uniform(2.0, 9.0, n)
    vy = rng.uniform(-1.0, 1.0, n)
    vz = 9.81 * 2.2 / (2 * vx) + rng.uniform(-1.0, 1.0, n)
    return np.column_stack([vx, vy, vz])


def test_drag_agrees_with_solve_ivp_to_a_tenth_of_a_millimetre_on_random_shots():
    rng = np.random.default_rng(20260)
    worst = 0.0
    for _ in range(12):  # 12 random (k, wind) draws × 10 random shots each
        drag = rng.uniform(0.01, 0.05)
        direction = rng.standard_normal(3)
        wind = rng.uniform(0.0, 2.0) * direction / np.linalg.norm(direction)
        shots = random_shots(rng, 10)
        task = DragArcheryTask(drag=drag, wind=tuple(wind))
        out = task.evaluate(shots)
        assert out.reached.all()
        ref = np.array([reference_hit(v, drag, wind)[0] for v in shots])
        worst = max(worst, float(np.abs(out.feedback - ref).max()))
    assert worst < 1e-4, f"worst deviation {worst:.3g} m"


def test_strong_head_wind_slow_shot_still_within_a_tenth_of_a_millimetre():
    wind = np.array([-2.0, 0.0, 0.0])
    shots = np.array([[2.0, 0.5, 5.9], [2.1, -0.9, 6.0], [2.5, 0.0, 3.5]])
    fb, flight_time, reached = drag_hit(shots, 2.2, 9.81, 0.05, wind)
    for v, f, t in zip(shots, fb, flight_time, strict=True):
        ref, t_ref = reference_hit(v, 0.05, wind)
        assert np.abs(f - ref).max() < 1e-4
        assert abs(t - t_ref) < 1e-5
    assert reached.all()


def test_zero_drag_and_wind_gives_the_closed_form():
    rng = np.random.default_rng(3)
    shots = random_shots(rng, 50)
    drag_free = DragArcheryTask(drag=0.0, wind=(0.0, 0.0, 0.0)).evaluate(shots)
    closed = ArcheryTask().evaluate(shots)
    np.testing.assert_allclose(drag_free.feedback, closed.feedback, atol=1e-10)


@settings(max_examples=40, deadline=None)
@given(
    vx=st.floats(1.0, 12.0),
    vy=st.floats(-2.0, 2.0),
    vz=st.floats(-3.0, 8.0),
    drag=st.floats(0.0, 0.1),
    wy=st.floats(-2.0, 2.0),
)
def test_a_batch_gives_each_row_what_a_single_shot_gives(vx, vy, vz, drag, wy):
    task = DragArcheryTask(drag=drag, wind=(0.0, wy, 0.0))
    theta = np.array([vx, vy, vz])
    batch = task.evaluate(np.stack([theta, task.theta0, theta]))
    single = task.evaluate(theta)
    np.testing.assert_array_equal(batch.feedback[0], single.feedback)
    np.testing.assert_array_equal(batch.feedback[2], single.feedback)
    assert np.all(np.isfinite(batch.feedback))


@settings(max_examples=30, deadline=None)
@given(vy=st.floats(-2.0, 2.0), drag=st.floats(0.01, 0.05))
def test_drag_pulls_the_hit_down_and_side_wind_pushes_it_along(vy, drag):
    theta = np.array([4.0, vy, 2.7])
    still = ArcheryTask().evaluate(theta).feedback
    no_wind = DragArcheryTask(drag=drag, wind=(0.0, 0.0, 0.0)).evaluate(theta).feedback
    windy = DragArcheryTask(drag=drag, wind=(0.0, 1.0, 0.0)).evaluate(theta).feedback
    assert no_wind[1] < still[1]  # slower forward flight: more time to fall
    assert windy[0] > no_wind[0]  # lateral wind carries the arrow along +y


def test_shots_that_never_reach_the_plane_get_the_finite_miss_feedback():
    task = DragArcheryTask(drag=0.05, wind=(-2.0, 0.0, 0.0))
    shots = np.array([[0.0, 0.0, 3.0], [-1.0, 0.0, 3.0], [0.3, 0.0, 3.0], [4.0, 0.0, 2.7]])
    out = task.evaluate(shots)
    assert out.reached.tolist() == [False, False, False, True]  # 0.3 m/s stalls in the head wind
    np.testing.assert_array_equal(out.feedback[:3], np.tile(task.miss_feedback, (3, 1)))
    np.testing.assert_array_equal(out.distance[:3], 10.0)
    assert np.all(np.isfinite(out.feedback))


def test_target_height_and_hand_gain_are_honoured():
    theta = np.array([4.0, 0.1, 2.7])
    base = DragArcheryTask().evaluate(theta).feedback
    high = DragArcheryTask(target_height=0.3).evaluate(theta).feedback
    np.testing.assert_allclose(high, base - [0.0, 0.3], atol=1e-15)
    hand = DragArcheryTask(hand_gain=8.0).evaluate(theta / 8.0).feedback
    np.testing.assert_allclose(hand, base, atol=1e-12)


def test_trajectory_ends_on_the_hit_point():
    task = DragArcheryTask()
    theta = np.array([4.0, 0.2, 2.8])
    path = task.trajectory(theta, n_points=30)
    assert path.shape == (30, 3)
    np.testing.assert_array_equal(path[0], 0.0)
    hit = task.evaluate(theta).feedback
    np.testing.assert_allclose(path[-1], [task.distance, *hit], atol=1e-6)


def test_geometry_fields_are_shared_with_the_closed_form_task():
    names = [f.name for f in dataclasses.fields(ArcheryTask)]
    assert names == [
        "distance",
        "gravity",
        "target_height",
        "face_diameter",
        "success_radius",
        "min_forward_speed",
        "miss_feedback",
        "hand_gain",
        "start",
        "theta0",
    ]
    drag_names = [f.name for f in dataclasses.fields(DragArcheryTask)]
    assert drag_names == [*names, "drag", "wind", "steps", "max_flight_steps"]
    assert repr(ArcheryTask()).startswith("ArcheryTask(distance=2.2, gravity=9.81,")
    np.testing.assert_array_equal(DragArcheryTask().theta0, ArcheryTask().theta0)
    assert DragArcheryTask() == DragArcheryTask() and DragArcheryTask() != DragArcheryTask(
        drag=0.01
    )


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"drag": -0.1}, "drag"),
        ({"drag": float("nan")}, "drag"),
        ({"wind": (0.0, 1.0)}, "wind"),
        ({"wind": (0.0, float("inf"), 0.0)}, "wind"),
        ({"steps": 0}, "steps"),
        ({"distance": 0.0}, "distance"),
    ],
)
def test_bad_parameters_are_rejected_by_name(kwargs, message):
    with pytest.raises((ValueError, TypeError), match=message):
        DragArcheryTask(**kwargs)


def test_bad_theta_is_rejected():
    with pytest.raises(ValueError, match="theta"):
        DragArcheryTask().evaluate([4.0, float("nan"), 2.0])
    with pytest.raises(ValueError, match="shape"):
        DragArcheryTask().evaluate([4.0, 2.0])


def test_reference_refuses_a_shot_that_never_reaches_the_plane():
    with pytest.raises(ValueError, match="does not reach the plane"):
        reference_hit([-1.0, 0.0, 1.0], 0.03, [0.0, 0.0, 0.0])
