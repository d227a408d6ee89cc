"""Robust ARCHER: ARCHER's vector regression inside a scale-free Levenberg–Marquardt trust region.

The published rule (:class:`~archer.learners.archer.ARCHER`) stays the reference for the
reproduction. This learner keeps its idea, a local linear map from θ to the feedback vector
solved for the target, and makes it safe on anyone's system. Every length in θ comes from one
scale s (a number or one per component; default 0.1·max(‖θ₀‖∞, 1), as DFO-LS [CFMR19], and
with m ≥ d smaller for a component of θ₀ more than 20 times below its largest:
:func:`default_scales`); the learner works in x = θ / s, so rescaling θ (and s with it)
changes nothing. Every length in
the feedback comes from the feedback itself (its residuals and their estimated noise).

1. **Warm-up**: min(m, d) + 1 vertices of a randomly oriented regular simplex of radius 1 (in
   x) around θ₀, enough for a first map on the subspace they span (ARCHER's N = 3 for the
   2-D archery feedback). If that first map is nearly blind (σ_min / σ_max of J below 1/3),
   one probe along the least-explored direction comes before the first step. θ₀ itself is
   not tried, unless the first step shows the warm-up said nothing of it: the curvature that
   step met, ‖miss‖ / ‖δ‖², would alone at the warm-up's radius account for a miss twice as
   large as the best trial's (a scale far too long for some component of θ puts every vertex
   far worse than the start); then θ₀ is the next trial (``start_probes``; m ≥ d only).
2. **Fit** (:func:`fit_affine`): r ≈ a + J (x − x_c) by weighted least squares over the
   2(d + 1) trials nearest the centre x_c (5(d + 1) once noise is seen), weights
   w_i = 1 / (σ̂² + ĉ² g_i⁴) (:func:`fit_weights`) at distance g_i: without noise the nearest
   trials decide, and the centre and the newest trial are interpolated (ARCHER's secant step;
   the model holds the secant along the last step, as DFO-LS's interpolation set always takes
   the newest point); with noise many trials are averaged.
3. **Step** (:func:`lm_step`): the Levenberg–Marquardt step, min ‖a − r_T + J δ‖ subject to
   ‖D δ‖ ≤ Δ, from the centre x_c. D = 1 (a round region) but along a component whose column
   of J is more than 50 times weaker than the strongest (θ badly scaled for one scale; m ≥ d
   only), where the region reaches farther (:func:`step_scaling`, MINPACK's column scaling
   where it is needed).
4. **Trust region** (:func:`update_radius`): Δ starts at Δ₀ = 8 (the first step may go 8
   scale lengths); ρ = actual / predicted reduction of ‖r − r_T‖² decides Δ (DFO-LS's rule
   [CFMR19]), which never falls below a resolution ρ_res. ρ_res falls
   by 10 only when steps of ρ_res are done: a failed step of that length in well-explored
   surroundings, or a model step shorter than ρ_res / 2 that gets no closer (DFO-LS's safety
   phase). Its only floor is the noise radius Δ_σ = σ̂ / ‖J‖ (:func:`noise_radius`), to which
   it is raised once noise is seen: without noise there is none, and the distance keeps
   falling to rounding.
5. **Noise** (:func:`noise_level`): the misses of the model's own predictions, one per step
   (the most recent 500 steps), over the many step lengths of a session: noise is the part
   that does not shrink with the step (in the first 12 steps, whose maps are still coarse,
   only misses that do not fall at all or fall slowly across a decade of step lengths count). No
   flag: where the misses shrink, σ̂² = 0. Misses that read noise are checked before they are
   believed: one trial next to the centre, 1/1000 of the noise radius away, where noise moves
   the feedback by about √2 σ̂ and a smooth map by less than σ̂ / 100. A map far from affine
   at the steps' scale (a pole, an exponential that overflows) misses its predictions as
   noise would, and its check says smooth: σ̂² stays 0 (until the misses read no noise, or
   the session has doubled its trials, when a new reading is checked anew). Noise that is a
   function of θ (a simulator's roughness that repeats exactly) moves the check too, as
   random noise does.
6. **Geometry**: a failed step, or a short one, whose nearby trials (within max(2Δ, 10ρ_res),
   DFO-LS's reach) do not span every direction is followed by a probe along the least-explored
   direction (:func:`least_explored`). After a failed step the probe goes
   max(min(g_far / 10, Δ), ρ_res), g_far the distance of the fit's farthest trial (DFO-LS's
   geometry step): not as far as the step that just failed. Where the region is stretched
   (item 3), whether a failed step calls for a probe is judged in its metric ‖D δ‖, as the
   step and Δ are: measured round, the trials far along a stretched component lie beyond the
   reach max(2Δ, 10ρ_res), the trials left in it span too little, and probes came after
   nearly every failed step, each g_far / 10 long along a component whose natural length is
   thousands of times shorter (Brown's badly scaled problem: probes that missed by 10 to 10³
   times f(θ₀); general benchmark, 100 sessions, mean first hit 49.2 → 45.7). The probe
   itself stays round (measured also in ‖D δ‖, it went 1 / D_j times farther along the weak
   components, and one scale for ``map4x4_scaled``'s 10⁶-fold spread of scales solved 26
   instead of 32 of 40 sessions; judged only, 30, at a lower mean first hit).
7. **Centre**: without noise the best trial; with noise, of the centre, the newest and the best
   trial, the one whose fit is closest to the target (one lucky shot does not capture it).
8. **Failures**: a failed trial (:meth:`~archer.learners.base.Learner.tell_failure`) halves
   Δ below its distance from the centre; nothing non-finite enters the state. A trial whose
   miss lies orders of magnitude beyond every other's (above a gap of 10⁶ between the sorted
   misses, above their median, and 10⁶ times the warm-up's: a pole, an overflow that the
   user's function capped) is off the model (:meth:`RobustARCHER._off_model`): left out of
   every fit and of the geometry.
9. **Forgetting**: trials older than a change of the system that the change detector of
   :mod:`~archer.learners.forgetting` finds are left out of every fit (until d + 2 new trials
   make a map, the old trials' J is kept, corrected by the least change that fits the new
   ones); on a stationary system nothing is. The detector runs only where a change can be
   told from curvature: once the learner has seen noise (σ̂ above 10⁻⁸ of the largest miss,
   not rounding; a drift shows as misses that do not shrink with the step, too) on at least
   12 step predictions (a curved problem's first few misses can look like a plateau, and
   forgetting discards the trials the centre rests on) or on misses of the shortest steps at
   least as large as of the longest (which no curvature explains: a face that moved), or on
   trials that came from another session (:meth:`~archer.learners.base.Learner.from_history`).
   Without noise, the offsets of converging trials drift with the curvature alone, and the
   detector would take that for a change.
10. **Bounds** (``lower``, ``upper``; none by default): a joint limit, a bow's top speed.
    Every proposal lies within them. A step that would leave the box is
    :func:`bounded_step`'s: the components it would take out stay at their bounds and the
    others step on. A probe turns each component that would leave it the other way (then
    clipped, where the box has no room). A trust region that keeps growing down a slope that
    falls only slowly (a faster arrow flies flatter, so the miss falls towards a limit as the
    speed grows) stops at the bound.

Counters: ``geometry_steps``, ``start_probes``, ``trust_shrink``, ``trust_grow``,
``resolution_cuts``, ``noise_limited``, ``noise_checks``, ``centre_kept``, ``failed_trials``,
``changes_detected``.
:attr:`RobustARCHER.stationary` says when the centre is a stationary point of ‖r − r_T‖² that
does not reach the target (more outputs than inputs).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from archer._validation import Array, brief
from archer.learners.base import Learner
from archer.learners.forgetting import stale_trials
from archer.learners.options import check_fields

_RCOND = 1e-12  # relative singular-value cut-off of the fit and the step [ours]
_TIE = 1e-9  # relative tolerance of every comparison of lengths, so that ties survive rounding
_BLIND = 1 / 3  # σ_min / σ_max of the first map below which its plane counts as blind [ours]
_STEP_MEMORY = 500  # the most recent step predictions the noise is read from [ours]: a state
# that stays small in a session of thousands of trials, and a noise that may change over one
_NOISE_FLOOR = 1e-8  # noise below this fraction of the largest miss is rounding [ours]
_EARLY_STEPS = 12  # the first step predictions, whose misses still fall a little as the maps
# improve, so that they can look like a plateau of noise [ours]: four per third of
# noise_level's test. Among them the noise is read only from flat misses or a decade of step
# lengths (noise_level), and forgetting waits for them (six steps are enough to weight a fit
# by the noise, not to throw trials away)
_SECANT_GAP = 1e3  # the stationarity test's secant uses trials this many rounding lengths away
# (10⁻¹⁰ relative: rounding then moves J by about 10⁻⁶, well below the test's 10⁻⁴) [ours]
_DECADE = 10.0  # the span of step lengths over which the first steps' slowly falling misses
# read as noise (noise_level) [ours]
_APART = 20.0  # a component of θ₀ this many times below the largest has a scale of its own
# (:func:`default_scales`, which gives the measured reasons) [ours]
_ZERO = float(np.sqrt(np.finfo(float).eps))  # a component of θ₀ this far below the largest is
# zero (rounding), and says nothing of its scale
_CHECK_GAP = 1e-3  # the noise check's distance, a fraction of the noise radius [ours]
_CHECK_MISS = 1e-2  # a feedback that moves by less than this fraction of σ̂ over the check's
# distance says the misses were not noise [ours]: a map moves it by less than σ̂ / 100 there
# unless its true slope is 10 times the fit's, and two draws of a noise differ by about √2 σ
# (less than σ / 10, were σ̂ ten times σ, with probability 6 % for a scalar feedback,
# 0.5 % for a 2-D one)
_OFF_MODEL = 1e6  # a miss this many times the next smaller one (above the median) is off the
# model (:meth:`RobustARCHER._off_model`) [ours]: Meyer's poles give 10⁸ to 10¹⁴⁵
_STRETCH_MAX = 1e8  # the farthest the region stretches along a weak column (step_scaling)
_RADIUS_MAX = 1e10  # the largest Δ, in units of the scale (DFO-LS's Δ_max [CFMR19])
_RADIUS0 = 8.0  # Δ₀ in units of the scale: the first step may go 8 probe lengths [ours]. A
# failed long first step costs one trial and shrinks Δ to below its length; a good one saves the
# growths to get there. Measured (general study, 100 sessions, robust ARCHER alone): the sum
# of the 29 mean first hits 565.6 at Δ₀ = 4 -> 551.0 (Wood 12.1 -> 8.8, Brown badly scaled
# 45.8 -> 42.5, box3 9.9 -> 7.3; Rosenbrock 24.6 -> 26.2, Biggs EXP6 33.2 -> 35.6, Meyer
# 40.1 -> 41.9); the archery scenarios (m < d, 1,000 sessions) within 0.05 trials. 16 went
# further on the general study (40 sessions) but sent Gulf research (held-out problems) onto
# the plateau where its exponentials vanish in 4 of 40 sessions
_WEAK = 50.0  # a column of J this many times below the largest marks a component the scale
# misjudges, along which the trust region is stretched (:func:`step_scaling`) [ours]; within
# it the region stays round: the columns of an estimated J differ by up to ~50 on well-scaled
# MGH problems, and stretching by all of them (MINPACK's full scaling) costs trials there
# (general study, 40 sessions: Rosenbrock 24.9 -> 28.5, Beale 13.1 -> 17.9, Brown-Dennis
# solved in none); 10 slows the arms and Freudenstein-Roth, 300 leaves map4x4_scaled stuck


def default_scale(theta0: Array) -> float:
    """0.1·max(‖θ₀‖∞, 1): the step a new user's θ₀ suggests (DFO-LS's ρ_beg [CFMR19])."""
    return 0.1 * max(float(np.max(np.abs(theta0))), 1.0)


def default_scales(theta0: Array) -> Array:
    """Robust ARCHER's default scale, one per component: s_i = 0.1·max(‖θ₀‖∞, 1)·min(1,
    20 |θ₀ᵢ| / ‖θ₀‖∞).

    DFO-LS's ρ_beg (:func:`default_scale`) for every component within a factor 20 of θ₀'s
    largest, and for one that is zero (or below √ε of the largest: rounding), which says
    nothing of its length. A component more than 20 times smaller than the largest is taken
    to be in a unit of its own (a decay rate beside an amplitude, a gain beside an offset) and
    its scale shrinks with it: a user who does not know the scales tells them by θ₀'s sizes,
    as relative finite differences assume [ours]. The factor 20 [ours, measured]: 10 also
    shrinks components of well-scaled starts (Brown–Dennis's −1 beside 25, ``map4x4``'s 0.13
    beside 1.42; general benchmark, 100 sessions: 31.3 → 31.9 and 10.2 → 10.5 trials); 100
    leaves Osborne 1's rates 0.01, 0.02 (150 times below 1.5) at a scale at which half the
    warm-up's vertices overflow (exp(320 × 0.1)). :meth:`RobustARCHER._scale` uses it only
    with at least as many feedback components as parameters.
    """
    size = np.abs(np.asarray(theta0, dtype=float))
    top = float(np.max(size))
    if top == 0:
        return np.full(size.shape, default_scale(size))
    ratio = np.where(size > _ZERO * top, np.minimum(1.0, _APART * size / top), 1.0)
    out: Array = default_scale(size) * ratio
    return out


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


def nearest(gaps: Array, count: int) -> NDArray[np.intp]:
    """Indices of the ``count`` smallest gaps, ascending, and of every gap tied with the last.

    Selection by value (to ``_TIE`` relative), so that trials at equal distances (steps of exactly
    Δ) are taken or left together, whatever the rounding.
    """
    order = np.argsort(gaps, kind="stable")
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
    with np.errstate(divide="ignore", over="ignore"):  # w = ∞ or 0 is meant: fit_affine takes it
        variance = sigma2 + curvature2 * gaps**4
        weights: Array = 1.0 / variance
    return weights


def fit_affine(x: Array, feedback: Array, weights: Array) -> tuple[Array, Array]:
    """Weighted least squares: (a, J) = argmin Σ_i w_i ‖r_i − a − J x_i‖² (x_i from the centre).

    With x̄ = Σ p_i x_i, r̄ = Σ p_i r_i (p = w / Σw, or uniform over the infinite weights), J solves
    min Σ w_i ‖(r_i − r̄) − J (x_i − x̄)‖² (least norm along unexplored directions, so few trials give
    ARCHER's least-norm map [CE Eq. 5]) and a = r̄ − J x̄. The trials of infinite weight are
    interpolated exactly: one fixes a; several also fix J on the directions from the first of
    them to the others (J = (R_E − r_1) (X_E − x_1)⁺ there, the secant condition of Broyden's
    method), and the other trials fit J on the remaining directions only.

    Args:
        x: trials minus the centre, scaled, shape ``(n, d)``.
        feedback: their outcomes, shape ``(n, m)``.
        weights: w_i ≥ 0, possibly ``inf``, shape ``(n,)``.

    Returns:
        ``(a, J)``, shapes ``(m,)`` and ``(m, d)``.
    """
    infinite = np.isinf(weights)
    if not infinite.any() and not weights.sum() > 0:  # every weight underflowed: all alike
        weights = np.ones_like(weights)
    several = infinite.sum() > 1
    first = int(np.argmax(infinite))
    if several:  # differences from the first exact trial (the centre): nothing lost near it
        x_ref, r_ref = x[first], feedback[first]
    else:  # the weighted means x̄, r̄
        p = infinite / infinite.sum() if infinite.any() else weights / weights.sum()
        x_ref, r_ref = p @ x, p @ feedback
    dx, dr = x - x_ref, feedback - r_ref
    exact = np.zeros((feedback.shape[1], x.shape[1]))
    if several:  # J on the span of the exact trials, the rest fitted around it
        others = infinite.copy()
        others[first] = False
        u, s, vt = np.linalg.svd(dx[others], full_matrices=False)
        keep = s > _RCOND * s[0] if s[0] > 0 else np.zeros(s.size, dtype=bool)
        exact = ((dr[others].T @ u[:, keep]) / s[keep]) @ vt[keep]
        dr = dr - dx @ exact.T
        dx = dx - (dx @ vt[keep].T) @ vt[keep]
    finite = np.where(infinite, 0.0, weights)
    root = np.sqrt(finite / finite.max()) if finite.max() > 0 else finite
    coef, *_ = np.linalg.lstsq(root[:, None] * dx, root[:, None] * dr, rcond=_RCOND)
    jac: Array = coef.T + exact
    return r_ref - jac @ x_ref, jac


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
    with np.errstate(over="ignore"):  # an overflowing Gauss–Newton step is simply too long
        coef = -b / s
        length = _norm(coef)
    if length <= radius * (1 + _TIE):
        return coef @ vt, False
    s, b = s / s[0], b / s[0]  # the same step with J / s₁ (λ / s₁²): no overflow in s²
    lam = 0.0 if np.isfinite(length) else _norm(s * b) / radius  # there, ‖δ(λ)‖ ≤ Δ
    for _ in range(50):
        coef = -s * b / (s**2 + lam)
        length = _norm(coef)
        if abs(length - radius) <= 1e-10 * radius:
            break
        slope = -length * np.sum((coef / length) ** 2 / (s**2 + lam))  # d‖δ‖/dλ
        lam = max(lam + (length - radius) / (-slope) * (length / radius), 0.0)
    return (coef * (radius / length)) @ vt, True


def bounded_step(residual: Array, jac: Array, radius: float, lower: Array, upper: Array) -> Array:
    """:func:`lm_step` within the box ``lower ≤ δ ≤ upper`` (the bounds on θ, from the centre).

    An active-set rule: take the Levenberg–Marquardt step of the free components; fix every
    component it takes out of the box at its bound, and solve again for the rest from there
    (the residual moved by the fixed part, in what is left of the radius), at most d times.
    The result is compared with the first step cut where it meets the box, t δ (t ≤ 1): along
    that line the model's ‖F + J t δ‖ is convex and no larger at t = 1 than at 0, so the cut
    step never predicts a larger miss than standing still; the better of the two is taken.
    Without bounds (or with a step inside them) this is :func:`lm_step`'s step.
    """
    first = lm_step(residual, jac, radius)[0]
    out = (first < lower) | (first > upper)
    if not out.any():
        return first  # (jac itself, not a copy of its columns: the same step to the last bit)
    step = np.where(out, np.clip(first, lower, upper), 0.0)
    free = ~out
    while free.any():
        left = radius**2 - float(step[~free] @ step[~free])
        if left <= 0:
            step[free] = 0.0
            break
        fixed = residual + jac[:, ~free] @ step[~free]
        step[free] = lm_step(fixed, jac[:, free], float(np.sqrt(left)))[0]
        out = free & ((step < lower) | (step > upper))
        if not out.any():
            break
        step[out] = np.clip(step[out], lower[out], upper[out])
        free &= ~out
    with np.errstate(divide="ignore", invalid="ignore"):
        room = np.where(first > 0, upper / first, np.where(first < 0, lower / first, np.inf))
    cut = float(np.clip(np.min(room), 0.0, 1.0)) * first
    better: Array = min(
        (np.clip(step, lower, upper), np.clip(cut, lower, upper)),
        key=lambda d: float(_norm(residual + jac @ d)),
    )
    return better


def step_scaling(jac: Array) -> Array:
    """D, the trust region's stretch per component: the step obeys ‖D δ‖ ≤ Δ.

    D_j = min(1, 50 ‖J_j‖ / max_k ‖J_k‖): a component whose column moves the feedback more
    than 50 times less per unit than the strongest one is one the scale misjudges (θ badly
    scaled: one scale for components whose natural lengths differ by orders of magnitude),
    and the region reaches 1 / D_j times farther along it, so that a component the steps need
    is not held to the length that the strongest, most curved one allows (Marquardt's and
    MINPACK's column scaling [M78], only where the columns differ by more than 50). Elsewhere
    D = 1, the round region. Only with m ≥ d: with fewer outputs than inputs many steps fit
    the model, the least-norm one is taken, and stretching would pick another (one that moves
    the weak components most) rather than reach a component no other can replace. Scale-free
    in θ and in the feedback. A zero or non-finite J gives D = 1. The stretch is at most 10⁸
    (D_j ≥ 10⁻⁸): a column that a converged session's fit, from trials at rounding distance,
    finds near zero stretched the region without bound before (steps of 10¹¹⁹ scale lengths
    after ``map4x4`` had converged, where the map overflows) [ours].
    """
    m, d = jac.shape
    cols = np.sqrt(np.einsum("ij,ij->j", jac, jac))
    top = float(cols.max()) if cols.size else 0.0
    if m < d or not 0 < top < np.inf:
        return np.ones(d)
    out: Array = np.minimum(1.0, np.maximum(_WEAK * cols / top, 1.0 / _STRETCH_MAX))
    return out


def _norm(v: Array) -> float:
    """‖v‖ without overflow in the squares (inf only when an entry is)."""
    top = float(np.max(np.abs(v))) if v.size else 0.0
    return top * float(np.linalg.norm(v / top)) if 0 < top < np.inf else top


def update_radius(radius: float, ratio: float, step: float) -> float:
    """The trust-region radius after a step of length ‖δ‖ with ratio ρ [CGT00, CFMR19].

    ρ < 0.1: Δ ← min(Δ / 2, ‖δ‖); 0.1 ≤ ρ < 0.7: Δ ← max(Δ / 2, ‖δ‖); ρ ≥ 0.7:
    Δ ← min(max(2Δ, 4‖δ‖), 10¹⁰). A failed short step shrinks Δ to the step, a good step on
    the boundary quadruples it. Thresholds and factors are DFO-LS's defaults (η₁ = 0.1, η₂ = 0.7,
    γ_dec = 0.5, γ_inc = 2, γ̄_inc = 4) [CFMR19]; the resolution ρ bounds Δ from below
    (:meth:`RobustARCHER._observe`).
    """
    if ratio < 0.1:
        return min(0.5 * radius, step)
    if ratio < 0.7:
        return max(0.5 * radius, step)
    return min(max(2.0 * radius, 4.0 * step), _RADIUS_MAX)


def noise_level(errors: Array, steps: Array) -> float:
    """σ̂², the squared miss of a model prediction that no shorter step removes (0 if none).

    The model's prediction of a step of length g misses the feedback by noise (E‖e‖² = σ²,
    whatever g) plus what the affine model gets wrong (an error of J, ≈ g², and curvature,
    ≈ g⁴), which vanishes as the steps shrink. So the noise shows as a plateau: from the
    longest third of the steps predicted so far (median step g_L, at least 4 times the shortest
    third's g_S) to the shortest third, the median squared miss falls by less than the steps
    do, e²_S / e²_L > g_S / g_L (noise-free it falls at least as (g_S / g_L)²). Then σ̂² is
    e²_S.
    Among a session's first 12 step predictions this slope test counts only over steps that
    span a decade, g_L ≥ 10 g_S; over a shorter span only misses that do not fall at all,
    e²_S ≥ e²_L (flat, as :meth:`RobustARCHER._misses_flat` also judges them), do. The first
    steps are taken on the warm-up's coarse map and the later, shorter ones on better maps, so
    an error of J that shrinks as the maps improve holds the short steps' misses up as noise
    would (with the slope test alone from six steps, noise-free tasks of the general benchmark
    read "noise" in up to a third of their sessions, and lost trials to it; with misses that
    fall by at most half counted as flat, Freudenstein–Roth still lost a trial on average).
    One error per step, out of sample, over the many lengths a session steps at; with fewer
    than six steps, or steps that span too little, there is no evidence of noise yet.
    """
    thirds = miss_by_step(errors, steps)
    if thirds is None:
        return 0.0
    (g_short, g_long), (e_short, e_long) = thirds
    span = g_long / g_short
    if span < 4.0:
        return 0.0
    early = errors.size < _EARLY_STEPS and span < _DECADE
    falls_slowly = e_short > e_long / span and not early
    flat = e_short >= e_long
    return e_short if falls_slowly or flat else 0.0


def miss_by_step(
    errors: Array, steps: Array
) -> tuple[tuple[float, float], tuple[float, float]] | None:
    """((g_S, g_L), (e²_S, e²_L)): the median step and squared miss of the shortest and the
    longest third of the predicted steps (:func:`noise_level`), or ``None`` with fewer than
    six steps or a zero shortest median step."""
    if errors.size < 6:
        return None
    order = np.argsort(steps, kind="stable")
    third = errors.size // 3
    short, long = order[:third], order[-third:]
    g = (float(np.median(steps[short])), float(np.median(steps[long])))
    if g[0] <= 0:
        return None
    return g, (float(np.median(errors[short])), float(np.median(errors[long])))


def noise_radius(sigma2: float, jac: Array) -> float:
    """Δ_σ = σ̂ / ‖J‖₂: the step whose largest predicted change of the feedback equals the noise.

    Below it a trial tells the noise, not the map, apart from the centre: the ratio test does
    not shrink Δ below Δ_σ. Without noise Δ_σ = 0 (no floor).
    """
    size = float(np.linalg.norm(jac, 2))
    return float(np.sqrt(sigma2)) / size if size > 0 else 0.0


def least_explored(
    x: Array, radius: float, rank: int | None = None, reach: float | None = None
) -> Array | None:
    """The unit direction the trials within 2Δ of the centre explore least, or ``None``.

    ``x``: trials relative to the centre (scaled). The local trials explore enough when their
    displacement matrix has ``rank`` singular values of at least Δ / 2 (``rank`` = d by default;
    with m < d feedback components, m directions are all a step can use); otherwise the right
    singular vector of the ``rank``-th one is returned (a direction no local trial has gone far
    along).
    """
    d = x.shape[1]
    k = d if rank is None else min(rank, d)
    reach = 2.0 * radius if reach is None else reach
    local = x[np.linalg.norm(x, axis=1) <= reach * (1 + _TIE)]
    padded = np.vstack([local, np.zeros((max(d - local.shape[0], 0), d))])
    _, s, vt = np.linalg.svd(padded, full_matrices=False)
    if s[k - 1] >= 0.5 * radius * (1 - _TIE):
        return None
    direction: Array = vt[k - 1]
    return direction


@dataclass(frozen=True)
class RobustARCHERConfig:
    """Robust ARCHER's one hyper-parameter.

    Attributes:
        scale: s, the length in θ of the first probes and the first trust radius: a positive
            number, one per component of θ, or ``None`` for DFO-LS's 0.1·max(‖θ₀‖∞, 1)
            [CFMR19], except, with at least as many feedback components as parameters, for a
            component of θ₀ more than 20 times smaller than its largest, whose scale shrinks
            with it (:func:`default_scales`, :meth:`RobustARCHER._scale`). Every other length
            in θ is a multiple of it.
        change_alpha: false-alarm level of the change detector that forgets the trials older
            than a change of the system (:mod:`~archer.learners.forgetting`), which runs only
            on evidence that tells a change from curvature (module docstring, item 9);
            1e-3 [ours]; 0 never forgets.
        lower, upper: bounds on θ, a number or one per component (``-inf`` / ``inf`` for a
            side without one), or ``None`` for none: every θ the learner proposes lies in
            ``lower ≤ θ ≤ upper`` (module docstring, item 10). θ₀ must lie within them.
    """

    scale: float | tuple[float, ...] | None = None
    change_alpha: float = 1e-3
    lower: float | tuple[float, ...] | None = None
    upper: float | tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        check_fields(self)
        if not 0 <= self.change_alpha < 1:
            raise ValueError(f"change_alpha must be in [0, 1), got {self.change_alpha!r}")
        for name in ("scale", "lower", "upper"):
            value = getattr(self, name)
            if value is None:
                continue
            values = np.atleast_1d(np.asarray(value, dtype=float))
            if values.ndim != 1 or values.size == 0:
                raise ValueError(f"{name} must be a number or a vector, got {value!r}")
            if name == "scale" and (not np.all(np.isfinite(values)) or np.any(values <= 0)):
                raise ValueError(f"scale must be finite and positive, got {brief(values)}")
            if np.any(np.isnan(values)):
                raise ValueError(f"{name} must not hold NaN, got {brief(values)}")
            if not isinstance(value, int | float):
                object.__setattr__(self, name, tuple(float(v) for v in values))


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
        self.bounds = self._bounds()  # (lower, upper) on θ, ±inf where there is none
        self._set_scale()
        self.radius = _RADIUS0  # Δ, in units of the scale
        self.rho = 1.0  # ρ, the resolution: Δ ≥ ρ, and ρ falls only when steps of ρ are done
        self.centre = 0  # index of the trial the model is centred on
        self._raw_sigma2 = 0.0  # σ̂² as the misses read it, before the noise check confirms it
        self._check = "none"  # the noise check (item 5): none, due, smooth or noisy
        self._checked = 0  # the trial count at the last check's verdict
        self._errors: list[tuple[float, float]] = []  # (‖e‖², ‖δ‖) of the predicted steps
        self._frame: Array | None = None
        self._probes: Array | None = None
        self._pending: dict[str, Any] | None = None  # what the last ask proposed, and why
        self._geometry_due = False
        self._start_due = False  # θ₀ is probed next (:meth:`_start_unseen`)
        self._aim_wide = False  # the next step is a long aim at a new target (retarget)
        self.forgotten = 0  # trials before this one are older than the last detected change

    def _per_component(self, name: str, default: float) -> Array:
        """Config field ``name`` (a number or one per component of θ; ``None``: ``default``)
        as a vector of θ's size."""
        d, value = self.theta0.size, getattr(self.config, name)
        if value is not None and np.size(value) not in (1, d):
            raise ValueError(f"{name} has {np.size(value)} components but theta0 has {d}")
        side = default if value is None else np.asarray(value, dtype=float)
        return np.broadcast_to(side, (d,)).copy()

    def _set_scale(self) -> None:
        """s (:meth:`_scale`) and the bounds in its units; the caches in x are dropped."""
        self.scale = self._scale()
        self._lower, self._upper = (side / self.scale for side in self.bounds)  # on x
        self._cache: tuple[Array, Array] | None = None
        self._fits: dict[tuple[Any, ...], Any] = {}  # caches, not state

    def _scale(self) -> Array:
        """The config's scale, or the default: :func:`default_scales`, but DFO-LS's one length
        (:func:`default_scale`) for every component once the feedback shows fewer components
        than θ has. There the region cannot be stretched along a component whose scale is too
        small (:func:`step_scaling`, m ≥ d only), and a component small in θ₀ by chance stalls
        the learner: restarted at an old archery trial whose lateral speed is near zero
        (``benchmarks/bench_retarget.py``, table 1), 9.2 % of 1,000 sessions found no hit, with
        one length none did. The feedback's size is known from the target, or from the first
        feedback (the first trial, asked before it, takes the per-component scale) [ours]."""
        if self.config.scale is not None:
            return self._per_component("scale", 0.0)
        d = self.theta0.size
        if self.target is not None and self.target.size < d:
            return np.full(d, default_scale(self.theta0))
        return default_scales(self.theta0)

    def _bounds(self) -> tuple[Array, Array]:
        """The bounds on θ (±inf where there are none); θ₀ must lie within them."""
        lower, upper = self._per_component("lower", -np.inf), self._per_component("upper", np.inf)
        wrong = np.flatnonzero(lower >= upper)
        if wrong.size:
            i = int(wrong[0])
            raise ValueError(f"lower[{i}] = {lower[i]:g} is not below upper[{i}] = {upper[i]:g}")
        outside = np.flatnonzero((self.theta0 < lower) | (self.theta0 > upper))
        if outside.size:
            i = int(outside[0])
            raise ValueError(
                f"theta0[{i}] = {self.theta0[i]:g} lies outside the bounds "
                f"[{lower[i]:g}, {upper[i]:g}]"
            )
        return lower, upper

    @property
    def sigma2(self) -> float:
        """σ̂², the estimated E‖noise‖² of one feedback: the misses' estimate once the noise
        check said noisy, else 0 (item 5, :meth:`_judge_noise`)."""
        return self._raw_sigma2 if self._check == "noisy" else 0.0

    @property
    def recommendation(self) -> Array:
        """The θ the learner currently believes best (the model's centre), or θ₀."""
        return self._thetas[self.centre].copy() if self._thetas else self.theta0.copy()

    @property
    def stationary(self) -> bool:
        """Whether the centre is a stationary point of ‖r − r_T‖² that misses the target.

        True when the gradient g = Jᵀ F is below 10⁻⁴ ‖J‖ ‖F‖ (F = a − r_T at the centre, J
        the secant of the 5(d + 1) trials nearest it at least 10³ rounding lengths away,
        :meth:`_wide_map`: a fit to trials at the rounding scale, where a converged session
        keeps probing, is good to 10⁻³ only; scale-free):
        the remaining miss is orthogonal to every change θ can make. A component of g that
        points out of the bounds at a centre on them counts as zero (the projected gradient).
        """
        if self._probes is None or self.n_told <= len(self._probes):
            return False
        a = self._fit(self.centre)[0]
        jac = self._wide_map(self.centre, self.n_told, _SECANT_GAP * self._rounding())
        assert self.target is not None
        residual = a - self.target
        size = np.linalg.norm(jac, 2) * np.linalg.norm(residual)
        gradient = jac.T @ residual
        x_c = self._x()[self.centre]
        blocked = ((x_c <= self._lower) & (gradient > 0)) | ((x_c >= self._upper) & (gradient < 0))
        gradient[blocked] = 0.0
        return bool(size > 0 and np.linalg.norm(gradient) <= 1e-4 * size)

    # ------------------------------------------------------------------ ask
    def _propose(self) -> Array:
        if self._frame is None:
            self._frame = random_frame(self.theta0.size, self.rng)
        if self._probes is None and self.target is not None:
            self._probes = simplex_probes(self._frame, self._warmup_size())
        warmup = self._warmup_size()
        asked = self.n_told + len(self._failures)
        usable = self.n_told - int(np.count_nonzero(self._off_model()))
        if asked < warmup or usable < 2:  # 1. the simplex around θ₀, halved per round
            rounds, vertex = divmod(asked, warmup)
            first = self._frame[:, 0] if self._probes is None else self._probes[vertex]
            # (the very first trial comes before the feedback's size, and the simplex, is known)
            start = self.theta0 / self.scale
            return self._theta(start + self._inward(start, 0.5**rounds * first))
        if self._check == "due":  # 5. the noise the misses read, checked next to the centre
            self._count("noise_checks")
            x_c = self._x()[self.centre]
            axis = self._frame[:, self.n_told % self.theta0.size]
            offset = self._check_length() * axis
            theta = self._theta(x_c + self._inward(x_c, offset))
            self._pending = {"theta": theta, "check": self.centre}
            return theta
        if self._start_due:  # 1. the warm-up said nothing of θ₀ (:meth:`_start_unseen`)
            self._start_due = False
            self._count("start_probes")
            return self.theta0.copy()  # (within the bounds: checked when the learner is made)
        x = self._x()
        x_c = x[self.centre]
        a, jac = self._fit(self.centre)  # 2. the fit
        assert self.target is not None
        if self._aim_wide:  # a long aim after a retarget: the secant, not the finest tangent
            jac = self._wide_map(self.centre, self.n_told)
        residual = a - self.target
        if self._geometry_due:  # 5. after a failed step in a poorly explored region
            self._geometry_due = False
            length = self._geometry_length()
            direction = self._unexplored(length, self.theta0.size)
            if direction is not None:
                self._count("geometry_steps")
                return self._theta(x_c + self._inward(x_c, length * direction))
        sv = np.linalg.svd(jac, compute_uv=False) if self.n_told == warmup else None
        if sv is not None and sv[-1] < _BLIND * sv[0]:  # 1. a nearly blind warm-up plane
            direction = self._unexplored(self.rho, self.theta0.size)
            if direction is not None:
                self._count("geometry_steps")
                return self._theta(x_c + self._inward(x_c, self.rho * direction))
        stretch = step_scaling(jac)  # 3. the region, stretched along badly scaled components
        while True:
            step = self._step(residual, jac, stretch, x_c)  # 3. the step
            length = float(np.linalg.norm(stretch * step))
            after = residual + jac @ step
            closer = after @ after <= 0.01 * (residual @ residual)
            if length >= 0.5 * self.rho or (closer and length >= self._rounding()):
                break  # a step of at least ρ / 2, or one the model says gets 10 times closer
            # the model's best is within the resolution and no closer: explore at ρ, or refine
            # ρ (DFO-LS's safety phase)
            direction = self._unexplored(self.rho, self.theta0.size)
            if direction is not None:
                self._count("geometry_steps")
                return self._theta(x_c + self._inward(x_c, self.rho * direction))
            if not self._refine(jac):
                if length == 0:  # at the noise floor with nothing to step to: sample there
                    probe = self.rho * self._frame[:, self.n_told % self._frame.shape[1]]
                    step = self._inward(x_c, probe)
                break
        after = residual + jac @ step
        theta = self._theta(x_c + step)
        self._pending = {
            "theta": theta,
            "before": float(residual @ residual),
            "predicted": float(after @ after),
            "prediction": (a + jac @ step).tolist(),
            "step": float(np.linalg.norm(step)),
            "length": float(np.linalg.norm(stretch * step)),
        }
        return theta

    def _step(self, residual: Array, jac: Array, stretch: Array, x_c: Array) -> Array:
        """:func:`bounded_step` in the region ‖D δ‖ ≤ Δ, D = ``stretch`` (:func:`step_scaling`):
        the round region's step of J D⁻¹ in η = D δ, mapped back (bit for bit the round step
        where D = 1)."""
        if np.all(stretch == 1.0):
            return bounded_step(residual, jac, self.radius, self._lower - x_c, self._upper - x_c)
        with np.errstate(over="ignore"):  # a bound at ±inf stays one
            lower, upper = (self._lower - x_c) * stretch, (self._upper - x_c) * stretch
        eta = bounded_step(residual, jac / stretch, self.radius, lower, upper)
        out: Array = eta / stretch
        return out

    def _poorly_explored(self) -> bool:
        """Whether a geometry probe is due after a failed step (item 6): judged in the region's
        metric ‖D δ‖ (:func:`step_scaling`), in which Δ and the reach are lengths."""
        stretch = step_scaling(self._fit(self.centre)[1])
        length = self._geometry_length(stretch)
        return self._unexplored(length, self.theta0.size, stretch) is not None

    def _geometry_length(self, stretch: Array | None = None) -> float:
        """The length of a probe after a failed step: max(min(g_far / 10, Δ), ρ), g_far the
        distance of the farthest trial of the fit from the centre (DFO-LS's geometry step
        [CFMR19]), in the region's metric ‖D (x − x_c)‖ where ``stretch`` D is given. A region
        grown large by good steps is probed at the scale of the trials that made the model,
        not at Δ, where the model has just failed."""
        x, _, gaps = self._local(self.centre)
        if stretch is not None and np.any(stretch != 1.0):
            gaps = np.sqrt(np.einsum("ij,ij->i", x * stretch, x * stretch))
        far = float(np.max(gaps))
        return max(min(0.1 * far, self.radius), self.rho)

    def _inward(self, x: Array, offset: Array) -> Array:
        """The probe offset from x, each component that would leave the bounds turned the
        other way, then cut to them (item 10): a probe keeps its length where the box has room
        for it. Within the bounds it is ``offset`` itself."""
        ahead = x + offset
        away = (ahead < self._lower) | (ahead > self._upper)
        if not away.any():
            return offset
        turned = np.clip(x + np.where(away, -offset, offset), self._lower, self._upper)
        inward: Array = turned - x
        return inward

    def _unexplored(
        self, length: float, rank: int | None = None, stretch: Array | None = None
    ) -> Array | None:
        """:func:`least_explored` around the centre at ``length``, over the trials within
        max(2Δ, 10ρ) of it (DFO-LS's reach of a useful interpolation point [CFMR19]), in
        ``rank`` directions (default min(m, d), all that a step can use); with ``stretch`` D,
        in the region's metric: offsets D (x − x_c), and the direction is one of η = D δ."""
        x = self._x()
        reach = max(2.0 * self.radius, 10.0 * self.rho)
        rank = self._rank() if rank is None else rank
        memory = x[self._usable()]  # what a change made stale, or off the model, explores nothing
        offsets = memory - x[self.centre]
        if stretch is not None:
            offsets = offsets * stretch
        return least_explored(offsets, length, rank, reach)

    def _rank(self) -> int:
        """How many directions a step can use: min(m, d)."""
        assert self.target is not None
        return min(self.target.size, self.theta0.size)

    def _rounding(self) -> float:
        """The shortest step that rounding leaves distinct from the centre (×10³ margin)."""
        return 1e-13 * max(1.0, float(np.max(np.abs(self._x()[self.centre]))))

    def _floor(self, jac: Array) -> float:
        """The least resolution: the noise radius (:func:`noise_radius`), or rounding."""
        return max(noise_radius(self.sigma2, jac), self._rounding())

    def _refine(self, jac: Array) -> bool:
        """ρ ← max(ρ / 10, floor), Δ ← max(ρ_old / 2, ρ) [CFMR19]; False at the floor."""
        floor = self._floor(jac)
        if self.rho <= floor * (1 + _TIE):
            if self.sigma2 > 0:
                self._count("noise_limited")
            return False
        old, self.rho = self.rho, max(0.1 * self.rho, floor)
        self.radius = max(0.5 * old, self.rho)
        self._count("resolution_cuts")
        return True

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
        """θ = s ⊙ x, back from scaled units, clipped to the bounds (a step to a bound, and
        s ⊙ (bound / s), can round past it by a unit in the last place)."""
        out: Array = np.clip(self.scale * x, *self.bounds)
        return out

    def _local(self, centre: int, start: int | None = None) -> tuple[Array, Array, Array]:
        """The 2(d + 1) (with noise 5(d + 1)) trials since ``start`` (default: since the last
        change of the system) nearest trial ``centre`` (:func:`nearest`): x − x_c, r, g."""
        x_all, feedback_all = self._arrays()
        on = self._usable(start)
        x = x_all[on] - x_all[centre]
        gaps = np.sqrt(np.einsum("ij,ij->i", x, x))
        order = nearest(gaps, (2 if self.sigma2 == 0 else 5) * (x.shape[1] + 1))
        return x[order], feedback_all[on][order], gaps[order]

    def _memory_start(self) -> int:
        """The first trial since the last change of the system (:func:`stale_trials`); cached."""
        if self.config.change_alpha == 0:
            return 0
        key = ("memory", 0, self.n_told)
        if key not in self._fits:
            if self._noisy() or self.n_prior > 0:
                x, feedback = self._arrays()
                self._store(key, stale_trials(x, feedback, self.config.change_alpha))
            else:  # 9. no evidence that tells a change from curvature: nothing more forgotten
                self._store(key, self.forgotten)
        start: int = self._fits[key]
        return start

    def _judge_noise(self) -> None:
        """σ̂² from the misses' estimate and the noise check (item 5). Noise the misses read is
        checked by one trial next to the centre (:meth:`_check_length`): noise moves the
        feedback there by about √2 σ̂, a smooth map by less than σ̂ / 100, and then the misses
        were the model's, not noise (a pole, an overflow, a map far from affine at the scale
        of the steps). σ̂² = 0 until the check says noisy, and while it says smooth; that
        verdict lapses when the misses read no noise or the session has doubled its trials
        since the check (a later reading is checked anew, so a verdict that luck got wrong
        does not last). Once a check says noisy, the misses' estimate stands."""
        lapsed = self._raw_sigma2 == 0 or self.n_told >= 2 * self._checked
        if self._check == "smooth" and lapsed:
            self._check = "none"
        if self._raw_sigma2 > 0 and self._check == "none":
            self._check = "due" if self.n_prior == 0 else "noisy"

    def _verdict(self, smooth: bool) -> None:
        """The noise check's verdict, at the present trial count."""
        self._check, self._checked = ("smooth" if smooth else "noisy"), self.n_told

    @staticmethod
    def _answers_check(theta: Array, pending: dict[str, Any] | None) -> bool:
        """Whether ``theta`` is the noise check that the last ask proposed."""
        return bool(pending and "check" in pending and np.array_equal(theta, pending["theta"]))

    def _check_length(self) -> float:
        """The noise check's distance from the centre: 1/1000 of the shorter of the noise
        radius σ̂ / ‖J‖ and the median of the shortest third of the steps whose misses read
        the noise (:func:`miss_by_step`), so that the map moves the feedback by less than
        σ̂ / 1000 there and the misses' steps were far longer."""
        errors, steps = np.array(self._errors).T
        thirds = miss_by_step(errors, steps)
        short = thirds[0][0] if thirds is not None else self.rho
        jac = self._fit(self.centre)[1]
        return _CHECK_GAP * min(noise_radius(self._raw_sigma2, jac), short)

    def _usable(self, start: int | None = None, end: int | None = None) -> NDArray[np.intp]:
        """Indices of the trials from ``start`` (default: the last change of the system) to
        ``end`` (default: all) that are not off the model: those a fit or a probe may use."""
        start = self._memory_start() if start is None else start
        return start + np.flatnonzero(~self._off_model()[start:end])

    def _off_model(self) -> NDArray[np.bool_]:
        """Per told trial, whether its miss is off the model (item 8): among the trials since
        the last change of the system, sorted by miss, one above the first gap of a factor 10⁶
        between neighbours that lies above the median, and 10⁶ times beyond the median miss of
        the session's first min(m, d) + 1 trials (the warm-up: the misses the scale implies; a
        system that changes after the session has converged misses by about as much as the
        warm-up did, and its trials stay in). A pole, or an overflow that the user's
        function capped (the exponential of a rate stepped too far), gives a miss that no
        affine model at the steps' scale explains, orders of magnitude beyond every other
        trial's (Meyer's problem: 10⁸ to 10¹⁴⁵ times the start's); through a fit it makes J
        absurd and every step minute. Such a trial stays in the history, in the ratio test
        (which shrinks the region after it) and in the noise estimate (the noise check tells
        its misses from noise), but it is left out of every fit and of the geometry. A smooth
        residual's misses fall from the start's to the best's through the steps between.
        Cached per trial count."""
        key = ("off", 0, self.n_told)
        if key not in self._fits:
            start = self._memory_start()
            misses = self._distances.array[start:]
            off = np.zeros(self.n_told, dtype=bool)
            if misses.size >= 2:
                order = np.argsort(misses, kind="stable")
                ranked = misses[order]
                with np.errstate(over="ignore"):  # a gap beyond the largest float is one
                    jumps = (ranked[1:] > _OFF_MODEL * ranked[:-1]) & (ranked[:-1] > 0)
                jumps[: (misses.size - 1) // 2] = False
                if jumps.any():
                    above = order[int(np.argmax(jumps)) + 1 :]
                    first = float(np.median(self._distances.array[: self._warmup_size()]))
                    with np.errstate(over="ignore"):
                        above = above[misses[above] > _OFF_MODEL * first]
                    off[start + above] = True
            self._store(key, off)
        out: NDArray[np.bool_] = self._fits[key]
        return out

    def _noisy(self) -> bool:
        """Whether the noise seen is more than rounding and enough to forget by: σ̂ above 10⁻⁸
        of the largest miss told (a noise-free system's misses still wobble at the rounding of
        its arithmetic), read from at least 12 step predictions or from misses that do not
        shrink at all with the step (:meth:`_misses_flat`) (item 9)."""
        if self.sigma2 == 0 or not self._distances:
            return False
        if len(self._errors) < _EARLY_STEPS and not self._misses_flat():
            return False
        return bool(self.sigma2 > (_NOISE_FLOOR * float(np.max(self._distances.array))) ** 2)

    def _misses_flat(self) -> bool:
        """Whether the shortest third of the steps misses at least as much as the longest
        (:func:`miss_by_step`): no curvature explains that, a change of the system or noise
        does, so it counts as evidence before 12 steps."""
        errors, steps = np.array(self._errors).T
        thirds = miss_by_step(errors, steps)
        return thirds is not None and thirds[1][0] >= thirds[1][1]

    def _curvature(self) -> float:
        """ĉ², the curvature term of the prediction errors: the median of (e² − σ̂²)⁺ / g⁴ over
        the steps (1 before any evidence)."""
        if len(self._errors) < 4:
            return 1.0
        errors, steps = np.array(self._errors).T
        with np.errstate(divide="ignore", invalid="ignore"):
            excess = np.maximum(errors - self.sigma2, 0.0) / steps**4
        excess = excess[np.isfinite(excess)]
        return max(float(np.median(excess)), 1e-300) if excess.size else 1.0

    def _fit(self, centre: int) -> tuple[Array, Array]:
        """(a, J) of :func:`fit_affine` around trial ``centre`` with the weights of
        :func:`fit_weights` for the current noise estimate; cached."""
        key = ("fit", centre, self.n_told, self.sigma2)
        if key not in self._fits:
            x, feedback, gaps = self._local(centre)
            curvature2 = self._curvature() if self.sigma2 > 0 else 1.0
            weights = fit_weights(gaps, self.sigma2, curvature2)
            few = x.shape[0] <= x.shape[1] + 1  # too few since a change for a map of their own
            if self.sigma2 == 0:
                x, feedback, weights = self._with_newest(centre, x, feedback, weights)
            a, jac = fit_affine(x, feedback, weights)
            start = self._memory_start()
            prior = self._wide_map(centre, start) if 0 < start and few else None
            if prior is not None and np.all(np.isfinite(prior)):
                # 9. too few trials since a change for a map: the old trials' J (a change
                # moves the offsets far more than the map), corrected by the least change that
                # fits the new trials (Broyden's idea)
                with np.errstate(over="ignore", invalid="ignore"):  # kept only if finite
                    a_new, correction = fit_affine(x, feedback - x @ prior.T, weights)
                if np.all(np.isfinite(a_new)) and np.all(np.isfinite(correction)):
                    a, jac = a_new, prior + correction
            self._store(key, (a, jac))
        fit: tuple[Array, Array] = self._fits[key]
        return fit

    def _with_newest(
        self, centre: int, x: Array, feedback: Array, weights: Array
    ) -> tuple[Array, Array, Array]:
        """Without noise, the newest trial is interpolated as exactly as the centre (weight ∞,
        added to the fit if it is not among the nearest): the model then holds the secant
        along the last step, so a step that failed corrects the map where it failed, however
        far it went (a trial of Δ = 64 weighs nothing under 1 / g⁴ beside nearer ones). DFO-LS's
        interpolation set likewise always takes the newest point [CFMR19]."""
        newest = self.n_told - 1
        if newest == centre or newest < self._memory_start() or self._off_model()[newest]:
            return x, feedback, weights
        x_all, feedback_all = self._arrays()
        offset = x_all[newest] - x_all[centre]
        same = np.all(x == offset, axis=1)
        if not same.any():
            x, feedback = np.vstack([x, offset]), np.vstack([feedback, feedback_all[newest]])
            weights, same = np.append(weights, 0.0), np.append(same, True)
        return x, feedback, np.where(same, np.inf, weights)

    def _wide_map(self, centre: int, end: int, least_gap: float = 0.0) -> Array:
        """J of the unweighted affine fit to the 5(d + 1) trials before ``end`` nearest trial
        ``centre`` (besides it, only those at least ``least_gap`` from it, where d + 1 are): a
        secant over the scale those trials span, not a tangent at the finest one (which a
        converged session knows only to rounding)."""
        x_all, feedback_all = self._arrays()
        x = x_all[:end] - x_all[centre]
        gaps = np.sqrt(np.einsum("ij,ij->i", x, x))
        on = self._usable(0, end)
        use = on[(gaps[on] >= least_gap) | (gaps[on] == 0)]
        use = use if use.size > x.shape[1] + 1 else on
        order = use[nearest(gaps[use], 5 * (x.shape[1] + 1))]
        return fit_affine(x[order], feedback_all[:end][order], np.ones(order.size))[1]

    def _store(self, key: tuple[Any, ...], value: Any) -> None:
        self._fits = {k: v for k, v in self._fits.items() if k[2] == self.n_told}
        self._fits[key] = value

    # ------------------------------------------------------------------ tell
    def _observe(self, theta: Array, feedback: Array) -> None:
        assert self.target is not None
        pending, self._pending = self._pending, None
        self._aim_wide = False
        if self.n_told == 1 and self.config.scale is None:
            self._set_scale()  # the feedback's size is known now
        if self.n_told < 2:
            return
        if self._answers_check(theta, pending):
            assert pending is not None
            change = feedback - self._feedback[pending["check"]]
            self._verdict(float(change @ change) < _CHECK_MISS**2 * self._raw_sigma2)
        checked = pending is not None and "check" in pending
        stepped = pending is not None and not checked and np.array_equal(theta, pending["theta"])
        if stepped:
            assert pending is not None
            miss = feedback - np.array(pending["prediction"])
            self._errors = [
                *self._errors[1 - _STEP_MEMORY :],
                (float(miss @ miss), pending["step"]),
            ]
            if len(self._errors) == 1 and self.n_told == self._warmup_size() + 1:
                self._start_due = self._start_unseen(miss, pending)  # 1. right after the warm-up
            errors, steps = np.array(self._errors).T
            self._raw_sigma2 = noise_level(errors, steps)
        self._judge_noise()
        changed = self._notice_change()
        self._update_centre()
        if changed:  # the first step on the new system is not cut, up to Δ₀
            self.radius = max(self.radius, min(self._reach_to_target(), _RADIUS0))
        if self.sigma2 > 0:  # 4. the resolution is raised to the noise once the noise is seen
            floor = self._floor(self._fit(self.centre)[1])
            if self.rho < floor:
                self._count("noise_limited")
                self.rho, self.radius = floor, max(self.radius, floor)
        if not stepped or changed:
            return  # a probe, a θ the learner did not propose, or a new system: no ratio test
        assert pending is not None
        before, predicted = pending["before"], pending["predicted"]
        length = pending.get("length", pending["step"])  # in the region's metric (‖D δ‖)
        miss = feedback - self.target
        gain = before - predicted  # ≤ 0: the model sees no way down (a stationary point)
        ratio = (before - (float(miss @ miss) - self.sigma2)) / gain if gain > 0 else -np.inf
        old = self.radius
        self.radius = max(update_radius(self.radius, ratio, length), self.rho)  # 4.
        if self.radius <= 1.5 * self.rho:
            self.radius = self.rho
        if self.radius != old:
            self._count("trust_shrink" if self.radius < old else "trust_grow")
        if ratio < 0.1 and self._poorly_explored():
            self._geometry_due = True  # 5. blame the geometry before the resolution
        elif ratio < 0.1 and max(length, old) <= self.rho * (1 + _TIE):
            self._refine(self._fit(self.centre)[1])

    def _start_unseen(self, miss: Array, pending: dict[str, Any]) -> bool:
        """1. Whether θ₀ itself is worth a trial after the first step: the curvature that step
        revealed, ĉ = ‖miss‖ / ‖δ‖², at the warm-up's radius 1 would alone account for a miss
        twice as large as the centre's, ĉ ≥ 2 ‖F‖. Then the warm-up's trials, all one scale from θ₀,
        say nothing of θ₀ (a scale far too long for some component puts every one of them far
        worse than the start) and θ₀ is probed, unless it was told already. Only with m ≥ d,
        as the stretch of the region (:func:`step_scaling`): without it θ₀ alone does not
        rescue a badly scaled θ (measured: every session of ``map4x4_scaled`` stalls at
        f/f₀ ≈ 0.1), and with fewer outputs than inputs the first step's miss is as often
        the noise or the curvature of an ordinary task (the archery scenarios: 5–20 % of the
        sessions, a trial lost in each) [ours]. The factor 2 is a margin for a curvature read
        from one step: the exponential residuals of Jennrich–Sampson give ĉ / ‖F‖ up to 1.9
        with θ₀ no better than the best vertex (θ₀ was tried in 26 of 40 sessions, a trial
        lost in each), a badly scaled θ gives 2.5 to 10⁶ in three sessions of four (median
        12; the general benchmark's ``map4x4_scaled``)."""
        length, before = float(pending["step"]), float(pending["before"])
        assert self.target is not None
        few = self.target.size < self.theta0.size
        if few or self.n_prior > 0 or not length > 0 or self._told(self.theta0):
            return False
        with np.errstate(over="ignore"):  # an overflowing curvature is simply large
            return bool(float(np.linalg.norm(miss)) / length**2 >= 2.0 * np.sqrt(before))

    def _told(self, theta: Array) -> bool:
        """Whether ``theta`` is one of the told trials (exactly)."""
        return any(np.array_equal(theta, t) for t in self._thetas)

    def _notice_change(self) -> bool:
        """A change of the system detected (more trials forgotten than before), counted in
        ``changes_detected``. The resolution stays: the geometry is judged on the trials since
        the change, so probes at the resolution rebuild the map. Returns whether it was."""
        start = self._memory_start()
        changed = start > self.forgotten
        if changed:
            self._count("changes_detected")
        self.forgotten = start
        return changed

    def _retargeted(self) -> None:
        """A new target or old trials. Old trials alone: centre on the one closest to the
        target; otherwise the centre stays where the model is best known. The trust radius is
        raised to the Gauss–Newton step to the new target (a converged session has shrunk it),
        so the first step is not cut."""
        if self._distances and self.n_prior == self.n_told:
            self.centre = int(np.argmin(self._distances))
        self._pending = None
        self._cache = None
        self.radius = max(self.radius, 1.0, self._reach_to_target())
        self._aim_wide = self.n_told > self._warmup_size()

    def _reach_to_target(self) -> float:
        """The length of the Gauss–Newton step from the centre to the target (0 before the
        warm-up is done), so that a first step after a new target or a change is not cut."""
        if self.target is None or self.n_told <= self._warmup_size():
            return 0.0
        a, jac = self._fit(self.centre)
        with np.errstate(over="ignore", invalid="ignore"):  # capped right below
            length = float(np.linalg.norm(np.linalg.pinv(jac, rcond=_RCOND) @ (self.target - a)))
        return min(length * (1 + _TIE), _RADIUS_MAX) if np.isfinite(length) else _RADIUS_MAX

    def _update_centre(self) -> None:
        """The centre: without noise, the best trial (the fit interpolates every trial, so its
        value there is the trial's own feedback). With noise, of the current centre, the newest
        trial and the best one, the trial whose fit is closest to the target: the fit averages
        the neighbours, so one lucky shot does not capture the centre.
        """
        assert self.target is not None
        start = self._memory_start()
        best = start + int(np.argmin(self._distances[start:]))
        if self.sigma2 == 0:
            self.centre = best
            return
        candidates = dict.fromkeys([self.centre, self.n_told - 1, best])
        with np.errstate(over="ignore"):  # a miss beyond 1e154 is inf, and loses
            misses = {i: float(np.linalg.norm(self._fit(i)[0] - self.target)) for i in candidates}
        chosen = min(misses, key=lambda i: (misses[i], i))
        if chosen != self.n_told - 1 and self.n_told - 1 != self.centre:
            self._count("centre_kept")
        self.centre = chosen

    def _observe_failure(self, theta: Array) -> None:
        """8. A failed trial: Δ ← ½ min(Δ, its scaled distance from the centre), ρ ≤ Δ. A
        failed noise check is not asked again: the misses' estimate stands, as it would
        without the check."""
        pending, self._pending = self._pending, None
        if self._answers_check(theta, pending):
            self._verdict(smooth=False)
        if not self._thetas:
            return
        gap = float(np.linalg.norm((theta - self._thetas[self.centre]) / self.scale))
        self.radius = 0.5 * min(self.radius, gap) if gap > 0 else 0.5 * self.radius
        self.rho = min(self.rho, self.radius)

    # ------------------------------------------------------------------ state
    def _extra_state(self) -> dict[str, Any]:
        pending = None
        if self._pending is not None:
            pending = {**self._pending, "theta": self._pending["theta"].tolist()}
        return {
            "radius": self.radius,
            "rho": self.rho,
            "centre": self.centre,
            "sigma2": self.sigma2,
            "raw_sigma2": self._raw_sigma2,
            "check": self._check,
            "checked": self._checked,
            "errors": [list(e) for e in self._errors],
            "frame": None if self._frame is None else self._frame.tolist(),
            "pending": pending,
            "geometry_due": self._geometry_due,
            "start_due": self._start_due,
            "aim_wide": self._aim_wide,
            "forgotten": self.forgotten,
        }

    def _load_extra_state(self, extra: dict[str, Any]) -> None:
        self.radius = float(extra["radius"])
        self.rho = float(extra.get("rho", self.radius))
        self.centre = int(extra["centre"])
        sigma2 = float(extra["sigma2"])  # a state saved before the noise check: believed
        self._raw_sigma2 = float(extra.get("raw_sigma2", sigma2))
        self._check = str(extra.get("check", "noisy" if sigma2 > 0 else "none"))
        self._checked = int(extra.get("checked", 0))
        errors = extra.get("errors", [])[-_STEP_MEMORY:]
        self._errors = [(float(e), float(g)) for e, g in errors]
        self._frame = None if extra["frame"] is None else np.array(extra["frame"], dtype=float)
        if self._frame is not None and self.target is not None:
            self._probes = simplex_probes(self._frame, self._warmup_size())
        pending = extra["pending"]
        if pending is not None:
            pending = {**pending, "theta": np.array(pending["theta"], dtype=float)}
        self._pending = pending
        self._geometry_due = bool(extra["geometry_due"])
        self._start_due = bool(extra.get("start_due", False))
        self._aim_wide = bool(extra.get("aim_wide", False))
        self.forgotten = int(extra.get("forgotten", 0))
