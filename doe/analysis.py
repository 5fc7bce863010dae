"""Least-squares analysis of two-level designs, with an honest account of the error estimate.

The model (the seed's eq. 13) in coded units: ``y = a0 + Σ a_i X_i + Σ a_ij X_i X_j (+ ...)``.
Coefficients are the seed's ``a_i``; an effect is ``ȳ(+) − ȳ(−) = 2 a_i``. The t-test, confidence
intervals and ANOVA need an estimate of the random error, which comes from the ``ν = n − p``
residual degrees of freedom. The seed's 2³ with the interaction model has ν = 1, and its response is
a deterministic simulation: the one residual is the three-factor interaction contrast, zero up to
round-off, so its t-values of 10⁶–10⁷ measure floating-point noise, not significance. A fit here
detects that case (ν = 0, or S at round-off level) and says so, and offers what practitioners use
instead: Lenth's pseudo standard error, the half-normal plot, the shares of the total sum of
squares, and (with centre points) the curvature check.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
from scipy import stats

from .designs import check_design

MODELS = ("linear", "interactions", "full")


def model_terms(names: list[str], model: str = "interactions") -> list[tuple[int, ...]]:
    """Column index tuples of each term: ``()`` for the mean, ``(i,)`` mains, ``(i, j)`` pairs, ..."""
    if model not in MODELS:
        raise ValueError(f"model: expected one of {MODELS}, got {model!r}")
    k = len(names)
    top = {"linear": 1, "interactions": min(2, k), "full": k}[model]
    terms: list[tuple[int, ...]] = [()]
    for order in range(1, top + 1):
        terms += list(itertools.combinations(range(k), order))
    return terms


def term_name(names: list[str], term: tuple[int, ...]) -> str:
    return "mean" if not term else ":".join(names[i] for i in term)


def parse_term(names: list[str], name: str) -> tuple[int, ...]:
    if name == "mean":
        return ()
    parts = name.split(":")
    unknown = [p for p in parts if p not in names]
    if unknown:
        raise ValueError(f"term {name!r}: unknown factor(s) {unknown}; factors are {names}")
    return tuple(sorted(names.index(p) for p in parts))


def model_matrix(design: np.ndarray, terms: list[tuple[int, ...]]) -> np.ndarray:
    X = np.ones((design.shape[0], len(terms)))
    for c, term in enumerate(terms):
        for i in term:
            X[:, c] *= design[:, i]
    return X


@dataclasses.dataclass(frozen=True)
class Lenth:
    """Lenth's (1989) margins for effects of an unreplicated design.

    ``pse = 1.5 · median{|c_j| : |c_j| < 2.5 s0}`` with ``s0 = 1.5 · median |c_j|``; ``dof = m/3``;
    margin of error ``me = t(0.975, d) · pse``; simultaneous margin ``sme = t(γ, d) · pse`` with
    ``γ = (1 + 0.95^{1/m}) / 2``. An effect beyond ``me`` is active at about 5 % individually, beyond
    ``sme`` with the family of m effects in view.
    """

    terms: list[str]
    effects: np.ndarray
    pse: float
    me: float
    sme: float
    dof: float
    alpha: float

    @property
    def active(self) -> list[str]:
        return [t for t, e in zip(self.terms, self.effects, strict=True) if abs(e) > self.me]

    @property
    def strongly_active(self) -> list[str]:
        return [t for t, e in zip(self.terms, self.effects, strict=True) if abs(e) > self.sme]


def lenth(effects, terms: list[str] | None = None, alpha: float = 0.05) -> Lenth:
    """Lenth's PSE, ME and SME for contrasts ``effects`` (at least 2)."""
    c = np.abs(np.asarray(effects, dtype=float))
    m = c.size
    if m < 2:
        raise ValueError("lenth: need at least 2 effects")
    if not np.isfinite(c).all():
        raise ValueError("lenth: effects must be finite")
    s0 = 1.5 * np.median(c)
    trimmed = c[c < 2.5 * s0]
    pse = 1.5 * float(np.median(trimmed)) if trimmed.size else 0.0
    d = m / 3.0
    gamma = (1 + (1 - alpha) ** (1.0 / m)) / 2
    return Lenth(
        terms=list(terms) if terms is not None else [f"c{j}" for j in range(m)],
        effects=np.asarray(effects, dtype=float),
        pse=pse,
        me=float(stats.t.ppf(1 - alpha / 2, d)) * pse,
        sme=float(stats.t.ppf(gamma, d)) * pse,
        dof=d,
        alpha=alpha,
    )


@dataclasses.dataclass(frozen=True)
class AnovaTable:
    """Sequential (type I) sums of squares; for an orthogonal design each term's SS is ``n · a_i²``."""

    terms: list[str]
    df: np.ndarray
    ss: np.ndarray
    share: np.ndarray
    f: np.ndarray
    p: np.ndarray
    residual_df: int
    residual_ss: float

    def to_text(self) -> str:
        lines = [f"{'term':<14}{'df':>4}{'sum of squares':>18}{'share':>9}{'F':>12}{'p':>10}"]
        for i, t in enumerate(self.terms):
            f = "" if not np.isfinite(self.f[i]) else f"{self.f[i]:12.4g}"
            p = "" if not np.isfinite(self.p[i]) else f"{self.p[i]:10.3g}"
            lines.append(f"{t:<14}{int(self.df[i]):>4}{self.ss[i]:>18.6g}{self.share[i]:>8.1%} {f:>12}{p:>10}")
        total = self.ss.sum() + self.residual_ss
        res_share = self.residual_ss / total if total > 0 else 0.0
        lines.append(f"{'residual':<14}{self.residual_df:>4}{self.residual_ss:>18.6g}{res_share:>8.1%}")
        return "\n".join(lines)


@dataclasses.dataclass(frozen=True)
class Curvature:
    """Centre-point check of the linear-plus-interactions model: is the centre where the corners say?"""

    factorial_mean: float
    center_mean: float
    difference: float
    ss: float
    n_center: int
    t: float
    p: float

    def to_text(self) -> str:
        test = f", t = {self.t:.3g}, p = {self.p:.3g}" if np.isfinite(self.p) else " (no pure error: no test)"
        return (f"curvature: mean(corners) - mean(centre) = {self.difference:.6g} "
                f"over {self.n_center} centre runs{test}")


ROUNDOFF = 1e-9
"""S below this fraction of the response scale is treated as no random error at all."""


@dataclasses.dataclass(frozen=True, eq=False)
class FactorialFit:
    """A fitted factorial model in coded units (see :func:`fit`).

    Aligned arrays (one entry per term, the mean first): ``coefficients`` (the seed's a_i),
    ``effects`` (2 a_i; NaN for the mean), ``se`` (S_i), ``t_values`` (|a_i|/S_i), ``p_values``.
    They are computed whenever ν > 0 (NaN when ν = 0). When there is no usable error estimate
    (:attr:`error_estimate` says why: round-off residuals, or a deterministic response whose
    residuals are lack of fit) they measure that, not significance: :meth:`significant` is then
    all False, :meth:`confidence_intervals` NaN, and :meth:`summary` does not print them.
    """

    design: np.ndarray
    y: np.ndarray
    names: list[str]
    model: str
    term_index: list[tuple[int, ...]]
    terms: list[str]
    coefficients: np.ndarray
    predicted: np.ndarray
    residuals: np.ndarray
    dof: int
    s2: float
    se: np.ndarray
    t_values: np.ndarray
    p_values: np.ndarray
    r2: float
    error_estimate: str
    deterministic: bool = False

    @property
    def effects(self) -> np.ndarray:
        e = 2.0 * self.coefficients
        e[0] = np.nan
        return e

    @property
    def has_error_estimate(self) -> bool:
        return self.error_estimate == "ok"

    def t_crit(self, alpha: float = 0.05) -> float:
        """Two-sided Student critical value at risk ``alpha`` with ν = :attr:`dof` (NaN when ν = 0)."""
        _check_alpha(alpha)
        return float(stats.t.ppf(1 - alpha / 2, self.dof)) if self.dof > 0 else math.nan

    def significant(self, alpha: float = 0.05) -> np.ndarray:
        """Bool per term: |t| > t_crit. All False when there is no usable error estimate."""
        if not self.has_error_estimate:
            return np.zeros(len(self.terms), dtype=bool)
        return self.t_values > self.t_crit(alpha)

    def confidence_intervals(self, alpha: float = 0.05) -> np.ndarray:
        """``(p, 2)`` intervals ``a_i ± t_crit · S_i`` (the seed's eq. 22); NaN without an error estimate."""
        if not self.has_error_estimate:
            return np.full((len(self.terms), 2), np.nan)
        h = self.t_crit(alpha) * self.se
        return np.stack([self.coefficients - h, self.coefficients + h], axis=-1)

    def reduced(self, terms: list[str] | None = None, alpha: float = 0.05) -> FactorialFit:
        """Refit on ``terms`` (names, the mean always kept), or on the significant terms.

        Without an error estimate and without ``terms``, the terms that Lenth's margin calls active
        are kept instead of the t-test's.
        """
        if terms is None:
            if self.has_error_estimate:
                keep = [t for t, s in zip(self.terms, self.significant(alpha), strict=True) if s]
            else:
                keep = self.lenth(alpha).active
        else:
            keep = list(terms)
        idx = sorted({parse_term(self.names, t) for t in keep if t != "mean"}, key=lambda t: (len(t), t))
        return _fit(self.design, self.y, self.names, [()] + idx, "reduced", self.deterministic)

    def lenth(self, alpha: float = 0.05) -> Lenth:
        """Lenth's margins on this fit's effects (use ``model="full"`` for a saturated 2^k)."""
        return lenth(self.effects[1:], self.terms[1:], alpha)

    def half_normal(self) -> tuple[list[str], np.ndarray, np.ndarray]:
        """Terms sorted by |effect|, their |effects| and the half-normal quantiles to plot them against."""
        e = np.abs(self.effects[1:])
        order = np.argsort(e)
        m = e.size
        quantiles = stats.norm.ppf(0.5 + 0.5 * (np.arange(1, m + 1) - 0.5) / m)
        return [self.terms[1:][i] for i in order], e[order], quantiles

    def anova(self) -> AnovaTable:
        X = model_matrix(self.design, self.term_index)
        Q, _ = np.linalg.qr(X)
        proj = Q.T @ self.y
        ss = proj[1:] ** 2
        res_ss = float(self.residuals @ self.residuals)
        total = ss.sum() + res_ss
        share = ss / total if total > 0 else np.zeros_like(ss)
        if self.has_error_estimate:
            f = ss / self.s2
            p = stats.f.sf(f, 1, self.dof)
        else:
            f = p = np.full(ss.shape, np.nan)
        return AnovaTable(self.terms[1:], np.ones(ss.size), ss, share, f, p, self.dof, res_ss)

    def curvature(self) -> Curvature | None:
        """Centre-point curvature, or ``None`` when the design has no centre runs."""
        center = np.all(self.design == 0, axis=1)
        corner = np.all(np.abs(self.design) == 1, axis=1)
        nc, nf = int(center.sum()), int(corner.sum())
        if nc == 0 or nf == 0:
            return None
        yf, yc = float(self.y[corner].mean()), float(self.y[center].mean())
        diff = yf - yc
        ss = nf * nc * diff**2 / (nf + nc)
        t = p = math.nan
        if nc >= 2:
            sc = float(self.y[center].std(ddof=1))
            if sc > ROUNDOFF * max(np.abs(self.y).max(), 1e-300):
                t = diff / (sc * math.sqrt(1 / nf + 1 / nc))
                p = float(2 * stats.t.sf(abs(t), nc - 1))
        return Curvature(yf, yc, diff, ss, nc, t, p)

    def predict(self, coded) -> np.ndarray:
        """Model prediction at coded points ``(m, k)``."""
        P = np.atleast_2d(np.asarray(coded, dtype=float))
        if P.shape[1] != len(self.names):
            raise ValueError(f"coded: expected {len(self.names)} columns, got {P.shape[1]}")
        return model_matrix(P, self.term_index) @ self.coefficients

    def summary(self, alpha: float = 0.05) -> str:
        n = self.y.size
        lines = [
            f"factorial fit: {n} runs, {len(self.terms)} terms ({self.model}), ν = n − p = {self.dof}",
            f"R² = {self.r2:.6f}" + (f", S² = {self.s2:.6g}" if self.dof > 0 else ""),
        ]
        head = f"{'term':<14}{'coef a_i':>14}{'effect':>14}"
        if self.has_error_estimate:
            ci = self.confidence_intervals(alpha)
            tc = self.t_crit(alpha)
            lines.append(f"Student t with ν = {self.dof}: t_crit({alpha:g}) = {tc:.4g}")
            lines.append(head + f"{'S_i':>12}{'t':>10}{'p':>10}   {int((1 - alpha) * 100)}% interval")
            sig = self.significant(alpha)
            for i, t in enumerate(self.terms):
                eff = "" if i == 0 else f"{self.effects[i]:14.6g}"
                lines.append(
                    f"{t:<14}{self.coefficients[i]:14.6g}{eff:>14}{self.se[i]:12.4g}{self.t_values[i]:10.3g}"
                    f"{self.p_values[i]:10.3g}   [{ci[i, 0]:.6g}, {ci[i, 1]:.6g}]{' *' if sig[i] else ''}"
                )
        else:
            lines.append(f"NO ERROR ESTIMATE: {self.error_estimate}. Student t-tests and confidence intervals "
                         "would be meaningless here; judged instead by Lenth's margins and variance shares.")
            an = self.anova()
            share = dict(zip(an.terms, an.share, strict=True))
            lines.append(head + f"{'share of SS':>14}")
            for i, t in enumerate(self.terms):
                eff = "" if i == 0 else f"{self.effects[i]:14.6g}"
                sh = "" if i == 0 else f"{share[t]:13.1%}"
                lines.append(f"{t:<14}{self.coefficients[i]:14.6g}{eff:>14}{sh:>14}")
            if len(self.terms) > 2:
                ln = self.lenth(alpha)
                lines.append(f"Lenth: PSE = {ln.pse:.6g}, ME = {ln.me:.6g}, SME = {ln.sme:.6g} (d = {ln.dof:.3g}); "
                             f"active: {', '.join(ln.active) or 'none'}")
        cur = self.curvature()
        if cur is not None:
            lines.append(cur.to_text())
        return "\n".join(lines)


def _check_alpha(alpha: float) -> None:
    if not (0 < alpha < 1):
        raise ValueError(f"alpha: expected a risk in (0, 1), got {alpha!r}")


def _fit(
    D: np.ndarray, y: np.ndarray, names: list[str], terms: list[tuple[int, ...]], model: str, deterministic: bool
) -> FactorialFit:
    X = model_matrix(D, terms)
    n, p = X.shape
    if n < p:
        raise ValueError(f"design: {n} runs cannot fit a model with {p} terms; use a simpler model or more runs")
    rank = np.linalg.matrix_rank(X)
    if rank < p:
        raise ValueError(f"design: the {p} model terms are aliased (rank {rank}); drop aliased terms")
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    pred = X @ coef
    res = y - pred
    dof = n - p
    scale = max(float(np.abs(y).max()), 1e-300)
    sst = float(((y - y.mean()) ** 2).sum())
    r2 = 1.0 - float(res @ res) / sst if sst > 0 else 1.0
    xtx_inv = np.linalg.inv(X.T @ X)
    if dof == 0:
        s2 = math.nan
        status = "ν = 0: the model is saturated, no residual degree of freedom is left to estimate the error"
    else:
        s2 = float(res @ res) / dof
        if deterministic:
            status = (f"the response is a deterministic simulation: the residual S² = {s2:.3g} on ν = {dof} is "
                      "lack of fit (the terms left out of the model), not random error")
        elif math.sqrt(s2) <= ROUNDOFF * scale:
            status = (f"the residual variance S² = {s2:.3g} is zero at round-off level (S/max|y| = "
                      f"{math.sqrt(s2) / scale:.1e}): the response is deterministic, there is no random error")
        else:
            status = "ok"
    se = np.sqrt(np.diag(xtx_inv) * s2)  # NaN when ν = 0
    if dof > 0:
        with np.errstate(divide="ignore", invalid="ignore"):
            tv = np.abs(coef) / se
        pv = 2 * stats.t.sf(tv, dof)
    else:
        tv = pv = np.full(p, np.nan)
    return FactorialFit(
        design=D, y=y, names=names, model=model, term_index=terms, terms=[term_name(names, t) for t in terms],
        coefficients=coef, predicted=pred, residuals=res, dof=dof, s2=s2, se=se,
        t_values=tv, p_values=pv, r2=r2, error_estimate=status, deterministic=deterministic,
    )


def fit(
    design, y, names: list[str] | None = None, model: str = "interactions", deterministic: bool = False
) -> FactorialFit:
    """Least-squares fit of a factorial model in coded units.

    Args:
        design: ``(n, k)`` coded levels (±1, 0 for centre points).
        y: ``(n,)`` responses.
        names: factor names (default ``x1 .. xk``); interaction terms are ``"a:d"``.
        model: ``"linear"`` (mean + mains), ``"interactions"`` (+ two-factor, the seed's eq. 13) or
            ``"full"`` (every interaction: saturated for a 2^k).
        deterministic: the responses come from a deterministic computation (a simulation without
            noise): residuals are then lack of fit, and no t-test or interval is computed.
    """
    D = check_design(design)
    try:
        yv = np.asarray(y, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"y: expected numbers, got {y!r}") from exc
    if yv.ndim != 1 or yv.shape[0] != D.shape[0]:
        raise ValueError(f"y: expected {D.shape[0]} responses (one per run), got shape {yv.shape}")
    if not np.isfinite(yv).all():
        bad = int(np.flatnonzero(~np.isfinite(yv))[0])
        raise ValueError(f"y[{bad}]: responses must be finite, got {yv[bad]!r}")
    k = D.shape[1]
    names = list(names) if names is not None else [f"x{i + 1}" for i in range(k)]
    if len(names) != k:
        raise ValueError(f"names: expected {k} factor names, got {len(names)}")
    if len(set(names)) != k:
        raise ValueError(f"names: duplicate factor names in {names}")
    bad_names = [nm for nm in names if not isinstance(nm, str) or not nm or ":" in nm or nm == "mean"]
    if bad_names:
        raise ValueError(f"names: {bad_names} are not usable factor names (non-empty, no ':', not 'mean')")
    return _fit(D, yv, names, model_terms(names, model), model, bool(deterministic))
