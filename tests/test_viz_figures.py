"""viz.figures: the viewer's plotly figures (path errors, projections, DOE charts).

Checks the figure content against independent computations (the ellipse quadratic form from the
covariance, eq. (11), closed-form factorial means, Lenth's formula), the layout properties a lecture
needs (axis titles with units, equal aspect, matched colours, round-off effects hidden), and, in a
real headless Chromium (marked ``browser``), that titles fit and labels do not overlap.
"""

from __future__ import annotations

import itertools
import json
import subprocess
import sys

import numpy as np
import pytest
from scipy import stats

import doe
import kin
from kin.trajectory import joint_path, path_errors
from viz import figures as F

TOL = kin.Tolerances(alpha=np.radians(0.01), a=0.05e-3, theta=np.radians(0.01), d=0.05e-3)


@pytest.fixture(scope="module")
def path_case():
    robot = kin.puma560()
    W = np.radians([[0, -90, 0, 0, 0, 0], [30, -45, 150, 0, -30, 0], [-40, -60, 120, 20, 40, 0]])
    path = joint_path(W, samples_per_segment=15)
    pe = path_errors(robot, path, TOL)
    return robot, path, pe, path.t / 0.5  # playback at 0.5 segments/s


@pytest.fixture(scope="module")
def fit3():
    """2^3 with y = 1 + 0.5 a + 0.3 d + 0.2 a·d exactly: effects a 1.0, d 0.6, a:d 0.4, the rest 0."""
    D = doe.full_factorial(3)
    a, d = D[:, 0], D[:, 1]
    y = 1.0 + 0.5 * a + 0.3 * d + 0.2 * a * d
    return doe.fit(D, y, names=["a", "d", "alpha"], model="interactions")


def _axes(fig, letter: str) -> dict:
    lay = fig.to_plotly_json()["layout"]
    return {k: v for k, v in lay.items() if k.startswith(f"{letter}axis")}


def _title(ax: dict) -> str:
    t = ax.get("title", {})
    return t.get("text", "") if isinstance(t, dict) else str(t)


def _has_unit(text: str) -> bool:
    return "[" in text and "]" in text and text.index("[") < text.index("]") - 1


# -- path --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("size", F.SIZES)
def test_path_errors_figure(path_case, size):
    _, path, pe, t_s = path_case
    fig = F.path_errors_figure(pe, t_s, t_now=float(t_s[7]), size=size)
    names = [tr.name for tr in fig.data]
    assert names == ["e_x", "e_y", "e_z", "e_g accuracy", "e_g repeatability"]
    np.testing.assert_allclose(fig.data[0].x, t_s)  # the playback time axis, not the path parameter
    assert float(fig.data[0].x[-1]) == pytest.approx(2 * path.t[-1])
    ex, ey, ez, eg = (np.asarray(fig.data[i].y) for i in range(4))
    np.testing.assert_allclose(eg, np.sqrt(ex**2 + ey**2 + ez**2), rtol=1e-12)  # eq. (11) from the plotted axes
    assert (np.asarray(fig.data[4].y) < eg).all()  # repeatability below accuracy
    assert _title(_axes(fig, "x")["xaxis"]) == "time [s]"
    assert _title(_axes(fig, "y")["yaxis"]) == "error [mm]"
    lay = fig.layout
    assert lay.legend.orientation == "h" and lay.legend.y <= 0.05  # below the plot, not eating it
    assert len(lay.title.text) <= 40 and lay.width is None and lay.height is None  # viser sizes it
    assert any(s.type == "line" for s in lay.shapes)  # playback cursor


@pytest.mark.parametrize("size", F.SIZES)
def test_path_projection_equal_aspect_and_matched_colours(path_case, size):
    _, _, pe, _ = path_case
    fig = F.path_projection_figure(pe, 250.0, size=size)
    ya = _axes(fig, "y")
    assert ya["yaxis"]["scaleanchor"] == "x" and ya["yaxis2"]["scaleanchor"] == "x2"
    assert ya["yaxis"]["scaleratio"] == 1 and ya["yaxis2"]["scaleratio"] == 1
    assert [_title(ya["yaxis"]), _title(ya["yaxis2"])] == ["y [mm]", "z [mm]"]
    xa = _axes(fig, "x")
    assert _title(xa["xaxis2"]) == "x [mm]"
    if size == "full":
        assert _title(xa["xaxis"]) == "x [mm]"
    else:  # stacked views share one x range and one x title
        assert xa["xaxis"]["range"] == xa["xaxis2"]["range"]
    by_name = {tr.name: tr for tr in fig.data}
    colours = {}
    for plane in ("XY", "XZ"):
        path, ell = by_name[f"{plane} path"], by_name[f"{plane} ellipses ×250"]
        assert path.line.color == ell.line.color
        assert path.xaxis == ell.xaxis and path.yaxis == ell.yaxis
        colours[plane] = path.line.color
    assert colours["XY"] != colours["XZ"]
    assert "×250" in fig.layout.title.text and "95%" in fig.layout.title.text
    # subplot titles in the colour of their plane
    assert [a.font.color for a in fig.layout.annotations] == [colours["XY"], colours["XZ"]]


def test_projection_ellipses_are_the_covariance_ellipses(path_case):
    """Each drawn ellipse satisfies (p - c)ᵀ Σ⁻¹ (p - c) = k² χ²₂(0.95), Σ the projected covariance."""
    robot, path, pe, _ = path_case
    k = 300.0
    fig = F.path_projection_figure(pe, k, n_ellipses=5)
    cov = kin.covariance(robot, path.q, TOL, "uniform")[:, :3, :3] * 1e6  # mm²
    chi2 = stats.chi2.ppf(0.95, 2)
    idx = np.unique(np.linspace(0, len(path) - 1, 5).round().astype(int))
    P = pe.position * 1e3
    for plane, (a, b) in (("XY", (0, 1)), ("XZ", (0, 2))):
        tr = next(t for t in fig.data if t.name == f"{plane} ellipses ×300")
        xs = np.array([np.nan if v is None else v for v in tr.x], dtype=float)
        ys = np.array([np.nan if v is None else v for v in tr.y], dtype=float)
        pieces = np.split(np.stack([xs, ys], 1), np.flatnonzero(np.isnan(xs)) + 1)
        pieces = [p[~np.isnan(p[:, 0])] for p in pieces if np.isfinite(p).any()]
        assert len(pieces) == len(idx)
        for piece, i in zip(pieces, idx, strict=True):
            S = cov[i][np.ix_([a, b], [a, b])]
            d = piece - P[i, [a, b]]
            m = np.einsum("ij,jk,ik->i", d, np.linalg.inv(S), d)
            np.testing.assert_allclose(m, k**2 * chi2, rtol=1e-6)


# -- DOE ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("size", F.SIZES)
def test_pareto_hides_round_off_effects(fit3, size):
    assert np.nanmin(np.abs(fit3.effects[1:])) < 1e-12  # the exact fit leaves round-off effects
    fig = F.doe_pareto_figure(fit3, unit="mm", size=size)
    bars = fig.data[0]
    shown = dict(zip(bars.y, bars.x, strict=True))
    assert shown == pytest.approx({"a:d": 0.4, "d": 0.6, "a": 1.0})  # closed-form effects, largest on top
    assert list(bars.y) == ["a:d", "d", "a"]
    assert "3 round-off terms" in fig.layout.title.subtitle.text
    assert _title(_axes(fig, "x")["xaxis"]) == "|effect| on response [mm]"


def test_pareto_lenth_lines_are_labelled_legend_entries():
    """Lenth's ME and SME as two legend entries (labels cannot overlap), at Lenth's values."""
    D = doe.full_factorial(3)
    rng = np.random.default_rng(7)
    X = doe.analysis.model_matrix(D, doe.analysis.model_terms(["a", "b", "c"], "full"))
    coef = np.r_[2.0, 1.5, -0.8, rng.normal(0, 0.05, 5)]
    fit = doe.fit(D, X @ coef, names=["a", "b", "c"], model="full")
    assert not fit.has_error_estimate
    fig = F.doe_pareto_figure(fit, unit="mm²")
    lines = [tr for tr in fig.data if tr.type == "scatter"]
    assert [tr.name.split()[:2] for tr in lines] == [["Lenth", "ME"], ["Lenth", "SME"]]
    # Lenth (1989) by hand: s0 = 1.5 median|c|, PSE = 1.5 median(|c| < 2.5 s0), d = m/3
    c = np.abs(2 * coef[1:])
    s0 = 1.5 * np.median(c)
    pse = 1.5 * np.median(c[c < 2.5 * s0])
    m = c.size
    me = stats.t.ppf(0.975, m / 3) * pse
    sme = stats.t.ppf((1 + 0.95 ** (1 / m)) / 2, m / 3) * pse
    assert lines[0].x[0] == pytest.approx(me) and lines[1].x[0] == pytest.approx(sme)
    assert lines[0].line.color != lines[1].line.color and all(tr.showlegend is not False for tr in lines)
    assert fig.layout.showlegend and fig.layout.legend.orientation == "h"
    assert "mm²" in _title(_axes(fig, "x")["xaxis"])


def test_pareto_with_error_estimate_uses_t():
    D = np.vstack([doe.full_factorial(3)] * 2)
    rng = np.random.default_rng(3)
    y = 1 + 0.5 * D[:, 0] + rng.normal(0, 0.05, len(D))
    fit = doe.fit(D, y, names=["a", "b", "c"], model="interactions")
    assert fit.has_error_estimate
    fig = F.doe_pareto_figure(fit)
    line = [tr for tr in fig.data if tr.type == "scatter"]
    assert len(line) == 1 and line[0].x[0] == pytest.approx(stats.t.ppf(0.975, fit.dof))
    assert _has_unit(_title(_axes(fig, "x")["xaxis"]))


@pytest.mark.parametrize("k", [3, 4])
@pytest.mark.parametrize("size", F.SIZES)
def test_interactions_grid_one_panel_per_pair(k, size):
    names = ["a", "d", "alpha", "theta"][:k]
    D = doe.full_factorial(k)
    y = 1.0 + 0.5 * D[:, 0] + 0.3 * D[:, 1] + 0.2 * D[:, 0] * D[:, 1] - 0.1 * D[:, 1] * D[:, -1]
    fit = doe.fit(D, y, names=names, model="interactions")
    fig = F.doe_interactions_figure(fit, unit="mm", size=size)
    pairs = list(itertools.combinations(range(k), 2))
    xaxes = _axes(fig, "x")
    assert len(xaxes) == len(pairs) and len(fig.data) == 2 * len(pairs)
    assert sum(1 for tr in fig.data if tr.showlegend) == 2  # one legend for the low/high lines
    assert [a.text.split(" (")[0] for a in fig.layout.annotations] == [f"{names[i]} × {names[j]}" for i, j in pairs]
    for p, (i, j) in enumerate(pairs):
        low, high = fig.data[2 * p], fig.data[2 * p + 1]
        assert low.xaxis == high.xaxis == ("x" if p == 0 else f"x{p + 1}")
        for tr, vj in ((low, -1.0), (high, 1.0)):
            # closed form: the mean over the other factors of the model at (x_i, x_j)
            want = []
            for vi in (-1.0, 1.0):
                x = np.zeros(k)
                x[i], x[j] = vi, vj
                xa, xd, xl = x[0], x[1], x[-1]
                want.append(1.0 + 0.5 * xa + 0.3 * xd + 0.2 * xa * xd - 0.1 * xd * xl)
            np.testing.assert_allclose(tr.y, want, atol=1e-12)
    for ax in xaxes.values():
        assert _has_unit(_title(ax)) or "coded" in _title(ax)
    assert _title(_axes(fig, "y")["yaxis"]) == "response [mm]"
    assert all(ax.get("matches", "y") == "y" for name, ax in _axes(fig, "y").items() if name != "yaxis")


def test_doe_figures_take_units_and_levels_from_the_experiment():
    from doe import experiments as E

    ex = E.seed_link1_study()
    fit = ex.fit("full")
    pareto = F.doe_pareto_figure(fit, ex)
    assert _title(_axes(pareto, "x")["xaxis"]) == "|effect| on e_g2 [mm²]"
    bars = pareto.data[0]
    big = np.abs(fit.effects[1:]).max()
    assert set(bars.y) == {t for t, e in zip(fit.terms[1:], fit.effects[1:], strict=True) if abs(e) > 1e-12 * big}
    assert not [tr for tr in pareto.data if tr.type == "scatter"]  # Lenth margins are round-off here: not drawn
    inter = F.doe_interactions_figure(fit, ex)
    assert _title(_axes(inter, "x")["xaxis"]) == "Δalpha link 1 [deg]"
    assert list(inter.data[0].x) == [f"{v:g}" for v in (ex.factors[0].low, ex.factors[0].high)]
    main = F.doe_main_effects_figure(fit, ex)
    assert len(_axes(main, "x")) == 3 and _title(_axes(main, "y")["yaxis"]) == "e_g2 [mm²]"


def test_figure_json_is_small(path_case, fit3):
    _, _, pe, t_s = path_case
    big_path = path_errors(kin.puma560(), joint_path(np.radians([[0, -90, 0, 0, 0, 0], [30, -45, 150, 0, -30, 0]]),
                                                     samples_per_segment=400), TOL)
    t_big = np.arange(len(big_path.position)) / 400 / 0.5
    for fig in (F.path_errors_figure(big_path, t_big), F.path_projection_figure(big_path, 100.0),
                F.doe_pareto_figure(fit3), F.doe_interactions_figure(fit3), F.doe_main_effects_figure(fit3)):
        n = len(fig.to_json())
        assert n < 150_000, (fig.layout.title.text, n)
        json.loads(fig.to_json())


def test_full_size_and_config(path_case):
    _, _, pe, t_s = path_case
    fig = F.path_errors_figure(pe, t_s, size="full")
    big = F.full_size(fig, 1200, 800)
    assert (big.layout.width, big.layout.height) == (1200, 800) and fig.layout.width is None
    assert F.PLOTLY_CONFIG["displayModeBar"] is False
    panel, full = F.path_errors_figure(pe, t_s), fig
    assert full.layout.font.size > panel.layout.font.size  # projector fonts


def test_bad_inputs(path_case, fit3):
    _, _, pe, t_s = path_case
    with pytest.raises(ValueError, match="size"):
        F.path_errors_figure(pe, t_s, size="huge")
    with pytest.raises(ValueError, match="t_s"):
        F.path_errors_figure(pe, t_s[:-1])
    with pytest.raises(ValueError, match="t_s"):
        F.path_errors_figure(pe, np.full_like(t_s, np.nan))
    with pytest.raises(ValueError, match="t_now"):
        F.path_errors_figure(pe, t_s, t_now=float("inf"))
    with pytest.raises(ValueError, match="pe"):
        F.path_errors_figure(object(), t_s)
    for bad in (0.0, -3.0, float("nan")):
        with pytest.raises(ValueError, match="exaggeration"):
            F.path_projection_figure(pe, bad)
    with pytest.raises(ValueError, match="n_ellipses"):
        F.path_projection_figure(pe, 10.0, n_ellipses=0)
    with pytest.raises(ValueError, match="fit"):
        F.doe_pareto_figure("not a fit")
    with pytest.raises(ValueError, match="alpha"):
        F.doe_pareto_figure(fit3, alpha=1.5)
    with pytest.raises(ValueError, match="unit"):
        F.doe_pareto_figure(fit3, unit=" ")
    one = doe.fit(doe.full_factorial(1), [1.0, 2.0], names=["a"], model="linear")
    with pytest.raises(ValueError, match="at least 2 factors"):
        F.doe_interactions_figure(one)
    with pytest.raises(ValueError, match="width, height"):
        F.full_size(F.doe_pareto_figure(fit3), 10, 10)


def test_doe_does_not_need_plotly():
    """The plotly figures moved out of doe: importing the doe package and its reports loads no plotly."""
    code = ("import sys, doe, doe.plots, doe.report, doe.experiments; "
            "assert not [m for m in sys.modules if m.startswith('plotly')], 'plotly imported'")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
    from doe import plots

    assert not [n for n in dir(plots) if n.startswith("plotly")]


# -- in a real browser -------------------------------------------------------------------------------


@pytest.mark.browser
def test_rendered_titles_fit_and_labels_do_not_overlap(path_case, tmp_path):
    """At 420 x 360 (side panel) and 1200 x 800 (projector): the title lies inside the figure, axis
    titles are drawn, legend entries do not overlap each other or the plot area."""
    playwright = pytest.importorskip("playwright.sync_api")
    from scripts.render_figures import ARGS, CHROMIUM, page_html

    _, _, pe, t_s = path_case
    D = doe.full_factorial(3)
    rng = np.random.default_rng(7)
    X = doe.analysis.model_matrix(D, doe.analysis.model_terms(["a", "b", "c"], "full"))
    fit = doe.fit(D, X @ np.r_[2.0, 1.5, -0.8, rng.normal(0, 0.05, 5)], names=["a", "b", "c"], model="full")
    probe = """() => {
        const box = e => { const r = e.getBoundingClientRect(); return [r.left, r.top, r.right, r.bottom]; };
        const root = box(document.querySelector('.plotly-graph-div'));
        return {root, title: box(document.querySelector('.gtitle')),
                legend: [...document.querySelectorAll('.legend .traces')].map(box),
                plot: [...document.querySelectorAll('.draglayer .nsewdrag')].map(box),
                axis_titles: [...document.querySelectorAll('.g-xtitle text, .g-ytitle text, [class*="xtitle"], [class*="ytitle"]')]
                    .map(e => e.textContent).filter(t => t.length > 0)};
    }"""

    def overlap(a, b, pad=0.0):
        return a[0] < b[2] - pad and b[0] < a[2] - pad and a[1] < b[3] - pad and b[1] < a[3] - pad

    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            for size, (w, h) in (("panel", (420, 360)), ("full", (1200, 800))):
                figs = {"errors": F.path_errors_figure(pe, t_s, size=size),
                        "projection": F.path_projection_figure(pe, 200.0, size=size),
                        "pareto": F.doe_pareto_figure(fit, unit="mm", size=size),
                        "interactions": F.doe_interactions_figure(fit, unit="mm", size=size)}
                page = browser.new_page(viewport={"width": w + 16, "height": h + 16})
                for name, fig in figs.items():
                    page.set_content(page_html(fig, w, h), wait_until="load")
                    page.wait_for_function("document.querySelectorAll('.main-svg').length > 0", timeout=30_000)
                    r = page.evaluate(probe)
                    root, title = r["root"], r["title"]
                    where = f"{name} at {size}"
                    assert root[0] - 1 <= title[0] and title[2] <= root[2] + 1 and title[1] >= root[1] - 1, where
                    assert any("[mm]" in t or "[s]" in t for t in r["axis_titles"]), where
                    assert r["plot"], where
                    if name in ("errors", "pareto"):
                        assert len(r["legend"]) >= 2, where  # e_x ... / Lenth ME, SME
                    for a, b in itertools.combinations(r["legend"], 2):
                        assert not overlap(a, b, pad=1.0), (where, a, b)
                    for leg in r["legend"]:
                        assert leg[2] <= root[2] + 1 and leg[3] <= root[3] + 1, where
                        for plot in r["plot"]:
                            assert not overlap(leg, plot, pad=2.0), (where, leg, plot)
                    page.screenshot(path=str(tmp_path / f"{name}-{size}.png"))
                page.close()
        finally:
            browser.close()
