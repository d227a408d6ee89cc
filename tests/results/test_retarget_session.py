"""Sessions aimed anew (``retarget``) and sessions started from an older one (``--from``)."""

from __future__ import annotations

import numpy as np
import pytest
from journal_helpers import dump, shoot

from archer import Session


def recorded(path, trials=5, learner="robust_archer"):
    with Session.create(path, learner=learner, seed=0) as s:
        for _ in range(trials):
            s.record(shoot(s.next_theta()))
    return path


def test_retarget_replaces_the_pending_theta_and_keeps_every_trial(tmp_path):
    journal = recorded(tmp_path / "bow.archer.db")
    with Session.open(journal) as s:
        before = s.trials
        old_theta = s.next_theta()
        theta = s.retarget([0.1, -0.05])
        assert not np.allclose(theta, old_theta)
        np.testing.assert_array_equal(s.next_theta(), theta)
        assert [t.theta.tolist() for t in s.trials] == [t.theta.tolist() for t in before]
        goal_distances = [np.linalg.norm(t.feedback - [0.1, -0.05]) for t in s.trials]
        np.testing.assert_allclose([t.distance for t in s.trials], goal_distances)
    with Session.open(journal) as s:  # the resumed learner aims at the new target
        np.testing.assert_array_equal(s.learner().target, [0.1, -0.05])


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["0.1"], "new_target must have 2 components"),
        (["0.1", "0.2", "0.3"], "new_target must have 2 components"),
        (["0.1", "nan"], "the new target must be finite"),
    ],
)
def test_a_bad_new_target_is_one_line_and_leaves_the_journal_unchanged(
    tmp_path, cli, args, message
):
    journal = recorded(tmp_path / "bow.archer.db", trials=3)
    before = dump(journal)
    code, out, err = cli("session", "retarget", "bow", *args, "--dir", str(tmp_path))
    assert code == 1 and out == "" and message in err and len(err.splitlines()) == 1
    assert dump(journal) == before


def test_retarget_from_the_terminal_takes_negative_numbers(tmp_path, cli):
    recorded(tmp_path / "bow.archer.db", trials=3)
    code, out, _ = cli("session", "retarget", "bow", "0.1", "-0.05", "--dir", str(tmp_path))
    assert code == 0 and "aimed at (0.1, -0.05)" in out and "trial 4: theta" in out


def test_start_from_an_old_session_marks_its_trials_as_prior(tmp_path, cli):
    recorded(tmp_path / "bow.archer.db", trials=6)
    d = str(tmp_path)
    code, out, _ = cli("session", "start", "far", "--from", "bow", "--seed", "1",
                        "--learner", "robust_archer", "--dir", d)  # fmt: skip
    assert code == 0 and "starting from the 6 trials of 'bow'" in out and "trial 7: theta" in out
    with Session.open(tmp_path / "far.archer.db") as s:
        assert s.n_prior == 6 and s.learner().n_prior == 6
        assert s.config["prior"]["journal"].endswith("bow.archer.db")
        s.record(shoot(s.next_theta()))
        s.undo()
        with pytest.raises(ValueError, match="trial 6 is a prior trial"):
            s.undo()
    code, out, _ = cli("session", "status", "far", "--dir", d)
    assert "6 (prior)" in out and "7 (prior)" not in out


def test_start_from_another_task_shape_is_refused_with_one_line(tmp_path, cli):
    recorded(tmp_path / "bow.archer.db", trials=3)
    d = str(tmp_path)
    for args, what in (
        (["--theta0", "1,2", "--dim", "2"], "θ, the new theta0 has 2"),
        (["--target", "0,0,0"], ""),
    ):
        code, _, err = cli("session", "start", "new", "--from", "bow", *args, "--dir", d)
        assert code == 1 and len(err.splitlines()) == 1 and what in err
        assert not (tmp_path / "new.archer.db").exists()
    with pytest.raises(
        ValueError, match="another task's journal: its trials have 2 values of feedback"
    ):
        with Session.open(tmp_path / "bow.archer.db") as old:
            Session.create(tmp_path / "x.archer.db", target=[0, 0, 0], prior=old)
