"""Smooth maps R^d → R^m with fewer, as many and more outputs than inputs, and a badly scaled θ.

r(θ) = A tanh(θ) + 0.3 B sin(θ) + 0.1 (θ·θ) 1 − b with fixed random A, B (seeded) and b
chosen so that the target is reached at a known θ* (m ≤ d), or (m > d) b = r-values of a
perturbed model so that the least residual is not zero: a model fit that cannot be exact,
whose f_L is found once by scipy's least squares to high accuracy.
"""

from __future__ import annotations

import numpy as np

from archer._validation import Array
from archer.tasks.general.base import ResidualTask


def _map(d: int, m: int, seed: int) -> tuple[Array, Array]:
    rng = np.random.default_rng(seed)
    return rng.standard_normal((m, d)) / np.sqrt(d), rng.standard_normal((m, d)) / np.sqrt(d)


def smooth_map(
    d: int, m: int, seed: int = 0, scales: tuple[float, ...] | None = None
) -> ResidualTask:
    """The map of the module docstring; ``scales`` D makes θ badly scaled: r(θ) = g(θ / D)."""
    a, b_mat = _map(d, m, seed)
    scale = np.ones(d) if scales is None else np.array(scales, dtype=float)

    def core(x: Array) -> Array:
        return np.tanh(x) @ a.T + 0.3 * np.sin(x) @ b_mat.T + 0.1 * np.sum(x**2, 1)[:, None]

    solution = np.random.default_rng(seed + 1).uniform(-0.8, 0.8, d)
    offset = core(solution[None, :])[0]
    if m > d:  # not reachable: perturb the data the model must fit
        offset = offset + 0.3 * np.random.default_rng(seed + 2).standard_normal(m)
    start = tuple((scale * (solution + 0.7)).tolist())
    name = f"map{d}x{m}" + ("_scaled" if scales is not None else "")

    def residual(theta: Array) -> Array:
        return core(theta / scale) - offset

    f_least = 0.0
    if m > d:
        # imported here: scipy.optimize adds a second to every start of `archer`
        from scipy.optimize import least_squares

        fit = least_squares(
            lambda x: residual(x[None, :])[0], np.array(start), xtol=1e-15, ftol=1e-15, gtol=1e-15
        )
        f_least = float(2 * fit.cost)
    return ResidualTask(name, residual, start, f_least=f_least)
