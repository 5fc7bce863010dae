"""Global sensitivity of the tool error to the DH tolerances: Sobol indices, Morris screening, and
the first-order variance shares that both must agree with at small tolerances.

Every uncertain parameter (a non-zero bound in the :class:`~kin.Tolerances`) is an input, deviating
uniformly within ±Δ (or normally with σ = Δ / k_sigma), independently of the others. The model is the
exact kinematics: ``output(FK(robot + δ, q) - FK(robot, q))`` with the output

- ``"x"``, ``"y"``, ``"z"``: one component of the tool position error [m];
- ``"norm"``: the position error's length ``|e_p|`` [m];
- ``"orientation"``: the rotation angle ``|w|`` of the orientation error [rad].

Samples are drawn and analysed as SALib does (Saltelli's design and estimators, ``SALib.sample.sobol``
and ``SALib.analyze.sobol``, vectorised here with SALib's own estimator functions and checked equal
to them; ``SALib.sample.morris`` / ``SALib.analyze.morris`` as they are) and evaluated in batches
through :func:`kin.fkine`'s kernel (one call per batch of perturbed robots).

:func:`linear_shares` needs no sampling: from the analytic parameter Jacobian ``J``, the share of
parameter i in the first-order variance is ``J_i² σ_i² / Σ_j J_j² σ_j²`` — for x, y, z exactly what
S1 and ST tend to as the tolerances shrink. ``|e_p|`` and ``|w|`` are not additive even to first
order (the length of a linear function of δ), so for ``"norm"``/``"orientation"`` the shares are
those of ``E|e|²`` (the trace of the first-order covariance block), and Sobol's ST exceeds S1 at any
tolerance scale: that gap is the norm's own interaction, not the kinematics'.

Parameter names follow the table: ``alpha1, a1, theta1, d1, alpha2, ...`` (row i of the robot's
``(n, 4)`` table; for modified DH, ``alpha{i}``/``a{i}`` are row i's α_{i-1}, a_{i-1}). Groups: by
link (``"link1"``, ...) or by kind (``"alpha"``, ``"a"``, ``"theta"``, ``"d"``), as SALib groups.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from .kinematics import fkine, param_jacobian, rotation_error
from .robot import PARAM_NAMES, DHRobot
from .tolerances import Tolerances, check_distribution, parameter_std

OUTPUTS = ("norm", "x", "y", "z", "orientation")
GROUPS = (None, "link", "kind")
EVAL_BATCH = 1 << 17
"""Perturbed robots per kernel call."""


# -- the problem ---------------------------------------------------------------------------------------


def parameter_labels(robot: DHRobot) -> list[str]:
    """``alpha1, a1, theta1, d1, alpha2, ...``: one label per entry of the ``(n, 4)`` table."""
    return [f"{k}{i + 1}" for i in range(robot.n) for k in PARAM_NAMES]


@dataclasses.dataclass(frozen=True)
class _Problem:
    robot: DHRobot
    q: np.ndarray  # (m, n)
    single: bool
    mask: np.ndarray  # (n, 4) uncertain parameters
    bounds: np.ndarray  # (D,) ±Δ
    sd: np.ndarray  # (D,) standard deviations
    names: list[str]
    distribution: str
    groups: str | None
    output: str

    @property
    def D(self) -> int:
        return int(self.mask.sum())

    def salib(self) -> dict:
        problem = {"num_vars": self.D, "names": list(self.names)}
        if self.distribution == "uniform":
            problem["bounds"] = [[-b, b] for b in self.bounds]
        else:
            problem["bounds"] = [[0.0, s] for s in self.sd]
            problem["dists"] = ["norm"] * self.D
        if self.groups is not None:
            problem["groups"] = self.group_labels()
        return problem

    def group_labels(self) -> list[str]:
        rows, cols = np.nonzero(self.mask)
        if self.groups == "link":
            return [f"link{r + 1}" for r in rows]
        return [PARAM_NAMES[c] for c in cols]

    def factor_names(self) -> list[str]:
        """Names of the indices SALib reports: parameters, or groups in order of first appearance."""
        if self.groups is None:
            return list(self.names)
        return list(dict.fromkeys(self.group_labels()))


def _problem(robot: DHRobot, q, tol: Tolerances, output: str, distribution: str, k_sigma: float,
             groups: str | None) -> _Problem:
    if not isinstance(tol, Tolerances):
        raise TypeError(f"tol: expected kin.Tolerances, got {type(tol).__name__}")
    if output not in OUTPUTS:
        raise ValueError(f"output: expected one of {OUTPUTS}, got {output!r}")
    if groups not in GROUPS:
        raise ValueError(f"groups: expected one of {GROUPS}, got {groups!r}")
    check_distribution(distribution)
    q = robot.check_q(q)
    if q.ndim > 2:
        raise ValueError(f"q: expected shape ({robot.n},) or (m, {robot.n}), got {q.shape}")
    single = q.ndim == 1
    q2 = np.atleast_2d(q)
    if q2.shape[0] < 1:
        raise ValueError("q: needs at least one pose")
    B = tol.as_array(robot.n)
    mask = B > 0
    if not mask.any():
        raise ValueError("tol: every tolerance is zero; there is nothing to be sensitive to")
    names = [n for n, keep in zip(parameter_labels(robot), mask.ravel(), strict=True) if keep]
    sd = parameter_std(B, distribution, k_sigma)[mask]
    return _Problem(robot, q2, single, mask, B[mask], sd, names, distribution, groups, output)


def _evaluate(pb: _Problem, X: np.ndarray) -> np.ndarray:
    """Model outputs ``(M, m)`` for parameter samples ``X (M, D)`` at every pose of ``pb.q``."""
    robot, q = pb.robot, pb.q
    M, m = X.shape[0], q.shape[0]
    T0 = fkine(robot, q)
    Y = np.empty((M, m))
    idx = np.flatnonzero(pb.mask.ravel())
    per = max(1, EVAL_BATCH // m)
    for s in range(0, M, per):
        e = min(M, s + per)
        delta = np.zeros((e - s, robot.n * 4))
        delta[:, idx] = X[s:e]
        T = fkine(robot, q, delta.reshape(e - s, 1, robot.n, 4))  # (k, m, 4, 4)
        if pb.output == "orientation":
            w = rotation_error(T[..., :3, :3], T0[..., :3, :3])
            Y[s:e] = np.linalg.norm(w, axis=-1)
            continue
        dp = T[..., :3, 3] - T0[:, :3, 3]
        if pb.output == "norm":
            Y[s:e] = np.linalg.norm(dp, axis=-1)
        else:
            Y[s:e] = dp[..., "xyz".index(pb.output)]
    return Y


def _check_n(name: str, n, minimum: int) -> int:
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < minimum:
        raise ValueError(f"{name}: expected a whole number >= {minimum}, got {n!r}")
    return int(n)


def _salib_seed(seed: int) -> int:
    # SALib's analyze treats a falsy seed as "no seed" (global state): keep it non-zero
    return int(seed) + 1


# -- SALib's Sobol design and estimators, vectorised ------------------------------------------------------
#
# SALib.sample.sobol.sample builds Saltelli's matrix in a triple Python loop (~1.5 s for n = 4096 and
# 24 parameters) and SALib.analyze.sobol.analyze bootstraps one parameter at a time (~1.5 s more).
# The two functions below produce the same numbers (checked against SALib in the tests) with array
# operations: the same scrambled Sobol base sequence and row layout, SALib's own scaling, SALib's
# estimators (Saltelli 2010 first order, Jansen total) and bootstrap indices.


def _group_masks(problem: dict) -> np.ndarray:
    """``(Dg, D)`` bool: which parameters each SALib factor (parameter or group) moves."""
    D = problem["num_vars"]
    groups = problem.get("groups")
    if not groups:
        return np.eye(D, dtype=bool)
    names = list(dict.fromkeys(groups))  # SALib's order: first appearance
    return np.array([[g == name for g in groups] for name in names])


def _saltelli_sample(problem: dict, n: int, second_order: bool, seed: int) -> np.ndarray:
    """``SALib.sample.sobol.sample(problem, n, calc_second_order=second_order, seed=seed)``, vectorised."""
    from SALib.util import scale_samples
    from scipy.stats import qmc

    D = problem["num_vars"]
    masks = _group_masks(problem)
    Dg = masks.shape[0]
    base = qmc.Sobol(d=2 * D, scramble=True, seed=seed).random(n)
    A, B = base[:, :D], base[:, D:]
    stride = 2 * Dg + 2 if second_order else Dg + 2
    X = np.empty((n, stride, D))
    X[:, 0] = A
    X[:, 1 : Dg + 1] = np.where(masks[None], B[:, None], A[:, None])
    if second_order:
        X[:, Dg + 1 : 2 * Dg + 1] = np.where(masks[None], A[:, None], B[:, None])
    X[:, -1] = B
    return scale_samples(X.reshape(-1, D), problem)


def _sobol_indices(Dg: int, Y: np.ndarray, num_resamples: int, conf_level: float, seed: int, second_order: bool = False,
                   block: int = 8):
    """S1, ST (and S2) with their bootstrap half-widths exactly as ``SALib.analyze.sobol.analyze``
    computes them, from one output column ``Y`` laid out by :func:`_saltelli_sample`.

    SALib's estimators — first order ``mean(B (AB_j - A)) / var``, Saltelli et al. 2010; total
    ``mean((A - AB_j)²) / 2 var``, Jansen 1999; second order ``mean(BA_j AB_k - A B) / var - S1_j - S1_k``,
    Saltelli 2002; ``var`` over A and B — on all parameters at once, the
    variance of each bootstrap resample computed once instead of once per parameter, with SALib's
    normalisation of Y and its resample indices (``default_rng(seed).integers``).
    """
    from SALib.analyze.sobol import separate_output_values
    from scipy.stats import norm

    step = 2 * Dg + 2 if second_order else Dg + 2
    N = Y.size // step
    Y = (Y - Y.mean()) / Y.std()
    A, B, AB, BA = separate_output_values(Y, Dg, N, second_order)
    r = np.random.default_rng(seed).integers(N, size=(N, num_resamples))
    Z = norm.ppf(0.5 + conf_level / 2)
    var = np.var(np.r_[A, B], axis=0)
    S1 = np.mean(B[:, None] * (AB - A[:, None]), axis=0) / var
    ST = 0.5 * np.mean((A[:, None] - AB) ** 2, axis=0) / var
    Ar, Br = A[r], B[r]  # (N, R)
    var_r = np.var(np.r_[Ar, Br], axis=0)[:, None]  # (R, 1)
    c1 = np.empty(Dg)
    cT = np.empty(Dg)
    for s in range(0, Dg, block):  # (N, R, block) at a time bounds the bootstrap's memory
        d = AB[r, s : s + block] - Ar[..., None]
        c1[s : s + block] = Z * (np.mean(Br[..., None] * d, axis=0) / var_r).std(axis=0, ddof=1)
        cT[s : s + block] = Z * (0.5 * np.mean(d**2, axis=0) / var_r).std(axis=0, ddof=1)
    if not second_order:
        return S1, ST, c1, cT, None, None
    # second order: all pairs at once, mean(BA_j AB_k) as one batched matrix product per resample
    ABr = np.ascontiguousarray(AB[r].transpose(1, 0, 2))  # (R, N, Dg)
    BAr = np.ascontiguousarray(BA[r].transpose(1, 2, 0))  # (R, Dg, N)
    S1r = np.mean(Br.T[..., None] * (ABr - Ar.T[..., None]), axis=1) / var_r  # (R, Dg)
    Vr = (BAr @ ABr / N - np.mean(Ar * Br, axis=0)[:, None, None]) / var_r[..., None]
    V = (BA.T @ AB / N - np.mean(A * B)) / var
    iu = np.triu_indices(Dg, 1)
    S2 = np.full((Dg, Dg), np.nan)
    S2c = np.full((Dg, Dg), np.nan)
    S2[iu] = (V - S1[:, None] - S1[None, :])[iu]
    S2c[iu] = Z * (Vr - S1r[:, :, None] - S1r[:, None, :])[:, iu[0], iu[1]].std(axis=0, ddof=1)
    return S1, ST, c1, cT, S2, S2c


# -- Sobol -----------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class SobolResult:
    """Sobol indices of one output with respect to the uncertain DH parameters (or their groups).

    Attributes:
        names: one label per index (``"a2"``, ``"theta3"``, or group names), table order.
        S1, ST: first-order and total indices, ``(D,)`` for one pose or ``(m, D)`` per pose.
        S1_conf, ST_conf: half-widths of their ``conf_level`` bootstrap intervals, same shapes.
        S2, S2_conf: ``(D, D)`` second-order indices (upper triangle) at one pose, or ``None``.
        q: ``(dof,)`` or ``(m, dof)`` poses; output, n, distribution, groups, seed: the settings.
        variance: ``(m,)`` or scalar output variance of the sample (SI units squared).
    """

    names: list[str]
    S1: np.ndarray
    ST: np.ndarray
    S1_conf: np.ndarray
    ST_conf: np.ndarray
    S2: np.ndarray | None
    S2_conf: np.ndarray | None
    q: np.ndarray
    output: str
    n: int
    distribution: str
    groups: str | None
    seed: int
    variance: np.ndarray | float
    model_runs: int

    @property
    def per_pose(self) -> bool:
        return self.S1.ndim == 2

    def _mean(self, x, conf: bool = False):
        if not self.per_pose:
            return x
        if conf:  # independent errors of the per-pose estimates
            return np.sqrt((x**2).sum(0)) / x.shape[0]
        return x.mean(0)

    @property
    def S1_mean(self) -> np.ndarray:
        """S1 averaged over the poses (S1 itself for one pose)."""
        return self._mean(self.S1)

    @property
    def ST_mean(self) -> np.ndarray:
        return self._mean(self.ST)

    @property
    def S1_conf_mean(self) -> np.ndarray:
        return self._mean(self.S1_conf, conf=True)

    @property
    def ST_conf_mean(self) -> np.ndarray:
        return self._mean(self.ST_conf, conf=True)

    def ranking(self) -> list[str]:
        """Names by decreasing (mean) ST."""
        order = np.argsort(-self.ST_mean, kind="stable")
        return [self.names[i] for i in order]

    def table(self, top: int | None = None) -> str:
        """Ranked text table of S1 and ST (means over the poses when there are several)."""
        order = np.argsort(-self.ST_mean, kind="stable")[: top or None]
        where = f"mean over {self.S1.shape[0]} poses" if self.per_pose else "one pose"
        lines = [f"Sobol indices of {self.output} ({where}; n = {self.n}, {self.model_runs:,} model runs)",
                 f"{'parameter':<12} {'S1':>8} {'±':>7} {'ST':>8} {'±':>7}"]
        S1, ST, c1, cT = self.S1_mean, self.ST_mean, self.S1_conf_mean, self.ST_conf_mean
        for i in order:
            lines.append(f"{self.names[i]:<12} {S1[i]:8.4f} {c1[i]:7.4f} {ST[i]:8.4f} {cT[i]:7.4f}")
        lines.append(f"{'sum':<12} {S1.sum():8.4f} {'':7} {ST.sum():8.4f}")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return {
            "method": "sobol", "output": self.output, "n": self.n, "model_runs": self.model_runs,
            "distribution": self.distribution, "groups": self.groups, "seed": self.seed,
            "names": self.names, "S1": self.S1.tolist(), "ST": self.ST.tolist(),
            "S1_conf": self.S1_conf.tolist(), "ST_conf": self.ST_conf.tolist(),
            "S1_mean": self.S1_mean.tolist(), "ST_mean": self.ST_mean.tolist(), "ranking": self.ranking(),
        }


def sobol(
    robot: DHRobot,
    q,
    tol: Tolerances,
    output: str = "norm",
    n: int = 1024,
    seed: int = 0,
    distribution: str = "uniform",
    k_sigma: float = 3.0,
    groups: str | None = None,
    second_order: bool = False,
    num_resamples: int = 100,
    conf_level: float = 0.95,
) -> SobolResult:
    """Sobol first-order and total indices of ``output`` at ``q`` (``(dof,)`` or ``(m, dof)``).

    ``n`` base samples (a power of two, for the Sobol sequence's balance) give ``n (D + 2)`` model
    runs, ``n (2D + 2)`` with ``second_order``; D is the number of uncertain parameters (or groups).
    With several poses the same parameter sample is evaluated at every pose and the indices are per
    pose (``(m, D)``), with their mean over the poses in ``.S1_mean``/``.ST_mean``.
    """
    n = _check_n("n", n, 2)
    if n & (n - 1):
        raise ValueError(f"n: expected a power of two (the Sobol sequence's balance), got {n}")
    pb = _problem(robot, q, tol, output, distribution, k_sigma, groups)
    if second_order and not pb.single:
        raise ValueError("second_order: only for one pose")
    problem = pb.salib()
    X = _saltelli_sample(problem, n, second_order, int(seed))
    Y = _evaluate(pb, X)
    names = pb.factor_names()
    G = len(names)
    S1 = np.empty((Y.shape[1], G))
    ST, c1, cT = np.empty_like(S1), np.empty_like(S1), np.empty_like(S1)
    S2 = S2c = None
    var = Y.var(axis=0)
    for j in range(Y.shape[1]):
        if var[j] == 0.0:
            raise ValueError(f"output {output!r} does not vary at pose {j} with these tolerances")
        S1[j], ST[j], c1[j], cT[j], S2, S2c = _sobol_indices(G, Y[:, j], num_resamples, conf_level,
                                                             _salib_seed(seed), second_order)
    if pb.single:
        S1, ST, c1, cT, var = S1[0], ST[0], c1[0], cT[0], float(var[0])
    return SobolResult(names, S1, ST, c1, cT, S2, S2c, np.asarray(q, dtype=float), output, n, distribution, groups,
                       int(seed), var, int(X.shape[0]))


# -- Morris ----------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class MorrisResult:
    """Morris elementary effects: ``mu_star`` (mean |effect|, importance), ``sigma`` (spread:
    interactions or non-linearity), ``mu``, ``mu_star_conf``; ``(D,)`` or ``(m, D)``, output units."""

    names: list[str]
    mu: np.ndarray
    mu_star: np.ndarray
    sigma: np.ndarray
    mu_star_conf: np.ndarray
    q: np.ndarray
    output: str
    trajectories: int
    num_levels: int
    groups: str | None
    seed: int
    model_runs: int

    @property
    def mu_star_mean(self) -> np.ndarray:
        return self.mu_star.mean(0) if self.mu_star.ndim == 2 else self.mu_star

    def ranking(self) -> list[str]:
        order = np.argsort(-self.mu_star_mean, kind="stable")
        return [self.names[i] for i in order]

    def table(self, top: int | None = None) -> str:
        mu_s = self.mu_star_mean
        sig = self.sigma.mean(0) if self.sigma.ndim == 2 else self.sigma
        order = np.argsort(-mu_s, kind="stable")[: top or None]
        unit, k = ("deg", 180 / math.pi) if self.output == "orientation" else ("mm", 1e3)
        lines = [f"Morris screening of {self.output} ({self.trajectories} trajectories, {self.model_runs:,} runs) "
                 f"[{unit} per unit of the normalised range]", f"{'parameter':<12} {'mu*':>10} {'sigma':>10}"]
        for i in order:
            lines.append(f"{self.names[i]:<12} {mu_s[i] * k:10.5f} {sig[i] * k:10.5f}")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return {"method": "morris", "output": self.output, "trajectories": self.trajectories,
                "num_levels": self.num_levels, "groups": self.groups, "seed": self.seed,
                "model_runs": self.model_runs, "names": self.names, "mu": self.mu.tolist(),
                "mu_star": self.mu_star.tolist(), "sigma": self.sigma.tolist(),
                "mu_star_conf": self.mu_star_conf.tolist(), "ranking": self.ranking()}


def morris(
    robot: DHRobot,
    q,
    tol: Tolerances,
    output: str = "norm",
    trajectories: int = 50,
    num_levels: int = 4,
    seed: int = 0,
    distribution: str = "uniform",
    k_sigma: float = 3.0,
    groups: str | None = None,
    num_resamples: int = 100,
    conf_level: float = 0.95,
) -> MorrisResult:
    """Morris screening (μ*, σ) with the calling convention of :func:`sobol`; ``trajectories (D + 1)``
    model runs."""
    from SALib.analyze import morris as morris_analyze
    from SALib.sample import morris as morris_sample

    trajectories = _check_n("trajectories", trajectories, 2)
    num_levels = _check_n("num_levels", num_levels, 2)
    pb = _problem(robot, q, tol, output, distribution, k_sigma, groups)
    problem = pb.salib()
    X = morris_sample.sample(problem, trajectories, num_levels=num_levels, seed=int(seed))
    Y = _evaluate(pb, X)
    names = pb.factor_names()
    G = len(names)
    mu, mu_s, sig, conf = (np.empty((Y.shape[1], G)) for _ in range(4))
    for j in range(Y.shape[1]):
        r = morris_analyze.analyze(problem, X, Y[:, j], num_resamples=num_resamples, conf_level=conf_level,
                                   num_levels=num_levels, seed=_salib_seed(seed))
        mu[j], mu_s[j], sig[j], conf[j] = r["mu"], r["mu_star"], r["sigma"], r["mu_star_conf"]
    if pb.single:
        mu, mu_s, sig, conf = mu[0], mu_s[0], sig[0], conf[0]
    return MorrisResult(names, mu, mu_s, sig, conf, np.asarray(q, dtype=float), output, trajectories, num_levels,
                        groups, int(seed), int(X.shape[0]))


# -- first-order variance shares ----------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class LinearShares:
    """First-order variance shares ``J_i² σ_i² / Σ J_j² σ_j²`` (sum to 1 per pose).

    ``shares`` is ``(D,)`` or ``(m, D)``; ``variance`` the first-order variance of the output (of
    ``|e|²``'s mean, i.e. the covariance trace, for ``norm``/``orientation``) in SI units squared.
    """

    names: list[str]
    shares: np.ndarray
    variance: np.ndarray | float
    q: np.ndarray
    output: str
    groups: str | None

    @property
    def shares_mean(self) -> np.ndarray:
        return self.shares.mean(0) if self.shares.ndim == 2 else self.shares

    def ranking(self) -> list[str]:
        order = np.argsort(-self.shares_mean, kind="stable")
        return [self.names[i] for i in order]

    def to_dict(self) -> dict:
        return {"method": "linear_shares", "output": self.output, "groups": self.groups, "names": self.names,
                "shares": self.shares.tolist(), "shares_mean": self.shares_mean.tolist(), "ranking": self.ranking()}


def linear_shares(robot: DHRobot, q, tol: Tolerances, output: str = "norm", distribution: str = "uniform",
                  k_sigma: float = 3.0, groups: str | None = None) -> LinearShares:
    """First-order variance shares from the analytic parameter Jacobian (no sampling).

    For ``x``/``y``/``z`` the limit of Sobol's S1 and ST at small tolerances; for ``norm`` and
    ``orientation`` the shares of the first-order ``E|e|²`` (the trace of the position or orientation
    covariance block). Grouped shares are the sums over the group.
    """
    pb = _problem(robot, q, tol, output, distribution, k_sigma, groups)
    G = param_jacobian(robot, pb.q)[..., pb.mask]  # (m, 6, D)
    rows = {"x": [0], "y": [1], "z": [2], "norm": [0, 1, 2], "orientation": [3, 4, 5]}[output]
    contrib = (G[:, rows] ** 2).sum(1) * pb.sd**2  # (m, D)
    total = contrib.sum(1)
    if np.any(total == 0):
        raise ValueError(f"output {output!r} has zero first-order variance at some pose with these tolerances")
    shares = contrib / total[:, None]
    names = pb.factor_names()
    if groups is not None:
        labels = pb.group_labels()
        shares = np.stack([shares[:, [k for k, lb in enumerate(labels) if lb == g]].sum(1) for g in names], 1)
    if pb.single:
        shares, total = shares[0], float(total[0])
    return LinearShares(names, shares, total, np.asarray(q, dtype=float), output, groups)


# -- figures ---------------------------------------------------------------------------------------------


def plot_indices(result: SobolResult, path: str | Path, top: int | None = 15, title: str | None = None) -> Path:
    """Ranked bar chart of S1 and ST with their confidence intervals (means over the poses)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    order = np.argsort(-result.ST_mean, kind="stable")[: top or None]
    x = np.arange(order.size)
    fig, ax = plt.subplots(figsize=(max(6.0, 0.45 * order.size + 2), 4.2))
    ax.bar(x - 0.2, result.S1_mean[order], 0.4, yerr=result.S1_conf_mean[order], capsize=3, label="S1 (first order)")
    ax.bar(x + 0.2, result.ST_mean[order], 0.4, yerr=result.ST_conf_mean[order], capsize=3, label="ST (total)")
    ax.set_xticks(x, [result.names[i] for i in order], rotation=45, ha="right")
    ax.set_ylabel("Sobol index")
    ax.set_ylim(bottom=min(0.0, float((result.S1_mean[order] - result.S1_conf_mean[order]).min())))
    where = f"mean over {result.S1.shape[0]} poses" if result.per_pose else "one pose"
    ax.set_title(title or f"Sobol indices of {result.output} ({where}, n = {result.n})")
    ax.legend()
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_heatmap(result: SobolResult, path: str | Path, index: str = "ST", top: int | None = 24) -> Path:
    """Pose × parameter heat map of ``ST`` (or ``S1``) for a per-pose result."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not result.per_pose:
        raise ValueError("plot_heatmap: needs a result for several poses (q of shape (m, dof))")
    if index not in ("S1", "ST"):
        raise ValueError(f"index: expected 'S1' or 'ST', got {index!r}")
    M = getattr(result, index)
    order = np.argsort(-result.ST_mean, kind="stable")[: top or None]
    fig, ax = plt.subplots(figsize=(max(6.0, 0.35 * order.size + 2), max(3.0, 0.12 * M.shape[0] + 1.5)))
    im = ax.imshow(M[:, order], aspect="auto", cmap="viridis", vmin=0, vmax=max(1e-9, float(M.max())),
                   interpolation="nearest")
    ax.set_xticks(np.arange(order.size), [result.names[i] for i in order], rotation=45, ha="right")
    ax.set_ylabel("pose")
    ax.set_title(f"{index} of {result.output} per pose")
    fig.colorbar(im, ax=ax, label=index)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
