"""Forgetting for a system that drifts or jumps: a change detector on the model's offsets.

A vector learner models the hit as r ≈ a + J θ. When the system changes (a bow that loses speed,
a wind that turns, a face moved to another distance), the offset of each trial,

    z_i = r_i − J θ_i,

stops being one constant plus noise, while J, how θ moves the hit, changes far less. The learner
keeps the trials since the last change it can detect, and forgets the older ones:

1. :func:`model_offsets`: z_i for every trial under a linear map J.
2. :func:`split_statistics`: for every split of the trials into an older part (at least
   ``min_reference`` trials) and a recent part, the generalised likelihood-ratio statistic of a
   shift in the mean of z (Gaussian noise of known variance; Basseville & Nikiforov 1993, §2.2):

       T_s = s (n − s) / n · ‖z̄_recent − z̄_older‖² / σ̂²,

   with σ̂² the noise variance per component from the median squared successive difference
   (von Neumann 1941's successive differences, with the median for the mean), which neither a
   jump nor a slow trend inflates.
3. :func:`memory_start`: if max_s T_s exceeds the χ²_m quantile at level α / (number of splits)
   (a Bonferroni bound on the maximum), the trials before the best split are forgotten and the
   test is repeated on the rest, the adaptive window of ADWIN (Bifet & Gavaldà 2007). A split
   that would leave k < ``min_reference`` recent trials needs ``min_reference / k`` times the
   evidence, so a few noisy trials cannot make up the whole memory on their own.

:func:`stale_trials` runs the test on the offsets under a J fitted to the trials themselves
(:func:`refitted_offsets`): a probe in a direction the learner had not yet explored does not
shift them, a change of the system does.

On a stationary system the offsets are one mean plus noise: with probability about 1 − α
nothing is forgotten, so there is no switch for the user to set. A sudden change is forgotten at
the first trial after it; a slow drift keeps a window whose lag and noise balance.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from archer._validation import Array

MIN_REFERENCE = 5
"""The fewest trials the older part of a split may have [ours]: a change is detected at the
first trial after it, once five trials describe the system before it."""


def model_offsets(thetas: Array, feedback: Array, jacobian: Array) -> Array:
    """The offsets z_i = r_i − J θ_i of the trials under the linear model J, shape ``(n, m)``."""
    offsets: Array = feedback - thetas @ jacobian.T
    return offsets


def refitted_offsets(thetas: Array, feedback: Array) -> Array:
    """The offsets under the least-squares affine fit r ≈ a + J θ of these trials themselves.

    A trial in a direction the learner's J had not explored (a probe) shifts the offsets under
    that J but not under a J fitted to it; a change of the system in time shifts both.
    """
    design = np.column_stack([np.ones(len(thetas)), thetas])
    coef, *_ = np.linalg.lstsq(design, feedback, rcond=None)
    jacobian = np.asarray(coef[1:].T, dtype=float)
    return model_offsets(thetas, feedback, jacobian)


def stale_trials(thetas: Array, feedback: Array, alpha: float) -> int:
    """How many of the oldest trials to forget: :func:`memory_start` of the offsets under a J
    fitted to the trials themselves (:func:`refitted_offsets`)."""
    return memory_start(refitted_offsets(thetas, feedback), alpha)


def noise_variance(offsets: Array) -> float:
    """σ̂², the noise variance per component, from the median successive difference.

    For z_i = μ + σ ε_i, ‖z_{i+1} − z_i‖² is 2σ² times a χ²_m variable, so
    σ̂² = median ‖z_{i+1} − z_i‖² / (2 · median χ²_m) (von Neumann's successive differences,
    with the median for the mean): a single jump or a slow trend barely moves it.
    """
    m = offsets.shape[1]
    steps = np.sum(np.diff(offsets, axis=0) ** 2, axis=1)
    return float(np.median(steps)) / (2 * _chi2_median(m)) if steps.size else 0.0


def split_statistics(
    offsets: Array, min_reference: int = MIN_REFERENCE
) -> tuple[NDArray[np.intp], Array]:
    """The statistic T_s of a mean shift after trial s, for s = ``min_reference`` … n − 1.

    T_s = s (n − s) / n · ‖z̄_{s:} − z̄_{:s}‖² / σ̂², σ̂² from :func:`noise_variance` (at least
    the rounding error of the offsets). Under no change and Gaussian noise each T_s is a χ²_m
    variable.

    Returns:
        ``(splits, statistics)``, both of shape ``(k,)``; empty if n ≤ ``min_reference``.
    """
    n, m = offsets.shape
    splits = np.arange(max(min_reference, 1), n)
    if splits.size == 0:
        return splits, np.empty(0)
    sums = np.vstack([np.zeros(m), np.cumsum(offsets, axis=0)])
    older = sums[splits] / splits[:, None]
    recent = (sums[n] - sums[splits]) / (n - splits)[:, None]
    shift = splits * (n - splits) / n * np.sum((recent - older) ** 2, axis=1)
    # offsets that repeat exactly (a converged noise-free session) have σ̂² = 0: rounding error
    # of their size stands in for the noise, so the largest shift still marks the change
    floor = (np.finfo(float).eps * (1.0 + float(np.max(np.abs(offsets))))) ** 2
    stats: Array = shift / max(noise_variance(offsets), floor)
    return splits, stats


@lru_cache(maxsize=16)
def _chi2_median(size: int) -> float:
    # imported here: scipy.stats adds a second to every start of `archer`
    from scipy.stats import chi2

    return float(chi2.median(size))


@lru_cache(maxsize=4096)
def change_threshold(size: int, splits: int, alpha: float) -> float:
    """The χ²_size quantile at level α / ``splits``: a bound for the largest of ``splits``
    statistics under no change (Bonferroni)."""
    from scipy.stats import chi2

    return float(chi2.isf(alpha / splits, size))


def memory_start(offsets: Array, alpha: float, min_reference: int = MIN_REFERENCE) -> int:
    """The first trial to keep: every trial before it is older than a detected change.

    Repeats :func:`split_statistics` on the trials not yet forgotten until no split exceeds
    :func:`change_threshold` (module docstring, step 3).

    Args:
        offsets: z_i of every trial in order, shape ``(n, m)`` (:func:`model_offsets`).
        alpha: the false-alarm level of each test; 0 never forgets.
        min_reference: the fewest trials the older part of a split may have.

    Returns:
        An index in ``0 … n − 1``; 0 when nothing is forgotten.
    """
    start = 0
    if alpha <= 0:
        return start
    while True:
        splits, stats = split_statistics(offsets[start:], min_reference)
        if splits.size == 0:
            return start
        recent = offsets.shape[0] - start - splits
        # a split that leaves k < min_reference recent trials needs min_reference / k times the
        # evidence: a jump far beyond the noise is forgotten at once, a modest one once confirmed
        margin = stats / np.maximum(1.0, min_reference / recent)
        best = int(np.argmax(margin))
        if margin[best] <= change_threshold(offsets.shape[1], splits.size, alpha):
            return start
        start += int(splits[best])
