"""Reference values and invariants of the ballistic archery task."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from archer import ArcheryTask
from archer.tasks import as_task

G, D = 9.81, 2.2


def test_reference_shot_hits_the_centre():
    # v_z = g·D / (2 v_x) with v_x = 4 gives g·D/8: the arrow crosses the plane at launch height.
    out = ArcheryTask().evaluate([4.0, 0.0, G * D / 8])
    np.testing.assert_allclose(out.feedback, [0.0, 0.0], atol=1e-15)
    assert out.distance == pytest.approx(0.0, abs=1e-15)
    assert bool(out.reached)


def test_default_start_misses_by_the_documented_amount():
    out = ArcheryTask().evaluate(ArcheryTask().theta0)
    t = D / 4.0
    np.testing.assert_allclose(out.feedback, [0.3 * t, 2.2 * t - 0.5 * G * t * t])
    assert out.distance == pytest.approx(0.3196, abs=1e-4)


def test_lateral_and_vertical_reference_values():
    # v = (2.2, 1, 0): t* = 1 s, lateral 1 m, drop g/2.
    out = ArcheryTask().evaluate([2.2, 1.0, 0.0])
    np.testing.assert_allclose(out.feedback, [1.0, -G / 2])


thetas = arrays(
    np.float64,
    st.tuples(st.integers(1, 20), st.just(3)),
    elements=st.floats(-8, 8, allow_nan=False),
)


@given(thetas)
@settings(max_examples=50, deadline=None)
def test_batch_and_single_evaluation_agree(batch):
    task = ArcheryTask()
    out = task.evaluate(batch)
    for i, theta in enumerate(batch):
        one = task.evaluate(theta)
        np.testing.assert_array_equal(out.feedback[i], one.feedback)
        assert out.distance[i] == one.distance
        assert out.reached[i] == one.reached
    assert np.all(np.isfinite(out.feedback))


@given(arrays(np.float64, 3, elements=st.floats(0.5, 8)), st.floats(-3, 3), st.floats(-3, 3))
@settings(max_examples=50, deadline=None)
def test_trajectory_ends_at_the_reported_hit(speed, vy, vz):
    task = ArcheryTask()
    theta = np.array([speed[0], vy, vz])
    end = task.trajectory(theta)[-1]
    hit = task.evaluate(theta).feedback
    np.testing.assert_allclose(end, [D, hit[0], hit[1] + task.target_height], atol=1e-9)
    np.testing.assert_allclose(task.trajectory(theta)[0], 0.0)


@pytest.mark.parametrize("vx", [0.0, -3.0, 0.05, 1e-9])
def test_shot_that_never_reaches_the_plane_gets_a_finite_penalty(vx):
    task = ArcheryTask()
    out = task.evaluate([vx, 0.2, 1.0])
    assert not bool(out.reached)
    np.testing.assert_array_equal(out.feedback, task.miss_feedback)
    assert out.distance == pytest.approx(10.0)
    assert np.all(np.isfinite(task.trajectory([vx, 0.2, 1.0])))


def test_unreached_rows_in_a_batch_do_not_affect_the_others():
    out = ArcheryTask().evaluate([[0.0, 0, 0], [4.0, 0, G * D / 8]])
    assert out.reached.tolist() == [False, True]
    assert out.distance[1] == pytest.approx(0.0, abs=1e-15)


def test_hand_vector_mode_is_the_velocity_task_rescaled():
    k = 12.0
    hand, velocity = ArcheryTask(hand_gain=k), ArcheryTask()
    theta = np.array([0.31, 0.02, 0.19])
    np.testing.assert_allclose(hand.evaluate(theta).feedback, velocity.evaluate(k * theta).feedback)
    np.testing.assert_allclose(hand.theta0 * k, velocity.theta0)


@pytest.mark.parametrize(
    ("theta", "message"),
    [
        ([np.nan, 0, 1], "non-finite"),
        ([4.0, np.inf, 1], "non-finite"),
        ([4.0, 0.0], "shape"),
        ([[[4.0, 0, 1]]], "shape"),
        ("abc", "numeric"),
    ],
)
def test_bad_theta_is_rejected_with_its_value(theta, message):
    with pytest.raises((ValueError, TypeError), match=message):
        ArcheryTask().evaluate(theta)


@pytest.mark.parametrize(
    "kwargs",
    [{"distance": 0.0}, {"distance": np.nan}, {"success_radius": -1.0}, {"hand_gain": 0.0}],
)
def test_impossible_task_configurations_are_rejected(kwargs):
    name = next(iter(kwargs))
    with pytest.raises(ValueError, match=name):
        ArcheryTask(**kwargs)


def test_plain_callable_becomes_a_task_and_its_feedback_is_checked():
    task = as_task(lambda theta: theta[:2] * 2)
    np.testing.assert_array_equal(task.evaluate([1.0, 2.0, 3.0]).feedback, [2.0, 4.0])
    with pytest.raises(ValueError, match="non-finite"):
        as_task(lambda theta: [np.nan, 0.0]).evaluate([1.0, 2.0])
    sizes = iter([[1.0, 2.0], [1.0, 2.0, 3.0]])
    changing = as_task(lambda theta: next(sizes))
    changing.evaluate([0.0])
    with pytest.raises(ValueError, match="size 3"):
        changing.evaluate([0.0])


def test_start_sets_theta0_and_is_checked():
    task = ArcheryTask(start=[4.0, 1.5, 4.0])
    assert task.theta0.tolist() == [4.0, 1.5, 4.0] and task.start == (4.0, 1.5, 4.0)
    assert not task.theta0.flags.writeable
    with pytest.raises(ValueError, match="start"):
        ArcheryTask(start=(4.0, float("nan"), 1.0))
    with pytest.raises(ValueError, match="start"):
        ArcheryTask(start=(4.0, 1.0))
