"""What the peer adapters share: optional imports that name their extra, and restore-by-replay.

pycma and DFO-LS keep their state in objects that are not plain data (and DFO-LS keeps it on a
worker thread's stack), so an adapter's :meth:`~archer.learners.base.Learner.state_dict` holds
the RNG state at construction plus the told history, and :meth:`ReplayLearner.from_state`
rebuilds the learner by replaying that history through ``ask``/``tell``. The peers are
deterministic given their RNG and their feedback, so the replay asks exactly the recorded θ
(checked bit for bit) and ends in exactly the saved RNG state; the next ``ask`` is then
bit-identical to the original's. Pickle goes through the same path.
"""

from __future__ import annotations

import copy
import importlib
from types import ModuleType
from typing import Any, TypeVar

import numpy as np
from numpy.typing import ArrayLike

from archer._validation import SeedLike, brief, short
from archer.learners.base import Learner, frozen_fields

R = TypeVar("R", bound="ReplayLearner")


def require(module: str, package: str, extra: str, user: str) -> ModuleType:
    """Import an optional dependency or fail with a message that says how to install it.

    Args:
        module: the import name (``"cma"``).
        package: the distribution name (``"cma"``, ``"DFO-LS"``).
        extra: the archer extra that installs it (``"peers"``).
        user: who needs it, for the message (``"CMAES"``).

    Raises:
        ImportError: naming the package and the extra.
    """
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise ImportError(
            f"{user} needs the optional package {package!r}, which is not installed: "
            f'pip install "archer[{extra}]"'
        ) from exc


class ReplayLearner(Learner):
    """A learner whose state is restored by replaying its history (module docstring)."""

    def __init__(
        self,
        theta0: ArrayLike,
        target: ArrayLike | None = None,
        *,
        seed: SeedLike = None,
        config: Any = None,
        **options: Any,
    ) -> None:
        super().__init__(theta0, target, seed=seed, config=config, **options)
        self._rng_start = copy.deepcopy(self.rng.bit_generator.state)

    def _extra_state(self) -> dict[str, Any]:
        return {"rng_start": self._rng_start}

    @classmethod
    def from_state(cls: type[R], state: dict[str, Any], **kwargs: Any) -> R:
        """Rebuild the learner by replaying the stored trials; check it lands in the same state."""
        if state.get("learner") != cls.name:
            raise ValueError(f"state is for learner {state.get('learner')!r}, not {cls.name!r}")
        start = state["extra"]["rng_start"]
        bit_generator = getattr(np.random, start["bit_generator"])()
        bit_generator.state = start
        config = cls.Config(**frozen_fields(state["config"]))
        learner = cls(
            state["theta0"],
            state["target"],
            seed=np.random.Generator(bit_generator),
            config=config,
            **kwargs,
        )
        for i, (theta, fb) in enumerate(zip(state["thetas"], state["feedback"], strict=True)):
            asked = learner.ask()
            if not np.array_equal(asked, np.asarray(theta, dtype=float)):
                raise ValueError(
                    f"replaying {cls.name}: trial {i + 1} asked {brief(asked)}, the state "
                    f"recorded {short(theta)}; the state does not come from this learner and config"
                )
            learner.tell(theta, fb)
        if learner.rng.bit_generator.state != state["rng"]:
            raise ValueError(f"replaying {cls.name} did not reproduce the saved RNG state")
        return learner

    def __reduce__(self) -> tuple[Any, ...]:
        return (_restore, (type(self), self.state_dict(), self._restore_kwargs()))

    def _restore_kwargs(self) -> dict[str, Any]:
        """Constructor arguments a state cannot hold (e.g. ``reward``), for pickle."""
        return {}


class SequentialReplayLearner(ReplayLearner):
    """A replayed peer whose library proposes one θ at a time and must hear about that θ.

    Subclasses set ``label`` (the library's name in messages) and ``_pending`` (the θ asked
    last, ``None`` once told).
    """

    label: str
    _pending: Any = None

    def _propose_batch(self, n: int) -> Any:
        raise ValueError(f"{self.label} proposes one θ at a time; got ask({n})")

    def tell(self, theta: ArrayLike, feedback: ArrayLike) -> None:
        """Record a trial; it must be the θ this learner asked last."""
        if self._pending is None or not np.array_equal(np.asarray(theta, float), self._pending):
            raise ValueError(
                f"{self.label} must be told the θ it asked last; expected "
                f"{None if self._pending is None else brief(self._pending)}, got {short(theta)}"
            )
        super().tell(theta, feedback)


def _restore(cls: type[ReplayLearner], state: dict[str, Any], kwargs: dict[str, Any]) -> Any:
    return cls.from_state(state, **kwargs)
