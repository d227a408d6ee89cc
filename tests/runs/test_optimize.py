"""``archer.optimize`` and the worked non-archery example (examples/throw_arm.py)."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import archer

ROOT = Path(__file__).resolve().parents[2]
spec = importlib.util.spec_from_file_location("throw_arm", ROOT / "examples" / "throw_arm.py")
assert spec is not None and spec.loader is not None
throw_arm = importlib.util.module_from_spec(spec)
sys.modules["throw_arm"] = throw_arm  # dataclasses look their module up
spec.loader.exec_module(throw_arm)


def test_optimize_hits_a_linear_target_exactly_at_the_first_regression():
    a = np.array([[1.0, 2.0, 0.0], [0.0, 1.0, -1.0]])
    res = archer.optimize(
        lambda th: a @ th, [0.0, 0.0, 0.0], [1.0, 2.0], "archer", trials=4, seed=1
    )
    assert res.trial == 4 and res.distance < 1e-12 and res.stop_reason == "budget"
    assert np.allclose(a @ res.theta, [1.0, 2.0]) and res.n_trials == 4
    assert res.history.thetas.shape == (4, 3) and res.learner.n_told == 4


def test_optimize_stops_within_and_reports_why():
    res = archer.optimize(lambda th: th**3 - 1.0, [0.5, 1.5], stop_within=1e-3, seed=0)
    assert res.stop_reason == "within" and res.distance < 1e-3 and res.n_trials == res.trial


def test_optimize_runs_power_and_passes_options():
    res = archer.optimize(lambda th: th, [0.3, 0.3], learner="power", trials=20, seed=0, n_best=2)
    assert res.learner.name == "power" and res.learner.config.n_best == 2
    assert res.distance == res.history.distances.min()


def test_optimize_rejects_bad_arguments():
    with pytest.raises(ValueError, match="unknown learner 'bfgs'"):
        archer.optimize(lambda th: th, [1.0], learner="bfgs")
    with pytest.raises(ValueError, match="trials must be at least 1"):
        archer.optimize(lambda th: th, [1.0], trials=0)
    with pytest.raises(RuntimeError, match="all 60 trials failed; the last: ValueError: feedback"):
        archer.optimize(lambda th: th * np.nan, [1.0], seed=0)


def test_optimize_records_failed_trials_and_goes_on():
    """f raises where θ₀ > 0.45 and returns NaN where θ₁ > 1.05: failed trials, not errors."""

    def f(th):
        if th[0] > 0.45:
            raise RuntimeError("the arm hit the table")
        return np.array([th[0] + 2 * th[1], th[1] ** 3 if th[1] <= 1.05 else np.nan])

    res = archer.optimize(f, [0.4, 1.0], target=[0.1, 0.125], seed=0, trials=40)
    assert res.failures and res.distance < 1e-9
    assert res.n_trials == 40 and res.learner.counters["failed_trials"] == len(res.failures)
    assert {reason.split(":")[0] for _, reason in res.failures} <= {"RuntimeError", "ValueError"}
    assert np.all(np.isfinite(res.learner.history.feedback))


def test_the_arm_drops_the_ball_from_the_hand_when_it_does_not_move():
    arm = throw_arm.ThrowingArm()
    hand, velocity = arm.release(np.zeros(3))
    assert np.allclose(velocity, 0.0) and hand[2] == pytest.approx(1.0 + 0.35 + 0.3 * np.sqrt(0.5))
    assert np.allclose(arm.landing(np.zeros(3)), hand[:2])
    assert arm.landing([0.0, 2.0, 2.0])[1] == 0.0  # no turn, no lateral miss
    assert (
        arm.landing([0.0, 3.0, 3.0])[0] > arm.landing([0.0, 2.0, 2.0])[0]
    )  # faster throws farther


def test_archer_learns_the_throw_in_a_few_trials():
    arm = throw_arm.ThrowingArm()
    res = archer.optimize(arm.landing, arm.theta0, target=throw_arm.GOAL, stop_within=0.02, seed=0)
    assert res.stop_reason == "within" and res.trial <= 15
    assert np.linalg.norm(arm.landing(res.theta) - throw_arm.GOAL) < 0.02
    firsts = throw_arm.compare(sessions=5)
    assert np.all(firsts["archer"] <= 10)


def test_the_example_runs_as_a_script():
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    cmd = [sys.executable, str(ROOT / "examples" / "throw_arm.py"), "--sessions", "3"]
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "stop: within" in done.stdout and "archer" in done.stdout.splitlines()[-2]


def test_a_step_per_component_solves_a_badly_scaled_theta():
    """examples/badly_scaled.py: θ scaled by (10³, 1, 10⁻³, 10); the default scale, read from
    θ₀'s sizes, solves it, but slower than the true scales."""
    path = ROOT / "examples" / "badly_scaled.py"
    spec = importlib.util.spec_from_file_location("badly_scaled", path)
    assert spec is not None and spec.loader is not None
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    from archer.runs.seeds import session_seeds

    seeds = session_seeds(0, "map4x4_scaled", 0)
    plain = example.first_hit(seeds.task, seeds.learner, per_component=False)
    hit = example.first_hit(seeds.task, seeds.learner, per_component=True)
    assert hit is not None and hit <= 20
    assert plain is not None and plain > 2 * hit
