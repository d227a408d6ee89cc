"""Names a sweep config (or a benchmark) can use for learners and task variants.

Learners: ``LEARNERS[name](theta0, seed, **options) -> Learner``; a learner may also have a
batch runner in ``BATCH_RUNNERS`` (many sessions in one numpy loop, bit-identical to one at a
time, experiments/batch.py). Tasks: ``TASKS[name](seed, **options) -> Task``, where ``seed`` is
the session's task stream (a ``SeedSequence``) for the noise wrappers.

Register more with :func:`register_learner` and :func:`register_task`, e.g.::

    register_learner("cma", lambda theta0, seed, **o: CMAES(theta0, seed=seed, **o))

Every task variant takes the noise options of :func:`with_noise` besides its own fields.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike

from archer._validation import Array, SeedLike
from archer.experiments.batch import run_archer_batch, run_power_batch
from archer.experiments.learner_names import LEARNERS as LEARNER_CLASSES
from archer.experiments.session import SessionResult
from archer.learners.base import Learner
from archer.tasks.archery import ArcheryTask
from archer.tasks.base import Task
from archer.tasks.drag import DragArcheryTask
from archer.tasks.noise import BowVariability, ControlNoise, ObservationNoise, noise_level

LearnerFactory = Callable[..., Learner]
"""``factory(theta0, seed, **options) -> Learner``."""

TaskFactory = Callable[..., Task]
"""``factory(seed, **options) -> Task``; ``seed`` is the session's task stream."""


class BatchRunner(Protocol):
    """``runner(tasks, theta0, seeds, trials, stop_within, **options) -> [SessionResult]``."""

    def __call__(
        self,
        tasks: Sequence[Task],
        theta0: ArrayLike,
        seeds: Sequence[SeedLike],
        trials: int = ...,
        stop_within: float | None = ...,
        target: ArrayLike | None = ...,
        **options: Any,
    ) -> list[SessionResult]: ...  # pragma: no cover - protocol


def with_noise(
    task: Task,
    seed: SeedLike,
    *,
    observation_std: float = 0.0,
    control_std: float = 0.0,
    gain_std: float = 0.0,
) -> Task:
    """Wrap ``task`` in the noise wrappers whose level is not zero (tasks/noise.py).

    The order is physical: the bow gain and the control error act on θ, then the feedback is
    observed with noise. Each wrapper gets its own child of ``seed`` (children 0, 1, 2 of a
    ``SeedSequence`` in that order), so adding one kind of noise leaves the others' draws alone.
    """
    for name, value in (
        ("observation_std", observation_std),
        ("control_std", control_std),
        ("gain_std", gain_std),
    ):
        noise_level(value, name)
    children = _children(seed)
    if gain_std:
        task = BowVariability(task, gain_std, seed=children[0])
    if control_std:
        task = ControlNoise(task, control_std, seed=children[1])
    if observation_std:
        task = ObservationNoise(task, observation_std, seed=children[2])
    return task


def _children(seed: SeedLike) -> list[Any]:
    if isinstance(seed, np.random.Generator):
        return [seed, seed, seed]  # one shared stream
    base = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    return [np.random.SeedSequence(base.entropy, spawn_key=(*base.spawn_key, i)) for i in range(3)]


_NOISE_KEYS = ("observation_std", "control_std", "gain_std")


def _split(options: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    noise = {k: v for k, v in options.items() if k in _NOISE_KEYS}
    return {k: v for k, v in options.items() if k not in _NOISE_KEYS}, noise


def paper_task(seed: SeedLike = None, **options: Any) -> Task:
    """The paper's drag-free :class:`ArcheryTask`, with optional noise (:func:`with_noise`)."""
    fields, noise = _split(options)
    return with_noise(ArcheryTask(**_tuples(fields)), seed, **noise)


def drag_task(seed: SeedLike = None, **options: Any) -> Task:
    """Drag and wind (:class:`DragArcheryTask`), with optional noise (:func:`with_noise`)."""
    fields, noise = _split(options)
    return with_noise(DragArcheryTask(**_tuples(fields)), seed, **noise)


def _tuples(fields: dict[str, Any]) -> dict[str, Any]:
    """TOML and JSON give lists; the frozen task fields want tuples."""
    return {k: tuple(v) if isinstance(v, list) else v for k, v in fields.items()}


def _plain(cls: type[Learner]) -> LearnerFactory:
    """A factory for a learner whose hyper-parameters are all keywords (every shipped learner)."""

    def factory(theta0: Array, seed: SeedLike, **options: Any) -> Learner:
        return cls(theta0, seed=seed, **_tuples(options))

    return factory


LEARNERS: dict[str, LearnerFactory] = {name: _plain(cls) for name, cls in LEARNER_CLASSES.items()}
BATCH_RUNNERS: dict[str, BatchRunner] = {"archer": run_archer_batch, "power": run_power_batch}
TASKS: dict[str, TaskFactory] = {"paper": paper_task, "drag": drag_task}


def register_learner(
    name: str, factory: LearnerFactory, *, batch: BatchRunner | None = None, replace: bool = False
) -> None:
    """Make ``name`` usable in sweep configs: ``factory(theta0, seed, **options) -> Learner``.

    Args:
        name: the name configs use.
        factory: builds one learner; ``seed`` is the session's learner stream.
        batch: optional runner of many sessions at once; it must give the same numbers as
            ``run_session`` with ``factory``'s learners.
        replace: allow replacing an existing name.
    """
    _check_name(name, LEARNERS, "learner", replace)
    if not callable(factory):
        raise TypeError(f"learner factory for {name!r} must be callable, got {factory!r}")
    LEARNERS[name] = factory
    BATCH_RUNNERS.pop(name, None)
    if batch is not None:
        BATCH_RUNNERS[name] = batch


def register_task(name: str, factory: TaskFactory, *, replace: bool = False) -> None:
    """Make ``name`` usable as a task variant: ``factory(seed, **options) -> Task``."""
    _check_name(name, TASKS, "task variant", replace)
    if not callable(factory):
        raise TypeError(f"task factory for {name!r} must be callable, got {factory!r}")
    TASKS[name] = factory


def _check_name(name: str, table: Mapping[str, Any], what: str, replace: bool) -> None:
    if not isinstance(name, str) or not name:
        raise ValueError(f"a {what} name must be a non-empty string, got {name!r}")
    if name in table and not replace:
        raise ValueError(f"{what} {name!r} is already registered (pass replace=True)")


def make_learner(
    name: str, theta0: ArrayLike, seed: SeedLike, options: Mapping[str, Any]
) -> Learner:
    """Build learner ``name``; an unknown name raises ``ValueError`` listing the known ones."""
    return _lookup(LEARNERS, name, "learner")(np.asarray(theta0, dtype=float), seed, **options)


def make_task(name: str, seed: SeedLike, options: Mapping[str, Any]) -> Task:
    """Build task variant ``name``; an unknown name raises ``ValueError`` listing the known ones."""
    return _lookup(TASKS, name, "task variant")(seed, **options)


def _lookup(table: Mapping[str, Any], name: str, what: str) -> Any:
    if name not in table:
        raise ValueError(f"unknown {what} {name!r}; known: {', '.join(sorted(table))}")
    return table[name]
