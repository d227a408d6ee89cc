"""Summary statistics of many sessions: first hits, their median and 90th percentile, curves."""

from __future__ import annotations

from typing import Any

import numpy as np

from archer._validation import Array


def first_hits(distances: Array, radius: float) -> Array:
    """1-based trial of the first distance below ``radius`` per session (rows); ``inf`` if none."""
    hit = distances < radius
    return np.where(hit.any(axis=1), hit.argmax(axis=1) + 1.0, np.inf)


def quantile_or_none(values: Array, q: float) -> float | None:
    """The ``q`` quantile taken as an observed value (inverted CDF); ``None`` if it is unsolved.

    Sessions that never hit count as ``inf``, so a median is ``None`` when half never hit.
    """
    value = float(np.quantile(values, q, method="inverted_cdf"))
    return value if np.isfinite(value) else None


def summarise_learner(distances: Array, radius: float) -> dict[str, Any]:
    """Statistics of one learner's sessions, ``distances`` of shape (sessions, trials).

    Returns first hits (``None`` where a session never hit), their median and 90th percentile
    (observed values, see :func:`quantile_or_none`), the fraction of sessions that hit within
    the budget, and the per-trial mean and standard deviation of the distance across sessions.
    """
    hits = first_hits(distances, radius)
    return {
        "first_hits": [int(h) if np.isfinite(h) else None for h in hits],
        "median_first_hit": quantile_or_none(hits, 0.5),
        "p90_first_hit": quantile_or_none(hits, 0.9),
        "solved_fraction": float(np.isfinite(hits).mean()),
        "mean_curve": distances.mean(axis=0).tolist(),
        "std_curve": distances.std(axis=0).tolist(),
    }


def speedup(slow: dict[str, Any], fast: dict[str, Any]) -> float | None:
    """Ratio of median first hits, ``slow / fast``; ``None`` when either median is unsolved."""
    a, b = slow["median_first_hit"], fast["median_first_hit"]
    return None if a is None or b is None else a / b
