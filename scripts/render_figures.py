"""Render the viewer's plotly figures to PNG in headless Chromium, at panel and projector size.

    python -m scripts.render_figures [--out artifacts]

Writes ``figures-<name>-panel.png`` (420 x 360 CSS px, figures built with ``size="panel"``),
``figures-<name>-viser.png`` (420 px wide, as tall as viser draws it with ``viz.figures.VISER_ASPECT``)
and ``figures-<name>-full.png`` (1200 x 800, ``size="full"``) for the path errors, the path projections,
the DOE Pareto (a whole-arm study, and the link-1 study whose round-off effects must not show),
the interactions and the main effects. plotly.js is inlined from the plotly package (no network);
the browser is the system chromium driven by playwright (no browser download).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]
SIZES = {"panel": (420, 360), "full": (1200, 800)}


def example_figures(size: str) -> dict:
    """name -> figure, from a PUMA 560 path at the seed's tolerances and two DOE studies."""
    import kin
    from doe import experiments as E
    from kin.trajectory import joint_path, path_errors
    from viz import figures as F

    robot = kin.puma560()
    tol = kin.Tolerances(alpha=np.radians(0.01), a=0.05e-3, theta=np.radians(0.01), d=0.05e-3)
    W = np.radians([[0, -90, 0, 0, 0, 0], [30, -45, 150, 0, -30, 0], [-40, -60, 120, 20, 40, 0], [0, -90, 0, 0, 0, 0]])
    path = joint_path(W, samples_per_segment=40)
    pe = path_errors(robot, path, tol)
    t_s = path.t / 0.5  # playback at 0.5 segments/s
    q = np.radians([0, -90, 0, 0, 0, 0])
    ex = E.whole_arm_tolerance_study(robot, q[None])
    fit = ex.fit("full")
    ex1 = E.seed_link1_study()
    fit1 = ex1.fit("full")
    return {
        "path-errors": F.path_errors_figure(pe, t_s, t_now=float(t_s[50]), size=size),
        "path-projection": F.path_projection_figure(pe, 100.0, size=size),
        "doe-pareto": F.doe_pareto_figure(fit, ex, size=size),
        "doe-pareto-link1": F.doe_pareto_figure(fit1, ex1, size=size),
        "doe-interactions": F.doe_interactions_figure(fit, ex, size=size),
        "doe-main-effects": F.doe_main_effects_figure(fit, ex, size=size),
    }


def page_html(fig, width: int, height: int) -> str:
    from viz.figures import PLOTLY_CONFIG

    return fig.to_html(include_plotlyjs=True, full_html=True, config=PLOTLY_CONFIG, default_width=f"{width}px",
                       default_height=f"{height}px")


def render(figs_by_size: dict[str, dict], out: Path, chromium: str = CHROMIUM) -> list[Path]:
    """Screenshot each figure at its size; returns the PNG paths."""
    from playwright.sync_api import sync_playwright

    from viz.figures import VISER_ASPECT

    out.mkdir(parents=True, exist_ok=True)
    paths = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=ARGS)
        try:
            for size, figs in figs_by_size.items():
                for name, fig in figs.items():
                    shots = [(size, *SIZES[size])]
                    if size == "panel":
                        aspect = VISER_ASPECT[name.replace("-link1", "").replace("-", "_")]
                        shots.append(("viser", 420, round(420 * aspect)))
                    for label, w, h in shots:
                        page = browser.new_page(viewport={"width": w + 16, "height": h + 16})
                        page.set_content(page_html(fig, w, h), wait_until="load")
                        page.wait_for_function("document.querySelectorAll('.main-svg').length > 0 && "
                                               "document.querySelector('.plotly .xtitle, .plotly .g-xtitle') !== null",
                                               timeout=30_000)
                        path = out / f"figures-{name}-{label}.png"
                        page.locator(".plotly-graph-div").screenshot(path=str(path))
                        paths.append(path)
                        page.close()
        finally:
            browser.close()
    return paths


def main(argv: list[str] | None = None) -> list[Path]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="artifacts", help="output folder")
    args = ap.parse_args(argv)
    paths = render({size: example_figures(size) for size in SIZES}, Path(args.out))
    for path in paths:
        print(path)
    return paths


if __name__ == "__main__":
    main()
