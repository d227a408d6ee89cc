"""Robust ARCHER: the paper's vector regression with the safeguards its failure modes call for.

The published rule (:class:`~archer.learners.archer.ARCHER`) stays the reference. This variant
keeps its idea, a local linear map from θ to the feedback vector solved for the target, and adds
one fix for each failure measured on the archery task (README, "Benchmark"):

1. **Well-spread warm-up.** Trials 1..m+1 are the vertices of a regular simplex of radius
   ``probe_scale`` centred on θ₀, in a random orientation. Random warm-up noise sometimes gives
   nearly collinear points whose regression extrapolates wildly (the published rule shot at
   > 2,000 m/s in 200 sessions), and a centred simplex makes the first model second-order
   accurate at θ₀.
2. **A local, noise-aware fit.** An affine model r ≈ a + J (θ − θ_c) around the centre θ_c is
   fitted to *all* trials by weighted least squares. The weights come from an error model
   fitted to the residuals, noise σ² plus curvature c²g⁴ at distance g
   (:func:`error_model_weights`):
   without noise the nearest trials decide (ARCHER's secant step); with noise many shots are
   averaged. A ridge pulls J towards its previous estimate, so shots that cluster within the
   noise cannot turn it into garbage.
3. **Geometry check.** Three trials span only a plane of θ (N = 3 in d = 3). If the fitted map
   is ill-conditioned (σ_min / σ_max of J below ``min_conditioning``), the plane nearly contains
   the direction the feedback is blind to; the next trial is then a probe along the direction
   the trials have explored least, instead of a long step on a bad plane.
4. **A trust region.** The least-norm step to the model's solution is cut to radius Δ, which is
   halved when the step achieved less than a quarter of the predicted reduction of the distance
   and doubled when it achieved more than three quarters on the boundary (the classic ratio
   test). Δ_max caps every step, so no shot is ever absurd; Δ_min keeps noise from freezing it.
5. **A recommendation that is not the luckiest shot.** The centre θ_c moves to the newest trial
   only if the model refitted around it predicts an outcome closer to the target than the model
   around the old centre; :attr:`RobustARCHER.recommendation` returns it.

Every safeguard that fires is counted in ``counters``: ``geometry_probes``, ``step_clipped``,
``trust_grow``, ``trust_shrink``, ``centre_kept``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import nnls

from archer._validation import Array, at_least, positive
from archer.learners.base import Learner
from archer.learners.forgetting import stale_trials

_UNEXPLORED_RIDGE = 1e-10  # keeps J zero along directions no trial has explored yet


def random_frame(dim: int, rng: np.random.Generator) -> Array:
    """A random orthonormal basis of R^dim, uniform over rotations (QR of a Gaussian, sign-fixed).

    Returns:
        An orthogonal matrix of shape ``(dim, dim)``; its columns are the basis.
    """
    q, r = np.linalg.qr(rng.standard_normal((dim, dim)))
    frame: Array = q * np.sign(np.diag(r))
    return frame


def simplex_probes(dim: int, count: int, scale: float, rng: np.random.Generator) -> Array:
    """The ``count`` vertices of a randomly oriented regular simplex of radius ``scale`` around 0.

    The best-spread design for an affine fit from ``count`` points: all pairwise distances equal,
    and the centre (θ₀) is the centroid, so a model fitted through them is second-order accurate
    there (a central difference), unlike one fitted through θ₀ and probes on one side.

    Args:
        dim: size of θ; ``count`` may be at most ``dim + 1``.
        count: number of vertices, at least 2.
        scale: distance of each vertex from the centre.
        rng: source of the random orientation (:func:`random_frame`).

    Returns:
        An array of shape ``(count, dim)`` whose rows sum to zero.
    """
    if not 2 <= count <= dim + 1:
        raise ValueError(f"a simplex in {dim} dimensions has 2 to {dim + 1} vertices, not {count}")
    k = count - 1  # the simplex spans k dimensions
    vertices = np.eye(count) - 1.0 / count  # centred, in the hyperplane Σx = 0 of R^count
    basis, _ = np.linalg.qr(vertices[:, :k])  # orthonormal basis of that hyperplane
    local = vertices @ basis  # (count, k) coordinates
    local *= scale / np.linalg.norm(local[0])
    frame = random_frame(dim, rng)[:, :k]  # a random orthonormal k-frame in R^dim
    out: Array = local @ frame.T
    return out


def fit_affine(
    thetas: Array,
    feedback: Array,
    centre: Array,
    weights: Array,
    ridge: float,
    prior: Array | None = None,
) -> tuple[Array, Array]:
    """Weighted ridge least squares for r ≈ a + J (θ − θ_c).

    Minimises Σ_i w_i ‖r_i − a − J (θ_i − θ_c)‖² + ridge · ‖J − J₀‖²_F, J₀ the ``prior``
    (zero by default; the intercept a is not penalised). With as many points as unknowns and
    ridge → 0 it interpolates, like ARCHER's secant step [CE Eq. 5]; with fewer it gives the
    least-norm J.

    Args:
        thetas: trials, shape ``(n, d)``.
        feedback: their outcomes, shape ``(n, m)``.
        centre: θ_c, shape ``(d,)``.
        weights: w_i ≥ 0, shape ``(n,)``.
        ridge: λ ≥ 0, in feedback² per θ² units.
        prior: J₀, shape ``(m, d)``, the map the ridge pulls towards; ``None`` for zero.

    Returns:
        ``(a, J)`` of shapes ``(m,)`` and ``(m, d)``.
    """
    n, d = thetas.shape
    design = np.hstack([np.ones((n, 1)), thetas - centre])  # (n, 1 + d)
    sw = np.sqrt(weights)[:, None]
    lhs = np.vstack([sw * design, np.hstack([np.zeros((d, 1)), np.sqrt(ridge) * np.eye(d)])])
    pull = np.zeros((d, feedback.shape[1])) if prior is None else np.sqrt(ridge) * prior.T
    rhs = np.vstack([sw * feedback, pull])
    coef, *_ = np.linalg.lstsq(lhs, rhs, rcond=None)
    return coef[0], coef[1:].T


def error_model_weights(
    gaps: Array, residuals: Array, support: NDArray[np.bool_], min_points: int
) -> Array:
    """Weighted-least-squares weights w_i = 1 / E‖e_i‖² under a noise + curvature error model.

    A trial at distance g from the centre misses the local linear model by noise (variance σ²,
    the same everywhere) plus curvature (≈ c g², growing away from the centre), so
    E‖e‖² ≈ σ² + c² g⁴. σ² and c² are fitted to the residuals of the ``support`` trials by
    non-negative least squares. Without noise (σ = 0) the weights fall as 1/g⁴ and the nearest
    trials decide, as ARCHER's secant step does; with noise they flatten and many shots are
    averaged. Distances below the nearest other trial's are raised to it, so the centre does
    not get an infinite weight. Normalised to mean 1.

    Args:
        gaps: distance of each trial from the centre, shape ``(n,)``.
        residuals: each trial's residual from a first fit, shape ``(n, m)``.
        support: which trials the error model is fitted to, shape ``(n,)``.
        min_points: fewer support trials than this leave too few residual degrees of freedom;
            the weights then assume no noise (w ∝ 1/g⁴).
    """
    positive_gaps = gaps[gaps > 0]
    floor = float(positive_gaps.min()) if positive_gaps.size else 1.0
    g4 = np.maximum(gaps, floor) ** 4
    n_support = int(support.sum())
    if n_support >= min_points:
        design = np.column_stack([np.ones(n_support), g4[support]])
        (sigma2, c2), _ = nnls(design, np.sum(residuals[support] ** 2, axis=1))
    else:  # too few residual degrees of freedom to tell noise from curvature
        sigma2, c2 = 0.0, 1.0
    variance = sigma2 + max(c2, 1e-12 * (sigma2 + 1.0)) * g4
    weights: Array = 1.0 / variance
    return weights * (weights.size / weights.sum())


def trust_region_step(intercept: Array, jacobian: Array, target: Array, radius: float) -> Array:
    """The least-norm Gauss–Newton step to the model's solution, cut to length ``radius``.

    δ = J⁺ (r_T − a) is the smallest change of θ whose predicted outcome is the target (the
    affine form of ARCHER's Eq. 6); if ‖δ‖ > radius it is scaled back. Should
    δ overflow (a vanishing J), its direction is taken from J scaled to unit size instead, so the
    step is always finite.
    """
    with np.errstate(over="ignore", invalid="ignore"):  # checked right below
        step: Array = np.linalg.pinv(jacobian) @ (target - intercept)
        length = float(np.linalg.norm(step))
    if not np.isfinite(length):
        size = float(np.max(np.abs(jacobian)))
        if size == 0.0:
            return np.zeros(jacobian.shape[1])
        step = np.linalg.pinv(jacobian / size) @ (target - intercept)  # parallel to δ
        length = float(np.linalg.norm(step))
        return step * (radius / length) if length > 0 else step
    return step if length <= radius else step * (radius / length)


@dataclass(frozen=True)
class RobustARCHERConfig:
    """Robust ARCHER's hyper-parameters ([ours], chosen from the runs in the README's Benchmark).

    Attributes:
        probe_scale: radius of the warm-up simplex around θ₀, θ units (m/s); the common
            exploration scale s₀ = 0.5 of the benchmark (``archer.benchmark.peers``).
        trust_radius: initial trust radius Δ₀, θ units.
        trust_bounds: (Δ_min, Δ_max); Δ_max caps every step, so no shot is ever absurd, and
            Δ_min keeps noise from freezing the learner.
        shrink_below: halve Δ when the actual reduction of the distance is below this fraction
            of the predicted one (the trust-region ratio test, Conn, Gould & Toint: 0.25).
        grow_above: double Δ when it is above this fraction and the step was cut (0.75).
        support: K, the fit's bandwidth is the distance from θ_c to its K-th nearest trial;
            10 averages observation noise, and costs nothing without noise (the nearest trials
            dominate once the learner converges).
        ridge: λ of the fit, pulling J towards its previous estimate (feedback² per θ²);
            it keeps J stable when converged shots cluster within the noise. The first fit
            has no previous estimate and uses a negligible λ = 1e-10 towards zero instead.
        min_conditioning: σ_min / σ_max of J under which the model counts as ill-posed.
        change_alpha: false-alarm level of the change detector that forgets trials older than
            a change of the system (:mod:`~archer.learners.forgetting`); 1e-3 [ours]: on a
            stationary system at most about 1 test in 1,000 forgets anything (a Bonferroni
            bound); 0 never forgets.
    """

    probe_scale: float = 0.5
    trust_radius: float = 2.0
    trust_bounds: tuple[float, float] = (0.05, 4.0)
    shrink_below: float = 0.25
    grow_above: float = 0.75
    support: int = 10
    ridge: float = 1e-2
    min_conditioning: float = 0.33
    change_alpha: float = 1e-3

    def __post_init__(self) -> None:
        positive(self.probe_scale, "probe_scale")
        positive(self.trust_radius, "trust_radius")
        low, high = self.trust_bounds
        positive(low, "trust_bounds[0]")
        if not low <= self.trust_radius <= high:
            raise ValueError(
                f"trust_bounds must be (low, high) with low <= trust_radius <= high, "
                f"got {self.trust_bounds} and trust_radius={self.trust_radius}"
            )
        if not 0 < self.shrink_below < self.grow_above:
            raise ValueError(
                f"need 0 < shrink_below < grow_above, got {self.shrink_below}, {self.grow_above}"
            )
        at_least(self.support, 2, "support")
        positive(self.ridge, "ridge", allow_zero=True)
        positive(self.min_conditioning, "min_conditioning")
        if not 0 <= self.change_alpha < 1:
            raise ValueError(f"change_alpha must be in [0, 1), got {self.change_alpha!r}")


class RobustARCHER(Learner):
    """ARCHER with a simplex warm-up, a noise-aware local fit, a geometry check and a trust region.

    Same contract and feedback as :class:`~archer.learners.archer.ARCHER`.

    Example:
        >>> learner = RobustARCHER(theta0=[4.0, 0.3, 2.2], seed=0)
        >>> theta = learner.ask(); learner.tell(theta, [0.1, -0.2])
    """

    Config: ClassVar[type] = RobustARCHERConfig
    name: ClassVar[str] = "robust_archer"
    reuses_history: ClassVar[bool] = True
    config: RobustARCHERConfig

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.radius = self.config.trust_radius
        self.centre = 0  # index of the trial the model is centred on
        self._probes: Array | None = None
        self._jacobian: Array | None = None  # the last fitted J, the ridge's prior
        self._prediction: list[float] | None = None  # [‖a − r_T‖, ‖predicted − r_T‖, clipped]
        self._fits: dict[Any, tuple[Array, Array]] = {}  # cache of derived fits, not state
        self._starts: dict[Any, int] = {}  # cache of the change detector's answer, not state
        self.forgotten = 0  # trials before this one are older than the last detected change

    @property
    def recommendation(self) -> Array:
        """The θ the learner currently believes best (the model's centre), or θ₀."""
        return self._thetas[self.centre].copy() if self._thetas else self.theta0.copy()

    # ------------------------------------------------------------------ ask
    def _propose(self) -> Array:
        n = self.n_told
        warmup = self._warmup_size()
        if n < warmup:  # 1. a regular simplex around θ₀
            if self._probes is None:
                self._probes = simplex_probes(
                    self.theta0.size, warmup, self.config.probe_scale, self.rng
                )
            return self.theta0 + self._probes[n]
        assert self.target is not None
        a, jac = self._fit()  # 2. the local, noise-aware fit
        self._jacobian = jac
        theta_c = self._thetas[self.centre]
        probe = self._ill_posed_direction(jac)  # 3. geometry check
        if probe is not None:
            self._count("geometry_probes")
            self._prediction = None
            return theta_c + self.config.probe_scale * probe
        step = trust_region_step(a, jac, self.target, self.radius)  # 4. trust region
        clipped = bool(np.linalg.norm(step) >= self.radius * (1 - 1e-12))
        if clipped:
            self._count("step_clipped")
        predicted = a + jac @ step
        self._prediction = [
            float(np.linalg.norm(a - self.target)),
            float(np.linalg.norm(predicted - self.target)),
            float(clipped),
        ]
        return theta_c + step

    def _warmup_size(self) -> int:
        """m + 1 simplex vertices (3 for the 2-D archery feedback), at most d + 1."""
        m = 2 if self.target is None else self.target.size
        return min(m, self.theta0.size) + 1

    def _fit(self, centre: int | None = None) -> tuple[Array, Array]:
        """Fit r ≈ a + J (θ − θ_c) around trial ``centre`` (default the current centre).

        Two passes: the K nearest trials with equal weights, then all trials weighted by
        :func:`error_model_weights` from that fit's residuals. The result depends only on the
        trials, the centre and the prior J, so it is cached for the next ask.
        """
        index = self.centre if centre is None else centre
        key = (index, self.n_told, None if self._jacobian is None else self._jacobian.tobytes())
        if key in self._fits:
            return self._fits[key]
        thetas, feedback = np.array(self._thetas), np.array(self._feedback)
        theta_c = thetas[index]
        keep = self._memory_start(thetas, feedback)  # forget what a change made stale
        thetas, feedback = thetas[keep:], feedback[keep:]
        gaps = np.linalg.norm(thetas - theta_c, axis=1)
        ridge = self.config.ridge if self._jacobian is not None else _UNEXPLORED_RIDGE
        k = min(self.config.support, len(gaps))
        nearest = (gaps <= np.partition(gaps, k - 1)[k - 1]).astype(float)
        a, jac = fit_affine(thetas, feedback, theta_c, nearest, ridge, self._jacobian)
        residuals = feedback - a - (thetas - theta_c) @ jac.T
        # the error model needs residual degrees of freedom beyond the 1 + d unknowns
        weights = error_model_weights(gaps, residuals, nearest > 0, thetas.shape[1] + 4)
        fit = fit_affine(thetas, feedback, theta_c, weights, ridge, self._jacobian)
        self._fits = {k: v for k, v in self._fits.items() if k[1] == self.n_told}
        self._fits[key] = fit
        return fit

    def _memory_start(self, thetas: Array, feedback: Array) -> int:
        """The first trial since the last change of the system (:func:`stale_trials`)."""
        if self._jacobian is None:
            return 0
        key = (self.n_told, self._jacobian.tobytes())
        if key not in self._starts:  # the same for every centre: computed once per fit round
            start = stale_trials(thetas, feedback, self._jacobian, self.config.change_alpha)
            self._starts = {key: start}
        return self._starts[key]

    def _ill_posed_direction(self, jac: Array) -> Array | None:
        """An unexplored unit θ-direction to probe if the fitted map is ill-posed, else ``None``.

        Ill-posed: σ_min / σ_max of J is below ``min_conditioning``. Few trials span only a
        plane of θ, and a plane that nearly contains the direction the
        feedback is blind to gives exactly this; the cure is a probe along the direction the
        trials have explored least. Once every direction is explored, no more probes.
        """
        sv = np.linalg.svd(jac, compute_uv=False)
        if sv[0] <= 0 or sv[-1] / sv[0] >= self.config.min_conditioning:
            return None
        spread = np.array(self._thetas) - self._thetas[self.centre]
        direction: Array = np.linalg.svd(spread, full_matrices=False)[2][-1]  # least explored
        if np.max(np.abs(spread @ direction)) >= 0.5 * self.config.probe_scale:
            return None
        return direction

    # ------------------------------------------------------------------ tell
    def _observe(self, theta: Array, feedback: Array) -> None:
        if self.n_told <= self._warmup_size():
            self.centre = int(np.argmin(self._distances))
            return
        if self._prediction is not None:
            self._update_radius(feedback)
        self._notice_change()
        self._update_centre()

    def _notice_change(self) -> None:
        """A change of the system detected (more trials forgotten than before): the old trust
        radius describes the old system, so it starts again from Δ₀ (``changes_detected``)."""
        start = self._memory_start(np.array(self._thetas), np.array(self._feedback))
        if start > self.forgotten:
            self._count("changes_detected")
            self.radius = max(self.radius, self.config.trust_radius)
        self.forgotten = start

    def _update_radius(self, feedback: Array) -> None:
        """The trust-region ratio test (Conn, Gould & Toint 2000, Alg. 6.1.1).

        ρ = actual / predicted reduction of the distance to the target, the "before" being the
        model's fitted value at the centre. ρ < ``shrink_below``: halve Δ; ρ > ``grow_above``
        with the step on the boundary: double Δ; Δ stays within ``trust_bounds``.
        """
        assert self._prediction is not None and self.target is not None
        before, predicted, clipped = self._prediction
        self._prediction = None
        actual = before - float(np.linalg.norm(feedback - self.target))
        ratio = actual / (before - predicted) if before > predicted else -np.inf
        low, high = self.config.trust_bounds
        if ratio < self.config.shrink_below:
            self.radius = max(self.radius / 2, low)
            self._count("trust_shrink")
        elif ratio > self.config.grow_above and clipped:
            self.radius = min(2 * self.radius, high)
            self._count("trust_grow")

    def _update_centre(self) -> None:
        """5. Move the centre to the newest trial only if the refitted model says it is closer.

        The comparison uses each model's intercept (the fitted outcome at its centre), which
        averages the neighbouring shots, so one lucky noisy shot does not capture the centre.
        """
        assert self.target is not None
        newest = self.n_told - 1
        a_old, _ = self._fit()
        a_new, _ = self._fit(centre=newest)  # cached: the next ask's fit if the centre moves
        if np.linalg.norm(a_new - self.target) < np.linalg.norm(a_old - self.target):
            self.centre = newest
        else:
            self._count("centre_kept")

    def _retargeted(self) -> None:
        """A new target or old trials: centre on the trial closest to the target, with the
        full initial trust radius (a converged session has shrunk it to Δ_min). Old trials
        without a model give the ridge its prior J from one unweighted fit of them all: the
        local fit alone would see only the converged cluster, which spans no direction."""
        self.centre = int(np.argmin(self._distances)) if self._distances else 0
        if self._jacobian is None and self.n_told > self.theta0.size:
            thetas, feedback = np.array(self._thetas), np.array(self._feedback)
            ones = np.ones(self.n_told)
            _, self._jacobian = fit_affine(
                thetas, feedback, thetas[self.centre], ones, _UNEXPLORED_RIDGE
            )
        self.radius = max(self.radius, self.config.trust_radius)
        self._prediction = None

    # ------------------------------------------------------------------ state
    def _extra_state(self) -> dict[str, Any]:
        return {
            "radius": self.radius,
            "centre": self.centre,
            "probes": None if self._probes is None else self._probes.tolist(),
            "jacobian": None if self._jacobian is None else self._jacobian.tolist(),
            "prediction": self._prediction,
            "forgotten": self.forgotten,
        }

    def _load_extra_state(self, extra: dict[str, Any]) -> None:
        self.radius = float(extra["radius"])
        self.centre = int(extra["centre"])
        self._probes = None if extra["probes"] is None else np.array(extra["probes"], dtype=float)
        self._jacobian = None if extra["jacobian"] is None else np.array(extra["jacobian"])
        self._prediction = extra["prediction"]
        self.forgotten = int(extra.get("forgotten", 0))
