"""run_session: seeding, reproducibility, early stopping, user callables."""

import numpy as np
import pytest

from archer import ARCHER, ArcheryTask, PoWER, run_session

LEARNERS = [ARCHER, PoWER]


@pytest.mark.parametrize("cls", LEARNERS)
def test_same_seed_gives_bit_identical_sessions(cls):
    task = ArcheryTask()
    a = run_session(task, cls(task.theta0, seed=7), trials=30)
    b = run_session(task, cls(task.theta0, seed=np.random.default_rng(7)), trials=30)
    np.testing.assert_array_equal(a.thetas, b.thetas)
    np.testing.assert_array_equal(a.feedback, b.feedback)


@pytest.mark.parametrize("cls", LEARNERS)
def test_different_seeds_differ(cls):
    task = ArcheryTask()
    a = run_session(task, cls(task.theta0, seed=1), trials=5)
    b = run_session(task, cls(task.theta0, seed=2), trials=5)
    assert not np.array_equal(a.thetas, b.thetas)


@pytest.mark.parametrize("cls", LEARNERS)
def test_no_global_rng_is_touched(cls):
    np.random.seed(123)  # noqa: NPY002 - the global RNG is what is checked
    before = np.random.get_state()[1].copy()  # noqa: NPY002
    task = ArcheryTask()
    run_session(task, cls(task.theta0, seed=3), trials=20)
    run_session(task, cls(task.theta0), trials=5)  # seed=None: fresh entropy, still not global
    np.testing.assert_array_equal(np.random.get_state()[1], before)  # noqa: NPY002


@pytest.mark.parametrize("cls", LEARNERS)
def test_stopping_within_5cm_is_the_prefix_of_the_full_session(cls):
    task = ArcheryTask()
    full = run_session(task, cls(task.theta0, seed=8), trials=60)
    stopped = run_session(task, cls(task.theta0, seed=8), trials=60, stop_within=0.05)
    hit = full.first_hit(0.05)
    assert hit is not None and stopped.n_trials == hit
    assert stopped.stop_reason == "within" and full.stop_reason == "budget"
    np.testing.assert_array_equal(stopped.thetas, full.thetas[:hit])


def test_a_plain_callable_with_its_own_target_works():
    a = np.array([[1.0, 0.5, 0.0], [0.0, 1.0, -1.0]])
    target = np.array([0.3, -0.2])
    result = run_session(lambda th: a @ th, ARCHER(np.zeros(3), target, seed=0), trials=6)
    assert result.first_hit(1e-9) == 4
    np.testing.assert_allclose(result.distances, np.linalg.norm(result.feedback - target, axis=1))


def test_first_hit_and_best_so_far():
    task = ArcheryTask()
    result = run_session(task, ARCHER(task.theta0, seed=0), trials=20)
    hit = result.first_hit()
    assert result.distances[hit - 1] < 0.05 and np.all(result.distances[: hit - 1] >= 0.05)
    assert np.all(np.diff(result.best_so_far()) <= 0)


@pytest.mark.parametrize(
    ("kwargs", "message"), [({"trials": 0}, "trials"), ({"stop_within": 0.0}, "stop_within")]
)
def test_bad_session_arguments(kwargs, message):
    task = ArcheryTask()
    with pytest.raises(ValueError, match=message):
        run_session(task, ARCHER(task.theta0, seed=0), **kwargs)
