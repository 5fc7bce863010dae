"""Tolerance allocation: the cheapest DH tolerances that meet an accuracy spec, with a certificate.

To first order the per-axis worst-case bound of the seed paper's eq. (10) is linear in the vector of
tolerances Δ ≥ 0 with non-negative coefficients ``|∂e/∂p_j|``, so its eq. (11)
``e_g(q; Δ) = ‖A(q) Δ + c(q)‖₂`` is convex in Δ (``c`` collects the parameters whose tolerance is
fixed). ``e_g(q_k) ≤ S`` at every pose of a set is a set of second-order cones. The statistical
version bounds the largest semi-axis of the position confidence ellipsoid,
``χ²₃(p) · λ_max(Σ_j σ_j² g_j g_jᵀ) ≤ S²`` with σ_j = Δ_j/√3 (uniform deviations): a linear matrix
inequality in σ². The cost–tolerance curves used here are convex and decreasing in Δ (and stay
convex when written in σ² = Δ²/3), so the problem is convex and its global optimum is computed with
cvxpy's conic solver Clarabel (interior point, bundled with cvxpy; SCS as a fall-back).

Every result carries its own optimality certificate, computed here and not taken from the solver:
from the solver's multipliers a Lagrange dual bound ``lower_bound`` (valid for any non-negative
multipliers: weak duality), so ``duality_gap = (cost − lower_bound) / cost`` bounds how far the
cost can be from the global minimum.

Units: SI inside (m, rad); :meth:`Allocation.summary` speaks mm and degrees. Parameters are named
by their DH subscripts (``a2``, ``θ3``); for modified DH row i holds α_{i−1}, a_{i−1}, θ_i, d_i.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from .kinematics import param_jacobian
from .propagation import chi2_quantile
from .robot import PARAM_NAMES, DHRobot
from .tolerances import Tolerances

METHODS = ("worst_case", "statistical")
COST_MODELS = ("reciprocal", "power", "exponential")
DEFAULT_REFERENCE = Tolerances.from_mm_deg(a=0.05, d=0.05, alpha=0.01, theta=0.01)
"""The README's tolerances: a, d ±0.05 mm; α, θ ±0.01°."""
DEFAULT_MAX_RELAX = 1000.0
"""Without an upper bound a tolerance may grow to this multiple of its reference."""
ACTIVE_RTOL = 1e-4
"""A pose is active (the spec binds there) when its error is within this fraction of the spec."""
_KIND_SYMBOL = {"alpha": "α", "a": "a", "theta": "θ", "d": "d"}
_KIND_ALIASES = {"alpha": "alpha", "α": "alpha", "a": "a", "theta": "theta", "θ": "theta", "d": "d"}
_SAFETY = 1e-9  # polished solutions meet the spec with this relative margin


# -- parameter names ---------------------------------------------------------------------------------


def param_labels(robot: DHRobot, greek: bool = True) -> np.ndarray:
    """``(n, 4)`` names of the DH parameters by their subscripts: ``α1, a1, θ1, d1`` for standard DH
    row 1; modified DH row i holds ``α_{i−1}, a_{i−1}, θ_i, d_i``."""
    out = np.empty((robot.n, 4), dtype=object)
    for i in range(robot.n):
        for k, kind in enumerate(PARAM_NAMES):
            sub = i if (robot.modified and kind in ("alpha", "a")) else i + 1
            out[i, k] = f"{_KIND_SYMBOL[kind] if greek else kind}{sub}"
    return out


def _lookup(robot: DHRobot, key: str) -> tuple[str, int | None]:
    """``"theta"`` → (theta, None: every link); ``"a2"``/``"θ3"`` → (kind, row index)."""
    text = str(key).strip()
    for alias in sorted(_KIND_ALIASES, key=len, reverse=True):
        if text.startswith(alias):
            rest = text[len(alias):]
            kind = _KIND_ALIASES[alias]
            if rest == "":
                return kind, None
            if rest.isdigit():
                sub = int(rest)
                row = sub if (robot.modified and kind in ("alpha", "a")) else sub - 1
                if not 0 <= row < robot.n:
                    break
                return kind, row
    raise ValueError(f"parameter {key!r}: expected a kind (alpha, a, theta, d) or a DH parameter such as "
                     f"{', '.join(param_labels(robot, greek=False)[min(1, robot.n - 1)])}")


def _per_param(robot: DHRobot, name: str, value: Any, default: float, allow_nan: bool = False) -> np.ndarray:
    """``(n, 4)`` from ``None`` (default), a scalar, an ``(n, 4)`` array, or a mapping of kind /
    parameter name → scalar or per-link list (later, more specific keys override)."""
    n = robot.n
    out = np.full((n, 4), float(default))
    if value is None:
        return out
    if isinstance(value, Mapping):
        items = sorted(value.items(), key=lambda kv: _lookup(robot, kv[0])[1] is not None)
        for key, v in items:
            kind, row = _lookup(robot, key)
            col = PARAM_NAMES.index(kind)
            arr = _finite_array(f"{name}[{key!r}]", v, allow_nan)
            if row is None:
                if arr.ndim == 0:
                    out[:, col] = arr
                elif arr.shape == (n,):
                    out[:, col] = arr
                else:
                    raise ValueError(f"{name}[{key!r}]: expected a number or {n} values (one per link), got shape {arr.shape}")
            else:
                if arr.ndim != 0:
                    raise ValueError(f"{name}[{key!r}]: expected one number for one parameter, got shape {arr.shape}")
                out[row, col] = arr
        return out
    arr = _finite_array(name, value, allow_nan)
    if arr.ndim == 0:
        return np.full((n, 4), float(arr))
    if arr.shape != (n, 4):
        raise ValueError(f"{name}: expected a number, a mapping by kind/parameter or shape ({n}, 4), got shape {arr.shape}")
    return arr.copy()


def _finite_array(name: str, v: Any, allow_nan: bool = False) -> np.ndarray:
    try:
        arr = np.array(v, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected numbers, got {v!r}") from exc
    bad = np.isinf(arr) | (np.isnan(arr) if not allow_nan else np.zeros(arr.shape, bool))
    if bad.any():
        raise ValueError(f"{name}: must be finite, got {v!r}")
    return arr


def _bounds(robot: DHRobot, bounds: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(lo, hi)`` each ``(n, 4)`` SI from a mapping key → (min, max) or a pair of Tolerances."""
    n = robot.n
    lo, hi = np.zeros((n, 4)), np.full((n, 4), np.nan)
    if bounds is None:
        return lo, hi
    if isinstance(bounds, tuple | list) and len(bounds) == 2 and all(isinstance(b, Tolerances) for b in bounds):
        return bounds[0].as_array(n).copy(), bounds[1].as_array(n).copy()
    if not isinstance(bounds, Mapping):
        raise ValueError("bounds: expected a mapping of kind or parameter → (min, max) in SI units, "
                         "or a pair (Tolerances min, Tolerances max)")
    items = sorted(bounds.items(), key=lambda kv: _lookup(robot, kv[0])[1] is not None)
    for key, pair in items:
        kind, row = _lookup(robot, key)
        col = PARAM_NAMES.index(kind)
        if not isinstance(pair, Sequence) or isinstance(pair, str) or len(pair) != 2:
            raise ValueError(f"bounds[{key!r}]: expected (min, max), got {pair!r}")
        for j, target in enumerate((lo, hi)):
            v = pair[j]
            if v is None:
                continue
            arr = _finite_array(f"bounds[{key!r}]", v)
            if (arr < 0).any():
                raise ValueError(f"bounds[{key!r}]: tolerances are >= 0, got {pair!r}")
            if row is None:
                if arr.ndim not in (0,) and arr.shape != (n,):
                    raise ValueError(f"bounds[{key!r}]: expected numbers or {n} values per bound, got {pair!r}")
                target[:, col] = arr
            else:
                if arr.ndim:
                    raise ValueError(f"bounds[{key!r}]: one parameter takes one (min, max), got {pair!r}")
                target[row, col] = arr
    return lo, hi


# -- cost models -------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class CostModel:
    """Cost of one parameter as a function of its relative tolerance ``x = Δ/Δ_ref`` (1 at x = 1 for
    the named models); the total is ``Σ_j w_j φ(x_j)``.

    ``reciprocal`` φ = 1/x; ``power`` φ = x^(−p) (``param`` = p > 0, default 2); ``exponential``
    φ = exp(−b (x − 1)) (``param`` = b > 0, default 1); ``callable``: a function of a cvxpy
    expression returning the elementwise cost with cvxpy atoms (convex and non-increasing in x).
    The exponential model costs only e^b at Δ = 0: give it minimum bounds (process capability), or
    it may drive a cheap-to-tighten tolerance to zero.
    """

    kind: str
    param: float = float("nan")
    func: Callable | None = None

    @classmethod
    def make(cls, cost: Any) -> CostModel:
        if isinstance(cost, CostModel):
            return cost
        if callable(cost):
            return cls("callable", func=cost)
        param = None
        if isinstance(cost, tuple | list) and len(cost) == 2:
            cost, param = cost
        if cost not in COST_MODELS:
            raise ValueError(f"cost: expected one of {COST_MODELS}, a (name, parameter) pair or a callable, got {cost!r}")
        if cost == "reciprocal":
            if param is not None:
                raise ValueError("cost: 'reciprocal' takes no parameter")
            return cls("reciprocal", 1.0)
        default = 2.0 if cost == "power" else 1.0
        p = default if param is None else param
        if isinstance(p, bool) or not isinstance(p, int | float) or not (p > 0 and math.isfinite(p)):
            raise ValueError(f"cost: the {cost} model's parameter must be a positive number, got {param!r}")
        return cls(cost, float(p))

    @property
    def label(self) -> str:
        return {"reciprocal": "Σ w·Δref/Δ", "power": f"Σ w·(Δref/Δ)^{self.param:g}",
                "exponential": f"Σ w·exp(−{self.param:g}·(Δ/Δref − 1))", "callable": "Σ w·φ(Δ/Δref) (user)"}[self.kind]

    def expr(self, x):
        import cvxpy as cp

        if self.kind == "reciprocal":
            return cp.inv_pos(x)
        if self.kind == "power":
            return cp.power(x, -self.param)
        if self.kind == "exponential":
            return cp.exp(-self.param * (x - 1.0))
        return self.func(x)

    def value(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        with np.errstate(divide="ignore", over="ignore"):
            if self.kind == "reciprocal":
                return 1.0 / x
            if self.kind == "power":
                return x ** (-self.param)
            if self.kind == "exponential":
                return np.exp(-self.param * (x - 1.0))
        import cvxpy as cp

        v = self.func(cp.Constant(np.atleast_1d(x)))
        return np.asarray(v.value if hasattr(v, "value") else v, dtype=float).reshape(x.shape)

    def deriv(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if self.kind == "reciprocal":
            return -1.0 / x**2
        if self.kind == "power":
            return -self.param * x ** (-self.param - 1.0)
        if self.kind == "exponential":
            return -self.param * np.exp(-self.param * (x - 1.0))
        h = 1e-6 * x
        return (self.value(x + h) - self.value(x - h)) / (2 * h)


def _min_1d(cost: CostModel, w, b, kappa, lo, hi):
    """Elementwise ``min over lo ≤ x ≤ hi of w φ(x) + b x^κ`` (convex in x: bisection on the derivative
    in log x; an end of the interval when the derivative does not change sign there)."""
    def dfun(x):
        return w * cost.deriv(x) + b * kappa * x ** (kappa - 1)

    la = np.log(np.maximum(lo, 1e-12 * hi))
    lc = np.log(hi)
    for _ in range(100):
        mid = 0.5 * (la + lc)
        pos = dfun(np.exp(mid)) > 0
        lc = np.where(pos, mid, lc)
        la = np.where(pos, la, mid)
    x = np.exp(0.5 * (la + lc))
    return w * cost.value(x) + b * x**kappa


# -- result types ------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Verification:
    """How the allocation holds up beyond the model it was optimised on.

    Attributes:
        first_order_max: max over all poses of the first-order error / spec, recomputed with
            :func:`kin.worst_case` (worst case) or :func:`kin.covariance` + :func:`kin.ellipsoid`
            (statistical); ≤ 1 means the spec is met.
        poses: indices of the checked (active) poses.
        first_order: ``(A,)`` the first-order e_g (or ellipsoid radius) at those poses (m).
        exact: ``(A,)`` exact worst-case e_g over the tolerance box (:func:`kin.exact_worst_case`,
            eq. 11 with the exact axis maxima) at those poses (m); ``nan`` when not computed.
        exact_norm: ``(A,)`` exact max ``|e|`` over the box (m).
        coverage: ``(A,)`` statistical only: Monte Carlo fraction of draws with ``|e| ≤ spec``.
        ellipsoid_coverage: ``(A,)`` statistical only: MC fraction inside the first-order ellipsoid.
        quantile: ``(A,)`` statistical only: MC ``confidence``-quantile of ``|e|`` (m).
        n_samples: Monte Carlo draws (0 when none).
        coverage_se: standard error of a coverage at ``confidence`` with ``n_samples`` draws.
    """

    first_order_max: float
    poses: np.ndarray
    first_order: np.ndarray
    exact: np.ndarray
    exact_norm: np.ndarray
    coverage: np.ndarray | None
    ellipsoid_coverage: np.ndarray | None
    quantile: np.ndarray | None
    n_samples: int
    coverage_se: float
    spec: float
    confidence: float
    method: str

    @property
    def exact_ratio(self) -> np.ndarray:
        """exact / first-order e_g at the checked poses (> 1: first order is optimistic)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return self.exact / self.first_order

    def summary(self) -> str:
        lines = [f"verification: first-order {'e_g' if self.method == 'worst_case' else 'ellipsoid radius'} ≤ spec at "
                 f"every pose: {'yes' if self.first_order_max <= 1 + 1e-12 else 'NO'} (max {self.first_order_max:.6f} × spec)"]
        if self.poses.size and np.isfinite(self.exact).any():
            r = self.exact_ratio
            worst = int(np.nanargmax(r))
            lines.append(f"  exact worst case at {self.poses.size} active pose(s): e_g exact/first-order "
                         f"{np.nanmin(r):.5f} … {np.nanmax(r):.5f}; max exact e_g {np.nanmax(self.exact) * 1e3:.5f} mm "
                         f"= {np.nanmax(self.exact) / self.spec:.5f} × spec (pose {int(self.poses[worst])}); "
                         f"max |e| {np.nanmax(self.exact_norm) * 1e3:.5f} mm")
            dev = np.nanmax(r) - 1.0
            lines.append(f"  first order is {'optimistic' if dev > 0 else 'pessimistic'} by {abs(dev):.3%} at worst "
                         "(exact above first order means the spec can be exceeded by that much)")
        if self.coverage is not None and self.poses.size:
            lines.append(f"  Monte Carlo ({self.n_samples} draws, exact kinematics) at the active poses: "
                         f"P(|e| ≤ spec) {self.coverage.min():.4f} … {self.coverage.max():.4f} "
                         f"(target ≥ {self.confidence:g}, SE {self.coverage_se:.4f}); inside the first-order "
                         f"ellipsoid {self.ellipsoid_coverage.min():.4f} … {self.ellipsoid_coverage.max():.4f}")
            lines.append(f"  {self.confidence:g}-quantile of |e| / spec: {self.quantile.min() / self.spec:.4f} … "
                         f"{self.quantile.max() / self.spec:.4f} (below 1: the ellipsoid-radius spec is conservative by that much)")
        return "\n".join(lines)


@dataclasses.dataclass(frozen=True, eq=False)
class Allocation:
    """The cheapest tolerances meeting ``spec`` at every pose of ``q`` (see :func:`allocate`).

    Attributes:
        tolerances: the allocated ``±`` bounds (a :class:`Tolerances` with per-link arrays, SI).
        cost: the cost of the chosen tolerances (fixed and certain parameters excluded).
        per_pose_error: ``(K,)`` first-order e_g (worst case) or ellipsoid radius at ``confidence``
            (statistical) at each pose (m).
        per_pose_orientation: ``(K,)`` the same for orientation (rad), or ``None``.
        active: indices of the poses where the position spec binds.
        active_orientation: indices where the orientation spec binds (empty without one).
        shadow_price: ``(K,)`` −d cost / d spec contributed by each pose's constraint, per metre
            (the cost of the optimised tolerances: ``no effect`` parameters are not counted).
        orientation_shadow_price: ``(K,)`` the same per radian of orientation spec, or ``None``.
        baseline: the reference uniformly scaled (clipped to the bounds) to just meet the spec.
        baseline_factor: that scale factor.
        baseline_cost: its cost.
        status: ``(n, 4)`` per parameter: ``free``, ``at min``, ``at max``, ``fixed``, ``certain``
            (reference 0, not allocated) or ``no effect`` (no first-order effect on the spec at these
            poses: not tightened, kept at its reference or at the baseline's scale, the looser, within
            its bounds; relaxing it further would act at second order).
        lower_bound: a Lagrange dual bound on the optimal cost (weak duality, computed here).
        duality_gap: ``(cost − lower_bound) / cost``: the cost is within this of the global optimum.
        verification: a :class:`Verification`, or ``None`` when ``verify=False``.
    """

    robot: DHRobot
    q: np.ndarray
    method: str
    spec: float
    orientation_spec: float | None
    confidence: float
    reference: Tolerances
    cost_model: CostModel
    weights: np.ndarray
    tolerances: Tolerances
    cost: float
    per_pose_error: np.ndarray
    per_pose_orientation: np.ndarray | None
    active: np.ndarray
    active_orientation: np.ndarray
    shadow_price: np.ndarray
    orientation_shadow_price: np.ndarray | None
    baseline: Tolerances
    baseline_factor: float
    baseline_cost: float
    status: np.ndarray
    lower_bound: float
    duality_gap: float
    solver: str
    solve_time: float
    verification: Verification | None = None

    @property
    def saving(self) -> float:
        """``1 − cost / baseline_cost``: the saving against uniform scaling of the reference (≥ 0)."""
        return 1.0 - self.cost / self.baseline_cost if self.baseline_cost > 0 else 0.0

    @property
    def saving_effective(self) -> float:
        """The saving counted over the parameters that affect the spec only (``no effect`` ones, not
        tightened here but scaled with the rest in the baseline, left out of both costs)."""
        B, Bb, ref = (t.as_array(self.robot.n) for t in (self.tolerances, self.baseline, self.reference))
        m = self.status == "no effect"
        if not m.any():
            return self.saving
        w = self.weights[m]
        c = self.cost - float(np.sum(w * self.cost_model.value(B[m] / ref[m])))
        cb = self.baseline_cost - float(np.sum(w * self.cost_model.value(Bb[m] / ref[m])))
        return 1.0 - c / cb if cb > 0 else 0.0

    @property
    def total_shadow_price(self) -> float:
        """Cost saved per metre of relaxed position spec (divide by 1e6 for per µm)."""
        return float(self.shadow_price.sum())

    @property
    def ratio(self) -> np.ndarray:
        """``(n, 4)`` allocated / reference tolerance (nan where the reference is 0)."""
        ref = self.reference.as_array(self.robot.n)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(ref > 0, self.tolerances.as_array(self.robot.n) / ref, np.nan)

    def conclusion(self, what: str | None = None, threshold: float = 0.2, most: int = 6) -> str:
        """One sentence: which tolerances to tighten and which to relax against uniform scaling of the
        reference (by more than ``threshold``; the ``most`` largest named, each with its factor
        against the reference), and the saving against uniform scaling."""
        labels = param_labels(self.robot)
        r = self.ratio
        s = self.baseline_factor
        free = np.isin(self.status, ("free", "at min", "at max")) & np.isfinite(r)
        rel = np.where(free, r / s, 1.0)
        order = np.argsort(rel, axis=None)
        tight = [f"{labels.flat[i]} (×{r.flat[i]:.2g})" for i in order if free.flat[i] and rel.flat[i] < 1 - threshold]
        loose = [f"{labels.flat[i]} (×{r.flat[i]:.2g})" for i in order[::-1] if free.flat[i] and rel.flat[i] > 1 + threshold]
        noeff = [labels.flat[i] for i in range(r.size) if self.status.flat[i] == "no effect"]
        K = self.q.shape[0]
        what = what or (f"these {K} poses" if K > 1 else "this pose")
        spec = (f"{self.spec * 1e3:.3g} mm" if self.method == "worst_case"
                else f"a {self.confidence:.0%} ellipsoid radius of {self.spec * 1e3:.3g} mm")
        head = f"To meet {spec} over {what}"
        if tight or loose:
            head += (f", where uniform scaling would put every tolerance at × {s:.3g} of the reference, "
                     + ", and ".join(p for p in (f"tighten {_join(tight, most)}" if tight else "",
                                                 f"relax {_join(loose, most)}" if loose else "") if p)
                     + f" (the others within {threshold:.0%} of uniform)")
        else:
            head += f", scale the reference by about × {s:.3g}"
        parts = [head]
        if noeff:
            parts.append(f"{_join(noeff)} do{'es' if len(noeff) == 1 else ''} not matter here (not tightened)")
        change = f"{-self.saving:+.0%}".replace("-", "−")
        parts.append(f"cost {change} against uniform scaling")
        return "; ".join(parts) + "."

    def table(self) -> list[dict]:
        """Per link: allocated Δα, Δa, Δθ, Δd in deg / mm, with the reference and the status."""
        B = self.tolerances.as_array(self.robot.n)
        R = self.reference.as_array(self.robot.n)
        rows = []
        for i in range(self.robot.n):
            row = {"link": i + 1}
            for k, kind in enumerate(PARAM_NAMES):
                unit, f = ("deg", 180 / math.pi) if kind in ("alpha", "theta") else ("mm", 1e3)
                row[f"d{kind}_{unit}"] = float(B[i, k] * f)
                row[f"ref_d{kind}_{unit}"] = float(R[i, k] * f)
                row[f"{kind}_status"] = str(self.status[i, k])
            rows.append(row)
        return rows

    def summary(self) -> str:
        labels = param_labels(self.robot)
        B = self.tolerances.as_array(self.robot.n)
        r = self.ratio
        spec = f"{self.spec * 1e3:.6g} mm" + (f" at {self.confidence:g} confidence (ellipsoid radius)"
                                              if self.method == "statistical" else " (first-order e_g, eq. 11)")
        lines = [f"tolerance allocation ({self.method}) for {self.robot.name}: spec {spec} over {self.q.shape[0]} pose(s)"]
        if self.orientation_spec is not None:
            lines.append(f"  orientation spec {math.degrees(self.orientation_spec):.6g} deg")
        lines.append(f"  cost model {self.cost_model.label}")
        lines.append("link   Δα [deg]         Δa [mm]          Δθ [deg]         Δd [mm]        (× reference)")
        for i in range(self.robot.n):
            cells = []
            for k, kind in enumerate(PARAM_NAMES):
                v = B[i, k] * (180 / math.pi if kind in ("alpha", "theta") else 1e3)
                mark = {"free": "", "at min": "↓", "at max": "↑", "fixed": "=", "certain": "0", "no effect": "~"}[self.status[i, k]]
                rr = f"×{r[i, k]:.3g}" if np.isfinite(r[i, k]) else ""
                cells.append(f"{v:9.5f}{mark:1} {rr:<6}")
            lines.append(f"{i + 1:>4}  " + "".join(f"{c:<17}" for c in cells))
        lines.append("  marks: ↓ at its min bound, ↑ at its max bound, = fixed, 0 certain (reference 0), "
                     "~ no first-order effect on the spec here (not tightened)")
        eff = (f" ({self.saving_effective:.2%} over the parameters that affect the spec)"
               if (self.status == "no effect").any() else "")
        lines.append(f"cost {self.cost:.6g}; baseline (reference × {self.baseline_factor:.4g}) {self.baseline_cost:.6g}; "
                     f"saving {self.saving:.2%}{eff}")
        lines.append(f"optimality: dual lower bound {self.lower_bound:.6g}, duality gap {self.duality_gap:.2e} "
                     f"({self.solver}, {self.solve_time:.2f} s)")
        act = ", ".join(f"{int(k)} ({self.per_pose_error[k] * 1e3:.4f} mm, {self.shadow_price[k] * 1e-6:.3g}/µm)"
                        for k in self.active[:12])
        more = f" and {self.active.size - 12} more" if self.active.size > 12 else ""
        lines.append(f"active poses [index (error, shadow price)]: {act}{more}")
        lines.append(f"relaxing the spec by 1 µm saves {self.total_shadow_price * 1e-6:.4g} in cost")
        if self.orientation_spec is not None:
            lines.append(f"active orientation poses: {', '.join(str(int(k)) for k in self.active_orientation[:12]) or 'none'}")
        noeff = labels[self.status == "no effect"]
        if noeff.size:
            lines.append(f"no first-order effect on the spec at these poses (not tightened: at the reference or the "
                         f"baseline's scale, the looser): {', '.join(noeff)}")
        if self.verification is not None:
            lines.append(self.verification.summary())
        return "\n".join(lines)


def _join(items: list[str], most: int | None = None) -> str:
    if most is not None and len(items) > most:
        return ", ".join(items[:most]) + f" and {len(items) - most} more"
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


# -- the problem ---------------------------------------------------------------------------------------


class _Problem:
    """The convex program for one robot, pose set, method and parameter set-up; solved for any spec."""

    def __init__(self, robot, q, method, confidence, orientation, reference, cost, weights, bounds, fixed):
        if not isinstance(robot, DHRobot):
            raise TypeError(f"robot: expected kin.DHRobot, got {type(robot).__name__}")
        if method not in METHODS:
            raise ValueError(f"method: expected one of {METHODS}, got {method!r}")
        if not (isinstance(confidence, int | float) and 0.0 < confidence < 1.0):
            raise ValueError(f"confidence: expected a probability in (0, 1), got {confidence!r}")
        q = robot.check_q(q)
        self.robot, self.method, self.confidence, self.orientation = robot, method, float(confidence), orientation
        self.q = q.reshape(-1, robot.n)
        n = robot.n
        reference = DEFAULT_REFERENCE if reference is None else reference
        if not isinstance(reference, Tolerances):
            raise TypeError(f"reference: expected kin.Tolerances, got {type(reference).__name__}")
        self.reference = reference
        ref = reference.as_array(n)
        self.cost = CostModel.make(cost)
        W = _per_param(robot, "weights", weights, 1.0)
        if (W < 0).any():
            raise ValueError("weights: must be >= 0")
        self.W = W
        F = _per_param(robot, "fixed", fixed, np.nan, allow_nan=True)
        if (F[np.isfinite(F)] < 0).any():
            raise ValueError("fixed: tolerances are >= 0")
        lo, hi = _bounds(robot, bounds)
        hi = np.where(np.isnan(hi), DEFAULT_MAX_RELAX * ref, hi)
        bad = np.argwhere((lo > hi) & (ref > 0) & np.isnan(F))
        if bad.size:
            i, k = bad[0]
            raise ValueError(f"bounds: min {lo[i, k]:g} exceeds max {hi[i, k]:g} for {param_labels(robot)[i, k]}")
        zero = np.argwhere((hi <= 0) & (ref > 0) & np.isnan(F))
        if zero.size:
            i, k = zero[0]
            raise ValueError(f"bounds: the max of {param_labels(robot)[i, k]} must be > 0 (a certain parameter has "
                             "reference 0, a given one goes in fixed)")
        self.fixed_mask = np.isfinite(F)
        self.free_mask = (ref > 0) & ~self.fixed_mask
        if not self.free_mask.any():
            raise ValueError("nothing to allocate: every parameter is fixed or has a zero reference tolerance")
        self.ref, self.lo, self.hi, self.F = ref, lo, hi, np.where(self.fixed_mask, F, 0.0)
        self.labels = param_labels(robot)
        # first-order sensitivities, flattened parameters (rows of 4 per link)
        G = param_jacobian(robot, self.q).reshape(self.q.shape[0], 6, n * 4)
        self.G = G
        free = self.free_mask.ravel()

        def negligible(rows):
            infl = np.linalg.norm(G[:, rows, free], axis=1).max(axis=0) * ref.ravel()[free]
            return infl <= 1e-10 * max(infl.max(), 1e-300)

        noeff_free = negligible(slice(0, 3))
        if orientation:
            noeff_free &= negligible(slice(3, 6))
        self.noeff_mask = np.zeros(n * 4, bool)
        self.noeff_mask[np.flatnonzero(free)[noeff_free]] = True
        self.noeff_mask = self.noeff_mask.reshape(n, 4)
        self.var_mask = self.free_mask & ~self.noeff_mask  # the optimisation variables
        if not self.var_mask.any():
            raise ValueError("nothing to allocate: no uncertain parameter has a first-order effect on the spec at "
                             f"these poses ({', '.join(self.labels[self.noeff_mask])})")
        # first order cannot see them: not tightened (set per spec in solve; a large value would act at second order)
        self.noeff_value = np.clip(ref, lo, hi)
        self._cvx = None
        self.chi2 = chi2_quantile(self.confidence, 3) if method == "statistical" else 1.0

    # -- errors of a full tolerance array ----------------------------------------------------------
    def errors(self, B: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """Per-pose position error and orientation error (m, rad) of tolerances ``B (..., n, 4)``;
        batched over leading dimensions of ``B``."""
        B = np.asarray(B, dtype=float)
        flat = B.reshape(B.shape[:-2] + (-1,))
        if self.method == "worst_case":
            e = np.einsum("kij,...j->...ki", np.abs(self.G), flat)
            pos = np.linalg.norm(e[..., :3], axis=-1)
            ori = np.linalg.norm(e[..., 3:], axis=-1) if self.orientation else None
            return pos, ori
        var = flat**2 / 3.0

        def radius(Gb):
            C = np.einsum("kij,...j,klj->...kil", Gb, var, Gb)
            return math.sqrt(self.chi2) * np.sqrt(np.clip(np.linalg.eigvalsh(C)[..., -1], 0, None))
        pos = radius(self.G[:, :3])
        ori = radius(self.G[:, 3:]) if self.orientation else None
        return pos, ori

    def worst_ratio(self, B, spec, ospec) -> np.ndarray:
        pos, ori = self.errors(B)
        r = pos.max(axis=-1) / spec
        if ori is not None:
            r = np.maximum(r, ori.max(axis=-1) / ospec)
        return r

    def full(self, x: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """Full ``(n, 4)`` tolerances with relative tolerances ``x`` on ``mask``, the rest as fixed/no effect."""
        B = self.F.copy()
        B[self.noeff_mask] = self.noeff_value[self.noeff_mask]
        B[mask] = np.asarray(x) * self.ref[mask]
        return B

    def noeff_cost(self) -> float:
        m = self.noeff_mask
        return float(np.sum(self.W[m] * self.cost.value(self.noeff_value[m] / self.ref[m]))) if m.any() else 0.0

    def cost_of(self, B: np.ndarray) -> float:
        x = B[self.free_mask] / self.ref[self.free_mask]
        return float(np.sum(self.W[self.free_mask] * self.cost.value(x)))

    def min_spec(self) -> tuple[float, float | None]:
        """The smallest achievable position (and orientation) error: free parameters at their min."""
        B = self.F.copy()
        B[self.free_mask] = self.lo[self.free_mask]
        pos, ori = self.errors(B)
        return float(pos.max()), (float(ori.max()) if ori is not None else None)

    def scale_to_fit(self, direction: np.ndarray, spec, ospec, smax: float) -> float:
        """Largest s in [0, smax] with ``clip(s · direction, lo, hi)`` (relative, on the variables) feasible."""
        lo = self.lo[self.var_mask] / self.ref[self.var_mask]
        hi = self.hi[self.var_mask] / self.ref[self.var_mask]

        def ok(s):
            return self.worst_ratio(self.full(np.clip(s * direction, lo, hi), self.var_mask), spec, ospec) <= 1 - _SAFETY

        if ok(smax):
            return smax
        a, b = 0.0, smax
        for _ in range(80):
            m = 0.5 * (a + b)
            a, b = (m, b) if ok(m) else (a, m)
        return a

    # -- cvxpy model ----------------------------------------------------------------------------------
    def _build(self, spec0, ospec0):
        import cvxpy as cp

        vm = self.var_mask.ravel()
        ref = self.ref.ravel()[vm]
        m = int(vm.sum())
        K = self.q.shape[0]
        x = cp.Variable(m, name="x")
        s = cp.Parameter(nonneg=True, name="spec")
        so = cp.Parameter(nonneg=True, name="orientation_spec")
        Bfix = self.F.ravel().copy()
        # parameters without a first-order effect are left out of the cones (their < 1e-10 share is
        # restored by the polish below; dropping it only relaxes the problem, so the dual bound holds)
        lo = self.lo.ravel()[vm] / ref
        hi = self.hi.ravel()[vm] / ref
        w = self.W.ravel()[vm]
        blocks = [(slice(0, 3), spec0, s)]
        if self.orientation:
            blocks.append((slice(3, 6), ospec0, so))
        cons, data = [], []
        if self.method == "worst_case":
            xv = x
            for rows, scale, par in blocks:
                A = np.abs(self.G[:, rows, :])
                M = A[:, :, vm] * ref / scale  # (K, 3, m): relative tolerance → fraction of the spec
                c = (A @ Bfix) / scale  # (K, 3)
                E = cp.reshape(M.reshape(K * 3, m) @ xv + c.ravel(), (K, 3), order="C")
                con = cp.norm(E, 2, axis=1) <= par
                cons.append(con)
                data.append((M, c, scale))
        else:
            u = cp.Variable(m, name="u")  # u = x², the variances relative to the reference
            xv = u
            for rows, scale, par in blocks:
                Gb = self.G[:, rows, :]
                coef = self.chi2 / (3.0 * scale**2)
                P = np.einsum("kij,klj->kjil", Gb[:, :, vm], Gb[:, :, vm]) * (coef * ref**2)[None, :, None, None]
                Fk = np.einsum("kij,j,klj->kil", Gb, Bfix**2, Gb) * coef
                Pf = P.reshape(K, m, 9)
                kc = []
                for k in range(K):
                    Mk = cp.reshape(Pf[k].T @ u, (3, 3), order="C") + Fk[k]
                    kc.append(par * np.eye(3) - (Mk + Mk.T) / 2 >> 0)
                cons.append(kc)
                data.append((P, Fk, scale))
        # the cost in x (statistical: x = sqrt(u), convex non-increasing costs stay convex)
        xe = x if self.method == "worst_case" else cp.sqrt(u)
        try:
            obj = cp.sum(cp.multiply(w, self.cost.expr(xe)))
        except Exception as exc:
            raise ValueError(f"cost: the callable did not give a cvxpy expression ({exc})") from exc
        flat_cons = []
        for c in cons:
            flat_cons += c if isinstance(c, list) else [c]
        lo_v = lo if self.method == "worst_case" else lo**2
        hi_v = hi if self.method == "worst_case" else hi**2
        bcons = [xv >= lo_v, xv <= hi_v]
        prob = cp.Problem(cp.Minimize(obj), flat_cons + bcons)
        if not prob.is_dcp(dpp=True):
            raise ValueError("cost: the cost model is not convex and non-increasing in the tolerance (DCP check failed)")
        self._cvx = dict(prob=prob, x=x, xv=xv, s=s, so=so, cons=cons, data=data, lo=lo, hi=hi, w=w, spec0=spec0, ospec0=ospec0)

    def baseline_factor(self, spec, ospec) -> float:
        """The uniform scale of the reference (clipped to the bounds) that just meets the spec."""
        smax = float(np.max(self.hi[self.var_mask] / self.ref[self.var_mask]))
        return self.scale_to_fit(np.ones(int(self.var_mask.sum())), spec, ospec, smax)

    def solve(self, spec: float, ospec: float | None) -> dict:
        import cvxpy as cp

        if self._cvx is None:
            self._build(spec, ospec)
        # no-effect parameters: at their reference, or scaled with the baseline when that is looser
        # (so that the allocation never costs more than uniform scaling)
        sb = self.baseline_factor(spec, ospec)
        self.noeff_value = np.clip(max(1.0, sb) * self.ref, self.lo, self.hi)
        cv = self._cvx
        cv["s"].value = spec / cv["spec0"]
        cv["so"].value = (ospec / cv["ospec0"]) if self.orientation else 1.0
        if self.method == "statistical":
            cv["s"].value = cv["s"].value ** 2
            cv["so"].value = cv["so"].value ** 2
        prob = cv["prob"]
        t0 = time.perf_counter()
        solver = "CLARABEL"
        with warnings.catch_warnings():
            # tight tolerances first (the optimum's tolerances, not only its cost, to ~1e-7); if Clarabel
            # stops short of them, its default tolerances; the dual bound computed here tells the quality
            warnings.simplefilter("ignore", UserWarning)
            try:
                prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-11, tol_gap_rel=1e-11, tol_feas=1e-11, tol_ktratio=1e-9)
                if prob.status != "optimal":
                    prob.solve(solver=cp.CLARABEL)
            except cp.error.SolverError:
                solver = "SCS"
                prob.solve(solver=cp.SCS, eps=1e-9, max_iters=100_000)
        if prob.status not in ("optimal", "optimal_inaccurate") or cv["xv"].value is None:
            raise RuntimeError(f"the solver ({solver}) did not solve the allocation problem: status {prob.status}")
        elapsed = time.perf_counter() - t0
        raw = np.asarray(cv["xv"].value, dtype=float)
        x = raw if self.method == "worst_case" else np.sqrt(np.clip(raw, 0, None))
        x = np.clip(x, cv["lo"], cv["hi"])
        # polish: the solver meets the cones to its tolerance; move to a point that meets the spec
        lo = cv["lo"]
        if self.worst_ratio(self.full(x, self.var_mask), spec, ospec) > 1 - _SAFETY:
            lo_rel = lo

            def ok(t):
                xt = lo_rel + t * (x - lo_rel)
                return self.worst_ratio(self.full(xt, self.var_mask), spec, ospec) <= 1 - _SAFETY

            a, b = 0.0, 1.0
            for _ in range(60):
                mid = 0.5 * (a + b)
                a, b = (mid, b) if ok(mid) else (a, mid)
            x = lo_rel + a * (x - lo_rel)
        duals = []
        for c in cv["cons"]:
            if isinstance(c, list):
                Z = np.array([np.asarray(ci.dual_value, float).reshape(3, 3) for ci in c])
                Z = 0.5 * (Z + np.swapaxes(Z, 1, 2))
                wv, V = np.linalg.eigh(Z)
                duals.append(np.einsum("kij,kj,klj->kil", V, np.clip(wv, 0, None), V))
            else:
                duals.append(np.clip(np.asarray(c.dual_value, float).ravel(), 0, None))
        return dict(x=x, duals=duals, solver=solver, time=elapsed, status=prob.status, baseline_factor=sb)

    def dual_bound(self, x, duals, spec, ospec) -> tuple[float, list[np.ndarray]]:
        """Lagrange dual bound on the optimal cost and per-pose shadow prices (per m / per rad)."""
        cv = self._cvx
        vm = self.var_mask.ravel()
        m = int(vm.sum())
        b = np.zeros(m)
        const = 0.0
        prices = []
        specs = [spec, ospec]
        for (mat, c, scale), lam, S in zip(cv["data"], duals, specs, strict=False):
            if self.method == "worst_case":
                v = np.einsum("kim,m->ki", mat, x) + c
                nrm = np.linalg.norm(v, axis=1)
                nvec = np.where(nrm[:, None] > 0, v / np.where(nrm > 0, nrm, 1)[:, None], 1 / math.sqrt(3))
                b += np.einsum("k,ki,kim->m", lam, nvec, mat)
                const += float(np.sum(lam * (np.einsum("ki,ki->k", nvec, c) - S / scale)))
                prices.append(lam / scale)
            else:
                b += np.einsum("kil,kjil->j", lam, mat)
                const += float(np.einsum("kil,kil->", lam, c)) - (S / scale) ** 2 * float(np.trace(lam, axis1=1, axis2=2).sum())
                prices.append(2 * S * np.trace(lam, axis1=1, axis2=2) / scale**2)
        kappa = 1 if self.method == "worst_case" else 2
        inner = _min_1d(self.cost, cv["w"], b, kappa, cv["lo"], cv["hi"])
        noeff_cost = self.noeff_cost()
        return float(inner.sum() + const + noeff_cost), prices


# -- public API ----------------------------------------------------------------------------------------


def _check_spec(name: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float | np.floating | np.integer) or not (v > 0 and math.isfinite(v)):
        raise ValueError(f"{name}: expected a positive number (SI units: metres / radians), got {v!r}")
    return float(v)


class InfeasibleSpecError(ValueError):
    """The spec is tighter than the fixed tolerances and the minimum bounds allow."""

    def __init__(self, message: str, smallest: float, orientation_smallest: float | None = None):
        super().__init__(message)
        self.smallest = smallest
        self.orientation_smallest = orientation_smallest


def _check_feasible(prob: _Problem, spec, ospec):
    pmin, omin = prob.min_spec()
    what = "e_g" if prob.method == "worst_case" else f"{prob.confidence:g} ellipsoid radius"
    why = "with the fixed tolerances and every free tolerance at its minimum bound"
    if pmin >= spec * (1 - _SAFETY):
        raise InfeasibleSpecError(
            f"spec {spec * 1e3:.6g} mm cannot be met: {why} the smallest achievable {what} over these poses is "
            f"{pmin * 1e3:.6g} mm; ask for more than that, or loosen the fixed tolerances / minimum bounds", pmin, omin)
    if ospec is not None and omin >= ospec * (1 - _SAFETY):
        raise InfeasibleSpecError(
            f"orientation_spec {math.degrees(ospec):.6g} deg cannot be met: {why} the smallest achievable orientation "
            f"error over these poses is {math.degrees(omin):.6g} deg", pmin, omin)


def _finish(prob: _Problem, spec, ospec, sol, verify, n_samples, seed, max_verify) -> Allocation:
    x = sol["x"]
    B = prob.full(x, prob.var_mask)
    cost = prob.cost_of(B)
    lower, prices = prob.dual_bound(x, sol["duals"], spec, ospec)
    # the baseline: the reference scaled uniformly (clipped to the bounds) to just meet the spec
    sb = sol["baseline_factor"]
    Bb = prob.F.copy()
    Bb[prob.free_mask] = np.clip(sb * prob.ref, prob.lo, prob.hi)[prob.free_mask]
    base_cost = prob.cost_of(Bb)
    if cost > base_cost:  # the solver stopped short (e.g. every tolerance at its max): the baseline is better
        x = Bb[prob.var_mask] / prob.ref[prob.var_mask]
        B = prob.full(x, prob.var_mask)
        cost = prob.cost_of(B)
    pos, ori = prob.errors(B)
    active = np.flatnonzero(pos >= spec * (1 - ACTIVE_RTOL))
    active_o = np.flatnonzero(ori >= ospec * (1 - ACTIVE_RTOL)) if ori is not None else np.array([], int)
    status = np.full(B.shape, "free", dtype=object)
    rel_lo, rel_hi = prob.lo / np.where(prob.ref > 0, prob.ref, 1), prob.hi / np.where(prob.ref > 0, prob.ref, 1)
    rel = B / np.where(prob.ref > 0, prob.ref, 1)
    status[prob.var_mask & (rel <= rel_lo * (1 + 1e-6) + 1e-9)] = "at min"
    status[prob.var_mask & (rel >= rel_hi * (1 - 1e-6))] = "at max"
    status[prob.noeff_mask] = "no effect"
    status[prob.fixed_mask] = "fixed"
    status[~prob.free_mask & ~prob.fixed_mask] = "certain"
    gap = (cost - lower) / cost if cost > 0 else 0.0
    tol = Tolerances.from_array(B)
    alloc = Allocation(
        robot=prob.robot, q=prob.q, method=prob.method, spec=spec, orientation_spec=ospec,
        confidence=prob.confidence, reference=prob.reference, cost_model=prob.cost, weights=prob.W,
        tolerances=tol, cost=cost, per_pose_error=pos, per_pose_orientation=ori, active=active,
        active_orientation=active_o, shadow_price=prices[0],
        orientation_shadow_price=prices[1] if len(prices) > 1 else None,
        baseline=Tolerances.from_array(Bb), baseline_factor=sb, baseline_cost=base_cost, status=status,
        lower_bound=lower, duality_gap=float(max(gap, 0.0)), solver=sol["solver"], solve_time=sol["time"],
    )
    if verify:
        alloc = dataclasses.replace(alloc, verification=verify_allocation(alloc, n_samples=n_samples, seed=seed,
                                                                          max_poses=max_verify))
    return alloc


def allocate(
    robot: DHRobot,
    q,
    spec: float,
    *,
    method: str = "worst_case",
    confidence: float = 0.95,
    orientation_spec: float | None = None,
    reference: Tolerances | None = None,
    cost: Any = "reciprocal",
    weights: Any = None,
    bounds: Any = None,
    fixed: Any = None,
    verify: bool = True,
    n_samples: int = 20_000,
    seed: int | np.random.Generator | None = 0,
    max_verify_poses: int = 10,
) -> Allocation:
    """The cheapest tolerances whose tool error meets ``spec`` at every pose of ``q`` (convex, global).

    Args:
        robot: the arm (its tool transform included).
        q: ``(dof,)`` or ``(K, dof)`` poses (rad / m).
        spec: bound on the position error [m]: the first-order e_g of eq. (11) for
            ``method="worst_case"``; the largest semi-axis of the position confidence ellipsoid at
            ``confidence`` for ``"statistical"`` (uniform deviations, σ = Δ/√3).
        orientation_spec: optional bound on the orientation error [rad], the same measure applied to
            the rotation-vector error (eq. 11's norm of the per-axis bounds, or the ellipsoid radius).
        reference: the scale of each parameter (default: a, d ±0.05 mm; α, θ ±0.01°). Parameters
            with a zero reference are certain (tolerance 0) unless ``fixed``.
        cost: ``"reciprocal"`` (default, Σ w Δ_ref/Δ: each parameter costs w at its reference),
            ``"power"`` / ``("power", p)``, ``"exponential"`` / ``("exponential", b)``, a
            :class:`CostModel`, or a callable ``φ(x)`` of the relative tolerance written with cvxpy
            atoms (convex, non-increasing).
        weights: ``w`` per parameter: a number, an ``(n, 4)`` array, or a mapping of kind
            (``"theta"``) or parameter (``"a2"``, ``"θ3"``) to a number or per-link list.
        bounds: mapping of kind or parameter to ``(min, max)`` [m or rad] (``None`` for no bound),
            or a pair ``(Tolerances min, Tolerances max)``. Without a max a tolerance may grow to
            ``DEFAULT_MAX_RELAX`` × its reference.
        fixed: mapping of kind or parameter to a given tolerance [m or rad] (per-link lists may hold
            NaN for "not fixed"); fixed tolerances count in the error but not in the cost.
        verify: check the result (:func:`verify_allocation`): exact worst case / Monte Carlo.
        n_samples, seed: Monte Carlo draws for the statistical verification.
        max_verify_poses: at most this many active poses are verified (largest shadow price first).

    Raises:
        InfeasibleSpecError (a ``ValueError``): the spec is tighter than the fixed tolerances and
            minimum bounds allow; the message and ``.smallest`` give the smallest achievable spec.
    """
    spec = _check_spec("spec", spec)
    ospec = None if orientation_spec is None else _check_spec("orientation_spec", orientation_spec)
    prob = _Problem(robot, q, method, confidence, ospec is not None, reference, cost, weights, bounds, fixed)
    _check_feasible(prob, spec, ospec)
    sol = prob.solve(spec, ospec)
    return _finish(prob, spec, ospec, sol, verify, n_samples, seed, max_verify_poses)


def verify_allocation(alloc: Allocation, n_samples: int = 20_000, seed=0, max_poses: int = 10) -> Verification:
    """First-order check at every pose (with :mod:`kin.propagation`, independently of the optimiser),
    the exact worst case (worst case) or a Monte Carlo coverage (statistical) at the active poses."""
    from .propagation import covariance, ellipsoid, exact_worst_case, monte_carlo, worst_case

    robot, q, tol, S = alloc.robot, alloc.q, alloc.tolerances, alloc.spec
    order = alloc.active[np.argsort(-alloc.shadow_price[alloc.active], kind="stable")][:max_poses]
    poses = np.sort(order)
    nanv = np.full(poses.size, np.nan)
    if alloc.method == "worst_case":
        wc = worst_case(robot, q, tol)
        fo_all = wc.global_error
        ratio = float(fo_all.max() / S)
        if alloc.orientation_spec is not None:
            ratio = max(ratio, float(np.linalg.norm(wc.orientation, axis=-1).max() / alloc.orientation_spec))
        if poses.size:
            ex = exact_worst_case(robot, q[poses], tol, method="optimize")
            exact, exact_norm = ex.global_error, ex.norm
        else:
            exact, exact_norm = nanv, nanv
        return Verification(ratio, poses, fo_all[poses], exact, exact_norm, None, None, None, 0, 0.0, S,
                            alloc.confidence, alloc.method)
    cov = covariance(robot, q, tol)
    rad = ellipsoid(cov[:, :3, :3], alloc.confidence).radii[:, 0]
    ratio = float(rad.max() / S)
    if alloc.orientation_spec is not None:
        ratio = max(ratio, float(ellipsoid(cov[:, 3:, 3:], alloc.confidence).radii[:, 0].max() / alloc.orientation_spec))
    cover = ell_cover = quant = None
    if poses.size:
        mc = monte_carlo(robot, q[poses], tol, n_samples=n_samples, seed=seed)
        cover = (mc.position_norm <= S).mean(axis=0)
        e = mc.errors[..., :3]
        Cinv = np.linalg.inv(cov[poses, :3, :3])
        d2 = np.einsum("spi,pij,spj->sp", e, Cinv, e)
        ell_cover = (d2 <= chi2_quantile(alloc.confidence, 3)).mean(axis=0)
        quant = np.quantile(mc.position_norm, alloc.confidence, axis=0)
    se = math.sqrt(alloc.confidence * (1 - alloc.confidence) / n_samples) if poses.size else 0.0
    return Verification(ratio, poses, rad[poses], nanv, nanv, cover, ell_cover, quant, n_samples if poses.size else 0,
                        se, S, alloc.confidence, alloc.method)


# -- Pareto: cost against spec ---------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Pareto:
    """Optimal and baseline cost over a range of specs (m); ``nan`` where a spec is infeasible."""

    specs: np.ndarray
    cost: np.ndarray
    baseline_cost: np.ndarray
    smallest: float
    method: str
    robot_name: str
    n_poses: int

    @property
    def saving(self) -> np.ndarray:
        return 1.0 - self.cost / self.baseline_cost

    def figure(self, path=None, mark: float | None = None):
        """A matplotlib figure (cost against spec for the optimum and for uniform scaling; saving);
        ``mark`` [m] draws a line at a chosen spec; saved as PNG when ``path`` is given."""
        import matplotlib

        matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt
        from matplotlib.ticker import FuncFormatter

        fig, (ax, ax2) = plt.subplots(2, 1, figsize=(7.5, 6.2), sharex=True, height_ratios=(2.2, 1))
        mm = self.specs * 1e3
        ax.plot(mm, self.baseline_cost, "o--", color="0.45", lw=2, label="uniform scaling of the reference")
        ax.plot(mm, self.cost, "o-", color="C0", lw=2.5, label="allocated (optimum)")
        if self.smallest > 0:
            ax.axvline(self.smallest * 1e3, color="C3", lw=1.5, ls=":", label=f"smallest achievable {self.smallest * 1e3:.3g} mm")
        if mark is not None:
            for a in (ax, ax2):
                a.axvline(mark * 1e3, color="k", lw=1, alpha=0.6)
            ax.annotate(f"spec {mark * 1e3:.3g} mm", (mark * 1e3, 1.0), xycoords=("data", "axes fraction"),
                        xytext=(4, -14), textcoords="offset points", fontsize=10)
        ax.set_yscale("log")
        fmt = FuncFormatter(lambda v, _: f"{v:g}")
        ax.yaxis.set_major_formatter(fmt)
        ax.yaxis.set_minor_formatter(fmt)
        ax.set_ylabel("cost", fontsize=12)
        what = "e_g (first order)" if self.method == "worst_case" else "ellipsoid radius"
        ax.set_title(f"{self.robot_name}: cost of meeting the spec over {self.n_poses} poses", fontsize=13)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=10)
        ax2.plot(mm, 100 * self.saving, "s-", color="C2", lw=2)
        ax2.set_ylabel("saving [%]", fontsize=12)
        ax2.set_xlabel(f"spec on {what} [mm]", fontsize=12)
        ax2.grid(True, alpha=0.3)
        top = np.nanmax(100 * self.saving) if np.isfinite(self.saving).any() else 1.0
        ax2.set_ylim(0, max(1.0, 1.3 * top))
        for a in (ax, ax2):
            a.tick_params(labelsize=11)
        fig.tight_layout()
        if path is not None:
            fig.savefig(path, dpi=120)
        return fig


def pareto(robot: DHRobot, q, specs, *, method: str = "worst_case", confidence: float = 0.95,
           orientation_spec: float | None = None, reference: Tolerances | None = None, cost: Any = "reciprocal",
           weights: Any = None, bounds: Any = None, fixed: Any = None) -> Pareto:
    """Optimal cost and the baseline's for each spec of ``specs`` [m] (one compiled problem, re-solved)."""
    arr = np.atleast_1d(np.asarray(specs, dtype=float))
    if arr.ndim != 1 or arr.size == 0 or not np.isfinite(arr).all() or (arr <= 0).any():
        raise ValueError(f"specs: expected positive spec values in metres, got {specs!r}")
    ospec = None if orientation_spec is None else _check_spec("orientation_spec", orientation_spec)
    prob = _Problem(robot, q, method, confidence, ospec is not None, reference, cost, weights, bounds, fixed)
    pmin, _ = prob.min_spec()
    arr = np.sort(arr)
    c, bc = np.full(arr.size, np.nan), np.full(arr.size, np.nan)
    for i, S in enumerate(arr):
        try:
            _check_feasible(prob, float(S), ospec)
        except InfeasibleSpecError:
            continue
        al = _finish(prob, float(S), ospec, prob.solve(float(S), ospec), False, 0, 0, 0)
        c[i], bc[i] = al.cost, al.baseline_cost
    return Pareto(arr, c, bc, pmin, method, robot.name, prob.q.shape[0])


# -- discrete grades ----------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, eq=False)
class GradeRounding:
    """The continuous optimum rounded to available grades that still meet the spec.

    Attributes:
        tolerances: the graded tolerances (SI).
        grade: ``(n, 4)`` index of the chosen grade per parameter (−1: not graded, kept as allocated).
        cost: cost of the graded set (grade costs if given, else the allocation's cost model).
        continuous_cost: the continuous optimum's cost in the same units (the allocation's own cost
            when no grade costs are given; else its cost with each parameter priced by interpolating
            its grade costs).
        extra_cost: ``cost − continuous_cost`` (≥ 0 with the cost model: the price of rounding).
        per_pose_error: ``(K,)`` error at each pose (m) with the graded tolerances.
        tightened: labels of the parameters tightened below their nearest grade to meet the spec.
    """

    tolerances: Tolerances
    grade: np.ndarray
    cost: float
    continuous_cost: float
    extra_cost: float
    per_pose_error: np.ndarray
    tightened: tuple[str, ...]

    def summary(self) -> str:
        t = self.tolerances.to_mm_deg()
        return (f"graded: cost {self.cost:.6g} (continuous optimum {self.continuous_cost:.6g}, rounding costs "
                f"{self.extra_cost:+.6g}); max error {self.per_pose_error.max() * 1e3:.5f} mm; tightened past the "
                f"nearest grade: {', '.join(self.tightened) or 'none'}\n  a [mm] {np.round(t['a_mm'], 6).tolist()}\n"
                f"  d [mm] {np.round(t['d_mm'], 6).tolist()}\n  alpha [deg] {np.round(t['alpha_deg'], 6).tolist()}\n"
                f"  theta [deg] {np.round(t['theta_deg'], 6).tolist()}")


def round_to_grades(alloc: Allocation, grades: Mapping[str, Any], grade_costs: Mapping[str, Any] | None = None) -> GradeRounding:
    """Round the allocation's free tolerances to available grades and restore the spec greedily.

    Args:
        alloc: a continuous :class:`Allocation`.
        grades: kind (``"a"``, ``"d"``, ``"alpha"``, ``"theta"``) → sequence of available ``±``
            tolerances [m or rad]; each entry a number or one value per link (e.g. ISO 286 IT grades,
            which depend on the nominal length of each link). Kinds not given stay continuous.
        grade_costs: optional kind → sequence of costs, one per grade (per parameter); without it a
            grade costs what the allocation's cost model says at that tolerance.

    Each graded parameter starts at the grade nearest its optimum (in log scale); while the spec is
    broken, the parameter whose next tighter grade removes most violation per unit of extra cost is
    tightened. Then any parameter whose next looser grade keeps the spec is loosened, largest saving
    first.
    """
    robot = alloc.robot
    n = robot.n
    prob = _Problem(robot, alloc.q, alloc.method, alloc.confidence, alloc.orientation_spec is not None,
                    alloc.reference, alloc.cost_model, alloc.weights, None, None)
    B = alloc.tolerances.as_array(n).copy()
    graded = np.isin(alloc.status, ("free", "at min", "at max", "no effect"))
    levels: dict[tuple[int, int], np.ndarray] = {}
    costs: dict[tuple[int, int], np.ndarray] = {}
    for key, values in grades.items():
        kind, row = _lookup(robot, key)
        if row is not None:
            raise ValueError(f"grades[{key!r}]: give grades per kind (alpha, a, theta, d), with per-link values if needed")
        col = PARAM_NAMES.index(kind)
        arr = _finite_array(f"grades[{key!r}]", values)
        if arr.ndim == 1:
            arr = np.repeat(arr[:, None], n, axis=1)
        if arr.ndim != 2 or arr.shape[1] != n or arr.shape[0] == 0 or (arr <= 0).any():
            raise ValueError(f"grades[{key!r}]: expected positive tolerances, each a number or {n} values (one per link)")
        gc = None
        if grade_costs is not None and key in grade_costs:
            gc = _finite_array(f"grade_costs[{key!r}]", grade_costs[key])
            if gc.shape != (arr.shape[0],):
                raise ValueError(f"grade_costs[{key!r}]: expected {arr.shape[0]} costs, one per grade")
        for i in range(n):
            if not graded[i, col]:
                continue
            order = np.argsort(arr[:, i])
            levels[(i, col)] = arr[order, i]
            if gc is not None:
                costs[(i, col)] = gc[order]
    if not levels:
        raise ValueError("grades: no graded kind matches a free parameter")
    ref = alloc.reference.as_array(n)

    def pcost(key, g_idx=None, value=None):
        if key in costs:
            if g_idx is not None:
                return float(costs[key][g_idx]) * alloc.weights[key]
            lv, cs = levels[key], costs[key]
            return float(np.interp(np.log(value), np.log(lv), cs)) * alloc.weights[key]
        v = levels[key][g_idx] if g_idx is not None else value
        return float(alloc.weights[key] * alloc.cost_model.value(np.array(v / ref[key])))

    idx = {}
    for key, lv in levels.items():
        idx[key] = int(np.argmin(np.abs(np.log(lv) - np.log(max(B[key], 1e-300)))))
        B[key] = lv[idx[key]]
    S, So = alloc.spec, alloc.orientation_spec
    tightened = []

    def violation(Bt):
        pos, ori = prob.errors(Bt)
        v = np.clip(pos / S - 1, 0, None).sum(axis=-1)
        if ori is not None:
            v = v + np.clip(ori / So - 1, 0, None).sum(axis=-1)
        return v

    keys = list(levels)
    while violation(B) > 0:
        best, best_score = None, -np.inf
        v0 = violation(B)
        for key in keys:
            if idx[key] == 0:
                continue
            Bt = B.copy()
            Bt[key] = levels[key][idx[key] - 1]
            dv = v0 - violation(Bt)
            dc = max(pcost(key, idx[key] - 1) - pcost(key, idx[key]), 1e-12)
            if dv > 0 and dv / dc > best_score:
                best, best_score = key, dv / dc
        if best is None:
            raise InfeasibleSpecError("grades: even the tightest available grades do not meet the spec", float("nan"))
        idx[best] -= 1
        B[best] = levels[best][idx[best]]
        tightened.append(str(param_labels(robot)[best]))
    improved = True
    while improved:
        improved = False
        cands = sorted((k for k in keys if idx[k] + 1 < levels[k].size),
                       key=lambda k: pcost(k, idx[k] + 1) - pcost(k, idx[k]))
        for key in cands:
            Bt = B.copy()
            Bt[key] = levels[key][idx[key] + 1]
            if violation(Bt) == 0 and pcost(key, idx[key] + 1) < pcost(key, idx[key]):
                idx[key] += 1
                B = Bt
                improved = True
                break
    grade = np.full((n, 4), -1)
    for key in keys:
        grade[key] = idx[key]
    Aorig = alloc.tolerances.as_array(n)
    others = [k for k in zip(*np.nonzero(graded), strict=True) if k not in levels]
    rest = sum(float(alloc.weights[k] * alloc.cost_model.value(np.array(Aorig[k] / ref[k]))) for k in others)
    cost = sum(pcost(k, idx[k]) for k in keys) + rest
    cont = sum(pcost(k, value=Aorig[k]) for k in keys) + rest
    pos, _ = prob.errors(B)
    return GradeRounding(Tolerances.from_array(B), grade, float(cost), float(cont), float(cost - cont), pos,
                         tuple(dict.fromkeys(tightened)))
