"""Robust ARCHER: ARCHER's vector regression inside a scale-free Levenberg–Marquardt trust region.

The published rule (:class:`~archer.learners.archer.ARCHER`) stays the reference for the
reproduction. This learner keeps its idea, a local linear map from θ to the feedback vector
solved for the target, and makes it safe on anyone's system. Every length in θ comes from one
scale s (a number or one per component; default 0.1·max(‖θ₀‖∞, 1), as DFO-LS [CFMR19]); the
learner works in x = θ / s, so rescaling θ (and s with it) changes nothing. Every length in
the feedback comes from the feedback itself (its residuals and their estimated noise).

1. **Warm-up**: min(m, d) + 1 vertices of a randomly oriented regular simplex of radius 1 (in
   x) around θ₀, enough for a first map on the subspace they span (ARCHER's N = 3 for the
   2-D archery feedback).
2. **Fit** (:func:`fit_affine`): r ≈ a + J (x − x_c) by weighted least squares over all trials,
   weights w_i = 1 / (σ̂² + ĉ² g_i⁴) (:func:`fit_weights`) from an error model of noise σ̂² and
   curvature ĉ² at distance g_i (:func:`noise_model`). Without noise the nearest trials decide
   and the centre is interpolated (ARCHER's secant step); with noise many trials are averaged.
3. **Step** (:func:`lm_step`): the Levenberg–Marquardt step, min ‖a − r_T + J δ‖ subject to
   ‖δ‖ ≤ Δ, from the centre x_c, the best trial (noise-aware when the feedback is noisy).
4. **Ratio test** (:func:`update_radius`): ρ = actual / predicted reduction of ‖r − r_T‖²;
   Δ halves on failure and grows on success. Its only floor is the noise scale
   Δ_σ = σ̂ / ‖J‖ (:func:`noise_radius`): without noise there is none, and the distance keeps
   falling to rounding; with noise Δ stops shrinking where trials would only tell the noise.
5. **Geometry**: a failed step whose local trials do not span every direction is followed by a
   probe along the least-explored direction instead of a shrink (:func:`least_explored`).
6. **Failures**: a failed trial (:meth:`~archer.learners.base.Learner.tell_failure`) halves
   Δ below its distance from the centre; nothing non-finite enters the state.

7. **Forgetting**: trials older than a change of the system that the change detector of
   :mod:`~archer.learners.forgetting` finds are left out of every fit; on a stationary system
   nothing is.

Counters: ``geometry_steps``, ``trust_shrink``, ``trust_grow``, ``noise_limited``,
``centre_kept``, ``failed_trials``, ``changes_detected``. :attr:`RobustARCHER.stationary` says
when the centre is a stationary point of ‖r − r_T‖² that does not reach the target (more
outputs than inputs).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from archer._validation import Array, brief
from archer.learners.base import Learner
from archer.learners.forgetting import stale_trials

_RCOND = 1e-12  # relative singular-value cut-off of the fit and the step [ours]
_TIE = 1e-9  # relative tolerance of every comparison of lengths, so that ties survive rounding


def random_frame(dim: int, rng: np.random.Generator) -> Array:
    """A random orthonormal basis of R^dim, uniform over rotations (QR of a Gaussian, sign-fixed).

    Returns:
        An orthogonal matrix of shape ``(dim, dim)``; its columns are the basis.
    """
    q, r = np.linalg.qr(rng.standard_normal((dim, dim)))
    frame: Array = q * np.sign(np.diag(r))
    return frame


def simplex_probes(frame: Array, count: int) -> Array:
    """The ``count`` vertices of a regular simplex of radius 1 around 0, spanned by ``frame``.

    All pairwise distances are equal and the centroid is 0 (θ₀), the best-spread design for an
    affine fit from ``count`` points. The first vertex is always ``frame[:, 0]``, so a learner
    can try it before it knows how many vertices it needs.

    Args:
        frame: an orthonormal basis (d, d), e.g. :func:`random_frame`.
        count: 2 to d + 1 vertices.

    Returns:
        An array of shape ``(count, d)`` whose rows sum to zero and have norm 1.
    """
    dim = frame.shape[0]
    if not 2 <= count <= dim + 1:
        raise ValueError(f"a simplex in {dim} dimensions has 2 to {dim + 1} vertices, not {count}")
    k = count - 1
    vertices = np.eye(count) - 1.0 / count  # centred, in the hyperplane Σx = 0 of R^count
    basis, _ = np.linalg.qr(vertices[:, :k])
    local = vertices @ basis
    local /= np.linalg.norm(local[0])
    mirror = local[0] - np.eye(k)[0]  # the reflection that takes vertex 0 to the first axis
    if np.linalg.norm(mirror) > 1e-12:
        mirror /= np.linalg.norm(mirror)
        local = local - 2.0 * np.outer(local @ mirror, mirror)
    out: Array = local @ frame[:, :k].T
    return out


def nearest(gaps: Array, count: int) -> Array:
    """Indices of the ``count`` smallest gaps, ascending, and of every gap tied with the last.

    Selection by value (to ``_TIE`` relative), so that trials at equal distances (steps of exactly
    Δ) are taken or left together, whatever the rounding.
    """
    order: Array = np.argsort(gaps, kind="stable")  # type: ignore[assignment]
    if gaps.size <= count:
        return order
    cut = gaps[order[count - 1]] * (1 + _TIE)
    return order[gaps[order] <= cut]


def fit_weights(gaps: Array, sigma2: float, curvature2: float) -> Array:
    """w_i = 1 / (σ² + c² g_i⁴): the inverse expected squared miss of the local affine model.

    A trial at distance g from the centre misses the model by noise (E‖e‖² = σ², the same
    everywhere) plus curvature (≈ c g², growing away from the centre). A trial with zero expected
    miss (the centre itself, without noise) gets w = ∞: the fit interpolates it.
    """
    variance = sigma2 + curvature2 * gaps**4
    with np.errstate(divide="ignore", over="ignore"):  # w = ∞ is meant: fit_affine takes it
        weights: Array = 1.0 / variance
    return weights


def fit_affine(x: Array, feedback: Array, weights: Array) -> tuple[Array, Array]:
    """Weighted least squares: (a, J) = argmin Σ_i w_i ‖r_i − a − J x_i‖² (x_i from the centre).

    With x̄ = Σ p_i x_i, r̄ = Σ p_i r_i (p = w / Σw, or uniform over the infinite weights), J solves
    min Σ w_i ‖(r_i − r̄) − J (x_i − x̄)‖² (least norm along unexplored directions, so few trials give
    ARCHER's least-norm map [CE Eq. 5]) and a = r̄ − J x̄. An infinite weight makes a interpolate
    that trial exactly.

    Args:
        x: trials minus the centre, scaled, shape ``(n, d)``.
        feedback: their outcomes, shape ``(n, m)``.
        weights: w_i ≥ 0, possibly ``inf``, shape ``(n,)``.

    Returns:
        ``(a, J)``, shapes ``(m,)`` and ``(m, d)``.
    """
    infinite = np.isinf(weights)
    p = infinite / infinite.sum() if infinite.any() else weights / weights.sum()
    x_mean, r_mean = p @ x, p @ feedback
    finite = np.where(infinite, 0.0, weights)
    root = np.sqrt(finite / finite.max()) if finite.max() > 0 else finite
    coef, *_ = np.linalg.lstsq(
        root[:, None] * (x - x_mean), root[:, None] * (feedback - r_mean), rcond=_RCOND
    )
    jac: Array = coef.T
    return r_mean - jac @ x_mean, jac


def loo_residuals(x: Array, feedback: Array, weights: Array) -> tuple[Array, Array]:
    """Leave-one-out residuals of the weighted affine fit, e_i / (1 − h_ii), and the leverages h.

    The prediction error of each trial by the fit to all the others (exact for fixed weights:
    h_ii is the diagonal of the weighted hat matrix, the row norms² of Q in √W [1, X] = QR).
    Out-of-sample, so a fit through few trials cannot hide the noise by interpolating it.
    """
    root = np.sqrt(weights / weights.max())
    design = root[:, None] * np.hstack([np.ones((x.shape[0], 1)), x])
    q, r = np.linalg.qr(design)
    keep = np.abs(np.diag(r)) > _RCOND * np.abs(np.diag(r)).max()
    q = q[:, keep]
    fitted = q @ (q.T @ (root[:, None] * feedback))
    leverage = np.einsum("ij,ij->i", q, q)
    with np.errstate(divide="ignore", invalid="ignore"):
        loo: Array = (root[:, None] * feedback - fitted) / (root * (1.0 - leverage))[:, None]
    return loo, leverage


def noise_model(gaps: Array, residuals: Array, parameters: int) -> tuple[float, float]:
    """(σ̂², ĉ²) of E‖e_i‖² = σ² + c² g_i⁴, fitted to leave-one-out residuals e_i.

    Non-negative least squares of ‖e_i‖² on (1, g_i⁴): noise misses by the same everywhere,
    curvature by more the farther a trial is from the centre. Noise must show near the centre
    too, so σ̂² is at most the median ‖e_i‖² of the nearer half of the trials (curvature that the
    g⁴ law fits badly cannot pass for noise). Returns (0, 1) when there are at most p + 2
    residuals (p = 1 + d parameters): too few to tell noise from curvature.
    """
    n = gaps.size
    if n <= parameters + 2:
        return 0.0, 1.0
    # imported here: scipy.optimize adds a second to every start of `archer`
    from scipy.optimize import nnls

    design = np.column_stack([np.ones(n), gaps**4])
    (sigma2, curvature2), _ = nnls(design, np.sum(residuals**2, axis=1))
    if sigma2 + curvature2 <= 0:
        return 0.0, 1.0
    nearer = gaps <= np.median(gaps) * (1 + _TIE)  # by value: ties at equal distances all count
    near = float(np.median(np.sum(residuals[nearer] ** 2, axis=1)))
    return min(float(sigma2), near), max(float(curvature2), 1e-300)


def lm_step(residual: Array, jac: Array, radius: float) -> tuple[Array, bool]:
    """The Levenberg–Marquardt step: δ = argmin ‖F + J δ‖ subject to ‖δ‖ ≤ Δ (F = a − r_T).

    With J = U S Vᵀ and b = Uᵀ F: the least-norm Gauss–Newton step δ = −V S⁻¹ b if it fits in the
    region, else δ(λ) = −V S b / (S² + λ) with λ > 0 such that ‖δ(λ)‖ = Δ ([M78]; Newton's
    method on 1/‖δ(λ)‖ − 1/Δ, which converges monotonically from λ = 0).

    Returns:
        ``(δ, clipped)``: the step and whether the Gauss–Newton step was longer than Δ.
    """
    u, s, vt = np.linalg.svd(jac, full_matrices=False)
    keep = s > _RCOND * (s[0] if s.size else 0.0)
    s, b, vt = s[keep], (u.T @ residual)[keep], vt[keep]
    if s.size == 0 or not np.any(b):
        return np.zeros(jac.shape[1]), False
    coef = -b / s
    length = float(np.linalg.norm(coef))
    if length <= radius * (1 + _TIE):
        return coef @ vt, False
    lam = 0.0
    for _ in range(50):
        coef = -s * b / (s**2 + lam)
        length = float(np.linalg.norm(coef))
        if abs(length - radius) <= 1e-10 * radius:
            break
        slope = -np.sum(s**2 * b**2 / (s**2 + lam) ** 3) / length  # d‖δ‖/dλ
        lam = max(lam + (length - radius) / (-slope) * (length / radius), 0.0)
    return (coef * (radius / length)) @ vt, True


def update_radius(radius: float, ratio: float, step: float) -> float:
    """The trust-region radius after a step of length ‖δ‖ with ratio ρ [CGT00].

    ρ < 0.1: Δ ← Δ / 2; 0.1 ≤ ρ < 0.7: Δ unchanged; ρ ≥ 0.7: Δ ← max(Δ, 4‖δ‖), so a step on
    the boundary quadruples Δ and a short one leaves it. The thresholds and factors are DFO-LS's
    defaults (η₁ = 0.1, η₂ = 0.7, γ_dec = 0.5, γ̄_inc = 4) [CFMR19].
    """
    if ratio < 0.1:
        return 0.5 * radius
    if ratio < 0.7:
        return radius
    return max(radius, 4.0 * step)


def noise_radius(sigma2: float, jac: Array) -> float:
    """Δ_σ = σ̂ / ‖J‖₂: the step whose largest predicted change of the feedback equals the noise.

    Below it a trial tells the noise, not the map, apart from the centre: the ratio test does
    not shrink Δ below Δ_σ. Without noise Δ_σ = 0 (no floor).
    """
    size = float(np.linalg.norm(jac, 2))
    return float(np.sqrt(sigma2)) / size if size > 0 else 0.0


def least_explored(x: Array, radius: float) -> Array | None:
    """The unit direction the trials within 2Δ of the centre explore least, or ``None``.

    ``x``: trials relative to the centre (scaled). The local trials span every direction when
    their displacement matrix has d singular values of at least Δ / 2; otherwise the right singular
    vector of the smallest one (a direction no local trial has gone far along) is returned.
    """
    d = x.shape[1]
    local = x[np.linalg.norm(x, axis=1) <= 2.0 * radius * (1 + _TIE)]
    padded = np.vstack([local, np.zeros((max(d - local.shape[0], 0), d))])
    _, s, vt = np.linalg.svd(padded)
    if s[d - 1] >= 0.5 * radius * (1 - _TIE):
        return None
    direction: Array = vt[d - 1]
    return direction


@dataclass(frozen=True)
class RobustARCHERConfig:
    """Robust ARCHER's one hyper-parameter.

    Attributes:
        scale: s, the length in θ of the first probes and the first trust radius: a positive
            number, one per component of θ, or ``None`` for DFO-LS's default
            0.1·max(‖θ₀‖∞, 1) [CFMR19]. Every other length in θ is a multiple of it.
        change_alpha: false-alarm level of the change detector that forgets the trials older
            than a change of the system (:mod:`~archer.learners.forgetting`); 1e-3 [ours] is
            the level of the drift benchmark (docs/retargeting.md); 0 (the default for now)
            never forgets: in a noise-free converging session the detector also fires on the
            curvature the local fit cannot explain and takes away trials that fit needs.
    """

    scale: float | tuple[float, ...] | None = None
    change_alpha: float = 0.0

    def __post_init__(self) -> None:
        if not 0 <= self.change_alpha < 1:
            raise ValueError(f"change_alpha must be in [0, 1), got {self.change_alpha!r}")
        if self.scale is None:
            return
        values = np.atleast_1d(np.asarray(self.scale, dtype=float))
        if values.ndim != 1 or values.size == 0:
            raise ValueError(f"scale must be a number or a vector, got {self.scale!r}")
        if not np.all(np.isfinite(values)) or np.any(values <= 0):
            raise ValueError(f"scale must be finite and positive, got {brief(values)}")
        if not isinstance(self.scale, int | float):
            object.__setattr__(self, "scale", tuple(float(v) for v in values))


class RobustARCHER(Learner):
    """ARCHER's regression in a scale-free Levenberg–Marquardt trust region (module docstring).

    Example:
        >>> learner = RobustARCHER(theta0=[4.0, 0.3, 2.2], seed=0)   # target r_T = 0
        >>> theta = learner.ask(); learner.tell(theta, [0.1, -0.2])
    """

    Config: ClassVar[type] = RobustARCHERConfig
    name: ClassVar[str] = "robust_archer"
    reuses_history: ClassVar[bool] = True
    config: RobustARCHERConfig

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.scale = self._scale()
        self.radius = 1.0  # Δ, in units of the scale
        self.centre = 0  # index of the trial the model is centred on
        self.sigma2 = 0.0  # σ̂², the estimated E‖noise‖² of one feedback
        self._frame: Array | None = None
        self._probes: Array | None = None
        self._pending: dict[str, Any] | None = None  # what the last ask proposed, and why
        self._geometry_due = False
        self._fits: dict[tuple[Any, ...], Any] = {}  # caches, not state
        self._cache: tuple[Array, Array] | None = None
        self.forgotten = 0  # trials before this one are older than the last detected change

    def _scale(self) -> Array:
        d, scale = self.theta0.size, self.config.scale
        if scale is None:
            return np.full(d, 0.1 * max(float(np.max(np.abs(self.theta0))), 1.0))
        if np.size(scale) not in (1, d):
            raise ValueError(f"scale has {np.size(scale)} components but theta0 has {d}")
        return np.broadcast_to(np.asarray(scale, dtype=float), (d,)).copy()

    @property
    def recommendation(self) -> Array:
        """The θ the learner currently believes best (the model's centre), or θ₀."""
        return self._thetas[self.centre].copy() if self._thetas else self.theta0.copy()

    @property
    def stationary(self) -> bool:
        """Whether the centre is a stationary point of ‖r − r_T‖² that misses the target.

        True when the model's gradient Jᵀ F is below 10⁻⁶ ‖J‖ ‖F‖ (F = a − r_T at the centre,
        scale-free): the remaining miss is orthogonal to every change θ can make.
        """
        if self._probes is None or self.n_told <= len(self._probes):
            return False
        a, jac, _ = self._model(self.centre)
        assert self.target is not None
        residual = a - self.target
        size = np.linalg.norm(jac, 2) * np.linalg.norm(residual)
        return bool(size > 0 and np.linalg.norm(jac.T @ residual) <= 1e-6 * size)

    # ------------------------------------------------------------------ ask
    def _propose(self) -> Array:
        if self._frame is None:
            self._frame = random_frame(self.theta0.size, self.rng)
        if self._probes is None and self.target is not None:
            self._probes = simplex_probes(self._frame, self._warmup_size())
        warmup = self._warmup_size()
        asked = self.n_told + len(self._failures)
        if asked < warmup or self.n_told < 2:  # 1. the simplex around θ₀, halved per round
            rounds, vertex = divmod(asked, warmup)
            if self._probes is None:  # the very first trial, before the feedback's size is known
                return self._theta(self.theta0 / self.scale + 0.5**rounds * self._frame[:, 0])
            return self._theta(self.theta0 / self.scale + 0.5**rounds * self._probes[vertex])
        x = self._x()
        x_c = x[self.centre]
        a, jac, _ = self._model(self.centre)  # 2. the fit
        assert self.target is not None
        residual = a - self.target
        step, clipped = lm_step(residual, jac, self.radius)  # 3. the step
        if self._geometry_due or clipped:  # 5. a probe along the least-explored direction
            self._geometry_due = False
            direction = least_explored(x - x_c, self.radius)
            if direction is not None:
                self._count("geometry_steps")
                return self._theta(x_c + self.radius * direction)
        after = residual + jac @ step
        theta = self._theta(x_c + step)
        self._pending = {
            "theta": theta,
            "before": float(residual @ residual),
            "predicted": float(after @ after),
            "step": float(np.linalg.norm(step)),
        }
        return theta

    def _warmup_size(self) -> int:
        """min(m, d) + 1 probes (d + 1 while the feedback's size m is still unknown)."""
        d = self.theta0.size
        return d + 1 if self.target is None else min(self.target.size, d) + 1

    def _x(self) -> Array:
        return self._arrays()[0]

    def _arrays(self) -> tuple[Array, Array]:
        """Every told θ in scaled units (n, d) and its feedback (n, m); cached per trial count."""
        if self._cache is None or self._cache[0].shape[0] != self.n_told:
            self._cache = (np.array(self._thetas) / self.scale, np.array(self._feedback))
        return self._cache

    def _theta(self, x: Array) -> Array:
        """θ = s ⊙ x, back from scaled units."""
        out: Array = self.scale * x
        return out

    def _model(self, centre: int) -> tuple[Array, Array, float]:
        """(a, J, σ̂²) of the fit centred on trial ``centre`` with the noise read there."""
        noise = self._noise(centre)
        a, jac = self._fit(centre, noise)
        return a, jac, noise[0]

    def _local(self, centre: int) -> tuple[Array, Array, Array]:
        """The 5(d + 1) trials nearest trial ``centre`` (:func:`nearest`): x − x_c, r, g."""
        x_all, feedback_all = self._arrays()
        start = self._memory_start()  # forget what a change of the system made stale
        x = x_all[start:] - x_all[centre]
        gaps = np.sqrt(np.einsum("ij,ij->i", x, x))
        order = nearest(gaps, 5 * (x.shape[1] + 1))
        return x[order], feedback_all[start:][order], gaps[order]

    def _memory_start(self) -> int:
        """The first trial since the last change of the system (:func:`stale_trials`); cached."""
        key = ("memory", 0, self.n_told)
        if key not in self._fits:
            x, feedback = self._arrays()
            self._store(key, stale_trials(x, feedback, self.config.change_alpha))
        start: int = self._fits[key]
        return start

    def _noise(self, centre: int) -> tuple[float, float]:
        """(σ̂², ĉ²) read around trial ``centre``: :func:`noise_model` of the leave-one-out
        residuals (:func:`loo_residuals`) of its 2(d + 1) nearest trials under the noise-free
        weights 1/g⁴ (g raised to the nearest other trial's, so that the centre's is finite).
        Cached per (centre, trials told)."""
        key = ("noise", centre, self.n_told)
        if key not in self._fits:
            x, feedback, gaps = self._local(centre)
            d = x.shape[1]
            k = nearest(gaps, 2 * (d + 1)).size
            loo, leverage = loo_residuals(x[:k], feedback[:k], np.ones(k))
            usable = np.flatnonzero((leverage < 0.99) & np.isfinite(loo).all(axis=1))
            self._store(key, noise_model(gaps[usable], loo[usable], d + 1))
        noise: tuple[float, float] = self._fits[key]
        return noise

    def _fit(self, centre: int, noise: tuple[float, float]) -> tuple[Array, Array]:
        """(a, J) of :func:`fit_affine` around trial ``centre`` with the weights of
        :func:`fit_weights` for the noise model ``noise``; cached."""
        key = ("fit", centre, self.n_told, noise)
        if key not in self._fits:
            x, feedback, gaps = self._local(centre)
            self._store(key, fit_affine(x, feedback, fit_weights(gaps, *noise)))
        fit: tuple[Array, Array] = self._fits[key]
        return fit

    def _store(self, key: tuple[Any, ...], value: Any) -> None:
        self._fits = {k: v for k, v in self._fits.items() if k[2] == self.n_told}
        self._fits[key] = value

    # ------------------------------------------------------------------ tell
    def _observe(self, theta: Array, feedback: Array) -> None:
        assert self.target is not None
        pending, self._pending = self._pending, None
        if self.n_told < 2:
            return
        self._notice_change()
        self._update_centre()
        _, _, self.sigma2 = self._model(self.centre)
        if pending is None or not np.array_equal(theta, pending["theta"]):
            return  # a probe, or a θ the learner did not propose: no ratio test
        before, predicted = pending["before"], pending["predicted"]
        miss = feedback - self.target
        gain = before - predicted  # ≤ 0: the model sees no way down (a stationary point)
        ratio = (before - (float(miss @ miss) - self.sigma2)) / gain if gain > 0 else -np.inf
        x = self._x()
        if ratio < 0.1 and least_explored(x - x[self.centre], self.radius) is not None:
            self._geometry_due = True  # 5. blame the geometry before the radius
            return
        new_radius = update_radius(self.radius, ratio, pending["step"])
        if new_radius < self.radius:  # 4. not below the noise
            floor = noise_radius(self.sigma2, self._model(self.centre)[1])
            if new_radius < floor:
                self._count("noise_limited")
                new_radius = min(self.radius, floor)
        if new_radius != self.radius:
            self._count("trust_shrink" if new_radius < self.radius else "trust_grow")
        self.radius = new_radius

    def _notice_change(self) -> None:
        """A change of the system detected (more trials forgotten than before): the trust radius
        learned on the old system starts again from 1 (``changes_detected``)."""
        start = self._memory_start()
        if start > self.forgotten:
            self._count("changes_detected")
            self.radius = max(self.radius, 1.0)
        self.forgotten = start

    def _retargeted(self) -> None:
        """A new target or old trials. Old trials alone: centre on the one closest to the
        target; otherwise the centre stays where the model is best known. The trust radius is
        raised to the Gauss–Newton step to the new target (a converged session has shrunk it),
        so the first step is not cut."""
        if self._distances and self.n_prior == self.n_told:
            self.centre = int(np.argmin(self._distances))
        self.radius = max(self.radius, 1.0)
        if self.target is not None and self.n_told > self._warmup_size():
            a, jac, _ = self._model(self.centre)
            step = np.linalg.pinv(jac, rcond=_RCOND) @ (self.target - a)
            self.radius = max(self.radius, float(np.linalg.norm(step)) * (1 + _TIE))
        self._pending = None
        self._cache = None

    def _update_centre(self) -> None:
        """The centre: of the current centre, the newest trial and the best one, the trial whose
        fit is closest to the target.

        Each candidate is judged by its fit's intercept a (the model's value there), all with the
        noise read around the current centre: without noise that is the trial's own feedback, so
        the centre is the best trial; with noise it averages the neighbours, so one lucky shot
        does not capture the centre.
        """
        assert self.target is not None
        candidates = dict.fromkeys([self.centre, self.n_told - 1, int(np.argmin(self._distances))])
        noise = self._noise(self.centre)  # one noise level for every candidate
        misses = {
            i: float(np.linalg.norm(self._fit(i, noise)[0] - self.target)) for i in candidates
        }
        best = min(misses, key=lambda i: (misses[i], i))
        if best != self.n_told - 1 and self.n_told - 1 != self.centre:
            self._count("centre_kept")
        self.centre = best

    def _observe_failure(self, theta: Array) -> None:
        """6. A failed trial: Δ ← ½ min(Δ, its scaled distance from the centre)."""
        self._pending = None
        if not self._thetas:
            return
        gap = float(np.linalg.norm((theta - self._thetas[self.centre]) / self.scale))
        self.radius = 0.5 * min(self.radius, gap) if gap > 0 else 0.5 * self.radius

    # ------------------------------------------------------------------ state
    def _extra_state(self) -> dict[str, Any]:
        pending = None
        if self._pending is not None:
            pending = {**self._pending, "theta": self._pending["theta"].tolist()}
        return {
            "radius": self.radius,
            "centre": self.centre,
            "sigma2": self.sigma2,
            "frame": None if self._frame is None else self._frame.tolist(),
            "pending": pending,
            "geometry_due": self._geometry_due,
            "forgotten": self.forgotten,
        }

    def _load_extra_state(self, extra: dict[str, Any]) -> None:
        self.radius = float(extra["radius"])
        self.centre = int(extra["centre"])
        self.sigma2 = float(extra["sigma2"])
        self._frame = None if extra["frame"] is None else np.array(extra["frame"], dtype=float)
        if self._frame is not None and self.target is not None:
            self._probes = simplex_probes(self._frame, self._warmup_size())
        pending = extra["pending"]
        if pending is not None:
            pending = {**pending, "theta": np.array(pending["theta"], dtype=float)}
        self._pending = pending
        self._geometry_due = bool(extra["geometry_due"])
        self.forgotten = int(extra.get("forgotten", 0))
