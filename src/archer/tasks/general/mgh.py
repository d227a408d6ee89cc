"""Moré–Garbow–Hillstrom least-squares test problems (ACM TOMS 7, 1981) with their f_L.

Each problem is r(θ) (vectorised over rows of θ), the standard start x₀ and the least value
f_L = min ‖r‖² reported by [MGH81]; [MW09] use
the same problems for derivative-free data profiles.
"""

from __future__ import annotations

import numpy as np

from archer._validation import Array
from archer.tasks.general.base import ResidualTask


def _rosenbrock(x: Array) -> Array:
    return np.stack([10 * (x[:, 1] - x[:, 0] ** 2), 1 - x[:, 0]], 1)


def _freudenstein_roth(x: Array) -> Array:
    a, b = x[:, 0], x[:, 1]
    return np.stack([-13 + a + ((5 - b) * b - 2) * b, -29 + a + ((b + 1) * b - 14) * b], 1)


def _beale(x: Array) -> Array:
    a, b = x[:, :1], x[:, 1:]
    y = np.array([1.5, 2.25, 2.625])
    return y - a * (1 - b ** np.arange(1, 4))


def _jennrich_sampson(x: Array) -> Array:
    i = np.arange(1, 11)
    return 2 + 2 * i - (np.exp(np.outer(x[:, 0], i)) + np.exp(np.outer(x[:, 1], i)))


def _helical_valley(x: Array) -> Array:
    a, b, c = x[:, 0], x[:, 1], x[:, 2]
    # [MGH81]: θ = arctan(b / a) / 2π, plus ½ where a < 0: continuous across b = 0 on the
    # side of the start (−1, 0, 0), unlike arctan2's cut there; a = 0 takes arctan's ±¼ limit
    with np.errstate(divide="ignore", invalid="ignore"):
        turn = np.where(a == 0, 0.25 * np.sign(b), np.arctan(b / a) / (2 * np.pi))
    theta = turn + 0.5 * (a < 0)
    return np.stack([10 * (c - 10 * theta), 10 * (np.hypot(a, b) - 1), c], 1)


_BARD_Y = np.array(
    [0.14, 0.18, 0.22, 0.25, 0.29, 0.32, 0.35, 0.39, 0.37, 0.58, 0.73, 0.96, 1.34, 2.10, 4.39]
)


def _bard(x: Array) -> Array:
    u = np.arange(1, 16)
    v = 16 - u
    w = np.minimum(u, v)
    return _BARD_Y - (x[:, :1] + u / (x[:, 1:2] * v + x[:, 2:3] * w))


def _box3(x: Array) -> Array:
    t = 0.1 * np.arange(1, 11)
    return (
        np.exp(-np.outer(x[:, 0], t))
        - np.exp(-np.outer(x[:, 1], t))
        - x[:, 2:3] * (np.exp(-t) - np.exp(-10 * t))
    )


def _powell_singular(x: Array) -> Array:
    a, b, c, d = x.T
    return np.stack(
        [a + 10 * b, np.sqrt(5) * (c - d), (b - 2 * c) ** 2, np.sqrt(10) * (a - d) ** 2], 1
    )


def _wood(x: Array) -> Array:
    a, b, c, d = x.T
    return np.stack(
        [
            10 * (b - a**2),
            1 - a,
            np.sqrt(90) * (d - c**2),
            1 - c,
            np.sqrt(10) * (b + d - 2),
            (b - d) / np.sqrt(10),
        ],
        1,
    )


_KO_Y = np.array(
    [0.1957, 0.1947, 0.1735, 0.1600, 0.0844, 0.0627, 0.0456, 0.0342, 0.0323, 0.0235, 0.0246]
)
_KO_U = np.array([4.0, 2.0, 1.0, 0.5, 0.25, 0.167, 0.125, 0.1, 0.0833, 0.0714, 0.0625])


def _kowalik_osborne(x: Array) -> Array:
    a, b, c, d = (x[:, i : i + 1] for i in range(4))
    u = _KO_U
    return _KO_Y - a * (u**2 + b * u) / (u**2 + c * u + d)


def _brown_dennis(x: Array) -> Array:
    t = np.arange(1, 21) / 5
    a, b, c, d = (x[:, i : i + 1] for i in range(4))
    return (a + b * t - np.exp(t)) ** 2 + (c + d * np.sin(t) - np.cos(t)) ** 2


def _biggs_exp6(x: Array) -> Array:
    t = 0.1 * np.arange(1, 14)
    y = np.exp(-t) - 5 * np.exp(-10 * t) + 3 * np.exp(-4 * t)
    a = [x[:, i : i + 1] for i in range(6)]
    return a[2] * np.exp(-t * a[0]) - a[3] * np.exp(-t * a[1]) + a[5] * np.exp(-t * a[4]) - y


def _trigonometric(x: Array) -> Array:
    n = x.shape[1]
    i = np.arange(1, n + 1)
    return n - np.sum(np.cos(x), 1)[:, None] + i * (1 - np.cos(x)) - np.sin(x)


def _brown_badly_scaled(x: Array) -> Array:
    a, b = x[:, 0], x[:, 1]
    return np.stack([a - 1e6, b - 2e-6, a * b - 2], 1)


# fmt: off
_MEYER_Y = np.array([
    34780, 28610, 23650, 19630, 16370, 13720, 11540, 9744,
    8261, 7030, 6005, 5147, 4427, 3820, 3307, 2872,
], dtype=float)
# fmt: on


def _meyer(x: Array) -> Array:
    t = 45 + 5 * np.arange(1, 17)
    return x[:, :1] * np.exp(x[:, 1:2] / (t + x[:, 2:3])) - _MEYER_Y


# fmt: off
_OSBORNE1_Y = np.array([
    0.844, 0.908, 0.932, 0.936, 0.925, 0.908, 0.881, 0.850, 0.818, 0.784, 0.751,
    0.718, 0.685, 0.658, 0.628, 0.603, 0.580, 0.558, 0.538, 0.522, 0.506, 0.490,
    0.478, 0.467, 0.457, 0.448, 0.438, 0.431, 0.424, 0.420, 0.414, 0.411, 0.406,
])
# fmt: on


def _osborne1(x: Array) -> Array:
    t = 10 * np.arange(33)
    decay = x[:, 1:2] * np.exp(-t * x[:, 3:4]) + x[:, 2:3] * np.exp(-t * x[:, 4:5])
    return _OSBORNE1_Y - (x[:, :1] + decay)


def _extended_rosenbrock(x: Array) -> Array:
    odd, even = x[:, 0::2], x[:, 1::2]
    return np.concatenate([10 * (even - odd**2), 1 - odd], 1)


# fmt: off
_GAUSSIAN_Y = np.array([
    0.0009, 0.0044, 0.0175, 0.0540, 0.1295, 0.2420, 0.3521, 0.3989,
    0.3521, 0.2420, 0.1295, 0.0540, 0.0175, 0.0044, 0.0009,
])
# fmt: on


def _gaussian(x: Array) -> Array:
    t = (8 - np.arange(1, 16)) / 2
    return x[:, :1] * np.exp(-x[:, 1:2] * (t - x[:, 2:3]) ** 2 / 2) - _GAUSSIAN_Y


def _gulf(x: Array) -> Array:
    t = np.arange(1, 11) / 100  # m = 10 of the 3 to 100 that [MGH81] allow
    y = 25 + (-50 * np.log(t)) ** (2 / 3)
    return np.exp(-(np.abs(y - x[:, 1:2]) ** x[:, 2:3]) / x[:, :1]) - t


def _penalty1(x: Array) -> Array:
    return np.concatenate([np.sqrt(1e-5) * (x - 1), (x**2).sum(1, keepdims=True) - 0.25], 1)


def _variably_dimensioned(x: Array) -> Array:
    s = ((x - 1) * np.arange(1, x.shape[1] + 1)).sum(1, keepdims=True)
    return np.concatenate([x - 1, s, s**2], 1)


def _brown_almost_linear(x: Array) -> Array:
    linear = x[:, :-1] + x.sum(1, keepdims=True) - (x.shape[1] + 1)
    return np.concatenate([linear, np.prod(x, 1, keepdims=True) - 1], 1)


def _discrete_boundary_value(x: Array) -> Array:
    h = 1 / (x.shape[1] + 1)
    t = h * np.arange(1, x.shape[1] + 1)
    pad = np.pad(x, ((0, 0), (1, 1)))
    return 2 * x - pad[:, :-2] - pad[:, 2:] + h**2 * (x + t + 1) ** 3 / 2


def _broyden_tridiagonal(x: Array) -> Array:
    pad = np.pad(x, ((0, 0), (1, 1)))
    return (3 - 2 * x) * x - pad[:, :-2] - 2 * pad[:, 2:] + 1


def _broyden_banded(x: Array) -> Array:
    n = x.shape[1]
    band = np.zeros((n, n))  # J_i: max(1, i − 5) ≤ j ≤ min(n, i + 1), j ≠ i
    for i in range(n):
        band[i, max(0, i - 5) : min(n, i + 2)] = 1.0
        band[i, i] = 0.0
    return x * (2 + 5 * x**2) + 1 - (x * (1 + x)) @ band.T


def _linear_full_rank(x: Array) -> Array:
    m = 10
    mean = 2 * x.sum(1, keepdims=True) / m
    return np.concatenate([x - mean - 1, np.repeat(-mean - 1, m - x.shape[1], 1)], 1)


def _linear_rank1(x: Array) -> Array:
    s = (x * np.arange(1, x.shape[1] + 1)).sum(1, keepdims=True)
    return np.arange(1, 11) * s - 1  # m = 10


def _powell_badly_scaled(x: Array) -> Array:
    a, b = x[:, :1], x[:, 1:2]
    return np.concatenate([1e4 * a * b - 1, np.exp(-a) + np.exp(-b) - 1.0001], 1)


def _watson(x: Array) -> Array:
    t = (np.arange(1, 30) / 29)[:, None]  # (29, 1)
    powers = t ** np.arange(x.shape[1])  # t^(j − 1), j = 1..n
    slope = (powers[:, :-1] * np.arange(1, x.shape[1])) @ x[:, 1:].T  # Σ (j − 1) x_j t^(j − 2)
    value = powers @ x.T  # Σ x_j t^(j − 1)
    return np.concatenate([(slope - value**2 - 1).T, x[:, :1], x[:, 1:2] - x[:, :1] ** 2 - 1], 1)


def _chebyquad(x: Array) -> Array:
    n = x.shape[1]
    y = 2 * x - 1
    previous, current = np.ones_like(y), y
    out = []
    for i in range(1, n + 1):  # m = n: T_i of the shifted Chebyshev polynomials on [0, 1]
        exact = 0.0 if i % 2 else -1 / (i * i - 1)
        out.append(current.mean(1) - exact)
        previous, current = current, 2 * y * current - previous
    return np.stack(out, 1)


PROBLEMS: dict[str, tuple[object, tuple[float, ...], float]] = {
    "mgh_rosenbrock": (_rosenbrock, (-1.2, 1.0), 0.0),
    "mgh_freudenstein_roth": (_freudenstein_roth, (0.5, -2.0), 48.9842536792),
    "mgh_beale": (_beale, (1.0, 1.0), 0.0),
    "mgh_jennrich_sampson": (_jennrich_sampson, (0.3, 0.4), 124.362182),
    "mgh_helical_valley": (_helical_valley, (-1.0, 0.0, 0.0), 0.0),
    "mgh_bard": (_bard, (1.0, 1.0, 1.0), 8.21487e-3),
    "mgh_box3": (_box3, (0.0, 10.0, 20.0), 0.0),
    "mgh_powell_singular": (_powell_singular, (3.0, -1.0, 0.0, 1.0), 0.0),
    "mgh_wood": (_wood, (-3.0, -1.0, -3.0, -1.0), 0.0),
    "mgh_kowalik_osborne": (_kowalik_osborne, (0.25, 0.39, 0.415, 0.39), 3.07505e-4),
    "mgh_brown_dennis": (_brown_dennis, (25.0, 5.0, -5.0, -1.0), 85822.2),
    "mgh_biggs_exp6": (_biggs_exp6, (1.0, 2.0, 1.0, 1.0, 1.0, 1.0), 5.65565e-3),
    "mgh_trigonometric": (_trigonometric, tuple([0.2] * 5), 0.0),
    "mgh_ext_rosenbrock": (_extended_rosenbrock, (-1.2, 1.0) * 4, 0.0),
    # three more of the Moré–Wild set [MW09]: exponential and rational fits whose start lies
    # where a step of DFO-LS's default length overflows, and a badly scaled pair
    "mgh_brown_badly_scaled": (_brown_badly_scaled, (1.0, 1.0), 0.0),
    "mgh_meyer": (_meyer, (0.02, 4000.0, 250.0), 87.9458),
    "mgh_osborne1": (_osborne1, (0.5, 1.5, -1.0, 0.01, 0.02), 5.46489e-5),
}
"""name → (residual, x₀, f_L). The local minimum of Freudenstein–Roth (48.98) is the one
solvers from x₀ find, and is used as f_L, as Moré & Wild do with the best value any solver
found; Biggs EXP6's 5.66e-3 is likewise its local minimum (its global one is 0)."""


def _ramp(n: int) -> tuple[float, ...]:
    return tuple(float(j) / (n + 1) for j in range(1, n + 1))


HELD_OUT: dict[str, tuple[object, tuple[float, ...], float]] = {
    "mgh_gaussian": (_gaussian, (0.4, 1.0, 0.0), 1.12793e-8),
    "mgh_gulf": (_gulf, (5.0, 2.5, 0.15), 0.0),
    "mgh_penalty1": (_penalty1, (1.0, 2.0, 3.0, 4.0), 2.24997e-5),
    "mgh_variably_dimensioned6": (
        _variably_dimensioned,
        tuple(1 - j / 6 for j in range(1, 7)),
        0.0,
    ),
    "mgh_variably_dimensioned10": (
        _variably_dimensioned,
        tuple(1 - j / 10 for j in range(1, 11)),
        0.0,
    ),
    "mgh_brown_almost_linear5": (_brown_almost_linear, (0.5,) * 5, 0.0),
    "mgh_brown_almost_linear10": (_brown_almost_linear, (0.5,) * 10, 0.0),
    "mgh_discrete_boundary_value6": (
        _discrete_boundary_value,
        tuple(t * (t - 1) for t in _ramp(6)),
        0.0,
    ),
    "mgh_discrete_boundary_value10": (
        _discrete_boundary_value,
        tuple(t * (t - 1) for t in _ramp(10)),
        0.0,
    ),
    "mgh_broyden_tridiagonal6": (_broyden_tridiagonal, (-1.0,) * 6, 0.0),
    "mgh_broyden_tridiagonal10": (_broyden_tridiagonal, (-1.0,) * 10, 0.0),
    "mgh_broyden_banded6": (_broyden_banded, (-1.0,) * 6, 0.0),
    "mgh_broyden_banded10": (_broyden_banded, (-1.0,) * 10, 0.0),
    "mgh_linear_full_rank": (_linear_full_rank, (1.0,) * 5, 5.0),
    "mgh_linear_rank1": (_linear_rank1, (1.0,) * 5, 90 / 42),
    "mgh_powell_badly_scaled": (_powell_badly_scaled, (0.0, 1.0), 0.0),
    "mgh_watson6": (_watson, (0.0,) * 6, 2.28767e-3),
    "mgh_watson9": (_watson, (0.0,) * 9, 1.39976e-6),
    "mgh_chebyquad6": (_chebyquad, _ramp(6), 0.0),
    "mgh_chebyquad8": (_chebyquad, _ramp(8), 3.51687e-3),
}
"""Twenty more problems of [MGH81], n = 2–10 (most of them in the Moré–Wild set [MW09]), kept
out of every choice made for the learners: the ``general_heldout`` study measures them on
problems their rules were not tuned on.
f_L as [MGH81] give it (linear full rank: m − n; linear rank 1: m (m − 1) / (2 (2m + 1)))."""


def mgh(name: str) -> ResidualTask:
    """The problem called ``name`` (a key of :data:`PROBLEMS` or :data:`HELD_OUT`), solved at
    τ = 10⁻³."""
    residual, start, f_least = {**PROBLEMS, **HELD_OUT}[name]
    return ResidualTask(name, residual, start, f_least=f_least)  # type: ignore[arg-type]
