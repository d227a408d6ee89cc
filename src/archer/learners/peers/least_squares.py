"""``scipy.optimize.least_squares`` with 2-point finite differences, behind ask/tell.

What a user without this project would try first: scipy's trust-region reflective solver on the
residual r(θ) − r_T, its Jacobian estimated by forward differences (``jac="2-point"``, step
≈ 1.5·10⁻⁸ relative, scipy's default). ``least_squares`` calls its function itself, so, as for
DFO-LS, it runs on a worker thread (:mod:`archer.learners.peers._thread`) that hands each x to
``ask`` and waits for ``tell``. When it returns (converged) it is started again from the best
trial (``counters["restarts"]``). Deterministic: it draws no random numbers.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from numpy.typing import ArrayLike

from archer._validation import Array, SeedLike
from archer.learners.peers._thread import ThreadedSolverLearner


def _least_squares(start: Array) -> Any:
    """``solve(f)``: scipy's trust-region reflective least squares from ``start``."""

    def solve(f: Any) -> Any:
        # imported here: scipy.optimize adds a second to every start of `archer`
        from scipy.optimize import least_squares

        return least_squares(f, start, jac="2-point", method="trf")

    return solve


@dataclass(frozen=True)
class LeastSquaresConfig:
    """No hyper-parameters: scipy's defaults, as a user would call it."""


class LeastSquares(ThreadedSolverLearner):
    """``scipy.optimize.least_squares`` (2-point differences) as an ask/tell learner.

    Example:
        >>> learner = LeastSquares(theta0=[4.0, 0.3, 2.2], seed=0)
        >>> theta = learner.ask(); learner.tell(theta, [0.1, -0.2]); learner.close()
    """

    Config: ClassVar[type] = LeastSquaresConfig
    name: ClassVar[str] = "least_squares"
    label = "least_squares"

    def __init__(
        self,
        theta0: ArrayLike,
        target: ArrayLike | None = None,
        *,
        seed: SeedLike = None,
        config: LeastSquaresConfig | None = None,
        **options: Any,
    ) -> None:
        super().__init__(theta0, target, seed=seed, config=config, **options)
        self._pending: Array | None = None

    def _propose(self) -> Array:
        if self._pending is not None:
            return self._pending.copy()
        if not self._thetas:
            self._pending = self.theta0.copy()
            return self.theta0.copy()
        while True:
            best = self.best
            assert best is not None
            solver = self._solver or self._start_solver(_least_squares(best.theta))
            kind, value = solver.next()
            if kind == "ask":
                self._pending = value
                return value.copy()
            if kind == "error":  # pragma: no cover
                raise value
            self._solver = None
            self._count("restarts")
