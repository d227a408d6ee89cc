"""Archery whose target, face or physics change with the trial index: retargeting and drift.

A robot that has learned to hit one target is asked to hit the next ring, a face moved to
another distance, or keeps shooting while its bow string stretches and the wind turns. A
:class:`ChangingArchery` is the archery task at trial t (0-based, counted by the task itself:
each shot is the next trial):

* **phases** of ``every`` trials: phase p has its own desired hit ``targets[p]`` (relative to
  the face centre) and its own face distance ``distances[p]``; a new target is a change of the
  goal, a new distance a change of the system;
* **ramps** over the whole session: the bow's speed factor s(t) (the launch velocity is s(t)·θ),
  the cross-wind w(t) (m/s, lateral) and the target height h(t) (m), each linear from its
  start to its end value over ``span`` trials (:class:`Ramp`).

:meth:`ChangingArchery.system_at` is the plain task of trial t (an
:class:`~archer.tasks.archery.ArcheryTask`, or a :class:`~archer.tasks.drag.DragArcheryTask`
when there is drag), so the physics are exactly those of the stationary tasks.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from archer._validation import Array, SeedLike, at_least, finite_array, positive, vector
from archer.tasks.archery import ArcheryTask
from archer.tasks.base import Outcome, Task
from archer.tasks.drag import DragArcheryTask
from archer.tasks.geometry import DEFAULT_THETA0
from archer.tasks.noise import with_noise


@dataclass(frozen=True)
class Ramp:
    """A value that changes linearly over a session: v(t) = start + (end − start)·min(t/span, 1).

    Attributes:
        start: the value at trial 0.
        end: the value from trial ``span`` on.
        span: trials over which it changes, at least 1.
    """

    start: float
    end: float
    span: int = 300

    def __post_init__(self) -> None:
        finite_array([self.start, self.end], "ramp start and end")
        at_least(self.span, 1, "span")

    def at(self, trial: int) -> float:
        """v(trial)."""
        return self.start + (self.end - self.start) * min(trial / self.span, 1.0)


RampLike = Ramp | float


class ChangingArchery:
    """The archery task of trial t: phases of targets and distances, ramps of speed, wind, height.

    Args:
        every: trials per phase (``targets`` and ``distances`` step to their next entry every
            ``every`` trials and keep their last entry); ``None`` for one phase.
        targets: the desired hit of each phase, shape ``(p, 2)``, metres from the face centre;
            default the centre.
        distances: the face distance of each phase, metres; default 2.2 m.
        speed: the bow's speed factor s(t) (``Ramp`` or a constant), > 0.
        wind: the lateral wind w(t) in m/s; only with ``drag`` > 0.
        height: the target centre's height h(t) in metres.
        drag: k of :class:`~archer.tasks.drag.DragArcheryTask`; 0 for the ballistic task.
        steps: RK4 steps per flight with drag.
        start: θ₀; default (4.0, 0.3, 2.2) m/s.
    """

    def __init__(
        self,
        *,
        every: int | None = None,
        targets: ArrayLike | None = None,
        distances: Sequence[float] | None = None,
        speed: RampLike = 1.0,
        wind: RampLike = 0.0,
        height: RampLike = 0.0,
        drag: float = 0.0,
        steps: int = 10,
        start: Sequence[float] | None = None,
    ) -> None:
        if every is not None:
            at_least(every, 1, "every")
        self.every = every
        goals = np.zeros((1, 2)) if targets is None else finite_array(targets, "targets")
        if goals.ndim != 2 or goals.shape[1] != 2 or goals.shape[0] == 0:
            raise ValueError(f"targets must have shape (p, 2), got {goals.shape}")
        self.targets = goals
        self.distances = vector([2.2] if distances is None else distances, "distances")
        for d in self.distances:
            positive(float(d), "distances")
        self.speed, self.wind = _ramp(speed, "speed"), _ramp(wind, "wind")
        self.height = _ramp(height, "height")
        positive(min(self.speed.start, self.speed.end), "speed")
        positive(drag, "drag", allow_zero=True)
        self.drag, self.steps = float(drag), steps
        self.theta0 = vector(DEFAULT_THETA0 if start is None else start, "start", size=3)
        self.theta0.setflags(write=False)
        self.trial = 0
        self._last: tuple[int, bytes, Outcome] | None = None  # the latest shot, not state
        self.system_at(0)  # checks every field the plain task checks

    theta_dim = 3
    feedback_dim = 2

    @property
    def success_radius(self) -> float:
        """5 cm, the innermost ring [CE §4.1]."""
        return 0.05

    def phase(self, trial: int) -> int:
        """The phase of ``trial`` (0-based)."""
        at_least(trial, 0, "trial")
        return 0 if self.every is None else trial // self.every

    def target_at(self, trial: int) -> Array:
        """The desired hit at ``trial``, relative to the face centre."""
        return self.targets[min(self.phase(trial), len(self.targets) - 1)].copy()

    def distance_at(self, trial: int) -> float:
        """The face distance at ``trial``, metres."""
        return float(self.distances[min(self.phase(trial), len(self.distances) - 1)])

    def system_at(self, trial: int) -> ArcheryTask | DragArcheryTask:
        """The plain archery task of ``trial``: its face distance, speed factor, wind and height."""
        fields: dict[str, Any] = {
            "distance": self.distance_at(trial),
            "target_height": self.height.at(trial),
            "hand_gain": self.speed.at(trial),
            "start": tuple(self.theta0),
        }
        if self.drag > 0:
            wind = (0.0, self.wind.at(trial), 0.0)
            return DragArcheryTask(**fields, drag=self.drag, wind=wind, steps=self.steps)
        return ArcheryTask(**fields)

    def changes(self, trials: int) -> list[tuple[int, bool]]:
        """Each trial below ``trials`` where a new phase starts, and whether its system changed
        (another face distance) or only its target."""
        if self.every is None:
            return []
        out = []
        for t in range(self.every, trials, self.every):
            moved = self.distance_at(t) != self.distance_at(t - 1)
            if moved or not np.array_equal(self.target_at(t), self.target_at(t - 1)):
                out.append((t, moved))
        return out

    def outcome_at(self, trial: int, theta: ArrayLike) -> Outcome:
        """The outcome of θ (one, shape ``(3,)``) shot at ``trial``; the counter is not moved.

        The latest shot is remembered, so judging a trial on the truth and then shooting it
        integrates the flight once.
        """
        arr = vector(theta, "theta", size=3)
        key = arr.tobytes()
        if self._last is None or self._last[:2] != (trial, key):
            self._last = (trial, key, self.system_at(trial).evaluate(arr))
        return self._last[2]

    def evaluate(self, theta: ArrayLike) -> Outcome:
        """Shoot θ (``(3,)``, or ``(k, 3)`` as k successive trials) and advance the counter."""
        arr = finite_array(theta, "theta")
        rows = arr.reshape(-1, arr.shape[-1]) if arr.ndim == 2 else arr[None, :]
        outs = []
        for row in rows:
            outs.append(self.outcome_at(self.trial, row))
            self.trial += 1
        if arr.ndim == 1:
            return outs[0]
        return Outcome(
            feedback=np.stack([o.feedback for o in outs]),
            distance=np.array([o.distance for o in outs]),
            reached=np.array([o.reached for o in outs]),
        )


def _ramp(value: RampLike, name: str) -> Ramp:
    """A constant as a flat ramp; a ramp as it is; anything else refused, naming ``name``."""
    if isinstance(value, Ramp):
        return value
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise TypeError(f"{name} must be a number or a Ramp, got {value!r}")
    return Ramp(float(value), float(value))


def schedule_stream(seed: SeedLike) -> np.random.Generator:
    """The stream a preset draws its targets and distances from: child 3 of the task's seed
    (children 0–2 are the noise wrappers', :func:`~archer.tasks.noise.with_noise`)."""
    if isinstance(seed, np.random.Generator):
        return seed
    base = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    return np.random.default_rng(
        np.random.SeedSequence(base.entropy, spawn_key=(*base.spawn_key, 3))
    )


def face_targets(count: int, radius: float, rng: np.random.Generator) -> Array:
    """``count`` points uniform on a disc of ``radius`` (r = radius·√u, φ uniform), (count, 2)."""
    r = radius * np.sqrt(rng.uniform(size=count))
    phi = rng.uniform(0.0, 2 * np.pi, size=count)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi)])


def moving_target(
    seed: SeedLike = None,
    *,
    every: int = 20,
    phases: int = 10,
    radius: float = 0.25,
    observation_std: float = 0.0,
    **fields: Any,
) -> Task:
    """The ``moving_target`` preset: the paper's task, aimed at the centre for ``every`` trials,
    then at a new point uniform on the face (``radius``) every ``every`` trials."""
    at_least(phases, 1, "phases")
    positive(radius, "radius")
    targets = np.vstack([np.zeros(2), face_targets(phases - 1, radius, schedule_stream(seed))])
    core = ChangingArchery(every=every, targets=targets, **_ramps(fields))
    return with_noise(core, seed, observation_std=observation_std)


def moved_face(
    seed: SeedLike = None,
    *,
    every: int = 30,
    near: float = 2.0,
    far: float = 4.0,
    observation_std: float = 0.0,
    **fields: Any,
) -> Task:
    """The ``moved_face`` preset: the face at 2.2 m for ``every`` trials, then moved to a distance
    uniform in [``near``, ``far``] m, aimed at its centre."""
    positive(near, "near")
    if not far >= near:
        raise ValueError(f"far must be at least near, got near={near!r}, far={far!r}")
    moved = float(schedule_stream(seed).uniform(near, far))
    core = ChangingArchery(every=every, distances=[2.2, moved], **_ramps(fields))
    return with_noise(core, seed, observation_std=observation_std)


def drifting(
    seed: SeedLike = None,
    *,
    span: int = 300,
    observation_std: float = 0.0,
    **fields: Any,
) -> Task:
    """The ``drift`` preset's builder: ramps given as ``(start, end)`` pairs over ``span``
    trials (``speed``, ``wind``, ``height``), any other field of :class:`ChangingArchery`."""
    core = ChangingArchery(**_ramps(fields, span))
    return with_noise(core, seed, observation_std=observation_std)


def _ramps(fields: dict[str, Any], span: int = 300) -> dict[str, Any]:
    """Turn ``(start, end)`` pairs of the ramp fields into :class:`Ramp` objects."""
    out = dict(fields)
    for name in ("speed", "wind", "height"):
        value = out.get(name)
        if isinstance(value, list | tuple):
            if len(value) != 2:
                raise ValueError(f"{name} must be a number or a (start, end) pair, got {value!r}")
            out[name] = Ramp(float(value[0]), float(value[1]), span)
    return out
