"""The benchmark's scenarios: named, documented presets of a task, its noise and its start θ₀.

Each scenario builds a fresh task for every session from that session's task stream, so every
learner meets the same noise draws in session s. Success is always judged on the noise-free
outcome of the *commanded* θ (:func:`archer.tasks.noiseless_outcome`); learners see only the
noisy feedback.

=================  =======================================================================
name               what it tests
=================  =======================================================================
paper              the paper's task [CE §4.1]: ballistic, D = 2.2 m, no noise, θ₀ misses
                   by 0.32 m (paper-spec §7)
obs_1cm            + observation noise σ_r = 1 cm per component ("measurement", [CE §4.2])
obs_3cm_ctrl       + observation noise 3 cm and control noise 0.05 m/s per component: one
                   shot's feedback is off by ≈ 6 cm, more than the 5 cm success radius
drag_wind          quadratic drag k = 0.03 /m and a 1.5 m/s cross-wind (paper-spec §5.4):
                   the nonlinearity the paper says calls for small N
target_10m         a target 10 m away, θ₀ = (8, 0.3, 6.5) m/s (misses by 0.59 m): longer
                   flight, stronger curvature of the hit in v_x
far_start          the paper's task from θ₀ = (4, 1.5, 4) m/s, which misses by 1.09 m
drag_wind_obs_1cm  drag and wind *and* 1 cm observation noise: nonlinearity and noise at once
bow_2pct           bow variability: every shot's speed scaled by exp(0.02 ε), 2 % spread
=================  =======================================================================
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from archer._validation import Array
from archer.tasks import (
    ArcheryTask,
    BowVariability,
    ControlNoise,
    DragArcheryTask,
    ObservationNoise,
    Task,
)

PAPER_THETA0 = (4.0, 0.3, 2.2)  # m/s, paper-spec §7
DRAG_STEPS = 10  # RK4 steps per flight: 0.1 µm from a 200-step reference, twice as fast as 20


@dataclass(frozen=True)
class Scenario:
    """One benchmark preset.

    Attributes:
        name: short identifier (used on the command line and in the tables).
        description: one line for the tables and the README.
        theta0: the start every learner gets, θ units (m/s).
        build: ``build(rng) -> task``; the task draws its noise from ``rng``.
    """

    name: str
    description: str
    theta0: tuple[float, ...]
    build: Callable[[np.random.Generator], Task]

    @property
    def start(self) -> Array:
        """θ₀ as an array."""
        return np.array(self.theta0, dtype=float)


def _paper(rng: np.random.Generator) -> Task:
    return ArcheryTask()


def _obs_1cm(rng: np.random.Generator) -> Task:
    return ObservationNoise(ArcheryTask(), 0.01, seed=rng)


def _obs_3cm_ctrl(rng: np.random.Generator) -> Task:
    return ObservationNoise(ControlNoise(ArcheryTask(), 0.05, seed=rng), 0.03, seed=rng)


def _drag_wind(rng: np.random.Generator) -> Task:
    return DragArcheryTask(drag=0.03, wind=(0.0, 1.5, 0.0), steps=DRAG_STEPS)


def _target_10m(rng: np.random.Generator) -> Task:
    return ArcheryTask(distance=10.0)


def _drag_wind_obs(rng: np.random.Generator) -> Task:
    drag = DragArcheryTask(drag=0.03, wind=(0.0, 1.5, 0.0), steps=DRAG_STEPS)
    return ObservationNoise(drag, 0.01, seed=rng)


def _bow(rng: np.random.Generator) -> Task:
    return BowVariability(ArcheryTask(), 0.02, seed=rng)


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario("paper", "the paper's task, no noise", PAPER_THETA0, _paper),
        Scenario("obs_1cm", "observation noise 1 cm", PAPER_THETA0, _obs_1cm),
        Scenario(
            "obs_3cm_ctrl",
            "observation noise 3 cm + control noise 0.05 m/s",
            PAPER_THETA0,
            _obs_3cm_ctrl,
        ),
        Scenario("drag_wind", "drag 0.03 /m + 1.5 m/s cross-wind", PAPER_THETA0, _drag_wind),
        Scenario("target_10m", "target 10 m away", (8.0, 0.3, 6.5), _target_10m),
        Scenario("far_start", "start misses by 1.09 m", (4.0, 1.5, 4.0), _paper),
        Scenario(
            "drag_wind_obs_1cm",
            "drag + cross-wind + observation noise 1 cm",
            PAPER_THETA0,
            _drag_wind_obs,
        ),
        Scenario("bow_2pct", "bow variability, 2 % speed spread", PAPER_THETA0, _bow),
    )
}


def get_scenario(name: str) -> Scenario:
    """The preset called ``name``; ``ValueError`` listing the known ones otherwise."""
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; choose from {', '.join(SCENARIOS)}")
    return SCENARIOS[name]
