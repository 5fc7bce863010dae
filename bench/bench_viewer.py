"""Viewer latency benchmark: server work per slider move, and page load in headless Chromium.

Run:  .venv/bin/python -m bench.bench_viewer          (--no-browser to skip the page-load part)

Targets (issue 4): a slider move to an updated scene in <= 30 ms of server work with first-order
overlays, <= 150 ms with 2 000 Monte Carlo samples (6-joint arm); page load to first rendered frame
<= 3 s in headless Chromium. The figures are medians over repeated moves; the kinematics part of
each update is printed beside the total so the cost of scene messages is visible.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import kin
from viz.server import ArmtolServer

ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]


def slider_latency(app: ArmtolServer, mc_samples: int, moves: int = 60) -> tuple[float, float, float]:
    s = app.shared_session
    s.panels["tolerances"].mc_input.value = mc_samples
    s.wait_idle()
    slider = s.panels["arm"].joint_sliders[0]
    totals, kin_part = [], []
    for i in range(moves):
        t = time.perf_counter()
        slider.value = float(-30 + i % 60)  # the real callback, then the session's worker: compute + scene + readout
        s.wait_idle()
        totals.append(time.perf_counter() - t)
        kin_part.append(s.view.seconds)
    totals.sort()
    return statistics.median(totals), totals[int(0.95 * len(totals)) - 1], statistics.median(kin_part)


def page_load(app: ArmtolServer, trials: int = 3) -> tuple[float, float, bool]:
    """Median seconds from navigation to the readout, and to the first frame drawn after it.

    The scene's nodes are sent before the readout's final text, so the first animation frame after
    the readout appears draws the arm; a screenshot afterwards checks that it really is there.
    """
    import io

    import matplotlib.image
    from playwright.sync_api import sync_playwright

    two_frames = "() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))"
    readouts, frames, drawn = [], [], True
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path="/usr/bin/chromium", args=ARGS)
        for _ in range(trials):
            page = b.new_page(viewport={"width": 1400, "height": 900})
            t0 = time.perf_counter()
            page.goto(app.url)
            page.get_by_text("e_g [mm]").first.wait_for(timeout=60000)
            readouts.append(time.perf_counter() - t0)
            page.evaluate(two_frames)
            frames.append(time.perf_counter() - t0)
            img = matplotlib.image.imread(io.BytesIO(page.screenshot()))[..., :3]
            drawn &= bool((img[:, : int(img.shape[1] * 0.68)].sum(-1) < 2.0).mean() > 0.01)
            page.close()
        b.close()
    return statistics.median(readouts), statistics.median(frames), drawn


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--no-browser", action="store_true")
    args = ap.parse_args(argv)
    app = ArmtolServer(kin.puma560(), port=0, shared=True)
    try:
        slider_latency(app, 0, moves=5)  # warm up compiled kernels
        fo = slider_latency(app, 0)
        mc = slider_latency(app, 2000)
        app.shared_session.panels["tolerances"].mc_input.value = 0
        print("viewer server work per slider move (PUMA 560, one session)")
        print(f"{'overlays':<28}{'median ms':>10}{'p95 ms':>9}{'of which kin ms':>17}   target")
        print(f"{'first order':<28}{fo[0] * 1e3:>10.1f}{fo[1] * 1e3:>9.1f}{fo[2] * 1e3:>17.1f}   <= 30 ms")
        print(f"{'+ 2000 Monte Carlo samples':<28}{mc[0] * 1e3:>10.1f}{mc[1] * 1e3:>9.1f}{mc[2] * 1e3:>17.1f}   <= 150 ms")
    finally:
        app.stop()
    if not args.no_browser and os.path.exists("/usr/bin/chromium"):
        app = ArmtolServer(kin.puma560(), port=0)
        try:
            t_readout, t_frame, drawn = page_load(app)
        finally:
            app.stop()
        print(f"page load, headless Chromium (software WebGL), median of 3: readout shown {t_readout:.2f} s, "
              f"first frame with the arm {t_frame:.2f} s (target <= 3 s){'' if drawn else ' -- ARM NOT DRAWN'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
