"""From DH tolerances to tool errors: first-order bounds, exact worst case, covariance, Monte Carlo.

Errors are world-frame differences ``perturbed - nominal``: position in metres, orientation as a
rotation vector in radians (see :func:`kin.kinematics.pose_error`). Every function broadcasts over
the leading dimensions of ``q``.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable

import numpy as np

from ._checks import count
from ._checks import rng as make_rng
from .kinematics import fkine, param_jacobian, pose_error
from .robot import DHRobot
from .tolerances import Tolerances, check_distribution, parameter_std

# -- first-order worst case (seed eq. 10-11) ---------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class WorstCase:
    """First-order worst-case bound ``e_i = Σ_k |∂p_i/∂k| Δ_k`` (metres, radians).

    Attributes:
        axis: ``(..., 3)`` bound on ``|e_x|, |e_y|, |e_z|`` (m) — the seed's max(e_i) of eq. (10).
        global_error: ``(...)`` the seed's eq. (11), ``sqrt(max e_x² + max e_y² + max e_z²)`` (m).
        orientation: ``(..., 3)`` bound on each rotation-vector component (rad).
        contributions: ``(..., 6, n, 4)`` the terms ``|∂e/∂k| Δ_k``: which parameter contributes what.
    """

    axis: np.ndarray
    global_error: np.ndarray
    orientation: np.ndarray
    contributions: np.ndarray

    def summary(self) -> str:
        ax = np.atleast_2d(self.axis.reshape(-1, 3))[0] * 1e3
        eg = float(np.ravel(self.global_error)[0]) * 1e3
        ori = np.degrees(np.atleast_2d(self.orientation.reshape(-1, 3))[0])
        return (
            "first-order worst case (first pose)\n"
            f"  e_x, e_y, e_z [mm]  {ax[0]:.6f}  {ax[1]:.6f}  {ax[2]:.6f}\n"
            f"  e_g [mm]            {eg:.6f}\n"
            f"  orientation [deg]   {ori[0]:.6f}  {ori[1]:.6f}  {ori[2]:.6f}"
        )


def _bounds(robot: DHRobot, tol: Tolerances) -> np.ndarray:
    if not isinstance(tol, Tolerances):
        raise TypeError(f"tol: expected kin.Tolerances, got {type(tol).__name__}")
    return tol.as_array(robot.n)


def worst_case(robot: DHRobot, q, tol: Tolerances) -> WorstCase:
    """First-order worst-case tool error over the tolerance box (seed eq. 10–11)."""
    return worst_case_from_jacobian(param_jacobian(robot, q), _bounds(robot, tol))


def worst_case_from_jacobian(G: np.ndarray, bounds: np.ndarray) -> WorstCase:
    """:func:`worst_case` from a parameter Jacobian ``G (..., 6, n, 4)`` already computed and the
    ``(n, 4)`` ± bounds: for callers that need several figures at the same poses."""
    contrib = np.abs(G) * bounds
    e = contrib.sum(axis=(-2, -1))
    axis = e[..., :3]
    return WorstCase(
        axis=axis,
        global_error=np.sqrt((axis**2).sum(-1)),
        orientation=e[..., 3:],
        contributions=contrib,
    )


# -- exact worst case --------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class ExactWorstCase:
    """Worst case of the exact perturbed kinematics over the tolerance box.

    Attributes:
        axis: ``(..., 3)`` max over the box of ``|e_x|, |e_y|, |e_z|`` (m).
        global_error: ``(...)`` eq. (11) with the exact axis maxima (m).
        norm: ``(...)`` max over the box of ``|e|`` (m); ``norm <= global_error`` always.
        arg_delta: ``(..., 3, n, 4)`` the deviations that reach each axis maximum.
        first_order: the :class:`WorstCase` bound at the same poses, for comparison.
        method: ``"vertices"`` (every corner of the box, then a local polish) or ``"optimize"``.
    """

    axis: np.ndarray
    global_error: np.ndarray
    norm: np.ndarray
    arg_delta: np.ndarray
    first_order: WorstCase
    method: str

    @property
    def ratio(self) -> np.ndarray:
        """``(..., 3)`` exact / first-order per axis (nan where the bound is zero)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(self.first_order.axis > 0, self.axis / self.first_order.axis, np.nan)

    def summary(self) -> str:
        fo = self.first_order
        rows = [f"exact worst case over the tolerance box ({self.method}), first pose [mm]",
                "            exact       first-order   ratio"]
        ax, fa, r = self.axis.reshape(-1, 3)[0], fo.axis.reshape(-1, 3)[0], self.ratio.reshape(-1, 3)[0]
        for i, name in enumerate("xyz"):
            rows.append(f"  e_{name}     {ax[i] * 1e3:.6f}    {fa[i] * 1e3:.6f}    {r[i]:.4f}")
        rows.append(f"  e_g     {float(np.ravel(self.global_error)[0]) * 1e3:.6f}    "
                    f"{float(np.ravel(fo.global_error)[0]) * 1e3:.6f}")
        rows.append(f"  max |e| {float(np.ravel(self.norm)[0]) * 1e3:.6f}")
        return "\n".join(rows)


def _maximise(robot, q1, T0, B, mask, x0, objective):
    """Local bounded maximisation (L-BFGS-B, analytic gradient) over the free parameters ``mask``.

    ``objective(e, G)`` returns the value and gradient to maximise from the position error ``e (3,)``
    and its derivative ``G (3, m)`` at the current deviations.
    """

    def f(x):
        delta = np.zeros((robot.n, 4))
        delta[mask] = x
        e = fkine(robot, q1, delta)[:3, 3] - T0[:3, 3]
        value, grad = objective(e, param_jacobian(robot, q1, delta)[:3][:, mask])
        return -value, -grad

    from scipy import optimize

    bounds = list(zip(-B[mask], B[mask], strict=True))
    res = optimize.minimize(f, x0, jac=True, method="L-BFGS-B", bounds=bounds)
    return res.x, -float(res.fun)


def _component(row: int, sign: float):
    return lambda e, G: (sign * e[row], sign * G[row])


def _squared_norm(e, G):
    return float(e @ e), 2.0 * (e @ G)


def exact_worst_case(
    robot: DHRobot, q, tol: Tolerances, method: str = "auto", max_vertices: int = 4096
) -> ExactWorstCase:
    """Maximise the exact tool position error over the box ``|δ_k| <= Δ_k``.

    ``method="vertices"`` evaluates all ``2^m`` corners of the box (m = number of non-zero bounds)
    in one batched call, then polishes the best corner of each objective with L-BFGS-B (the
    maximum of a trigonometric function need not sit on a corner). ``"optimize"`` starts from the
    corner that the first-order bound picks (sign of each derivative) instead. ``"auto"`` uses
    vertices when ``2^m <= max_vertices``. Poses are handled one by one (a Python loop): use it to
    check the first-order bound at a few poses, not along long trajectories.
    """
    if method not in ("auto", "vertices", "optimize"):
        raise ValueError(f"method: expected 'auto', 'vertices' or 'optimize', got {method!r}")
    B = _bounds(robot, tol)
    q = robot.check_q(q)
    batch = q.shape[:-1]
    qf = q.reshape(-1, robot.n)
    mask = B > 0
    m = int(mask.sum())
    use_vertices = method == "vertices" or (method == "auto" and 2**m <= max_vertices)
    if use_vertices and m > 20:
        raise ValueError(f"method='vertices' with {m} non-zero bounds means 2^{m} corners; use 'optimize'")
    fo = worst_case(robot, q, tol)
    axis = np.zeros((qf.shape[0], 3))
    norm = np.zeros(qf.shape[0])
    arg = np.zeros((qf.shape[0], 3, robot.n, 4))
    if m:
        if use_vertices:
            signs = np.array(list(itertools.product((-1.0, 1.0), repeat=m)))
            corners = np.zeros((signs.shape[0], robot.n, 4))
            corners[:, mask] = signs * B[mask]
        for j, q1 in enumerate(qf):
            T0 = fkine(robot, q1)
            if use_vertices:
                e = fkine(robot, q1, corners)[:, :3, 3] - T0[:3, 3]
                best_corner = np.argmax(np.abs(e), axis=0)
                # oriented so that e_i > 0 at the start
                starts = [np.sign(e[best_corner[i], i] or 1.0) * corners[best_corner[i], mask] for i in range(3)]
                norm_start = corners[np.argmax((e**2).sum(-1)), mask]
            else:
                G = param_jacobian(robot, q1)[:3][:, mask]
                starts = [np.where(G[i] >= 0, 1.0, -1.0) * B[mask] for i in range(3)]
                norm_start = starts[int(np.argmax(fo.axis.reshape(-1, 3)[j]))]
            for i in range(3):
                # |e_i| = max(e_i, -e_i): polish both signs, -e_i from the mirrored corner
                candidates = [_maximise(robot, q1, T0, B, mask, s * starts[i], _component(i, s)) for s in (1.0, -1.0)]
                bx, best = max(candidates, key=lambda c: c[1])
                axis[j, i] = abs(best)
                arg[j, i][mask] = bx
            _, val = _maximise(robot, q1, T0, B, mask, norm_start, _squared_norm)
            norm[j] = math.sqrt(max(val, 0.0))
    axis = axis.reshape(batch + (3,))
    return ExactWorstCase(
        axis=axis,
        global_error=np.sqrt((axis**2).sum(-1)),
        norm=norm.reshape(batch),
        arg_delta=arg.reshape(batch + (3, robot.n, 4)),
        first_order=fo,
        method="vertices" if use_vertices else "optimize",
    )


# -- statistics: covariance and ellipsoids -----------------------------------------------------------


def parameter_covariance(
    robot: DHRobot, tol: Tolerances, distribution: str = "uniform", k_sigma: float = 3.0
) -> np.ndarray:
    """``(n, 4)`` variances of the parameter errors (independent, zero mean), SI units squared."""
    return parameter_std(_bounds(robot, tol), distribution, k_sigma) ** 2


def covariance(
    robot: DHRobot, q, tol: Tolerances, distribution: str = "uniform", k_sigma: float = 3.0
) -> np.ndarray:
    """First-order covariance of the tool error, ``(..., 6, 6)``: ``Σ = G Σ_p Gᵀ``.

    Rows/columns: position (m) first, then rotation vector (rad). Parameter errors are independent
    with the standard deviation of :func:`kin.tolerances.parameter_std`.
    """
    return covariance_from_jacobian(param_jacobian(robot, q), parameter_covariance(robot, tol, distribution, k_sigma))


def covariance_from_jacobian(G: np.ndarray, variances: np.ndarray) -> np.ndarray:
    """:func:`covariance` from a parameter Jacobian ``G (..., 6, n, 4)`` already computed and the
    ``(n, 4)`` parameter variances (:func:`parameter_covariance`)."""
    Gf = G.reshape(G.shape[:-2] + (-1,))
    return np.einsum("...ik,k,...jk->...ij", Gf, np.asarray(variances).reshape(-1), Gf)


def chi2_quantile(p: float, k: int) -> float:
    """The ``p`` quantile of χ² with ``k`` degrees of freedom (= ``scipy.stats.chi2.ppf``, from
    :mod:`scipy.special`, which loads in a fraction of the time of :mod:`scipy.stats`)."""
    from scipy.special import gammaincinv

    return 2.0 * float(gammaincinv(k / 2.0, p))


@dataclasses.dataclass(frozen=True)
class Ellipsoid:
    """Confidence ellipsoid ``xᵀ Σ⁻¹ x <= χ²_k(p)`` of a k-dimensional Gaussian error.

    Attributes:
        radii: ``(..., k)`` semi-axes, largest first (units of the covariance's square root).
        axes: ``(..., k, k)`` unit directions, column ``i`` for ``radii[..., i]``.
        confidence: the probability p.
        scale: ``sqrt(χ²_k(p))``, the number of standard deviations along each axis.
    """

    radii: np.ndarray
    axes: np.ndarray
    confidence: float
    scale: float

    @property
    def volume(self) -> np.ndarray:
        k = self.radii.shape[-1]
        return math.pi ** (k / 2) / math.gamma(k / 2 + 1) * np.prod(self.radii, axis=-1)


def ellipsoid(cov, confidence: float = 0.95) -> Ellipsoid:
    """The ``confidence`` ellipsoid (χ² with k = ``cov.shape[-1]`` dof) of covariance ``cov (..., k, k)``.

    Use the 3x3 position block for a position ellipsoid, a 2x2 block for its projection on a plane.
    """
    cov = np.asarray(cov, dtype=float)
    if cov.ndim < 2 or cov.shape[-1] != cov.shape[-2]:
        raise ValueError(f"cov: expected shape (..., k, k), got {cov.shape}")
    if not np.isfinite(cov).all():
        raise ValueError("cov: must be finite")
    if not (0.0 < confidence < 1.0):
        raise ValueError(f"confidence: expected a probability in (0, 1), got {confidence!r}")
    k = cov.shape[-1]
    w, V = np.linalg.eigh(0.5 * (cov + np.swapaxes(cov, -1, -2)))
    w, V = w[..., ::-1], V[..., ::-1]
    scale = math.sqrt(chi2_quantile(confidence, k))
    return Ellipsoid(radii=scale * np.sqrt(np.clip(w, 0.0, None)), axes=V, confidence=confidence, scale=scale)


# -- Monte Carlo on the exact kinematics -------------------------------------------------------------

MAX_SAMPLES = 1_000_000_000
"""The ceiling of :func:`monte_carlo`: at most this many pose evaluations (samples × poses). At the
2–2.5 M samples/s measured for one pose on a 2-core machine that is some 7–8 minutes; more is refused."""

EXACT_NORM_VALUES = 1 << 22
"""With ``keep_errors=False``, ``|e_p|`` of every sample is kept, and quantiles are exact, while
samples × poses is at most this (4 Mi values, 32 MB). Beyond it the quantiles come from a log-binned
histogram (:data:`HISTOGRAM_DECADES` decades in at most :data:`HISTOGRAM_BINS` bins per pose), so
memory does not grow with the sample count."""

HISTOGRAM_BINS = 1 << 14
HISTOGRAM_DECADES = 8
"""The histogram spans from 10⁻⁶ to 10² times the largest ``|e_p|`` of the first chunk of samples
(values outside it are counted and interpolated to the exact minimum and maximum). With 2¹⁴ bins
one bin is 10^(8/16384) - 1 = 0.11 % wide: a quantile read from it is within 0.11 % (relative) of the
exact quantile of the same samples. Above 1024 poses the bins per pose shrink to keep the histogram
at 128 MB (2²⁴ / poses bins, at least 1024: 1.8 %)."""

MAX_KEPT_BYTES = 1 << 31
"""``keep_errors=True`` keeps every error vector (48 bytes per sample and pose): refused above 2 GiB."""


class _NormHistogram:
    """Counts of ``|e_p|`` per pose in log-spaced bins (see :data:`HISTOGRAM_BINS`)."""

    def __init__(self, first: np.ndarray, poses: int) -> None:
        self.bins = int(min(HISTOGRAM_BINS, max(1024, (1 << 24) // max(poses, 1))))
        top = first.max(axis=0).reshape(-1)
        top = np.where(top > 0, top, 1.0)  # all zero so far (zero tolerances): any range will do
        self.log_lo = np.log(top) + math.log(10.0) * (2 - HISTOGRAM_DECADES)
        self.step = math.log(10.0) * HISTOGRAM_DECADES / self.bins
        self.counts = np.zeros((top.size, self.bins + 2), dtype=np.int64)  # [under, bins..., over]
        self.min = np.full(top.size, np.inf)
        self.max = np.zeros(top.size)

    def add(self, norms: np.ndarray) -> None:
        x = norms.reshape(norms.shape[0], -1)  # (k, poses)
        with np.errstate(divide="ignore"):
            idx = np.floor((np.log(x) - self.log_lo) / self.step)
        idx = np.clip(np.nan_to_num(idx, nan=-1.0, neginf=-1.0), -1, self.bins).astype(np.int64) + 1
        flat = idx + (self.bins + 2) * np.arange(x.shape[1])
        self.counts += np.bincount(flat.ravel(), minlength=self.counts.size).reshape(self.counts.shape)
        np.minimum(self.min, x.min(axis=0), out=self.min)
        np.maximum(self.max, x.max(axis=0), out=self.max)

    def quantile(self, p: np.ndarray) -> np.ndarray:
        """``(len(p), poses)``: each quantile located in its bin, log-linearly inside it."""
        n = self.counts[0].sum()
        cum = np.cumsum(self.counts, axis=1)
        out = np.empty((p.size, self.counts.shape[0]))
        for j in range(self.counts.shape[0]):
            for i, pi in enumerate(p):
                target = pi * n
                b = int(np.searchsorted(cum[j], max(target, 1e-300), side="left"))
                b = min(b, self.bins + 1)
                below = cum[j, b - 1] if b else 0
                frac = (target - below) / max(self.counts[j, b], 1)
                lo_edge = math.exp(self.log_lo[j] + (b - 1) * self.step)
                hi_edge = lo_edge * math.exp(self.step)
                if b == 0:  # below the histogram: between the exact minimum and its lower edge
                    lo_edge, hi_edge = self.min[j], math.exp(self.log_lo[j])
                elif b == self.bins + 1:  # above it: up to the exact maximum
                    lo_edge, hi_edge = lo_edge, self.max[j]
                lo_edge, hi_edge = min(lo_edge, self.max[j]), min(hi_edge, self.max[j])
                lo_edge, hi_edge = max(lo_edge, self.min[j]), max(hi_edge, self.min[j])
                if lo_edge > 0 and hi_edge > 0:
                    out[i, j] = lo_edge * (hi_edge / lo_edge) ** frac
                else:
                    out[i, j] = lo_edge + frac * (hi_edge - lo_edge)
        return out


@dataclasses.dataclass(frozen=True)
class MonteCarloResult:
    """Samples of the exact tool error ``FK(perturbed) - FK(nominal)``.

    Attributes:
        errors: ``(n_samples, ..., 6)`` position (m) and rotation vector (rad), or ``None`` when
            ``keep_errors=False``.
        position_norm: ``(n_samples, ...)`` ``|e_p|`` (m); ``None`` when ``keep_errors=False`` and
            samples × poses exceeds :data:`EXACT_NORM_VALUES` (the quantiles then come from a
            histogram, within 0.11 %).
        mean: ``(..., 6)`` sample mean.
        covariance: ``(..., 6, 6)`` sample covariance (position block first).
        axis_max: ``(..., 3)`` sample maxima of ``|e_x|, |e_y|, |e_z|`` (m).
        global_error: ``(...)`` eq. (11) from the sample maxima (m).
        orientation_max: ``(..., 3)`` sample maxima of each ``|rotation-vector component|`` (rad).
        n_samples, distribution, sampler: how it was drawn.
        norm_max: ``(...)`` the largest ``|e_p|`` (m).
        quantile_method: ``"exact"`` or ``"histogram"``.
    """

    errors: np.ndarray | None
    position_norm: np.ndarray | None
    mean: np.ndarray
    covariance: np.ndarray
    axis_max: np.ndarray
    global_error: np.ndarray
    orientation_max: np.ndarray
    n_samples: int
    distribution: str
    sampler: str
    norm_max: np.ndarray | None = None
    quantile_method: str = "exact"
    _histogram: _NormHistogram | None = dataclasses.field(default=None, repr=False, compare=False)

    def quantile(self, p) -> np.ndarray:
        """Quantile(s) ``p`` of ``|e_p|`` over the samples (m), shape ``p.shape + (...)``."""
        if self.position_norm is not None:
            return np.quantile(self.position_norm, p, axis=0)
        pa = np.asarray(p, dtype=float)
        if not np.all((pa >= 0) & (pa <= 1)):
            raise ValueError("Quantiles must be in the range [0, 1]")
        batch = self.global_error.shape
        return self._histogram.quantile(pa.reshape(-1)).reshape(pa.shape + batch)

    def summary(self) -> str:
        q50, q95, q99 = (float(np.ravel(self.quantile(p))[0]) * 1e3 for p in (0.5, 0.95, 0.99))
        ax = self.axis_max.reshape(-1, 3)[0] * 1e3
        sd = np.sqrt(np.diagonal(self.covariance, axis1=-2, axis2=-1)).reshape(-1, 6)[0]
        return (
            f"Monte Carlo, {self.n_samples} samples ({self.distribution}, {self.sampler}), first pose\n"
            f"  std x, y, z [mm]       {sd[0] * 1e3:.6f}  {sd[1] * 1e3:.6f}  {sd[2] * 1e3:.6f}\n"
            f"  max |e_x|,|e_y|,|e_z|  {ax[0]:.6f}  {ax[1]:.6f}  {ax[2]:.6f}\n"
            f"  e_g [mm]               {float(np.ravel(self.global_error)[0]) * 1e3:.6f}\n"
            f"  |e| median/95%/99% [mm] {q50:.6f} / {q95:.6f} / {q99:.6f}"
        )


def sample_deviations(
    robot: DHRobot,
    tol: Tolerances,
    n_samples: int,
    distribution: str = "uniform",
    seed: int | np.random.Generator | None = 0,
    sampler: str = "random",
    k_sigma: float = 3.0,
) -> np.ndarray:
    """``(n_samples, n, 4)`` random DH deviations within the tolerances (SI).

    ``"uniform"`` draws each parameter on ``[-Δ, Δ]``; ``"normal"`` with σ = Δ/k_sigma (unbounded).
    ``sampler="sobol"`` uses a scrambled Sobol sequence (scipy.stats.qmc) instead of pseudo-random
    numbers. Parameters with a zero bound stay exactly zero.
    """
    return _Sampler(robot, tol, distribution, seed, sampler, k_sigma).draw(count("n_samples", n_samples, 0))


class _Sampler:
    def __init__(self, robot, tol, distribution, seed, sampler, k_sigma):
        check_distribution(distribution)
        if sampler not in ("random", "sobol"):
            raise ValueError(f"sampler: expected 'random' or 'sobol', got {sampler!r}")
        self.n = robot.n
        self.B = _bounds(robot, tol)
        self.mask = self.B > 0
        self.sd = parameter_std(self.B, distribution, k_sigma)[self.mask]
        self.lim = self.B[self.mask]
        self.distribution = distribution
        self.rng = make_rng(seed)
        m = int(self.mask.sum())
        self.sobol = None
        if sampler == "sobol" and m:
            from scipy.stats import qmc

            self.sobol = qmc.Sobol(d=m, scramble=True, rng=self.rng)

    def draw(self, k: int) -> np.ndarray:
        """``(k, n, 4)`` deviations; parameters with a zero bound are exactly zero."""
        m = int(self.mask.sum())
        if not m or not k:
            return np.zeros((k, self.n, 4))
        if self.sobol is not None:
            u = self.sobol.random(k)
            if self.distribution == "uniform":
                x = (2.0 * u - 1.0) * self.lim
            else:
                from scipy.special import ndtri  # the standard normal quantile

                x = ndtri(np.clip(u, 1e-12, 1 - 1e-12)) * self.sd
        elif self.distribution == "uniform":
            x = self.rng.random((k, m))  # in-place scaling: these arrays are large on the hot path
            x *= 2.0
            x -= 1.0
            x *= self.lim
        else:
            x = self.rng.standard_normal((k, m))
            x *= self.sd
        if m == self.n * 4:
            return x.reshape(k, self.n, 4)
        out = np.zeros((k, self.n * 4))
        out[:, np.flatnonzero(self.mask.ravel())] = x
        return out.reshape(k, self.n, 4)


def monte_carlo(
    robot: DHRobot,
    q,
    tol: Tolerances,
    n_samples: int = 10_000,
    distribution: str = "uniform",
    seed: int | np.random.Generator | None = 0,
    sampler: str = "random",
    k_sigma: float = 3.0,
    chunk_size: int = 1 << 17,
    keep_errors: bool = True,
    progress: Callable[[int, int], None] | None = None,
) -> MonteCarloResult:
    """Monte Carlo of the exact perturbed kinematics.

    Each sample is one perturbed robot (deviations from :func:`sample_deviations`), evaluated at
    every pose of ``q (..., n)``. Work is done in chunks of ``chunk_size`` samples (divided among
    the poses). With ``keep_errors=True`` every error vector is kept (``.errors``; refused above
    :data:`MAX_KEPT_BYTES`). With ``keep_errors=False`` only streaming statistics are: running
    moments about the first chunk's mean (mean, covariance), the maxima, and ``|e_p|`` for the
    quantiles — exactly up to :data:`EXACT_NORM_VALUES` values, beyond in a fixed log-binned
    histogram (within 0.11 %, see :data:`HISTOGRAM_BINS`) — so memory does not depend on
    ``n_samples``. At most :data:`MAX_SAMPLES` samples × poses. ``progress(done, total)`` is
    called after each chunk.
    """
    q = robot.check_q(q)
    batch = q.shape[:-1]
    poses = math.prod(batch)
    n_samples = count("n_samples", n_samples, 2, max(2, MAX_SAMPLES // max(poses, 1)))
    chunk_size = count("chunk_size", chunk_size)
    if keep_errors and n_samples * poses * 48 > MAX_KEPT_BYTES:
        raise ValueError(f"n_samples: keeping {n_samples:,} error vectors at {poses} pose(s) needs "
                         f"{n_samples * poses * 48 / 2**30:.1f} GiB; pass keep_errors=False for streaming statistics")
    sampler_ = _Sampler(robot, tol, distribution, seed, sampler, k_sigma)
    T0 = fkine(robot, q)
    per_chunk = max(1, chunk_size // max(1, poses))
    errors = np.empty((n_samples,) + batch + (6,)) if keep_errors else None
    exact = keep_errors or n_samples * poses <= EXACT_NORM_VALUES
    norms = np.empty((n_samples,) + batch) if exact else None
    hist = None
    s1 = np.zeros(batch + (6,))
    abs_max = np.zeros(batch + (6,))
    norm_max = np.zeros(batch)
    done = 0
    # accumulate about the first chunk's mean, for a numerically stable covariance
    shift = None
    s2 = np.zeros(batch + (6, 6))
    while done < n_samples:
        k = min(per_chunk, n_samples - done)
        delta = sampler_.draw(k).reshape((k,) + (1,) * len(batch) + (robot.n, 4))
        e = pose_error(fkine(robot, q, delta), T0)
        if shift is None:
            shift = e.mean(axis=0)
        c = e - shift
        s1 += c.sum(axis=0)
        s2 += np.einsum("k...i,k...j->...ij", c, c)
        np.maximum(abs_max, np.abs(e).max(axis=0), out=abs_max)
        nk = np.linalg.norm(e[..., :3], axis=-1)
        np.maximum(norm_max, nk.max(axis=0), out=norm_max)
        if norms is not None:
            norms[done : done + k] = nk
        else:
            if hist is None:
                hist = _NormHistogram(nk, poses)
            hist.add(nk)
        if errors is not None:
            errors[done : done + k] = e
        done += k
        if progress is not None:
            progress(done, n_samples)
    mean_c = s1 / n_samples
    cov = (s2 - n_samples * mean_c[..., :, None] * mean_c[..., None, :]) / (n_samples - 1)
    return MonteCarloResult(
        errors=errors,
        position_norm=norms,
        mean=mean_c + shift,
        covariance=cov,
        axis_max=abs_max[..., :3],
        global_error=np.sqrt((abs_max[..., :3] ** 2).sum(-1)),
        orientation_max=abs_max[..., 3:],
        n_samples=n_samples,
        distribution=distribution,
        sampler=sampler,
        norm_max=norm_max,
        quantile_method="exact" if norms is not None else "histogram",
        _histogram=hist,
    )
