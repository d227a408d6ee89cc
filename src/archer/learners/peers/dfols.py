"""DFO-LS (Cartis, Fiala, Marteau & Roberts 2019) behind the ask/tell contract.

DFO-LS (``dfols``, GPL-3, so the optional extra ``dfols``) minimises ‖r(θ)‖² by a derivative-free
Gauss–Newton trust-region method on a linear interpolation model of the residual *vector*: the
closest relative of ARCHER, since both fit a linear model of the feedback vector from past
trials. It is a function, ``dfols.solve(objfun, x0)``, that calls ``objfun`` itself. The
adapter inverts the control:

1. ``solve`` runs on a worker thread (:mod:`archer.learners.peers._thread`); its ``objfun(x)``
   hands x to ``ask`` and blocks until ``tell`` hands back the feedback minus the target (the
   residual vector). Exactly one side runs at a time, so the run is as deterministic as DFO-LS
   itself.
2. The start: θ₀ and d probes θ₀ + ρ_beg qᵢ along a random orthonormal frame qᵢ drawn from the
   learner's Generator (DFO-LS would use the coordinate axes, making every session identical);
   they are passed to ``solve`` as its ``EvaluationDatabase``, so DFO-LS builds its first model
   from them.
3. When ``solve`` returns (converged, or stalled), it is restarted from the best trial with
   ρ_beg / 10 and the whole history as the database (``counters["restarts"]``); if it returns
   without asking anything, the best θ is repeated (``counters["repeats"]``).

Randomness: DFO-LS draws from the global ``np.random`` only for random initial directions,
growing, or restarts. The adapter uses none of them (``objfun_has_noise=False`` and
``restarts.use_restarts=False``: DFO-LS is told nothing about the noise, like every learner),
so the global RNG is never touched; a test checks this.

State round trip: see :mod:`archer.learners.peers._replay`; a restored learner replays the history
through a fresh worker thread. Call :meth:`DFOLS.close` (or let it be garbage-collected) to end
the worker thread.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from archer._validation import Array, SeedLike, positive
from archer.learners.options import check_fields
from archer.learners.peers._replay import require
from archer.learners.peers._thread import Solve, SolverThread, ThreadedSolverLearner
from archer.learners.robust import default_scale, random_frame


@dataclass(frozen=True)
class DFOLSConfig:
    """DFO-LS settings.

    Attributes:
        rhobeg: initial trust radius ρ_beg and length of the start probes, θ units; the
            benchmark's common exploration scale 0.5, or ``None`` for DFO-LS's own default
            0.1·max(‖θ₀‖∞, 1) [CFMR19].
        maxfun: evaluations per ``solve`` call (large: the session's budget decides).
    """

    rhobeg: float | None = 0.5
    maxfun: int = 10_000

    def __post_init__(self) -> None:
        check_fields(self)
        if self.rhobeg is not None:
            positive(self.rhobeg, "rhobeg")
        if self.maxfun < 1:
            raise ValueError(f"maxfun must be at least 1, got {self.maxfun}")


class DFOLS(ThreadedSolverLearner):
    """DFO-LS as an ask/tell learner on the residual vector r − r_T (module docstring).

    Example:
        >>> learner = DFOLS(theta0=[4.0, 0.3, 2.2], seed=0)
        >>> theta = learner.ask(); learner.tell(theta, [0.1, -0.2]); learner.close()
    """

    Config: ClassVar[type] = DFOLSConfig
    name: ClassVar[str] = "dfols"
    label = "DFO-LS"
    config: DFOLSConfig

    def __init__(
        self,
        theta0: ArrayLike,
        target: ArrayLike | None = None,
        *,
        seed: SeedLike = None,
        config: DFOLSConfig | None = None,
        **options: Any,
    ) -> None:
        self._dfols = require("dfols", "DFO-LS", "dfols", "DFOLS")
        super().__init__(theta0, target, seed=seed, config=config, **options)
        frame = random_frame(self.theta0.size, self.rng)
        rhobeg = self.config.rhobeg
        if rhobeg is None:
            rhobeg = default_scale(self.theta0)
        self._start = [self.theta0] + [self.theta0 + rhobeg * q for q in frame.T]
        self._rhobeg = rhobeg
        self._pending: Array | None = None
        self._asked_since_start = 0

    # ------------------------------------------------------------------ ask
    def _propose(self) -> Array:
        if self._pending is not None:
            return self._pending.copy()
        n = self.n_told
        if n < len(self._start):  # 2. the start probes
            self._pending = self._start[n].copy()
            return self._pending.copy()
        while True:
            solver = self._solver or self._launch()
            kind, value = solver.next()
            if kind == "ask":
                self._asked_since_start += 1
                self._pending = value
                return value.copy()
            if kind == "error":
                raise value
            self._solver = None  # 3. solve returned: restart, or repeat the best
            if self._asked_since_start == 0:
                self._count("repeats")
                best = self.best
                assert best is not None
                self._pending = best.theta
                return best.theta.copy()
            self._count("restarts")
            self._rhobeg /= 10

    def _launch(self) -> SolverThread:
        """Start ``solve`` from the best trial with the whole history as its database."""
        assert self.target is not None
        database = self._dfols.evaluations_database.EvaluationDatabase()
        best = int(np.argmin(self._distances))
        for i, (theta, fb) in enumerate(zip(self._thetas, self._feedback, strict=True)):
            database.append(theta.copy(), fb - self.target, make_starting_eval=i == best)
        self._asked_since_start = 0
        return self._start_solver(self._solve(database))

    def _solve(self, start: Any) -> Solve:
        """``solve(f)``: DFO-LS from ``start`` (told nothing about the noise, no restarts)."""
        dfols, rhobeg, maxfun = self._dfols, self._rhobeg, self.config.maxfun

        def solve(f: Any) -> Any:
            return dfols.solve(
                f,
                start,
                rhobeg=rhobeg,
                rhoend=1e-10,
                maxfun=maxfun,
                objfun_has_noise=False,
                user_params={"restarts.use_restarts": False},
                do_logging=False,
            ).x

        return solve
