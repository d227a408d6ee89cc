"""The task contract: θ in, an :class:`Outcome` (feedback vector) out.

A task is anything with ``evaluate(theta) -> Outcome``. A plain callable ``f(theta) -> feedback``
is wrapped by :func:`as_task`, so users can aim their own systems without writing a class.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from archer._validation import Array, finite_array, vector


@dataclass(frozen=True)
class Outcome:
    """What one shot (or a batch of shots) produced.

    Attributes:
        feedback: the outcome relative to the goal, shape ``(m,)`` or ``(k, m)``; for archery the
            hit on the target plane relative to the centre, metres.
        distance: ``‖feedback‖``, shape ``()`` or ``(k,)``.
        reached: ``False`` where the shot never produced a real outcome (an arrow that never
            reaches the target plane); the feedback is then a finite penalty, never NaN.
    """

    feedback: Array
    distance: Array
    reached: Array


@runtime_checkable
class Task(Protocol):
    """Anything that turns parameters into an :class:`Outcome`."""

    def evaluate(self, theta: ArrayLike) -> Outcome:  # pragma: no cover - protocol
        ...


class FunctionTask:
    """A task around a user's callable ``f(theta) -> feedback`` (one θ at a time).

    Every returned feedback is checked: it must be a finite vector of the same size on every call.
    """

    def __init__(self, function: Callable[[Array], ArrayLike]) -> None:
        if not callable(function):
            raise TypeError(f"task must have evaluate() or be callable, got {function!r}")
        self.function = function
        self._dim: int | None = None

    def evaluate(self, theta: ArrayLike) -> Outcome:
        theta_arr = finite_array(theta, "theta")
        if theta_arr.ndim == 2:
            outs = [self.evaluate(row) for row in theta_arr]
            return Outcome(
                feedback=np.stack([o.feedback for o in outs]),
                distance=np.array([o.distance for o in outs]),
                reached=np.array([o.reached for o in outs]),
            )
        theta_arr = vector(theta_arr, "theta")
        feedback = vector(self.function(theta_arr.copy()), "feedback returned by the task")
        if self._dim is None:
            self._dim = feedback.size
        elif feedback.size != self._dim:
            raise ValueError(
                f"the task returned feedback of size {feedback.size}, "
                f"earlier calls returned {self._dim}"
            )
        return Outcome(
            feedback=feedback,
            distance=np.asarray(np.linalg.norm(feedback)),
            reached=np.asarray(True),
        )


def as_task(task: Task | Callable[[Array], ArrayLike]) -> Task:
    """Return ``task`` itself if it has ``evaluate``, else wrap the callable in a FunctionTask."""
    if isinstance(task, Task):
        return task
    return FunctionTask(task)
