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


def mgh(name: str) -> ResidualTask:
    """The problem called ``name`` (a key of :data:`PROBLEMS`), solved at τ = 10⁻³."""
    residual, start, f_least = PROBLEMS[name]
    return ResidualTask(name, residual, start, f_least=f_least)  # type: ignore[arg-type]
