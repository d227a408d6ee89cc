"""Changing archery: phases of targets and distances, ramps of speed, wind and height."""

import numpy as np
import pytest

from archer.tasks.archery import ArcheryTask, ballistic_hit
from archer.tasks.changing import ChangingArchery, Ramp, face_targets, schedule_stream
from archer.tasks.drag import DragArcheryTask
from archer.tasks.noise import core_task
from archer.tasks.presets import make_task

THETA = np.array([4.2, 0.1, 2.6])


def test_ramp_is_linear_then_flat():
    ramp = Ramp(1.0, 0.95, 300)
    assert [ramp.at(0), ramp.at(150), ramp.at(300), ramp.at(900)] == pytest.approx(
        [1.0, 0.975, 0.95, 0.95]
    )


def test_speed_factor_scales_the_launch_velocity():
    task = ChangingArchery(speed=Ramp(1.0, 0.9, 100))
    hit, _ = ballistic_hit(0.95 * THETA, 2.2, 9.81)
    np.testing.assert_allclose(task.outcome_at(50, THETA).feedback, hit, atol=1e-12)


def test_height_moves_the_hit_down_by_the_rise_of_the_target():
    task = ChangingArchery(height=Ramp(0.0, 0.2, 100))
    base = ArcheryTask().evaluate(THETA).feedback
    np.testing.assert_allclose(task.outcome_at(25, THETA).feedback, base - [0.0, 0.05])


def test_a_moved_face_is_the_ballistic_hit_at_the_new_distance():
    task = ChangingArchery(every=10, distances=[2.2, 3.5])
    hit, _ = ballistic_hit(THETA, 3.5, 9.81)
    np.testing.assert_allclose(task.outcome_at(10, THETA).feedback, hit)
    np.testing.assert_allclose(
        task.outcome_at(9, THETA).feedback, ballistic_hit(THETA, 2.2, 9.81)[0]
    )
    assert task.changes(25) == [(10, True)]  # the last distance is kept: no change at 20


def test_a_turning_wind_deflects_a_straight_shot_both_ways():
    task = ChangingArchery(wind=Ramp(-1.5, 1.5, 100), drag=0.03)
    straight = np.array([4.5, 0.0, 2.6])
    left, right = task.outcome_at(0, straight).feedback, task.outcome_at(100, straight).feedback
    assert left[0] < -0.005 and right[0] == pytest.approx(-left[0], rel=1e-9)
    assert task.outcome_at(50, straight).feedback[0] == pytest.approx(0.0, abs=1e-12)
    expected = DragArcheryTask(drag=0.03, wind=(0, 1.5, 0), steps=10).evaluate(straight)
    np.testing.assert_allclose(right, expected.feedback)


def test_changes_lists_new_targets_and_new_distances():
    task = ChangingArchery(every=5, targets=[[0, 0], [0.1, 0], [0.1, 0]], distances=[2.2, 2.2, 3])
    assert task.changes(20) == [(5, False), (10, True)]
    np.testing.assert_array_equal(task.target_at(17), [0.1, 0])


def test_each_shot_is_the_next_trial():
    task = ChangingArchery(every=2, distances=[2.2, 3.0])
    first = task.evaluate(np.stack([THETA, THETA]))
    assert task.trial == 2
    np.testing.assert_array_equal(first.feedback[0], first.feedback[1])
    assert not np.allclose(task.evaluate(THETA).feedback, first.feedback[0])
    assert task.trial == 3


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"every": 0}, "every must be at least 1"),
        ({"targets": [[0, 0, 0]]}, r"targets must have shape \(p, 2\)"),
        ({"distances": [2.2, -1.0]}, "distances must be a finite positive"),
        ({"speed": Ramp(1.0, -0.1)}, "speed must be a finite positive"),
        ({"wind": "strong"}, "wind must be a number or a Ramp"),
    ],
)
def test_bad_fields_are_refused_naming_them(options, match):
    with pytest.raises((ValueError, TypeError), match=match):
        ChangingArchery(**options)


def test_face_targets_are_on_the_face_and_seeded():
    points = face_targets(500, 0.25, schedule_stream(7))
    assert np.max(np.linalg.norm(points, axis=1)) <= 0.25
    assert np.mean(np.linalg.norm(points, axis=1) < 0.125) == pytest.approx(0.25, abs=0.06)
    np.testing.assert_array_equal(points, face_targets(500, 0.25, schedule_stream(7)))


def test_presets_draw_their_schedule_from_the_task_seed():
    seed = np.random.SeedSequence(3)
    a = core_task(make_task("moving_target", seed))
    b = core_task(make_task("moving_target", np.random.SeedSequence(3)))
    np.testing.assert_array_equal(a.targets, b.targets)
    assert a.targets.shape == (10, 2) and np.all(a.targets[0] == 0)
    face = core_task(make_task("moved_face", seed))
    assert face.distances[0] == 2.2 and 2.0 <= face.distances[1] <= 4.0
    drift = make_task("drift", seed)
    core = core_task(drift)
    assert drift.std == 0.01 and core.speed.at(300) == pytest.approx(0.95)
    assert (core.wind.start, core.wind.end, core.drag) == (-1.5, 1.5, 0.03)
