"""A solver that calls its function itself, run behind ask/tell on a worker thread.

DFO-LS and ``scipy.optimize.least_squares`` take a function ``f(x)`` and call it themselves.
:class:`SolverThread` runs ``solve(f)`` on a daemon thread whose ``f(x)`` hands x to ``ask``
through a one-slot queue and blocks until ``tell`` hands back the residual. Exactly one side
runs at a time, so a run is as deterministic as the solver itself.
:class:`ThreadedSolverLearner` holds one such thread and ends it on :meth:`close` or when the
learner is garbage-collected.
"""

from __future__ import annotations

import queue
import threading
import weakref
from collections.abc import Callable
from typing import Any

import numpy as np

from archer._validation import Array
from archer.learners.peers._replay import SequentialReplayLearner

Solve = Callable[[Callable[[Array], Array]], Any]
"""``solve(f) -> result``: runs the solver on ``f`` until it returns."""


class _Stop(BaseException):
    """Raised inside ``f`` to end a worker whose learner is gone (not an ``Exception``, so no
    ``except Exception`` inside the solver can swallow it)."""


_STOP = object()


class SolverThread:
    """``solve(f)`` on a daemon thread, talking through two one-slot queues.

    ``next()`` returns ``("ask", x)`` for each call of ``f``, then ``("done", result)`` or
    ``("error", exception)`` once ``solve`` has returned or raised.
    """

    def __init__(self, solve: Solve) -> None:
        self.asks: queue.Queue[tuple[str, Any]] = queue.Queue(maxsize=1)
        self.tells: queue.Queue[Any] = queue.Queue(maxsize=1)
        self.thread = threading.Thread(target=self._run, args=(solve,), daemon=True)
        self.thread.start()

    def next(self) -> tuple[str, Any]:
        """The solver's next request, waiting for it."""
        return self.asks.get()

    def reply(self, residual: Array) -> None:
        """Hand ``f``'s value back to the solver."""
        self.tells.put(residual)

    def _f(self, x: Array) -> Array:
        self.asks.put(("ask", np.array(x, dtype=float)))
        reply = self.tells.get()
        if reply is _STOP:
            raise _Stop
        return np.asarray(reply, dtype=float)

    def _run(self, solve: Solve) -> None:
        try:
            result = solve(self._f)
            self.asks.put(("done", result))
        except _Stop:
            return
        except Exception as exc:  # pragma: no cover - surfaced to the caller of ask()
            self.asks.put(("error", exc))

    def stop(self) -> None:
        """End the thread (idempotent). If a reply is still queued, wait until the thread has
        taken it and asks again (it never blocks anywhere else), then hand it the stop."""
        while self.thread.is_alive():
            try:
                self.tells.put(_STOP, timeout=0.05)
                return
            except queue.Full:
                continue


class ThreadedSolverLearner(SequentialReplayLearner):
    """A peer that drives one :class:`SolverThread` at a time: it starts one with
    :meth:`_start_solver`, hands each told feedback minus the target to it, and ends it on
    :meth:`close` (or when garbage-collected)."""

    _solver: SolverThread | None = None
    _finalizer: Any = None

    def _start_solver(self, solve: Solve) -> SolverThread:
        self._solver = SolverThread(solve)
        self._finalizer = weakref.finalize(self, self._solver.stop)
        return self._solver

    def _observe(self, theta: Array, feedback: Array) -> None:
        assert self.target is not None
        self._pending = None
        if self._solver is not None:
            self._solver.reply(feedback - self.target)

    def close(self) -> None:
        """End the worker thread (it is also ended when the learner is garbage-collected)."""
        if self._finalizer is not None:
            self._finalizer()
        self._solver = None
