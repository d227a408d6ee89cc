"""Batched sessions give, bit for bit, what one learner at a time gives with the same seeds."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from archer import ARCHER, ArcheryTask, PoWER, run_session
from archer.learners import ARCHERConfig, PoWERConfig
from archer.learners.batched import insert_sorted, row_norms
from archer.learners.registry import learner_entry
from archer.runs.session import run_sessions
from archer.tasks import BowVariability, ControlNoise, DragArcheryTask, ObservationNoise


def run_archer_batch(tasks, theta0, seeds, trials, stop_within=None, **options):
    assert learner_entry("archer").batched
    return run_sessions(
        tasks, learner_entry("archer"), theta0, seeds, trials, stop_within, **options
    )


def run_power_batch(tasks, theta0, seeds, trials, stop_within=None, **options):
    assert learner_entry("power").batched
    return run_sessions(
        tasks, learner_entry("power"), theta0, seeds, trials, stop_within, **options
    )


def seeds(k):
    return [np.random.SeedSequence(7, spawn_key=(i, 0)) for i in range(k)]


def shared(k):
    return [ArcheryTask()] * k


def equal_but_distinct(k):
    return [ArcheryTask() for _ in range(k)]


def noisy(k):
    return [
        ObservationNoise(
            ControlNoise(BowVariability(ArcheryTask(), 0.01, seed=200 + i), 0.01, seed=100 + i),
            0.005,
            seed=i,
        )
        for i in range(k)
    ]


def drag(k):
    return [DragArcheryTask()] * k


def assert_same_sessions(batched, singles):
    assert len(batched) == len(singles)
    for b, s in zip(batched, singles, strict=True):
        np.testing.assert_array_equal(b.thetas, s.thetas)
        np.testing.assert_array_equal(b.feedback, s.feedback)
        np.testing.assert_array_equal(b.distances, s.distances)
        np.testing.assert_array_equal(b.reached, s.reached)
        np.testing.assert_array_equal(b.target, s.target)
        assert (b.learner, b.counters, b.events, b.stop_reason) == (
            s.learner,
            s.counters,
            s.events,
            s.stop_reason,
        )


@pytest.mark.parametrize(
    ("make_tasks", "stop_within", "options"),
    [
        (shared, None, {}),
        (shared, 0.05, {}),
        (equal_but_distinct, None, {"n_best": 5, "ridge": 1e-3, "clean_first_trial": True}),
        (shared, None, {"tie_break": False, "warmup": 4}),
        (noisy, None, {}),
        (drag, 0.05, {}),
    ],
)
def test_archer_batch_is_bit_identical_to_one_session_at_a_time(make_tasks, stop_within, options):
    k, trials = (10 if make_tasks is drag else 40), 40
    theta0 = ArcheryTask().theta0
    batched = run_archer_batch(make_tasks(k), theta0, seeds(k), trials, stop_within, **options)
    tasks = make_tasks(k)
    singles = [
        run_session(tasks[i], ARCHER(theta0, seed=seeds(k)[i], **options), trials, stop_within)
        for i in range(k)
    ]
    assert_same_sessions(batched, singles)
    if not options.get("tie_break", True):
        assert all(not r.counters for r in batched)
    elif stop_within is None:
        assert any(r.counters.get("tie_breaks") for r in batched)  # the tie-break path ran


@pytest.mark.parametrize(
    ("make_tasks", "stop_within", "options"),
    [
        (shared, None, {}),
        (shared, 0.05, {"n_best": 3}),
        (equal_but_distinct, None, {"adapt_variance": True, "variance_best": 10}),
        (noisy, None, {"exploration_std": 0.2}),
        (drag, None, {}),
    ],
)
def test_power_batch_is_bit_identical_to_one_session_at_a_time(make_tasks, stop_within, options):
    k, trials = (10 if make_tasks is drag else 30), 40
    theta0 = ArcheryTask().theta0
    batched = run_power_batch(make_tasks(k), theta0, seeds(k), trials, stop_within, **options)
    tasks = make_tasks(k)
    singles = [
        run_session(tasks[i], PoWER(theta0, seed=seeds(k)[i], **options), trials, stop_within)
        for i in range(k)
    ]
    assert_same_sessions(batched, singles)


def test_misses_are_recorded_as_not_reached():
    theta0 = np.array([0.2, 0.0, 1.0])  # warm-up noise sends some shots backwards
    batched = run_archer_batch(shared(10), theta0, seeds(10), 5)
    singles = [run_session(ArcheryTask(), ARCHER(theta0, seed=s), 5) for s in seeds(10)]
    assert_same_sessions(batched, singles)
    assert not all(r.reached.all() for r in batched)


def test_splitting_a_batch_changes_nothing():
    theta0 = ArcheryTask().theta0
    whole = run_archer_batch(shared(12), theta0, seeds(12), 30)
    parts = run_archer_batch(shared(5), theta0, seeds(12)[:5], 30)
    parts += run_archer_batch(shared(7), theta0, seeds(12)[5:], 30)
    assert_same_sessions(whole, parts)


def test_bad_batch_arguments_are_rejected():
    theta0 = ArcheryTask().theta0
    with pytest.raises(ValueError, match="one task per seed"):
        run_archer_batch(shared(3), theta0, seeds(2), 10)
    with pytest.raises(ValueError, match="n_best"):
        run_archer_batch(shared(2), theta0, seeds(2), 10, n_best=1)
    with pytest.raises(TypeError, match="bogus"):
        run_power_batch(shared(2), theta0, seeds(2), 10, bogus=1)
    with pytest.raises(ValueError, match="trials"):
        run_power_batch(shared(2), theta0, seeds(2), 0)


@settings(max_examples=60, deadline=None)
@given(
    keys=st.lists(
        st.lists(st.sampled_from([0.0, 0.5, 1.0, 2.0, np.inf]), min_size=7, max_size=7),
        min_size=1,
        max_size=4,
    ),
    width=st.integers(1, 5),
)
def test_incremental_insertion_keeps_what_a_stable_argsort_keeps(keys, width):
    all_keys = np.array(keys)  # (sessions, trials), with ties and infinities
    k, n = all_keys.shape
    order = np.zeros((k, width), dtype=int)
    kept = np.full((k, width), np.inf)
    for t in range(n):
        insert_sorted(order, kept, t, all_keys[:, t])
        expected = np.argsort(all_keys[:, : t + 1], axis=1, kind="stable")[:, :width]
        m = min(t + 1, width)
        np.testing.assert_array_equal(order[:, :m], expected[:, :m])


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)), min_size=1, max_size=20))
def test_row_norms_match_the_learners_norm_bit_for_bit(rows):
    diff = np.array(rows, dtype=float)
    np.testing.assert_array_equal(row_norms(diff), [np.linalg.norm(r) for r in diff])


def test_power_batch_refuses_a_return_that_underflows_like_the_learner():
    far = [ArcheryTask(target_height=-800.0)] * 2  # 800 m misses: exp(−d) underflows to 0
    theta0 = ArcheryTask().theta0
    with pytest.raises(ValueError, match="finite positive"):
        run_session(far[0], PoWER(theta0, seed=0), 3)
    with pytest.raises(ValueError, match="finite positive"):
        run_power_batch(far, theta0, seeds(2), 3)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), trials=st.integers(1, 80), d=st.integers(1, 6))
def test_one_call_for_all_normals_draws_what_one_call_per_trial_draws(seed, trials, d):
    """The batch runners rely on it: a session's normals are drawn in one call."""
    whole = np.random.default_rng(seed).standard_normal((trials, d))
    rng = np.random.default_rng(seed)
    np.testing.assert_array_equal(whole, np.stack([rng.standard_normal(d) for _ in range(trials)]))


ARCHER_FIELDS = {
    "n_best": st.integers(2, 6),
    "warmup": st.integers(2, 5),
    "warmup_std": st.floats(0.05, 1.0),
    "clean_first_trial": st.booleans(),
    "ridge": st.one_of(st.just(0.0), st.floats(1e-6, 1e-1)),
    "rcond": st.floats(1e-12, 1e-6),
    "tie_break": st.booleans(),
    "tie_tolerance": st.one_of(st.just(0.0), st.floats(1e-12, 1e-6)),
    "tie_break_scale": st.floats(0.05, 4.0),
}
POWER_FIELDS = {
    "n_best": st.integers(1, 8),
    "exploration_std": st.floats(0.05, 0.5),
    "adapt_variance": st.booleans(),
    "variance_best": st.integers(2, 50),
    "variance_clip": st.tuples(st.floats(0.05, 1.0), st.floats(1.0, 20.0)),
}
TASKS = {"shared": shared, "distinct": equal_but_distinct, "noisy": noisy}


def test_the_property_tests_draw_every_config_field():
    """A new hyper-parameter must enter the property tests below, or this fails."""
    assert set(ARCHER_FIELDS) == {f.name for f in dataclasses.fields(ARCHERConfig)}
    assert set(POWER_FIELDS) == {f.name for f in dataclasses.fields(PoWERConfig)}


@settings(max_examples=40, deadline=None)
@given(
    options=st.fixed_dictionaries(ARCHER_FIELDS),
    root=st.integers(0, 2**32 - 1),
    k=st.integers(1, 5),
    trials=st.integers(1, 30),
    stop_within=st.one_of(st.none(), st.floats(0.005, 0.1)),
    kind=st.sampled_from(sorted(TASKS)),
)
def test_any_archer_config_batched_is_run_session_bit_for_bit(
    options, root, k, trials, stop_within, kind
):
    theta0 = ArcheryTask().theta0
    seeds = [np.random.SeedSequence(root, spawn_key=(i,)) for i in range(k)]
    batched = run_archer_batch(TASKS[kind](k), theta0, seeds, trials, stop_within, **options)
    tasks = TASKS[kind](k)
    singles = [
        run_session(tasks[i], ARCHER(theta0, seed=seeds[i], **options), trials, stop_within)
        for i in range(k)
    ]
    assert_same_sessions(batched, singles)


@settings(max_examples=30, deadline=None)
@given(
    options=st.fixed_dictionaries(POWER_FIELDS),
    root=st.integers(0, 2**32 - 1),
    k=st.integers(1, 5),
    trials=st.integers(1, 30),
    stop_within=st.one_of(st.none(), st.floats(0.005, 0.1)),
    kind=st.sampled_from(sorted(TASKS)),
)
def test_any_power_config_batched_is_run_session_bit_for_bit(
    options, root, k, trials, stop_within, kind
):
    theta0 = ArcheryTask().theta0
    seeds = [np.random.SeedSequence(root, spawn_key=(i,)) for i in range(k)]
    batched = run_power_batch(TASKS[kind](k), theta0, seeds, trials, stop_within, **options)
    tasks = TASKS[kind](k)
    singles = [
        run_session(tasks[i], PoWER(theta0, seed=seeds[i], **options), trials, stop_within)
        for i in range(k)
    ]
    assert_same_sessions(batched, singles)


def test_tie_break_scale_reaches_the_batched_runner():
    """The scale sets the tie-break radius in both paths (a copy of the rule once dropped it)."""
    theta0 = ArcheryTask().theta0
    runs = {
        scale: run_archer_batch(shared(20), theta0, seeds(20), 40, tie_break_scale=scale)
        for scale in (0.25, 1.0)
    }
    differ = sum(
        not np.array_equal(a.thetas, b.thetas) for a, b in zip(runs[0.25], runs[1.0], strict=True)
    )
    assert differ >= 15
