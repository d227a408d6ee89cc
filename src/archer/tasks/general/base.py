"""What the general tasks share: a smooth residual r(θ) whose target is zero.

A :class:`ResidualTask` evaluates a vectorised residual function, one θ of shape ``(d,)`` or a
batch ``(k, d)``, and carries what a benchmark needs to judge it: the start θ₀, the least value
f_L of f = ‖r‖² (known, or 0 where the target is reachable) and a success radius on ‖r‖.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from archer._validation import Array, finite_array
from archer.tasks.base import Outcome

_CAP = 1e150  # a residual component beyond this is reported as ±1e150, so no norm overflows
Residual = Callable[[Array], Array]
"""``residual(theta (k, d)) -> (k, m)``."""


@dataclass(frozen=True, eq=False)
class ResidualTask:
    """A task whose feedback is a residual vector, the target zero.

    Attributes:
        name: a short name for tables.
        residual: the vectorised residual function.
        start: θ₀.
        f_least: f_L, the least value of f = ‖r‖² (Moré, Garbow & Hillstrom 1981 where known).
        tau: the accuracy that counts as solved: f ≤ f_L + τ (f(θ₀) − f_L) [MW09]; the success
            radius is √ of that bound.
    """

    name: str
    residual: Residual = field(repr=False)
    start: tuple[float, ...]
    f_least: float = 0.0
    tau: float = 1e-3

    @property
    def theta0(self) -> Array:
        """The start θ₀."""
        return np.array(self.start, dtype=float)

    @property
    def theta_dim(self) -> int:
        """d, the size of θ."""
        return len(self.start)

    @property
    def feedback_dim(self) -> int:
        """m, the size of the residual."""
        return int(self.residual(self.theta0[None, :]).shape[1])

    @property
    def f0(self) -> float:
        """f(θ₀) = ‖r(θ₀)‖²."""
        r = self.residual(self.theta0[None, :])[0]
        return float(r @ r)

    @property
    def success_radius(self) -> float:
        """√(f_L + τ (f(θ₀) − f_L)): a trial this close to zero solves the task."""
        return float(np.sqrt(self.f_least + self.tau * (self.f0 - self.f_least)))

    def evaluate(self, theta: ArrayLike) -> Outcome:
        """r(θ) for one θ ``(d,)`` or a batch ``(k, d)``."""
        arr = finite_array(theta, "theta")
        rows = np.atleast_2d(arr)
        if rows.shape[-1] != self.theta_dim:
            raise ValueError(f"theta must have {self.theta_dim} components, got {rows.shape[-1]}")
        with np.errstate(all="ignore"):
            r = np.asarray(self.residual(rows), dtype=float)
        r = np.clip(np.nan_to_num(r, nan=_CAP), -_CAP, _CAP)  # finite, far worse than any trial
        out = r if arr.ndim == 2 else r[0]
        return Outcome(
            feedback=out,
            distance=np.linalg.norm(out, axis=-1),
            reached=np.asarray(np.ones(out.shape[:-1], dtype=bool) if arr.ndim == 2 else True),
        )
