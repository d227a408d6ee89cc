"""Noise wrappers that work around any task: observation noise, control noise, bow variability.

[CE §4.2] names the reasons the real robot needed more trials than the simulation: measurement
uncertainties, robot control errors and physical bow variability. Each is a
wrapper around anything with ``evaluate(theta) -> Outcome``; they nest, e.g.
``ObservationNoise(ControlNoise(ArcheryTask(), 0.02, seed=1), 0.005, seed=2)``.

- :class:`ObservationNoise`: the feedback is observed with Gaussian error, r̃ = r + σ_r ε.
- :class:`ControlNoise`: the executed θ is θ + σ_θ ε (a robot's control error).
- :class:`BowVariability`: the executed θ is g·θ with a per-shot gain g = exp(σ_g ε), so the
  launch speed varies from shot to shot while the direction does not.

ε ~ N(0, I) is drawn from the wrapper's own ``numpy.random.Generator`` (give it the session's
stream): one draw per row, so a batch of k θ draws exactly what k single calls would.
:func:`with_noise` is the one way archer stacks them (task presets, sweeps, the robot preset).
:meth:`noiseless` gives the noise-free outcome of the *commanded* θ through the whole chain,
which is what a benchmark judges success on.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from archer._validation import Array, SeedLike, as_rng, finite_array, positive
from archer.tasks.base import Outcome, Task


def noise_level(value: Any, name: str) -> float:
    """A noise level: a finite number ≥ 0, else ``TypeError`` / ``ValueError`` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise TypeError(f"{name} must be a number, got {value!r}")
    positive(float(value), name, allow_zero=True)
    return float(value)


def noiseless_outcome(task: Task, theta: ArrayLike) -> Outcome:
    """The noise-free outcome of ``theta``: ``task.noiseless`` if it has one, else ``evaluate``."""
    method = getattr(task, "noiseless", None)
    return method(theta) if callable(method) else task.evaluate(theta)


class NoiseWrapper(ABC):
    """Common part of the wrappers: the wrapped task, the stream and the pass-through attributes.

    Attributes:
        task: the wrapped task.
        rng: the stream the noise is drawn from.
    """

    def __init__(self, task: Task, seed: SeedLike = None) -> None:
        if not callable(getattr(task, "evaluate", None)):
            raise TypeError(f"task must have an evaluate(theta) method, got {task!r}")
        self.task = task
        self.rng = as_rng(seed)

    @abstractmethod
    def evaluate(self, theta: ArrayLike) -> Outcome:
        """Shoot θ (shape ``(d,)``) or a batch (``(k, d)``) with this wrapper's noise."""

    def noiseless(self, theta: ArrayLike) -> Outcome:
        """The outcome of the commanded θ with every noise of the chain switched off."""
        return noiseless_outcome(self.task, theta)

    @property
    def theta0(self) -> Array:
        """The wrapped task's start θ₀."""
        return self._inner("theta0")

    @property
    def theta_dim(self) -> int:
        """The wrapped task's size of θ."""
        return int(self._inner("theta_dim"))

    @property
    def feedback_dim(self) -> int:
        """The wrapped task's size of the feedback."""
        return int(self._inner("feedback_dim"))

    @property
    def success_radius(self) -> float:
        """The wrapped task's success radius."""
        return float(self._inner("success_radius"))

    def _inner(self, name: str) -> Any:
        if not hasattr(self.task, name):
            raise AttributeError(f"the wrapped task {self.task!r} has no attribute {name!r}")
        return getattr(self.task, name)

    def _normal(self, shape: tuple[int, ...]) -> Array:
        return self.rng.standard_normal(shape)


class ObservationNoise(NoiseWrapper):
    """Feedback observed with Gaussian error: r̃ = r + σ_r ε ([CE §4.2]'s "measurement").

    A shot that never reached the target keeps its penalty feedback unchanged (the noise is still
    drawn, so the stream does not depend on which shots reach).

    Args:
        task: the wrapped task.
        std: σ_r, in the feedback's units (metres for archery), ≥ 0.
        seed: the stream (an int, a ``SeedSequence`` or the session's ``Generator``).
    """

    def __init__(self, task: Task, std: float, seed: SeedLike = None) -> None:
        self.std = noise_level(std, "std")
        super().__init__(task, seed)

    def observe(self, out: Outcome) -> Outcome:
        """The noisy observation of a true outcome (one or a batch), drawing from the stream."""
        feedback = np.asarray(out.feedback, dtype=float)
        reached = np.asarray(out.reached, dtype=bool)
        noise = self.std * self._normal(feedback.shape)
        noisy = np.where(reached[..., None], feedback + noise, feedback)
        return Outcome(feedback=noisy, distance=np.linalg.norm(noisy, axis=-1), reached=reached)

    def evaluate(self, theta: ArrayLike) -> Outcome:
        """Shoot θ (one or a batch) and observe each hit with noise."""
        return self.observe(self.task.evaluate(theta))


class ExecutionNoise(NoiseWrapper):
    """A wrapper whose noise acts on θ before the shot: the task executes ``perturb(θ)``."""

    @abstractmethod
    def perturb(self, theta: ArrayLike) -> Array:
        """The executed θ for the commanded θ (one or a batch), drawing from the stream."""

    def evaluate(self, theta: ArrayLike) -> Outcome:
        """Execute the perturbed θ (one or a batch)."""
        return self.task.evaluate(self.perturb(theta))


class ControlNoise(ExecutionNoise):
    """The executed θ is θ + σ_θ ε ("robot control errors", [CE §4.2]).

    Args:
        task: the wrapped task.
        std: σ_θ, in θ's units (m/s for the velocity θ, metres in hand-vector mode), ≥ 0.
        seed: the stream.
    """

    def __init__(self, task: Task, std: float, seed: SeedLike = None) -> None:
        self.std = noise_level(std, "std")
        super().__init__(task, seed)

    def perturb(self, theta: ArrayLike) -> Array:
        """The executed θ for the commanded θ (one or a batch), drawing from the stream."""
        arr = finite_array(theta, "theta")
        return arr + self.std * self._normal(arr.shape)


class BowVariability(ExecutionNoise):
    """Per-shot bow gain: the executed θ is g·θ, g = exp(σ_g ε) ([CE §4.2]'s "bow variability").

    The gain scales the launch velocity (in both θ modes), so the speed varies by about σ_g
    relative from shot to shot and the direction stays; the log-normal form [ours] keeps g > 0.

    Args:
        task: the wrapped task.
        gain_std: σ_g, relative (0.02 is a 2 % spread in speed), ≥ 0.
        seed: the stream.
    """

    def __init__(self, task: Task, gain_std: float, seed: SeedLike = None) -> None:
        self.gain_std = noise_level(gain_std, "gain_std")
        super().__init__(task, seed)

    def perturb(self, theta: ArrayLike) -> Array:
        """The executed θ for the commanded θ (one or a batch), drawing one gain per row."""
        arr = finite_array(theta, "theta")
        gain = np.exp(self.gain_std * self._normal(arr.shape[:-1]))
        return arr * np.asarray(gain)[..., None]


NOISE_OPTIONS = ("observation_std", "control_std", "gain_std")
"""The noise levels :func:`with_noise` takes, as task presets and sweep configs name them."""


def with_noise(
    task: Task,
    seed: SeedLike,
    *,
    observation_std: float = 0.0,
    control_std: float = 0.0,
    gain_std: float = 0.0,
) -> Task:
    """Wrap ``task`` in the noise wrappers whose level is not zero.

    The order is physical: the bow gain (:class:`BowVariability`, innermost) and the control
    error (:class:`ControlNoise`) act on θ, then the feedback is observed with noise
    (:class:`ObservationNoise`, outermost). With a ``SeedSequence`` (or an int) as ``seed``,
    each wrapper draws from its own child (children 0, 1, 2 in that order), so adding one kind
    of noise leaves the others' draws alone; a ``Generator`` is shared by all of them.
    """
    levels = {
        "observation_std": noise_level(observation_std, "observation_std"),
        "control_std": noise_level(control_std, "control_std"),
        "gain_std": noise_level(gain_std, "gain_std"),
    }
    streams = _streams(seed)
    if levels["gain_std"]:
        task = BowVariability(task, levels["gain_std"], seed=streams[0])
    if levels["control_std"]:
        task = ControlNoise(task, levels["control_std"], seed=streams[1])
    if levels["observation_std"]:
        task = ObservationNoise(task, levels["observation_std"], seed=streams[2])
    return task


def _streams(seed: SeedLike) -> list[Any]:
    """Three streams for :func:`with_noise`: children of a ``SeedSequence``, or one Generator."""
    if isinstance(seed, np.random.Generator):
        return [seed, seed, seed]
    if isinstance(seed, np.random.SeedSequence):
        base = seed
    else:
        as_rng(seed)  # checks the seed
        base = np.random.SeedSequence(seed)
    return [np.random.SeedSequence(base.entropy, spawn_key=(*base.spawn_key, i)) for i in range(3)]


def core_task(task: Task) -> Task:
    """The task inside every noise wrapper of ``task``."""
    while isinstance(task, NoiseWrapper):
        task = task.task
    return task


def evaluate_each(tasks: Sequence[Task], thetas: Array) -> Outcome:
    """Row i of ``thetas`` (k, d) through ``tasks[i]``, as k single ``evaluate`` calls would give.

    Each task keeps its own noise streams (one per session), but where the chains have the same
    shape the noise-free core is called once for the whole batch: wrappers of one kind draw their
    noise row by row, then the wrapped tasks are evaluated together, and equal (or identical)
    tasks evaluate all rows in one call. Any other mix falls back to one call per row.
    """
    first = tasks[0]
    if all(task is first for task in tasks):
        return first.evaluate(thetas)
    kind = type(first)
    if issubclass(kind, NoiseWrapper) and all(type(task) is kind for task in tasks):
        wrappers: list[Any] = list(tasks)
        inner = [w.task for w in wrappers]
        if isinstance(first, ObservationNoise):
            out = evaluate_each(inner, thetas)
            rows = [w.observe(_row(out, i)) for i, w in enumerate(wrappers)]
            return _stack(rows)
        perturbed = np.stack([w.perturb(row) for w, row in zip(wrappers, thetas, strict=True)])
        return evaluate_each(inner, perturbed)
    if all(task == first for task in tasks):
        return first.evaluate(thetas)
    return _stack([task.evaluate(row) for task, row in zip(tasks, thetas, strict=True)])


def _row(out: Outcome, i: int) -> Outcome:
    return Outcome(feedback=out.feedback[i], distance=out.distance[i], reached=out.reached[i])


def _stack(rows: Sequence[Outcome]) -> Outcome:
    return Outcome(
        feedback=np.stack([np.asarray(r.feedback, dtype=float) for r in rows]),
        distance=np.array([r.distance for r in rows], dtype=float),
        reached=np.array([r.reached for r in rows], dtype=bool),
    )
