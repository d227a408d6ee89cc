"""Input checks shared by tasks, learners and experiments.

Every check raises a ``ValueError`` (or ``TypeError``) that names the offending argument and
shows the bad value, so that a NaN never travels silently into the maths.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]
SeedLike = int | np.random.Generator | np.random.SeedSequence | None
T = TypeVar("T")


def as_rng(seed: SeedLike) -> np.random.Generator:
    """Return a ``numpy.random.Generator`` for ``seed`` without touching the global RNG.

    An existing ``Generator`` is used as it is (shared, not copied).
    """
    if isinstance(seed, np.random.Generator):
        return seed
    if isinstance(seed, bool) or not (
        seed is None or isinstance(seed, int | np.integer | np.random.SeedSequence)
    ):
        raise TypeError(
            f"seed must be an int, a numpy Generator, a SeedSequence or None, got {seed!r}"
        )
    if isinstance(seed, int | np.integer) and seed < 0:
        raise ValueError(f"seed must be non-negative, got {seed}")
    return np.random.default_rng(seed)


def finite_array(value: ArrayLike, name: str) -> Array:
    """Convert ``value`` to a float array and reject NaN or infinity, naming ``name``."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be numeric, got {value!r}") from exc
    if not np.all(np.isfinite(arr)):
        bad = arr[~np.isfinite(arr)].ravel()[0]
        raise ValueError(f"{name} contains a non-finite value ({bad}): {brief(arr)}")
    return arr


def vector(value: ArrayLike, name: str, size: int | None = None) -> Array:
    """A finite 1-D float vector, optionally of a given ``size``."""
    arr = finite_array(value, name)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be a 1-D vector, got shape {arr.shape}")
    if arr.size == 0:
        raise ValueError(f"{name} must not be empty")
    if size is not None and arr.size != size:
        raise ValueError(f"{name} must have {size} components, got {arr.size}: {brief(arr)}")
    return arr


def positive(value: float, name: str, *, allow_zero: bool = False) -> None:
    """Reject NaN, infinity and values that are not strictly positive (or non-negative)."""
    if not np.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        want = "non-negative" if allow_zero else "positive"
        raise ValueError(f"{name} must be a finite {want} number, got {value!r}")


def at_least(value: int, minimum: int, name: str) -> None:
    """Reject integers below ``minimum`` (and non-integers)."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be at least {minimum}, got {value}")


def new_name(name: Any, table: Mapping[str, Any], what: str, replace: bool) -> None:
    """Check a name about to be registered in ``table`` (the learner registry, the task presets)."""
    if not isinstance(name, str) or not name.strip() or name != name.strip():
        raise ValueError(f"a {what} name must be a non-empty string without spaces, got {name!r}")
    if name in table and not replace:
        raise ValueError(f"{what} {name!r} is already registered (pass replace=True)")


def lookup(table: Mapping[str, T], name: Any, what: str) -> T:
    """``table[name]``, or a ``ValueError`` that lists the registered names."""
    if not isinstance(name, str) or name not in table:
        raise ValueError(f"unknown {what} {name!r}; choose one of {', '.join(table)}")
    return table[name]


def brief(arr: Any) -> str:
    """A short text of an array for error messages: at most 8 entries, 4 digits."""
    return np.array2string(np.asarray(arr), precision=4, threshold=8)


def short(value: Any, limit: int = 8) -> str:
    """``repr(value)`` for a message: a long list, tuple or array shows at most ``limit``
    entries (:func:`brief`), and any text at most 200 characters."""
    if isinstance(value, list | tuple | np.ndarray) and len(value) > limit:
        try:
            return brief(np.asarray(value, dtype=float))
        except (TypeError, ValueError):
            return repr(list(value[:limit]))[:-1] + f", … ({len(value)} entries)]"
    text = repr(value)
    return text if len(text) <= 200 else text[:200] + "…"
