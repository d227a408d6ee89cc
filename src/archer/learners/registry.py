"""The learner registry: every learner by name, the named variants, and the user's own.

One table, used by every command, study, sweep, session journal and :func:`archer.optimize`.
An entry is a learner class plus fixed hyper-parameters, so a *variant* (a learner with other
defaults, like Nevergrad's ``ParametrizedOnePlusOne(...)`` instances) is an entry too::

    from archer.learners.registry import register_learner
    register_learner("archer_n5", ARCHER, description="ARCHER with N = 5", n_best=5)
    register_learner("mine", MyLearner)            # any Learner subclass

A registered learner runs in parallel sweeps too: a worker process receives the entry itself,
and the class travels by its import path (a class defined in a script's ``__main__`` is sent
by value). A class that a worker cannot import fails with an error naming the import path.
"""

from __future__ import annotations

import importlib
import importlib.util
from dataclasses import dataclass
from typing import Any

from numpy.typing import ArrayLike

from archer._validation import SeedLike, lookup, new_name
from archer.learners.archer import ARCHER
from archer.learners.base import Learner
from archer.learners.options import make_config
from archer.learners.peers import CMAES, DFOLS
from archer.learners.pibb import PIBB
from archer.learners.power import PoWER
from archer.learners.random_search import RandomSearch
from archer.learners.robust import RobustARCHER


@dataclass(frozen=True)
class LearnerEntry:
    """One registered learner.

    Attributes:
        name: the name commands, configs and journals use.
        cls: the :class:`Learner` subclass.
        fixed: hyper-parameters this entry sets, as ``(key, value)`` pairs; call-time options
            override them.
        description: one line for tables and ``--help``.
        requires: ``(import name, archer extra)`` of an optional package it needs, or ``None``.
    """

    name: str
    cls: type[Learner]
    fixed: tuple[tuple[str, Any], ...] = ()
    description: str = ""
    requires: tuple[str, str] | None = None

    @property
    def options(self) -> dict[str, Any]:
        """The fixed hyper-parameters as a dict."""
        return dict(self.fixed)

    @property
    def available(self) -> bool:
        """Whether the optional package it needs (if any) is installed."""
        return self.requires is None or importlib.util.find_spec(self.requires[0]) is not None

    @property
    def import_path(self) -> str:
        """``module:QualName`` of the class."""
        return f"{self.cls.__module__}:{self.cls.__qualname__}"

    @property
    def batched(self) -> bool:
        """Whether the class has its own batched runner (``run_batch``, e.g. ARCHER, PoWER).

        Only a class that defines ``run_batch`` itself counts: a subclass that changes the rule
        would otherwise inherit a runner of its parent's rule.
        """
        return "run_batch" in vars(self.cls)

    def build(
        self,
        theta0: ArrayLike,
        target: ArrayLike | None = None,
        *,
        seed: SeedLike = None,
        **options: Any,
    ) -> Learner:
        """The learner, with the entry's hyper-parameters overridden by ``options``."""
        return self.cls(theta0, target, seed=seed, **{**self.options, **options})


_ENTRIES: dict[str, LearnerEntry] = {}


def register_learner(
    name: str,
    cls: type[Learner],
    *,
    description: str = "",
    requires: tuple[str, str] | None = None,
    replace: bool = False,
    **options: Any,
) -> LearnerEntry:
    """Register ``cls`` (with ``options`` as fixed hyper-parameters) under ``name``.

    Args:
        name: a non-empty name, not yet registered unless ``replace``.
        cls: a :class:`Learner` subclass.
        description: one line for tables.
        requires: ``(import name, extra)`` of an optional package the class needs.
        replace: allow replacing an existing entry.
        **options: hyper-parameters of the variant; they are checked now, by building the
            class's config.

    Returns:
        The new entry.
    """
    new_name(name, _ENTRIES, "learner", replace)
    if not (isinstance(cls, type) and issubclass(cls, Learner)):
        raise TypeError(f"learner {name!r} must be a Learner subclass, got {cls!r}")
    make_config(cls.Config, options)  # a bad option fails here, naming the field
    entry = LearnerEntry(name, cls, tuple(sorted(options.items())), description, requires)
    _ENTRIES[name] = entry
    return entry


def learner_entry(name: str) -> LearnerEntry:
    """The entry called ``name``; ``ValueError`` listing the registered names otherwise."""
    return lookup(_ENTRIES, name, "learner")


def learner_names() -> list[str]:
    """Every registered name, shipped ones first, in registration order."""
    return list(_ENTRIES)


def make_learner(
    name: str,
    theta0: ArrayLike,
    target: ArrayLike | None = None,
    *,
    seed: SeedLike = None,
    **options: Any,
) -> Learner:
    """Build the learner registered as ``name``, its hyper-parameters given as keywords."""
    return learner_entry(name).build(theta0, target, seed=seed, **options)


def learner_class(name: str, import_path: str | None = None) -> type[Learner]:
    """The class whose ``Learner.name`` is ``name`` (for rebuilding a stored state).

    Looks in the registry, then imports ``import_path`` (``module:QualName``) if given.
    """
    for entry in _ENTRIES.values():
        if entry.cls.name == name:
            return entry.cls
    if import_path is not None:
        cls = import_class(import_path)
        if getattr(cls, "name", None) == name:
            return cls
    raise ValueError(
        f"no registered learner class is called {name!r}"
        + (f" and {import_path!r} does not define it" if import_path else "")
        + "; register it with archer.learners.registry.register_learner"
    )


def import_class(path: str) -> type[Learner]:
    """Import ``module:QualName``; a clear ``ValueError`` if it cannot be found."""
    module_name, _, qualname = path.partition(":")
    try:
        obj: Any = importlib.import_module(module_name)
        for part in qualname.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as exc:
        raise ValueError(
            f"cannot import learner class {path!r} ({exc}); define it in a module that can be "
            "imported (not in __main__ or inside a function)"
        ) from exc
    if not (isinstance(obj, type) and issubclass(obj, Learner)):
        raise ValueError(f"{path!r} is not a Learner subclass")
    return obj


for _cls, _description, _requires in (
    (ARCHER, "ARCHER, the paper's rule [CE §3.2], with a tie-break", None),
    (RobustARCHER, "ARCHER with a simplex warm-up, noise-aware fit and trust region", None),
    (PoWER, "PoWER, EM policy search on exp(−distance) [CE §3.1]", None),
    (CMAES, "CMA-ES (pycma) on exp(−distance)", ("cma", "peers")),
    (DFOLS, "DFO-LS, derivative-free Gauss–Newton on the feedback vector", ("dfols", "dfols")),
    (PIBB, "PI-BB, black-box path-integral policy improvement", None),
    (RandomSearch, "random search around the best trial", None),
):
    register_learner(_cls.name, _cls, description=_description, requires=_requires)
register_learner(
    "archer_plain",
    ARCHER,
    description="ARCHER exactly as published: no tie-break (stalls in a noise-free simulator)",
    tie_break=False,
)
