"""The paper's simulation experiment [CE §4.1], end to end.

- Fig. 3 mode: ``sessions`` × ``trials`` for PoWER and ARCHER from the same θ₀, no early stop.
- Fig. 2 mode: one session of each learner stopped when the arrow lands within 5 cm. A
  learner's choices never depend on later trials, so this is exactly the first-hit prefix of
  session 0 of the Fig. 3 run; it is read back from the stored trials, not run again.

Every session's randomness comes from ``SeedSequence(seed, spawn_key=(learner, session))``:
PoWER and ARCHER have separate streams, and each session's numbers do not depend on the others.
All results are written to disk (``trials.csv``, ``summary.json``) before the figures are drawn
from them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from archer._validation import at_least
from archer.experiments.session import SessionResult, run_session
from archer.experiments.storage import read_trials_csv, write_json, write_trials_csv
from archer.learners import ARCHER, PoWER
from archer.learners.base import Learner
from archer.reporting.figures import plot_learning_curves, plot_trajectories
from archer.reporting.summary import speedup, summarise_learner
from archer.tasks.archery import ArcheryTask

LEARNERS: dict[str, type[Learner]] = {"power": PoWER, "archer": ARCHER}


@dataclass(frozen=True)
class ReproduceConfig:
    """What ``archer reproduce`` runs; defaults from [CE §4.1] (40 sessions × 60 trials)."""

    sessions: int = 40
    trials: int = 60
    seed: int = 0

    def __post_init__(self) -> None:
        at_least(self.sessions, 1, "sessions")
        at_least(self.trials, 1, "trials")
        at_least(self.seed, 0, "seed")


def session_seed(root: int, learner_index: int, session: int) -> np.random.SeedSequence:
    """The seed of one session: independent of every other session and learner."""
    return np.random.SeedSequence(root, spawn_key=(learner_index, session))


def run_sessions(
    task: ArcheryTask, config: ReproduceConfig, progress: Callable[[], None] | None = None
) -> dict[str, list[SessionResult]]:
    """Fig. 3 mode: every learner, every session, the whole budget."""
    results: dict[str, list[SessionResult]] = {}
    for index, (name, cls) in enumerate(LEARNERS.items()):
        results[name] = []
        for s in range(config.sessions):
            rng = np.random.default_rng(session_seed(config.seed, index, s))
            results[name].append(run_session(task, cls(task.theta0, seed=rng), config.trials))
            if progress is not None:
                progress()
    return results


def reproduce(
    out_dir: Path,
    config: ReproduceConfig | None = None,
    task: ArcheryTask | None = None,
    progress: Callable[[], None] | None = None,
) -> dict[str, Any]:
    """Run the experiment, store it in ``out_dir`` and draw the figures from what was stored.

    Writes ``trials.csv``, ``summary.json``, ``fig3.png`` and ``fig2.png``; returns the summary.
    ``progress`` is called once after each finished session.
    """
    config = config or ReproduceConfig()
    task = task or ArcheryTask()
    out_dir.mkdir(parents=True, exist_ok=True)
    results = run_sessions(task, config, progress)
    write_trials_csv(out_dir / "trials.csv", results)

    stored = read_trials_csv(out_dir / "trials.csv")
    radius = task.success_radius
    learners = {}
    for name, arrays in stored.items():
        stats = summarise_learner(arrays["distances"], radius)
        fig2_trials = stats["first_hits"][0] or config.trials
        stats["fig2_trials"] = fig2_trials
        stats["fig2_hit"] = stats["first_hits"][0] is not None
        stats["tie_breaks"] = sum(r.counters.get("tie_breaks", 0) for r in results[name])
        stats["sessions_tie_break_before_hit"] = sum(
            r.fired_before_first_hit("tie_breaks", radius) for r in results[name]
        )
        learners[name] = stats
    summary = {
        "config": asdict(config),
        "task": {
            "distance": task.distance,
            "gravity": task.gravity,
            "success_radius": radius,
            "theta0": task.theta0.tolist(),
        },
        "learners": learners,
        "speedup_median_first_hit": speedup(learners["power"], learners["archer"]),
    }
    write_json(out_dir / "summary.json", summary)

    plot_learning_curves(
        {n: (np.array(s["mean_curve"]), np.array(s["std_curve"])) for n, s in learners.items()},
        out_dir / "fig3.png",
        n_sessions=config.sessions,
    )
    plot_trajectories(
        {
            name: [
                task.trajectory(theta) for theta in stored[name]["thetas"][0, : s["fig2_trials"]]
            ]
            for name, s in learners.items()
        },
        out_dir / "fig2.png",
        distance=task.distance,
        face_radius=task.face_radius,
        success_radius=radius,
        target_height=task.target_height,
    )
    return summary
