"""The ask/tell contract, for every learner of the benchmark: shapes, seeding, state round trip."""

import json
import pickle
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from archer import ARCHER, ArcheryTask, PoWER
from archer.learners import CMAES, DFOLS, PIBB, RandomSearch, RobustARCHER, pibb_weights

THETA0 = np.array([4.0, 0.3, 2.2])
LEARNERS = {
    "archer": ARCHER,
    "robust_archer": RobustARCHER,
    "power": PoWER,
    "cma_es": CMAES,
    "dfols": DFOLS,
    "pibb": PIBB,
    "random_search": RandomSearch,
}
TASK = ArcheryTask()


def _drive(learner, trials):
    """Ask/tell ``trials`` times on the paper task; return the asked θ."""
    asked = []
    for _ in range(trials):
        theta = learner.ask()
        asked.append(theta.copy())
        learner.tell(theta, TASK.evaluate(theta).feedback)
    return np.array(asked)


def _close(learner):
    close = getattr(learner, "close", None)
    if close is not None:
        close()


@pytest.fixture(params=list(LEARNERS))
def cls(request):
    return LEARNERS[request.param]


def test_ask_gives_one_finite_theta_of_the_right_shape(cls):
    learner = cls(THETA0, seed=0)
    asked = _drive(learner, 12)
    assert asked.shape == (12, 3) and np.all(np.isfinite(asked))
    assert learner.history.thetas.shape == (12, 3)
    assert learner.history.feedback.shape == (12, 2)
    assert learner.best is not None and learner.best.theta.shape == (3,)
    assert learner.name == cls.name
    _close(learner)


def test_same_seed_same_trials_and_another_seed_others(cls):
    a, b, c = cls(THETA0, seed=7), cls(THETA0, seed=7), cls(THETA0, seed=8)
    first, second, other = _drive(a, 15), _drive(b, 15), _drive(c, 15)
    np.testing.assert_array_equal(first, second)
    assert not np.array_equal(first, other)
    for learner in (a, b, c):
        _close(learner)


def test_global_numpy_random_is_never_touched(cls):
    before = np.random.get_state()[1].copy()  # noqa: NPY002 - the global state is the point
    learner = cls(THETA0, seed=1)
    _drive(learner, 20)
    _close(learner)
    np.testing.assert_array_equal(np.random.get_state()[1], before)  # noqa: NPY002


@pytest.mark.parametrize("told", [0, 5, 13])
def test_state_round_trips_through_json_and_continues_bit_identically(cls, told):
    original = cls(THETA0, seed=3)
    _drive(original, told)
    state = json.loads(json.dumps(original.state_dict()))
    restored = cls.from_state(state)
    assert restored.counters == original.counters
    np.testing.assert_array_equal(restored.history.thetas, original.history.thetas)
    np.testing.assert_array_equal(_drive(restored, 8), _drive(original, 8))
    _close(original)
    _close(restored)


def test_pickle_round_trip_continues_bit_identically(cls):
    original = cls(THETA0, seed=4)
    _drive(original, 9)
    clone = pickle.loads(pickle.dumps(original))
    np.testing.assert_array_equal(_drive(clone, 6), _drive(original, 6))
    _close(original)
    _close(clone)


def test_state_of_another_learner_is_refused(cls):
    state = RandomSearch(THETA0, seed=0).state_dict() if cls is not RandomSearch else None
    if state is None:
        state = PIBB(THETA0, seed=0).state_dict()
    with pytest.raises(ValueError, match="state is for learner"):
        cls.from_state(state)


@pytest.mark.parametrize("cls", [CMAES, DFOLS])
def test_replayed_state_must_come_from_the_same_learner(cls):
    original = cls(THETA0, seed=3)
    _drive(original, 6)
    state = original.state_dict()
    state["thetas"][4] = [9.0, 9.0, 9.0]
    with pytest.raises(ValueError, match="trial 5 asked"):
        cls.from_state(state)
    _close(original)


@pytest.mark.parametrize("cls", [CMAES, DFOLS])
def test_adapters_must_be_told_the_theta_they_asked(cls):
    learner = cls(THETA0, seed=0)
    theta = learner.ask()
    np.testing.assert_array_equal(learner.ask(), theta)  # asking again gives the same θ
    with pytest.raises(ValueError, match="must be told the θ it asked"):
        learner.tell(theta + 1.0, [0.0, 0.0])
    with pytest.raises(ValueError, match="one θ at a time"):
        learner.ask(3)
    _close(learner)


@pytest.mark.parametrize("cls", [PoWER, PIBB, RandomSearch])
def test_batch_ask_of_sampling_learners(cls):
    learner = cls(THETA0, seed=0)
    assert learner.ask(4).shape == (4, 3)


@pytest.mark.parametrize(
    ("cls", "module", "extra"), [(CMAES, "cma", "peers"), (DFOLS, "dfols", "dfols")]
)
def test_adapters_name_their_extra_when_the_package_is_missing(monkeypatch, cls, module, extra):
    monkeypatch.setitem(sys.modules, module, None)  # makes ``import module`` fail
    with pytest.raises(ImportError, match=rf'pip install "archer\[{extra}\]"'):
        cls(THETA0, seed=0)


def test_cma_es_tells_pycma_whole_populations_and_moves_its_mean():
    learner = CMAES(THETA0, seed=0)
    popsize = learner.es.popsize
    _drive(learner, popsize - 1)
    assert learner.es.countiter == 0
    _drive(learner, 1)
    assert learner.es.countiter == 1
    assert not np.array_equal(learner.mean, THETA0)


def test_dfols_starts_from_a_random_frame_and_converges_on_the_paper_task():
    learner = DFOLS(THETA0, seed=0)
    asked = _drive(learner, 30)
    probes = asked[1:4] - THETA0
    np.testing.assert_allclose(probes @ probes.T, 0.25 * np.eye(3), atol=1e-12)  # ρ_beg = 0.5
    assert TASK.evaluate(learner.best.theta).distance < 1e-3
    worker = learner._solver
    learner.close()
    if worker is not None:
        worker.thread.join(timeout=5)
        assert not worker.thread.is_alive()


def test_dfols_without_rhobeg_probes_at_its_own_default():
    """ρ_beg = None: DFO-LS's own 0.1·max(‖θ₀‖∞, 1), here 0.4 (THETA0's largest is 4)."""
    learner = DFOLS(THETA0, seed=0, rhobeg="none")
    probes = _drive(learner, 4)[1:4] - THETA0
    learner.close()
    scale = 0.1 * max(np.max(np.abs(THETA0)), 1.0)
    np.testing.assert_allclose(probes @ probes.T, scale**2 * np.eye(3), atol=1e-12)


@given(costs=arrays(np.float64, 10, elements=st.floats(-5, 5)), h=st.floats(0.1, 20))
@settings(max_examples=100, deadline=None)
def test_pibb_weights_are_a_distribution_favouring_low_costs(costs, h):
    weights = pibb_weights(costs, h)
    assert np.all(weights > 0) and np.isclose(weights.sum(), 1.0)
    order = np.argsort(costs, kind="stable")
    assert np.all(np.diff(weights[order]) <= 1e-15)


def test_pibb_moves_its_mean_to_the_weighted_batch_and_decays():
    learner = PIBB(THETA0, seed=0, batch=4)
    asked = _drive(learner, 4)
    costs = -np.exp(-TASK.evaluate(asked).distance)
    np.testing.assert_allclose(learner.mean, pibb_weights(costs, 10.0) @ asked)
    assert learner.std == pytest.approx(0.5 * 0.8)


def test_random_search_samples_around_the_best_trial():
    learner = RandomSearch(THETA0, seed=0, std=1e-6)
    _drive(learner, 5)
    np.testing.assert_allclose(learner.ask(), learner.best.theta, atol=1e-4)


def test_dfols_worker_thread_ends_when_the_learner_is_garbage_collected():
    import gc

    learner = DFOLS(THETA0, seed=0)
    _drive(learner, 6)  # past the start probes: a worker thread waits for feedback
    worker = learner._solver
    assert worker is not None and worker.thread.is_alive()
    del learner
    gc.collect()
    worker.thread.join(timeout=5)
    assert not worker.thread.is_alive()
