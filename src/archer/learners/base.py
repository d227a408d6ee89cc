"""The learner contract shared by ARCHER, PoWER and the peers: ask/tell over vector feedback.

Shape, after pycma and Nevergrad: ``ask() -> θ``, ``tell(θ, feedback)``, ``best``, ``history``,
and a state that round-trips through :meth:`Learner.state_dict` / :meth:`Learner.from_state`
(or pickle), RNG included. Every learner receives the same vector feedback; a scalar learner
reduces it with its ``reward`` callable.
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any, ClassVar, NamedTuple, TypeVar

import numpy as np
from numpy.typing import ArrayLike

from archer._validation import Array, SeedLike, as_rng, brief, finite_array, vector
from archer.learners.batched import row_norms
from archer.learners.options import make_config

RewardFn = Callable[[Array, Array], float]
"""``reward(feedback, target) -> float``; larger is better."""

L = TypeVar("L", bound="Learner")


def exp_distance_reward(feedback: Array, target: Array) -> float:
    """The paper's scalar return, R = exp(−‖r_T − r‖) [CE Eq. 1]."""
    return float(np.exp(-np.linalg.norm(feedback - target)))


class Best(NamedTuple):
    """The best trial so far: its θ, its feedback, its distance to the target, its 1-based index."""

    theta: Array
    feedback: Array
    distance: float
    trial: int


class History(NamedTuple):
    """Every trial told so far, in order: ``thetas`` (n, d) and ``feedback`` (n, m)."""

    thetas: Array
    feedback: Array


class TrialColumn:
    """One column of the told trials (θ rows, feedback rows or distances) as one float array
    that grows in place: ``append`` is amortised O(1), and the whole column is read without a
    copy (``np.asarray(column)``), so that a learner rebuilt from a long history costs little.

    Rows read from it are read-only views; an index of a column of scalars gives a ``float``.
    """

    __slots__ = ("_buf", "_n")

    def __init__(self, values: ArrayLike = ()) -> None:
        self._buf = np.array(values, dtype=float)
        self._n = len(self._buf)

    def append(self, value: ArrayLike) -> None:
        row = np.asarray(value, dtype=float)
        if self._n == 0 and self._buf.shape[1:] != row.shape:
            self._buf = np.empty((8, *row.shape))
        elif self._n == len(self._buf):
            grown = np.empty((max(8, 2 * self._n), *self._buf.shape[1:]))
            grown[: self._n] = self._buf[: self._n]
            self._buf = grown
        self._buf[self._n] = row
        self._n += 1

    @property
    def array(self) -> Array:
        """The column as a read-only array: ``(n, k)`` for rows, ``(n,)`` for scalars."""
        view = self._buf[: self._n]
        view.flags.writeable = False
        return view

    def __array__(self, dtype: Any = None, copy: bool | None = None) -> Array:
        view = self.array
        return view.astype(dtype) if dtype is not None else (view.copy() if copy else view)

    def __len__(self) -> int:
        return self._n

    def __iter__(self) -> Any:
        return iter(self.array)

    def __getitem__(self, index: Any) -> Any:
        item = self.array[index]
        return float(item) if item.ndim == 0 else item


class Learner(ABC):
    """Base class: holds θ₀, the target, the RNG, the history and the counters of safeguards.

    Subclasses set ``Config`` (a frozen dataclass) and implement :meth:`_propose`, and may
    override :meth:`_observe` to update their state after each ``tell``.

    Attributes:
        n_prior: how many of the trials in :attr:`history` came from an earlier session
            (:meth:`from_history`); they are the first ``n_prior`` rows.
    """

    Config: ClassVar[type]
    name: ClassVar[str]
    reuses_history: ClassVar[bool] = False
    """Whether the learner's model is a function of its trials alone, so that it can be aimed
    anew (:meth:`retarget`) or started from old trials (:meth:`from_history`). A learner whose
    state was built from returns to the old target (PoWER, CMA-ES) or from its own sequence of
    asks (DFO-LS) cannot, and says so."""

    def __init__(
        self,
        theta0: ArrayLike,
        target: ArrayLike | None = None,
        *,
        seed: SeedLike = None,
        config: Any = None,
        **options: Any,
    ) -> None:
        if config is not None and options:
            raise TypeError("pass hyper-parameters either as config= or as keywords, not both")
        self.config = config if config is not None else make_config(self.Config, options)
        if not isinstance(self.config, self.Config):
            raise TypeError(
                f"config must be a {self.Config.__name__}, got {type(self.config).__name__}"
            )
        self.theta0 = vector(theta0, "theta0")
        self.target: Array | None = None if target is None else vector(target, "target")
        self.rng = as_rng(seed)
        self._thetas = TrialColumn()
        self._feedback = TrialColumn()
        self._distances = TrialColumn()
        self._failures: list[Array] = []
        self.counters: dict[str, int] = {}
        self.n_prior = 0

    # ------------------------------------------------------------------ the contract
    def ask(self, n: int | None = None) -> Array:
        """The next θ to try, shape ``(d,)``; with ``n``, a batch of shape ``(n, d)``."""
        if n is None:
            return self._propose()
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ValueError(f"n must be a positive integer, got {n!r}")
        return self._propose_batch(n)

    def tell(self, theta: ArrayLike, feedback: ArrayLike) -> None:
        """Record that ``theta`` produced ``feedback`` (a vector of the target's size)."""
        theta_arr = vector(theta, "theta", size=self.theta0.size)
        if feedback is None:
            raise TypeError(
                "feedback is None; for a trial that gave no feedback call tell_failure(theta)"
            )
        fb = vector(feedback, "feedback")
        if self.target is None:
            self.target = np.zeros_like(fb)
        elif fb.size != self.target.size:
            raise ValueError(
                f"feedback has {fb.size} components but the target has {self.target.size}: {fb}"
            )
        with np.errstate(over="ignore"):  # an overflow is refused right below, without a warning
            distance = float(np.linalg.norm(fb - self.target))
        if not np.isfinite(distance):
            raise ValueError(
                f"feedback {brief(fb)} is too large: its distance to the target overflows"
            )
        self._thetas.append(theta_arr)
        self._feedback.append(fb)
        self._distances.append(distance)
        self._observe(theta_arr, fb)

    def tell_failure(self, theta: ArrayLike) -> None:
        """Record that ``theta`` gave no usable feedback (the system failed, the hit was not seen).

        The trial is counted (``counters["failed_trials"]``) and kept in :attr:`failures`, but no
        feedback enters the learner's model. A learner that would propose the same θ again
        moves away from it instead (ARCHER's tie-break treats a failed θ as a repeat).
        """
        theta_arr = vector(theta, "theta", size=self.theta0.size)
        self._failures.append(theta_arr.copy())
        self._count("failed_trials")
        self._observe_failure(theta_arr)

    @property
    def failures(self) -> Array:
        """The θ of every failed trial, in order, shape ``(k, d)``."""
        return np.array(self._failures).reshape(-1, self.theta0.size)

    @property
    def best(self) -> Best | None:
        """The told trial closest to the target, or ``None`` before the first ``tell``."""
        if not self._thetas:
            return None
        i = int(np.argmin(self._distances))
        return Best(self._thetas[i].copy(), self._feedback[i].copy(), self._distances[i], i + 1)

    @property
    def history(self) -> History:
        """All trials told so far."""
        d, m = self.theta0.size, 0 if self.target is None else self.target.size
        if not self._thetas:
            return History(np.empty((0, d)), np.empty((0, m)))
        return History(self._thetas.array.copy(), self._feedback.array.copy())

    @property
    def n_told(self) -> int:
        """How many trials have been told."""
        return len(self._thetas)

    # ------------------------------------------------------------------ aiming anew
    def retarget(self, new_target: ArrayLike) -> None:
        """Aim at ``new_target`` from the next trial on, keeping every trial and the model.

        The distances and :attr:`best` are recomputed against the new target; what the learner
        learned about the system (its local model) stays. Counted in ``counters["retargets"]``.

        Raises:
            ValueError: ``new_target`` is not finite or not of the feedback's size (nothing
                changes).
            TypeError: the learner's state depends on the old target (:attr:`reuses_history`).
        """
        self._require_history_model("retargeted")
        size = None if self.target is None else self.target.size
        target = vector(new_target, "new_target", size=size)
        distances = [_distance(fb, target, "new_target") for fb in self._feedback]
        self.target = target.copy()
        self._distances = TrialColumn(distances)
        self._count("retargets")
        self._retargeted()

    @classmethod
    def from_history(
        cls: type[L],
        thetas: ArrayLike,
        feedback: ArrayLike,
        target: ArrayLike | None = None,
        *,
        theta0: ArrayLike | None = None,
        seed: SeedLike = None,
        **kwargs: Any,
    ) -> L:
        """A new learner that starts from an earlier session's trials (marked :attr:`n_prior`).

        Args:
            thetas: the old trials' θ, shape ``(n, d)``.
            feedback: their feedback, shape ``(n, m)``.
            target: the new target r_T; default zeros.
            theta0: the new start; default the old trial closest to ``target``.
            seed: the new learner's seed.
            **kwargs: the learner's hyper-parameters (or ``config=``).

        Raises:
            ValueError: the arrays are not finite, not 2-D, of different lengths, or the target
                does not match the feedback's size.
            TypeError: the learner cannot use old trials (:attr:`reuses_history`).
        """
        cls._require_history_model("started from old trials")
        old_thetas, old_feedback = (
            _trial_matrix(thetas, "thetas"),
            _trial_matrix(feedback, "feedback"),
        )
        if old_thetas.shape[0] != old_feedback.shape[0]:
            raise ValueError(
                f"thetas has {old_thetas.shape[0]} rows but feedback has {old_feedback.shape[0]}"
            )
        m = old_feedback.shape[1]
        goal = np.zeros(m) if target is None else vector(target, "target", size=m)
        distances = [_distance(fb, goal, "target") for fb in old_feedback]
        start = old_thetas[int(np.argmin(distances))] if theta0 is None else theta0
        learner = cls(start, goal, seed=seed, **kwargs)
        if old_thetas.shape[1] != learner.theta0.size:
            raise ValueError(
                f"thetas has {old_thetas.shape[1]} columns but theta0 has {learner.theta0.size}"
            )
        learner._thetas = TrialColumn(old_thetas)
        learner._feedback = TrialColumn(old_feedback)
        learner._distances = TrialColumn(distances)
        learner.n_prior = len(distances)
        learner._retargeted()
        return learner

    @classmethod
    def _require_history_model(cls, what: str) -> None:
        if not cls.reuses_history:
            raise TypeError(
                f"learner {cls.name!r} cannot be {what}: its state is not a function of its "
                "trials alone; start a new one instead"
            )

    # ------------------------------------------------------------------ state
    def state_dict(self, *, history: bool = True) -> dict[str, Any]:
        """Everything needed to continue exactly: config, θ₀, target, history, counters, RNG.

        Plain Python values only (lists, floats, ints, strings), so it can be stored as JSON.
        With ``history=False`` the told trials (``thetas``, ``feedback``) are left out, for a
        store that keeps them elsewhere and puts them back before :meth:`from_state`.
        """
        state = {
            "learner": self.name,
            "config": dataclasses.asdict(self.config),
            "theta0": self.theta0.tolist(),
            "target": None if self.target is None else self.target.tolist(),
            "failures": [t.tolist() for t in self._failures],
            "counters": dict(self.counters),
            "n_prior": self.n_prior,
            "rng": self.rng.bit_generator.state,
            "extra": self._extra_state(),
        }
        if history:
            state["thetas"] = self._thetas.array.tolist()
            state["feedback"] = self._feedback.array.tolist()
        return state

    @classmethod
    def from_state(cls: type[L], state: dict[str, Any], **kwargs: Any) -> L:
        """Rebuild a learner from :meth:`state_dict`; its next ``ask`` is bit-identical.

        ``kwargs`` go to the constructor for what a state cannot hold (a custom ``reward``).
        """
        if state.get("learner") != cls.name:
            raise ValueError(f"state is for learner {state.get('learner')!r}, not {cls.name!r}")
        config = cls.Config(**frozen_fields(state["config"]))
        learner = cls(state["theta0"], state["target"], config=config, **kwargs)
        rng_state = state["rng"]
        bit_generator = getattr(np.random, rng_state["bit_generator"])()
        bit_generator.state = rng_state
        learner.rng = np.random.Generator(bit_generator)
        if len(state["thetas"]):  # one array each, then rows: a long history loads in one go
            thetas = np.array(state["thetas"], dtype=float)
            feedback = np.array(state["feedback"], dtype=float)
            if thetas.shape[0] != feedback.shape[0]:
                raise ValueError(
                    f"state has {thetas.shape[0]} thetas but {feedback.shape[0]} feedback rows"
                )
            goal = learner.target if learner.target is not None else np.zeros(feedback.shape[1])
            learner._thetas = TrialColumn(thetas)
            learner._feedback = TrialColumn(feedback)
            learner._distances = TrialColumn(row_norms(feedback - goal))
        learner._failures = [np.array(t, dtype=float) for t in state.get("failures", [])]
        learner.counters = dict(state["counters"])
        learner.n_prior = int(state.get("n_prior", 0))
        learner._load_extra_state(state["extra"])
        return learner

    # ------------------------------------------------------------------ for subclasses
    @abstractmethod
    def _propose(self) -> Array:
        """The next θ (shape ``(d,)``)."""

    def _propose_batch(self, n: int) -> Array:
        return np.stack([self._propose() for _ in range(n)])

    def _observe(self, theta: Array, feedback: Array) -> None:  # noqa: B027 - optional hook
        """Update internal state after a trial (default: nothing beyond the history)."""

    def _observe_failure(self, theta: Array) -> None:  # noqa: B027 - optional hook
        """Update internal state after a failed trial (default: nothing)."""

    def _retargeted(self) -> None:  # noqa: B027 - optional hook
        """Update what depends on the target, after :meth:`retarget` or after
        :meth:`from_history` loaded trials (default: nothing; the distances and ``best`` are
        already recomputed)."""

    def _extra_state(self) -> dict[str, Any]:
        return {}

    def _load_extra_state(self, extra: dict[str, Any]) -> None:  # noqa: B027 - optional hook
        """Restore what :meth:`_extra_state` saved."""

    def _count(self, event: str) -> None:
        self.counters[event] = self.counters.get(event, 0) + 1


class ScalarLearner(Learner):
    """A learner that ranks trials by a scalar return, ``reward(feedback, target) -> float``.

    It receives the same vector feedback as every learner and reduces it itself; the default is
    the paper's R = exp(−‖r − r_T‖) [CE Eq. 1], and any callable can replace it.
    """

    def __init__(
        self,
        theta0: ArrayLike,
        target: ArrayLike | None = None,
        *,
        seed: SeedLike = None,
        reward: RewardFn = exp_distance_reward,
        config: Any = None,
        **options: Any,
    ) -> None:
        super().__init__(theta0, target, seed=seed, config=config, **options)
        if not callable(reward):
            raise TypeError(f"reward must be callable, got {reward!r}")
        self.reward = reward

    def _return(self, feedback: Array) -> float:
        """The scalar return of ``feedback``; a non-finite value raises ``ValueError``."""
        assert self.target is not None  # set by the first tell
        value = float(self.reward(feedback, self.target))
        if not np.isfinite(value):
            raise ValueError(f"reward must return a finite number, got {value!r}")
        return value


def _distance(feedback: Array, target: Array, name: str) -> float:
    """‖feedback − target‖; ``ValueError`` naming ``name`` if it overflows."""
    distance = float(np.linalg.norm(feedback - target))
    if not np.isfinite(distance):
        raise ValueError(f"{name} {brief(target)} is too far: its distance to a hit overflows")
    return distance


def _trial_matrix(value: ArrayLike, name: str) -> Array:
    """A finite 2-D array with at least one row, naming ``name``."""
    arr = finite_array(value, name)
    if arr.ndim != 2 or arr.shape[0] == 0 or arr.shape[1] == 0:
        raise ValueError(
            f"{name} must be a non-empty 2-D array (one row per trial), got {arr.shape}"
        )
    return arr


def frozen_fields(config: dict[str, Any]) -> dict[str, Any]:
    """JSON turns tuples into lists; frozen configs want tuples back."""
    return {k: tuple(v) if isinstance(v, list) else v for k, v in config.items()}
