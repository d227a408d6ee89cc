"""``scipy.optimize.least_squares`` with 2-point finite differences, behind ask/tell.

What a user without this project would try first: scipy's trust-region reflective solver on the
residual r(θ) − r_T, its Jacobian estimated by forward differences (``jac="2-point"``, step
≈ 1.5·10⁻⁸ relative, scipy's default). ``least_squares`` calls its function itself, so, as for
DFO-LS (:mod:`archer.learners.peers.dfols`), it runs on a worker thread that hands each x to
``ask`` and waits for ``tell``. When it returns (converged) it is started again from the best
trial (``counters["restarts"]``). Deterministic: it draws no random numbers.
"""

from __future__ import annotations

import queue
import threading
import weakref
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from archer._validation import Array, SeedLike
from archer.learners.peers._replay import SequentialReplayLearner

_STOP = object()


class _Stop(BaseException):
    """Raised inside the residual to end a worker whose learner is gone."""


class _Solve:
    """One ``least_squares`` call on a daemon thread, talking through two one-slot queues."""

    def __init__(self, start: Array) -> None:
        self.asks: queue.Queue[tuple[str, Any]] = queue.Queue(maxsize=1)
        self.tells: queue.Queue[Any] = queue.Queue(maxsize=1)
        self.thread = threading.Thread(target=self._run, args=(start,), daemon=True)
        self.thread.start()

    def _residual(self, x: Array) -> Array:
        self.asks.put(("ask", np.array(x, dtype=float)))
        reply = self.tells.get()
        if reply is _STOP:
            raise _Stop
        return np.asarray(reply, dtype=float)

    def _run(self, start: Array) -> None:
        # imported here: scipy.optimize adds a second to every start of `archer`
        from scipy.optimize import least_squares

        try:
            least_squares(self._residual, start, jac="2-point", method="trf")
            self.asks.put(("done", None))
        except _Stop:
            return
        except Exception as exc:  # pragma: no cover - surfaced to the caller of ask()
            self.asks.put(("error", exc))

    def stop(self) -> None:
        """End the thread (idempotent)."""
        while self.thread.is_alive():
            try:
                self.tells.put(_STOP, timeout=0.05)
                return
            except queue.Full:
                continue


@dataclass(frozen=True)
class LeastSquaresConfig:
    """No hyper-parameters: scipy's defaults, as a user would call it."""


class LeastSquares(SequentialReplayLearner):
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
        self._solve: _Solve | None = None
        self._finalizer: Any = None
        self._pending: Array | None = None

    def _propose(self) -> Array:
        if self._pending is not None:
            return self._pending.copy()
        if not self._thetas:
            self._pending = self.theta0.copy()
            return self.theta0.copy()
        while True:
            if self._solve is None:
                best = self.best
                assert best is not None
                self._solve = _Solve(best.theta)
                self._finalizer = weakref.finalize(self, self._solve.stop)
            kind, value = self._solve.asks.get()
            if kind == "ask":
                self._pending = value
                return value.copy()
            if kind == "error":  # pragma: no cover
                raise value
            self._solve = None
            self._count("restarts")

    def _observe(self, theta: Array, feedback: Array) -> None:
        assert self.target is not None
        self._pending = None
        if self._solve is not None:
            self._solve.tells.put(feedback - self.target)

    def close(self) -> None:
        """End the worker thread (it is also ended when the learner is garbage-collected)."""
        if self._finalizer is not None:
            self._finalizer()
        self._solve = None
