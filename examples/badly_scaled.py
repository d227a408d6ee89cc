"""θ in mixed units: tell robust ARCHER one step per component.

The general study's ``map4x4_scaled`` is a smooth map R⁴ → R⁴ whose θ is scaled by
D = (10³, 1, 10⁻³, 10): a step of 1 in θ₁ does what a step of 10⁻⁶ does in θ₃. The default
scale reads what it can from θ₀'s sizes (``archer.learners.robust.default_scales``: a component
more than 20 times below the largest gets a scale that shrinks with it), which brings it
within reach in every session, but θ₀'s sizes are not the true scales, so the learner still
spends trials finding them (it tries θ₀ itself and stretches its trust region along the
components the feedback barely sees). Told ``scale=D * s`` it works as on the unscaled map.

Run it: ``python examples/badly_scaled.py`` (``--sessions N``). Prints, for the default scale and
the per-component one, the first trial of each session within the task's radius (200 trials;
``none`` if not within them) and the mean (an unsolved session counts as 201).
"""

from __future__ import annotations

import argparse

import numpy as np

import archer
from archer.learners.robust import default_scale
from archer.runs.seeds import session_seeds
from archer.tasks.presets import make_task

TRIALS = 200
D = np.array([1e3, 1.0, 1e-3, 10.0])  # the preset's scales


def first_hit(
    task_seed: np.random.SeedSequence, learner_seed: np.random.SeedSequence, per_component: bool
) -> int | None:
    """The first trial within the task's success radius, or None."""
    task = make_task("map4x4_scaled", task_seed)
    scale = D * default_scale(task.theta0 / D) if per_component else None
    result = archer.optimize(
        task,
        task.theta0,
        np.zeros(4),
        trials=TRIALS,
        stop_within=task.success_radius,
        seed=learner_seed,
        scale=scale,
    )
    return result.trial if result.stop_reason == "within" else None


def main() -> None:
    """Both scales on the same sessions."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", type=int, default=10)
    args = parser.parse_args()
    for label, per_component in (("default scale", False), ("scale = D * s", True)):
        hits = []
        for i in range(args.sessions):
            seeds = session_seeds(0, "map4x4_scaled", i)
            hits.append(first_hit(seeds.task, seeds.learner, per_component))
        mean = np.mean([TRIALS + 1 if h is None else h for h in hits])
        shown = " ".join("none" if h is None else str(h) for h in hits)
        print(f"{label:<14} first hits: {shown}; mean {mean:.1f}")


if __name__ == "__main__":
    main()
