"""The viewer's plotly figures: path errors, path projections and the DOE charts.

Pure functions of the results (``kin.trajectory.PathErrors``, ``doe.FactorialFit``) returning a
``plotly.graph_objects.Figure``; nothing here touches viser or a scene. Each takes ``size``:

- ``"panel"`` (default): for the viewer's ~400 px wide side panel (compact fonts, stacked subplots);
- ``"full"``: for a modal or a separate page at projector size (larger fonts, side-by-side subplots).

The figures never set a width or height (viser sizes them: ``height = width × aspect``); for a
separate page use :func:`full_size`. Pass :data:`PLOTLY_CONFIG` as ``config`` to hide plotly's mode
bar (``gui.add_plotly(fig, config=PLOTLY_CONFIG, aspect=VISER_ASPECT[name])``).

Lengths are shown in mm, times in s, angles in degrees.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

SIZES = ("panel", "full")

PLOTLY_CONFIG = {"displayModeBar": False, "displaylogo": False, "responsive": True}
"""Plotly config for the viewer: no mode bar over the titles."""

VISER_ASPECT = {
    "path_errors": 0.85,
    "path_projection": 1.3,
    "path_projection_full": 0.55,
    "doe_pareto": 1.0,
    "doe_interactions": 1.25,
    "doe_interactions_full": 0.62,
    "doe_main_effects": 0.8,
}
"""Suggested ``aspect`` for ``viser``'s ``add_plotly`` (viser 1.1 draws ``height = width × aspect``)."""

# Okabe–Ito colours: distinct for colour-blind viewers and on a projector
BLUE, ORANGE, GREEN, VERMILLION, PURPLE, SKY, BLACK, GREY = (
    "#0072B2", "#E69F00", "#009E73", "#D55E00", "#CC79A7", "#56B4E9", "#000000", "#9a9a9a",
)
ROUND_OFF = 1e-12
"""Effects below this fraction of the largest |effect| are round-off: not drawn as bars."""


def _go():
    import plotly.graph_objects as go

    return go


def _check_size(size: str) -> str:
    if size not in SIZES:
        raise ValueError(f"size: expected one of {SIZES}, got {size!r}")
    return size


def _fonts(size: str) -> dict:
    if size == "full":
        return {"base": 16, "title": 21, "small": 14, "sub": 17}
    return {"base": 11, "title": 13, "small": 10, "sub": 11.5}


def _layout(fig, size: str, title: str, *, subtitle: str = "", legend: bool = True, bottom: int | None = None,
            left: int | None = None, top: int | None = None) -> None:
    f = _fonts(size)
    full = size == "full"
    head = dict(text=title, font=dict(size=f["title"]), x=0.5, xanchor="center", y=0.985, yanchor="top", yref="container")
    if subtitle:
        head["subtitle"] = dict(text=subtitle, font=dict(size=f["small"], color="#555"))
    default_top = (70 if full else 42) + ((f["small"] + 8) if subtitle else 0)
    fig.update_layout(
        template="plotly_white",
        font=dict(size=f["base"], family="Arial, Helvetica, sans-serif", color="#222"),
        title=head,
        margin=dict(l=left if left is not None else (75 if full else 52), r=20 if full else 10,
                    t=top if top is not None else default_top, b=bottom if bottom is not None else (60 if full else 44)),
        showlegend=legend,
        legend=dict(orientation="h", yanchor="bottom", y=0.0, yref="container", x=0.5, xanchor="center",
                    font=dict(size=f["small"]), itemwidth=30, bgcolor="rgba(255,255,255,0.8)"),
        hoverlabel=dict(font=dict(size=f["small"])),
        autosize=True,
    )
    fig.update_annotations(font=dict(size=f["sub"]))  # subplot titles


def _plain(k: float) -> str:
    """An exaggeration factor as a plain number: 420, 3.2, 0.5 (never a logarithm)."""
    if k >= 100:
        return f"{k:.0f}"
    return f"{k:.3g}"


def full_size(fig, width: int = 1200, height: int = 800):
    """A copy of ``fig`` with a fixed ``width`` x ``height`` in px, for a separate page or an export
    (build the figure with ``size="full"`` for projector fonts)."""
    if not (isinstance(width, int) and isinstance(height, int) and width >= 200 and height >= 150):
        raise ValueError(f"width, height: expected integers >= 200 and >= 150 px, got {width!r}, {height!r}")
    out = _go().Figure(fig)
    out.update_layout(width=width, height=height, autosize=False)
    return out


# -- path ------------------------------------------------------------------------------------------


def _check_path(pe, t_s=None) -> int:
    for attr in ("position", "accuracy", "repeatability", "ellipse_xy", "ellipse_xz"):
        if not hasattr(pe, attr):
            raise ValueError(f"pe: expected a kin.trajectory.PathErrors, got {type(pe).__name__}")
    T = int(np.asarray(pe.position).shape[0])
    if t_s is not None:
        t = np.asarray(t_s, dtype=float)
        if t.shape != (T,):
            raise ValueError(f"t_s: expected {T} times (one per path sample), got shape {t.shape}")
        if not np.isfinite(t).all():
            raise ValueError("t_s: must be finite")
    return T


def path_errors_figure(pe, t_s, *, t_now: float | None = None, size: str = "panel"):
    """First-order worst-case errors along a path against time.

    Args:
        pe: a :class:`kin.trajectory.PathErrors` (metres).
        t_s: ``(T,)`` time of each sample in seconds, as playback runs it.
        t_now: optional playback time [s], drawn as a vertical line.
        size: ``"panel"`` or ``"full"``.

    Traces: e_x, e_y, e_z (accuracy, per axis), e_g accuracy (all tolerances) and e_g repeatability
    (joint tolerances only), in mm.
    """
    size = _check_size(size)
    _check_path(pe, t_s)
    go = _go()
    t = np.asarray(t_s, dtype=float)
    full = size == "full"
    w_thin, w_thick = (2.5, 4.5) if full else (1.5, 2.8)
    fig = go.Figure()
    e = np.asarray(pe.accuracy.axis) * 1e3
    for i, (name, color) in enumerate((("e_x", VERMILLION), ("e_y", GREEN), ("e_z", BLUE))):
        fig.add_trace(go.Scatter(x=t, y=e[:, i], name=name, mode="lines", line=dict(color=color, width=w_thin),
                                 hovertemplate=f"{name} %{{y:.3f}} mm<extra></extra>"))
    fig.add_trace(go.Scatter(x=t, y=np.asarray(pe.accuracy.global_error) * 1e3, name="e_g accuracy", mode="lines",
                             line=dict(color=BLACK, width=w_thick), hovertemplate="e_g %{y:.3f} mm<extra></extra>"))
    fig.add_trace(go.Scatter(x=t, y=np.asarray(pe.repeatability.global_error) * 1e3, name="e_g repeatability",
                             mode="lines", line=dict(color=PURPLE, width=w_thick, dash="dash"),
                             hovertemplate="e_g rep. %{y:.3f} mm<extra></extra>"))
    if t_now is not None:
        if not math.isfinite(float(t_now)):
            raise ValueError(f"t_now: must be finite, got {t_now!r}")
        fig.add_vline(x=float(t_now), line=dict(color=GREY, width=2, dash="dot"))
    _layout(fig, size, "Worst-case error along the path", bottom=95 if full else 70)
    fig.update_layout(hovermode="x unified")
    fig.update_xaxes(title=dict(text="time [s]", standoff=4), range=[float(t.min()), float(t.max())], showline=True,
                     linecolor="#888")
    fig.update_yaxes(title=dict(text="error [mm]", standoff=4), rangemode="tozero", showline=True, linecolor="#888")
    return fig


def _ellipse_polyline(ell, P: np.ndarray, a: int, b: int, idx: np.ndarray, k: float, n: int = 48):
    """x, y lists (mm) of the ellipses at the samples ``idx``, ``None``-separated, scaled by ``k``."""
    th = np.linspace(0.0, 2.0 * np.pi, n)
    circle = np.stack([np.cos(th), np.sin(th)])  # (2, n)
    radii = np.asarray(ell.radii)[idx]  # (m, 2) [m]
    axes = np.asarray(ell.axes)[idx]  # (m, 2, 2)
    pts = axes @ (radii[:, :, None] * circle[None]) * 1e3 * k  # (m, 2, n) [mm]
    xs = np.full((len(idx), n + 1), np.nan)
    ys = np.full((len(idx), n + 1), np.nan)
    xs[:, :n] = P[idx, a, None] + pts[:, 0]
    ys[:, :n] = P[idx, b, None] + pts[:, 1]
    to_list = lambda v: [None if np.isnan(x) else float(x) for x in v.ravel()]  # noqa: E731
    return to_list(xs), to_list(ys)


def path_projection_figure(pe, exaggeration: float, *, n_ellipses: int = 12, size: str = "panel"):
    """The path's XY and XZ projections with their error ellipses, as two equal-aspect subplots.

    Args:
        pe: a :class:`kin.trajectory.PathErrors` (``ellipse_xy``/``ellipse_xz``: the projections of
            the accuracy ellipsoid, χ² with 2 dof).
        exaggeration: factor applied to the ellipses (> 0), stated in the title ("ellipses ×N").
        n_ellipses: about how many ellipses to draw along the path.
        size: ``"panel"`` (XY above XZ) or ``"full"`` (side by side).

    Each plane has one colour: its path (thick) and its ellipses (thin) share it.
    """
    size = _check_size(size)
    T = _check_path(pe)
    k = float(exaggeration)
    if not (math.isfinite(k) and k > 0):
        raise ValueError(f"exaggeration: expected a positive finite factor, got {exaggeration!r}")
    if isinstance(n_ellipses, bool) or not isinstance(n_ellipses, int) or n_ellipses < 1:
        raise ValueError(f"n_ellipses: expected an integer >= 1, got {n_ellipses!r}")
    from plotly.subplots import make_subplots

    go = _go()
    full = size == "full"
    P = np.asarray(pe.position) * 1e3
    conf = float(pe.ellipse_xy.confidence)
    planes = (("XY", "top view", 0, 1, pe.ellipse_xy, BLUE, "y"), ("XZ", "side view", 0, 2, pe.ellipse_xz, VERMILLION, "z"))
    idx = np.unique(np.linspace(0, T - 1, min(n_ellipses, T)).round().astype(int))
    curves = [_ellipse_polyline(ell, P, a, b, idx, k) for (_, _, a, b, ell, _, _) in planes]
    spans = []  # data extent per plane, path and ellipses, with a 6 % margin
    for (_, _, a, b, *_), (xs, ys) in zip(planes, curves, strict=True):
        ex = np.array([v for v in xs if v is not None] + list(P[:, a]))
        ey = np.array([v for v in ys if v is not None] + list(P[:, b]))
        lo, hi = np.array([ex.min(), ey.min()]), np.array([ex.max(), ey.max()])
        pad = 0.06 * max(float((hi - lo).max()), 1e-6)
        spans.append((lo - pad, hi + pad))
    if full:
        rows, cols, heights = 1, 2, None
    else:
        # XY above XZ on one x range, each row as tall as its equal-aspect picture needs
        x_lo = min(sp[0][0] for sp in spans)
        x_hi = max(sp[1][0] for sp in spans)
        spans = [(np.array([x_lo, lo[1]]), np.array([x_hi, hi[1]])) for lo, hi in spans]
        h = np.array([(hi[1] - lo[1]) / (hi[0] - lo[0]) for lo, hi in spans])
        rows, cols, heights = 2, 1, list(np.clip(h / h.sum(), 0.25, 0.75))
    fig = make_subplots(rows=rows, cols=cols, subplot_titles=[f"{p[0]} ({p[1]})" for p in planes],
                        horizontal_spacing=0.1, vertical_spacing=0.14, row_heights=heights)
    w_path, w_ell = (4.0, 2.0) if full else (2.6, 1.3)
    for j, (plane, _, a, b, _ell, color, yname) in enumerate(planes):
        r, c = (1, j + 1) if full else (j + 1, 1)
        xs, ys = curves[j]
        (x0, y0), (x1, y1) = spans[j]
        fig.add_trace(go.Scatter(x=xs, y=ys, mode="lines", name=f"{plane} ellipses ×{_plain(k)}", legendgroup=plane,
                                 line=dict(color=color, width=w_ell), opacity=0.75, hoverinfo="skip"), row=r, col=c)
        fig.add_trace(go.Scatter(x=P[:, a], y=P[:, b], mode="lines", name=f"{plane} path", legendgroup=plane,
                                 line=dict(color=color, width=w_path),
                                 hovertemplate=f"x %{{x:.1f}} mm, {yname} %{{y:.1f}} mm<extra></extra>"), row=r, col=c)
        fig.add_trace(go.Scatter(x=[P[0, a]], y=[P[0, b]], mode="markers", name="start", legendgroup="start",
                                 showlegend=j == 0, marker=dict(color=BLACK, size=10 if full else 7, symbol="circle-open",
                                                                line=dict(width=2)),
                                 hovertemplate="start<extra></extra>"), row=r, col=c)
        axis = "" if j == 0 else str(j + 1)
        shared_x = not full and j == 0  # stacked: one x title, under the lower view (same x range)
        fig.update_xaxes(title=dict(text="" if shared_x else "x [mm]", standoff=2), row=r, col=c, showline=True, linecolor="#888",
                         constrain="domain", range=[float(x0), float(x1)])
        fig.update_yaxes(title=dict(text=f"{yname} [mm]", standoff=2), row=r, col=c, showline=True, linecolor="#888",
                         scaleanchor=f"x{axis}", scaleratio=1, constrain="domain", range=[float(y0), float(y1)])
    for ann, p in zip(fig.layout.annotations, planes, strict=True):  # subplot titles in the plane's colour
        ann.font.color = p[5]
    title = f"Path (○ start) and {conf:.0%} error ellipses ×{_plain(k)}"
    _layout(fig, size, title, legend=False, bottom=60 if full else 40)
    return fig


# -- DOE -------------------------------------------------------------------------------------------


def _check_fit(fit) -> None:
    for attr in ("terms", "effects", "design", "y", "names"):
        if not hasattr(fit, attr):
            raise ValueError(f"fit: expected a doe.FactorialFit, got {type(fit).__name__}")


def _response(fit, experiment, unit: str | None) -> tuple[str, str]:
    """(response name, unit) for axis titles."""
    if unit is not None and (not isinstance(unit, str) or not unit.strip()):
        raise ValueError(f"unit: expected a non-empty string such as 'mm', got {unit!r}")
    if experiment is not None:
        name = str(experiment.response)
        u = unit or ("mm²" if name == "e_g2" else "mm")
        return name, u
    return "response", unit or "units of y"


def _factor_axes(fit, experiment) -> list[tuple[str, np.ndarray]]:
    """Per factor: axis title with unit and the physical (or coded) low/high levels."""
    if experiment is None:
        return [(f"{n} (coded level)", np.array([-1.0, 1.0])) for n in fit.names]
    out = []
    for f in experiment.factors:
        where = "" if f.links is None else f" link {','.join(map(str, f.links))}"
        out.append((f"Δ{f.kind}{where} [{f.unit}]", np.array([f.low, f.high], dtype=float)))
    return out


def doe_pareto_figure(fit, experiment=None, *, unit: str | None = None, alpha: float = 0.05, size: str = "panel"):
    """Pareto chart of a factorial fit: |effects| (or |t| when the fit has an error estimate) as
    horizontal bars, largest on top, with Lenth's ME and SME (or t_crit) as labelled lines.

    Effects below ``1e-12 ×`` the largest |effect| are round-off: they get no bar, and a note says how
    many. ``experiment`` (a ``doe.experiments.ToleranceExperiment``) or ``unit`` give the response unit.
    """
    size = _check_size(size)
    _check_fit(fit)
    if not (0 < alpha < 1):
        raise ValueError(f"alpha: expected 0 < alpha < 1, got {alpha!r}")
    go = _go()
    f = _fonts(size)
    full = size == "full"
    name, u = _response(fit, experiment, unit)
    terms = list(fit.terms[1:])
    effects = np.abs(np.asarray(fit.effects[1:], dtype=float))
    biggest = float(np.nanmax(effects)) if effects.size and np.isfinite(effects).any() else 0.0
    real = effects > ROUND_OFF * biggest if biggest > 0 else np.zeros(effects.shape, dtype=bool)
    if fit.has_error_estimate:
        values = np.abs(np.asarray(fit.t_values[1:], dtype=float))
        xtitle = "|t| = |effect| / its standard error [–]"
        marks = [(fit.t_crit(alpha), f"t_crit({alpha:g}, ν = {fit.dof}) = {fit.t_crit(alpha):.3g}", VERMILLION)]
        threshold = marks[0][0]
        marks_at_round_off = False
    else:
        values = effects
        xtitle = f"|effect| on {name} [{u}]"
        ln = fit.lenth(alpha) if len(terms) > 1 else None
        marks = [] if ln is None else [(ln.me, f"Lenth ME {ln.me:.3g} {u}", VERMILLION),
                                       (ln.sme, f"Lenth SME {ln.sme:.3g} {u}", PURPLE)]
        # Lenth's margins come from the median |effect|: when most effects are exactly zero they are
        # round-off too, and drawing them would only put two lines on the axis
        marks_at_round_off = bool(marks) and marks[1][0] <= ROUND_OFF * biggest
        if marks_at_round_off:
            marks = []
        threshold = marks[0][0] if marks else 0.0
    keep = np.flatnonzero(real)
    order = keep[np.argsort(values[keep])]
    colors = [BLUE if values[i] > threshold else GREY for i in order]
    fig = go.Figure(go.Bar(x=values[order], y=[terms[i] for i in order], orientation="h", marker_color=colors,
                           showlegend=False, hovertemplate="%{y}: %{x:.4g}<extra></extra>"))
    xmax = max([float(values[order].max()) if order.size else 0.0] + [m[0] for m in marks if math.isfinite(m[0])])
    # reference lines are legend entries (below the plot): their labels can never overlap
    for x, label, color in marks:
        if math.isfinite(x):
            fig.add_trace(go.Scatter(x=[x, x], y=[0, 1], yaxis="y2", mode="lines", name=label,
                                     line=dict(color=color, width=3 if full else 2, dash="dash"),
                                     hovertemplate=f"{label}<extra></extra>"))
    hidden = int((~real).sum())
    notes = [] if fit.has_error_estimate else ["no error estimate: Lenth's margins"]
    if marks_at_round_off:
        notes = ["the other effects vanish: Lenth's margins ≈ 0"]
    if hidden:
        notes.append(f"{hidden} round-off {'term' if hidden == 1 else 'terms'} (≈ 0) hidden")
    top = (70 if full else 42) + len(notes) * (f["small"] + 8)
    _layout(fig, size, "Pareto of effects", subtitle="<br>".join(notes), legend=bool(marks), top=top,
            bottom=(95 if full else 70) if marks else None)
    fig.update_layout(bargap=0.25, yaxis2=dict(overlaying="y", range=[0, 1], visible=False, fixedrange=True))
    fig.update_xaxes(title=dict(text=xtitle, standoff=4), range=[0, 1.05 * xmax if xmax > 0 else 1], showline=True,
                     linecolor="#888")
    fig.update_layout(yaxis=dict(title=dict(text="term", standoff=2), tickfont=dict(size=f["small"]), automargin=True))
    return fig


def _pair_means(fit, i: int, j: int) -> np.ndarray:
    """(2, 2): mean response with factor j at low/high (rows) and factor i at low/high (columns)."""
    D, y = np.asarray(fit.design), np.asarray(fit.y)
    out = np.full((2, 2), np.nan)
    for r, vj in enumerate((-1.0, 1.0)):
        for c, vi in enumerate((-1.0, 1.0)):
            sel = (D[:, i] == vi) & (D[:, j] == vj)
            if sel.any():
                out[r, c] = float(y[sel].mean())
    return out


def doe_interactions_figure(fit, experiment=None, *, unit: str | None = None, size: str = "panel"):
    """Two-factor interaction plots as a grid of small panels, one per factor pair (i, j): the mean
    response against factor i at its low and high level, one line with factor j low (dashed) and one
    with j high (solid). Parallel lines: no interaction. Shared y axis across panels."""
    size = _check_size(size)
    _check_fit(fit)
    k = len(fit.names)
    if k < 2:
        raise ValueError(f"fit: interaction plots need at least 2 factors, got {k}")
    from plotly.subplots import make_subplots

    go = _go()
    f = _fonts(size)
    full = size == "full"
    name, u = _response(fit, experiment, unit)
    axes = _factor_axes(fit, experiment)
    pairs = list(itertools.combinations(range(k), 2))
    cols = min(3 if full else 2, len(pairs))
    rows = math.ceil(len(pairs) / cols)
    titles = [f"{fit.names[i]} × {fit.names[j]} (lines: {fit.names[j]})" for i, j in pairs]
    specs = [[{} if r * cols + c < len(pairs) else None for c in range(cols)] for r in range(rows)]  # no empty panel
    fig = make_subplots(rows=rows, cols=cols, subplot_titles=titles, shared_yaxes=True, specs=specs,
                        horizontal_spacing=0.06 if full else 0.08,
                        vertical_spacing=(0.2 if full else 0.16) if rows > 2 else (0.22 if full else 0.2))
    w = 3.5 if full else 2.2
    ms = 10 if full else 7
    for p, (i, j) in enumerate(pairs):
        r, c = p // cols + 1, p % cols + 1
        means = _pair_means(fit, i, j)
        xlab, lv = axes[i]
        xs = [f"{v:g}" for v in lv] if experiment is not None else ["low", "high"]
        for row, (lvl, dash, color, symbol) in enumerate((("low", "dash", SKY, "circle"), ("high", "solid", BLUE, "square"))):
            fig.add_trace(go.Scatter(x=xs, y=means[row], mode="lines+markers", name=f"line factor {lvl}",
                                     legendgroup=lvl, showlegend=p == 0,
                                     line=dict(color=color, width=w, dash=dash), marker=dict(size=ms, symbol=symbol),
                                     hovertemplate=f"{fit.names[j]} {lvl}: %{{y:.4g}} {u}<extra></extra>"),
                          row=r, col=c)
        fig.update_xaxes(title=dict(text=xlab, standoff=2, font=dict(size=f["small"])), row=r, col=c,
                         tickfont=dict(size=f["small"]), showline=True, linecolor="#888")
    for r in range(1, rows + 1):
        fig.update_yaxes(title=dict(text=f"{name} [{u}]", standoff=2, font=dict(size=f["small"])), row=r, col=1)
    fig.update_yaxes(tickfont=dict(size=f["small"]), showline=True, linecolor="#888", matches="y")
    _layout(fig, size, "Interactions", subtitle="parallel lines: no interaction", bottom=80 if full else 58,
            left=80 if full else 58, top=115 if full else 74)
    return fig


def doe_main_effects_figure(fit, experiment=None, *, unit: str | None = None, size: str = "panel"):
    """Main effects: the mean response at each factor's low and high level, one small panel per
    factor (shared y axis), the grand mean dotted."""
    size = _check_size(size)
    _check_fit(fit)
    from plotly.subplots import make_subplots

    go = _go()
    f = _fonts(size)
    full = size == "full"
    name, u = _response(fit, experiment, unit)
    axes = _factor_axes(fit, experiment)
    k = len(fit.names)
    cols = min(k, 4 if full else 2)
    rows = math.ceil(k / cols)
    specs = [[{} if r * cols + c < k else None for c in range(cols)] for r in range(rows)]
    fig = make_subplots(rows=rows, cols=cols, subplot_titles=list(fit.names), shared_yaxes=True, specs=specs,
                        horizontal_spacing=0.06 if full else 0.08, vertical_spacing=0.22 if full else 0.2)
    D, y = np.asarray(fit.design), np.asarray(fit.y)
    for j in range(k):
        r, c = j // cols + 1, j % cols + 1
        means = [float(y[D[:, j] == v].mean()) if (D[:, j] == v).any() else np.nan for v in (-1.0, 1.0)]
        xlab, lv = axes[j]
        xs = [f"{v:g}" for v in lv] if experiment is not None else ["low", "high"]
        fig.add_trace(go.Scatter(x=xs, y=means, mode="lines+markers", showlegend=False,
                                 line=dict(color=BLUE, width=3.5 if full else 2.2), marker=dict(size=10 if full else 7),
                                 hovertemplate=f"%{{y:.4g}} {u}<extra></extra>"), row=r, col=c)
        fig.add_hline(y=float(y.mean()), line=dict(color=GREY, dash="dot", width=1.5), row=r, col=c)
        fig.update_xaxes(title=dict(text=xlab, standoff=2, font=dict(size=f["small"])), row=r, col=c,
                         tickfont=dict(size=f["small"]), showline=True, linecolor="#888")
    for r in range(1, rows + 1):
        fig.update_yaxes(title=dict(text=f"{name} [{u}]", standoff=2, font=dict(size=f["small"])), row=r, col=1)
    fig.update_yaxes(matches="y", showline=True, linecolor="#888", tickfont=dict(size=f["small"]))
    _layout(fig, size, "Main effects", subtitle="mean response at low / high; dotted: grand mean", legend=False,
            top=115 if full else 74)
    return fig


def sensitivity_figure(result, *, top: int = 12, size: str = "panel"):
    """Sobol first-order (S1) and total (ST) indices of the largest ``top`` parameters at one pose,
    as horizontal bars with their confidence intervals (a :class:`kin.sensitivity.SobolResult`)."""
    go = _go()
    _check_size(size)
    S1, ST = np.atleast_2d(result.S1).mean(0), np.atleast_2d(result.ST).mean(0)
    c1, ct = np.atleast_2d(result.S1_conf).mean(0), np.atleast_2d(result.ST_conf).mean(0)
    order = np.argsort(ST)[::-1][:top][::-1]
    names = [result.names[i] for i in order]
    fig = go.Figure()
    fig.add_trace(go.Bar(y=names, x=ST[order], error_x=dict(type="data", array=ct[order]), orientation="h",
                         name="ST (total, with interactions)", marker_color=BLUE))
    fig.add_trace(go.Bar(y=names, x=S1[order], error_x=dict(type="data", array=c1[order]), orientation="h",
                         name="S1 (alone)", marker_color=ORANGE))
    fig.update_layout(barmode="group")
    _layout(fig, size, f"Sobol indices of the tool error ({result.output})", bottom=70)
    fig.update_xaxes(title_text="share of the variance", range=[0, max(1.0, float(np.max(ST + ct)) * 1.05)])
    fig.update_yaxes(title_text="parameter")
    return fig
