"""The told trials as columns that grow in place: what a long session's rebuild relies on."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import archer.learners.robust as robust
from archer.learners import ARCHER, RobustARCHER
from archer.learners.base import TrialColumn
from archer.runs.session import run_session
from archer.tasks.archery import ArcheryTask


@settings(max_examples=30, deadline=None)
@given(st.lists(st.lists(st.floats(-1e6, 1e6), min_size=3, max_size=3), max_size=40))
def test_a_column_holds_what_was_appended_in_order(rows):
    column = TrialColumn()
    for row in rows:
        column.append(row)
    expected = np.array(rows, dtype=float).reshape(-1, 3)
    assert len(column) == len(rows) and bool(column) == bool(rows)
    np.testing.assert_array_equal(np.asarray(column).reshape(-1, 3), expected)
    assert [r.tolist() for r in column] == expected.tolist()


def test_a_column_of_scalars_gives_floats_and_rows_are_read_only():
    distances = TrialColumn()
    for value in (0.5, 0.25, 2.0):
        distances.append(value)
    assert type(distances[1]) is float and distances[1] == 0.25
    assert int(np.argmin(distances)) == 1
    rows = TrialColumn(np.eye(3))
    with pytest.raises(ValueError, match="read-only"):
        rows[0][0] = 5.0  # a told trial cannot be changed through a view
    again = pickle.loads(pickle.dumps(rows))
    again.append([1.0, 2.0, 3.0])
    assert len(again) == 4 and len(rows) == 3


def test_a_state_without_history_rebuilds_the_same_learner_from_the_trials():
    learner = ARCHER([4.0, 0.3, 2.2], seed=3)
    run_session(ArcheryTask(), learner, 12)
    state = learner.state_dict(history=False)
    assert "thetas" not in state and "feedback" not in state
    history = learner.history
    rebuilt = ARCHER.from_state({**state, "thetas": history.thetas, "feedback": history.feedback})
    assert rebuilt.ask().tobytes() == learner.ask().tobytes()
    assert rebuilt.best is not None and learner.best is not None
    assert rebuilt.best.theta.tobytes() == learner.best.theta.tobytes()
    assert rebuilt.best.distance == learner.best.distance


def test_robust_archer_reads_its_noise_from_its_recent_steps_only(monkeypatch):
    """The state of a long session stays small: only the most recent step predictions."""
    monkeypatch.setattr(robust, "_STEP_MEMORY", 5)
    learner = RobustARCHER([4.0, 0.3, 2.2], seed=1)
    run_session(ArcheryTask(), learner, 40)
    state = learner.state_dict()
    assert len(state["extra"]["errors"]) == 5
    assert RobustARCHER.from_state(state).ask().tobytes() == learner.ask().tobytes()
