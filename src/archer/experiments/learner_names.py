"""Learner classes by name, so that a journal, :func:`archer.optimize` and the sweep registry
(experiments/registry.py) build them from one table."""

from __future__ import annotations

from typing import Any

from numpy.typing import ArrayLike

from archer._validation import SeedLike
from archer.learners import (
    ARCHER,
    CMAES,
    DFOLS,
    PIBB,
    Learner,
    PoWER,
    RandomSearch,
    RobustARCHER,
)

LEARNERS: dict[str, type[Learner]] = {
    cls.name: cls for cls in (ARCHER, PoWER, RobustARCHER, CMAES, DFOLS, PIBB, RandomSearch)
}
"""The shipped learners, by their ``name``; any other imported :class:`Learner` subclass with a
``name`` is found too (:func:`learner_class`), so a journal can hold a user's own learner."""


def _subclasses(cls: Any) -> list[Any]:
    """Every subclass of ``cls``, recursively."""
    out = []
    for sub in cls.__subclasses__():
        out += [sub, *_subclasses(sub)]
    return out


def learner_class(name: str) -> type[Learner]:
    """The learner class called ``name``: ``"archer"``, ``"power"`` or another imported learner."""
    known = dict(LEARNERS)
    for sub in _subclasses(Learner):
        known.setdefault(getattr(sub, "name", ""), sub)
    known.pop("", None)
    if not isinstance(name, str) or name not in known:
        raise ValueError(f"unknown learner {name!r}; choose one of {sorted(known)}")
    return known[name]


def build_learner(
    name: str,
    theta0: ArrayLike,
    target: ArrayLike | None = None,
    *,
    seed: SeedLike = None,
    **options: Any,
) -> Learner:
    """Build the learner called ``name`` with its hyper-parameters given as keywords."""
    return learner_class(name)(theta0, target, seed=seed, **options)
