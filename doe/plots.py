"""Figures of a factorial study for reports (matplotlib; the viewer's plotly figures are in ``viz.figures``).

Every function takes a :class:`~doe.analysis.FactorialFit` (and, for physical axes, the
:class:`~doe.experiments.ToleranceExperiment` it came from) and returns a figure; nothing is shown
or written unless asked.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

from .analysis import FactorialFit


def _mpl():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _axis_info(fit: FactorialFit, experiment=None):
    """Per factor: label and a coded→physical mapping (identity when no experiment is given)."""
    if experiment is None:
        return [(n, lambda c: c) for n in fit.names], "response"
    info = []
    for f in experiment.factors:
        lo, hi = f.low, f.high
        info.append((f"Δ{f.kind} [{f.unit}]" + ("" if f.links is None else f" link {','.join(map(str, f.links))}"),
                     lambda c, lo=lo, hi=hi: (lo + hi) / 2 + np.asarray(c) * (hi - lo) / 2))
    return info, experiment.response_label


def _level_means(fit: FactorialFit, j: int):
    x = fit.design[:, j]
    return [float(fit.y[x == v].mean()) for v in (-1.0, 1.0)]


def main_effects(fit: FactorialFit, experiment=None):
    """Mean response at each factor's low and high level (the seed's Fig. 7)."""
    plt = _mpl()
    info, ylabel = _axis_info(fit, experiment)
    k = len(fit.names)
    fig, axes = plt.subplots(1, k, figsize=(3.2 * k, 3.2), sharey=True, squeeze=False)
    for j, ax in enumerate(axes[0]):
        label, to_phys = info[j]
        xs = to_phys(np.array([-1.0, 1.0]))
        ax.plot(xs, _level_means(fit, j), "o-", color="C0", lw=2)
        ax.set_xticks(xs, [f"{v:g}" for v in xs])
        ax.axhline(fit.y.mean(), color="0.6", ls=":", lw=1)
        ax.set_xlabel(label)
        ax.set_title(f"effect {fit.effects[1 + j]:.3g}", fontsize=9)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel(ylabel, fontsize=8)
    fig.suptitle("Main effects (data means at low / high)")
    fig.tight_layout()
    return fig


def interactions(fit: FactorialFit, experiment=None):
    """Two-factor interaction plots: response against factor i at factor j low and high."""
    plt = _mpl()
    info, ylabel = _axis_info(fit, experiment)
    pairs = list(itertools.combinations(range(len(fit.names)), 2))
    cols = min(3, len(pairs))
    rows = (len(pairs) + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 3.2 * rows), squeeze=False)
    for ax in axes.ravel()[len(pairs):]:
        ax.set_visible(False)
    for ax, (i, j) in zip(axes.ravel(), pairs, strict=False):
        xi, xj = fit.design[:, i], fit.design[:, j]
        for vj, style in ((-1.0, "o--"), (1.0, "s-")):
            means = [float(fit.y[(xi == vi) & (xj == vj)].mean()) for vi in (-1.0, 1.0)]
            ax.plot(info[i][1](np.array([-1.0, 1.0])), means, style,
                    label=f"{fit.names[j]} {'low' if vj < 0 else 'high'}")
        xs = info[i][1](np.array([-1.0, 1.0]))
        ax.set_xticks(xs, [f"{v:g}" for v in xs])
        ax.set_xlabel(info[i][0])
        name = f"{fit.names[i]}:{fit.names[j]}"
        eff = fit.effects[fit.terms.index(name)] if name in fit.terms else np.nan
        ax.set_title(f"{name}  effect {eff:.3g}", fontsize=9)
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    for r in range(rows):
        axes[r][0].set_ylabel(ylabel, fontsize=7)
    fig.tight_layout()
    return fig


def pareto(fit: FactorialFit, alpha: float = 0.05):
    """Pareto chart: |t| with the critical t when the fit has an error estimate, else |effects|
    with Lenth's ME and SME."""
    plt = _mpl()
    terms = fit.terms[1:]
    if fit.has_error_estimate:
        values, xlabel = fit.t_values[1:], "|t| = |a_i| / S_i"
        lines = [(fit.t_crit(alpha), f"t_crit({alpha:g}, ν={fit.dof})", "C3")]
    else:
        values, xlabel = np.abs(fit.effects[1:]), "|effect|"
        ln = fit.lenth(alpha) if len(terms) > 1 else None
        lines = [] if ln is None else [(ln.me, "Lenth ME", "C3"), (ln.sme, "Lenth SME", "C1")]
    order = np.argsort(values)
    fig, ax = plt.subplots(figsize=(6.4, 0.35 * len(terms) + 1.4))
    ax.barh([terms[i] for i in order], values[order], color="C0")
    for x, label, color in lines:
        ax.axvline(x, color=color, ls="--", label=f"{label} = {x:.3g}")
    if lines:
        ax.legend(fontsize=8, loc="lower right")
    ax.set_xlabel(xlabel)
    ax.set_title("Pareto of effects" + ("" if fit.has_error_estimate else " (no error estimate: Lenth margins)"),
                 fontsize=10)
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    return fig


def half_normal(fit: FactorialFit, alpha: float = 0.05):
    """Half-normal plot of |effects|: the inactive ones line up through the origin."""
    plt = _mpl()
    names, e, z = fit.half_normal()
    fig, ax = plt.subplots(figsize=(5.4, 4.2))
    ax.plot(z, e, "o", color="C0")
    ln = fit.lenth(alpha) if len(names) > 1 else None
    # label the effects that stand out (beyond Lenth's margin), or the largest three
    labelled = [i for i in range(len(names)) if ln is not None and e[i] > ln.me] or list(range(len(names)))[-3:]
    for i in labelled:
        ax.annotate(names[i], (z[i], e[i]), textcoords="offset points", xytext=(-4, 4), ha="right", fontsize=8)
    if ln is not None:
        ax.plot([0, z.max()], [0, z.max() * ln.pse], color="0.5", ls=":", label=f"PSE slope {ln.pse:.3g}")
        ax.axhline(ln.me, color="C3", ls="--", label=f"Lenth ME {ln.me:.3g}")
        ax.legend(fontsize=8)
    ax.set_xlabel("half-normal quantile")
    ax.set_ylabel("|effect|")
    ax.set_title("Half-normal plot of effects", fontsize=10)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def response_surfaces(fit: FactorialFit, experiment=None, third_levels=(-1.0, 0.0, 1.0)):
    """For each factor pair, iso-curves of the fitted model with the other factors at low/centre/high
    (the seed's Figs. 8–10). Needs at least 2 factors."""
    plt = _mpl()
    k = len(fit.names)
    if k < 2:
        raise ValueError("response surfaces need at least 2 factors")
    info, ylabel = _axis_info(fit, experiment)
    pairs = list(itertools.combinations(range(k), 2))
    levels = list(third_levels) if k > 2 else [0.0]
    fig, axes = plt.subplots(len(pairs), len(levels), figsize=(3.6 * len(levels), 3.1 * len(pairs)), squeeze=False)
    g = np.linspace(-1, 1, 41)
    G1, G2 = np.meshgrid(g, g, indexing="ij")
    for r, (i, j) in enumerate(pairs):
        others = [m for m in range(k) if m not in (i, j)]
        for c, lev in enumerate(levels):
            P = np.zeros((G1.size, k))
            P[:, i], P[:, j] = G1.ravel(), G2.ravel()
            P[:, others] = lev
            Z = fit.predict(P).reshape(G1.shape)
            ax = axes[r][c]
            X1, X2 = info[i][1](G1), info[j][1](G2)
            cs = ax.contourf(X1, X2, Z, levels=12, cmap="viridis")
            ax.contour(X1, X2, Z, levels=12, colors="k", linewidths=0.4)
            fig.colorbar(cs, ax=ax, shrink=0.85)
            ax.set_xlabel(info[i][0], fontsize=8)
            ax.set_ylabel(info[j][0], fontsize=8)
            if others:
                which = {-1.0: "low", 0.0: "centre", 1.0: "high"}.get(lev, f"{lev:+.2f}")
                ax.set_title(f"{', '.join(fit.names[m] for m in others)} at {which}", fontsize=9)
    fig.suptitle(f"Fitted {ylabel}: iso-curves for each pair", fontsize=10)
    fig.tight_layout()
    return fig


def predicted_vs_observed(fit: FactorialFit):
    """Model predictions against the responses (the seed's Fig. 11)."""
    plt = _mpl()
    fig, ax = plt.subplots(figsize=(4.6, 4.4))
    ax.plot(fit.y, fit.predicted, "o", color="C0")
    lo, hi = float(min(fit.y.min(), fit.predicted.min())), float(max(fit.y.max(), fit.predicted.max()))
    pad = 0.05 * (hi - lo or 1.0)
    ax.plot([lo - pad, hi + pad], [lo - pad, hi + pad], color="0.5", ls="--")
    ax.set_xlabel("observed")
    ax.set_ylabel("predicted")
    ax.set_title(f"Predicted vs observed (R² = {fit.r2:.6f})", fontsize=10)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


FIGURE_NAMES = ("main_effects", "pareto", "half_normal", "predicted_vs_observed", "interactions", "response_surfaces")
"""The figures :func:`save_all` writes (the last two only for two factors or more)."""


def save_all(fit: FactorialFit, folder: str | Path, experiment=None, fmt: str = "png") -> list[Path]:
    """Write every figure to ``folder`` as ``fmt`` (png or svg); returns the paths."""
    plt = _mpl()
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    figures = {
        "main_effects": main_effects(fit, experiment),
        "pareto": pareto(fit),
        "half_normal": half_normal(fit),
        "predicted_vs_observed": predicted_vs_observed(fit),
    }
    if len(fit.names) >= 2:
        figures["interactions"] = interactions(fit, experiment)
        figures["response_surfaces"] = response_surfaces(fit, experiment)
    assert set(figures) <= set(FIGURE_NAMES)
    paths = []
    for name, fig in figures.items():
        path = folder / f"{name}.{fmt}"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths
