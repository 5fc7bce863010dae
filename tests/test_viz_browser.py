"""The viewer in a real browser: Debian's headless Chromium driven by playwright.

Screenshots are kept in ``artifacts/`` (viewer-initial.png, viewer-after-tolerance.png).
"""

from __future__ import annotations

import io
import os
import re
import time
from pathlib import Path

import numpy as np
import pytest

import kin
from viz.server import ArmtolServer

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]
ARTIFACTS = Path(__file__).resolve().parents[1] / "artifacts"

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def browser():
    if not os.path.exists(CHROMIUM):
        pytest.fail("Debian's chromium is missing: run the README's test command (bash scripts/test.sh), "
                    "which installs it")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            yield b
        finally:
            b.close()


def readout_eg(page) -> tuple[float, float]:
    text = page.locator("table").first.inner_text()
    m = re.search(r"e_g \[mm\]\s+([0-9.]+)\s+([0-9.]+)", text)
    assert m, text
    return float(m.group(1)), float(m.group(2))


def wait_for(pred, timeout=20.0, what="condition"):
    t = time.time()
    while time.time() - t < timeout:
        v = pred()
        if v:
            return v
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


def scene_pixels(png: bytes) -> np.ndarray:
    import matplotlib.image

    img = matplotlib.image.imread(io.BytesIO(png))[..., :3]
    return img[:, : int(img.shape[1] * 0.68)]  # left of the control panel


def open_viewer(browser, app):
    page = browser.new_page(viewport={"width": 1400, "height": 900})
    t0 = time.time()
    page.goto(app.url)
    page.get_by_text("e_g [mm]").first.wait_for(timeout=30000)
    page.locator("canvas").first.wait_for(timeout=30000)
    return page, t0


def test_viewer_renders_the_arm_and_reacts_per_tab(browser, app):
    ARTIFACTS.mkdir(exist_ok=True)
    page_a, t0 = open_viewer(browser, app)
    wait_for(lambda: len(app.sessions) == 1, what="session A")
    session_a = next(iter(app.sessions.values()))

    # the canvas shows the arm: wait until the 3-D area is no longer blank
    def drawn():
        px = scene_pixels(page_a.screenshot())
        dark = (px.sum(-1) < 2.0).mean()  # arm, shadow, overlays (not white background / light grid)
        red = ((px[..., 0] > 0.6) & (px[..., 1] < 0.45) & (px[..., 2] < 0.5)).mean()
        return (dark > 0.01 and red > 2e-4) and (dark, red)

    dark, red = wait_for(drawn, timeout=40, what="a rendered arm with its ellipsoid")
    load_s = time.time() - t0
    print(f"\npage load to first rendered arm: {load_s:.2f} s (dark fraction {dark:.3f}, red {red:.4f})")
    first = page_a.screenshot(path=str(ARTIFACTS / "viewer-initial.png"))

    # the readout is the library's number for this session's state
    acc, rep = readout_eg(page_a)
    st = session_a.state
    tol = kin.Tolerances.from_array(st.bounds)
    assert acc == pytest.approx(kin.worst_case(st.robot, st.q, tol).global_error * 1e3, abs=1e-4)
    assert rep == pytest.approx(kin.worst_case(st.robot, st.q, tol.repeatability()).global_error * 1e3, abs=1e-4)

    # tolerance controls, with their units
    page_a.get_by_role("tab", name="Tolerances").click()
    for label in ("Δa [mm]", "Δd [mm]", "Δα [deg]", "Δθ [deg]", "confidence [%]", "Monte Carlo samples (0 = off)"):
        assert page_a.locator("label", has_text=label).count() >= 1, label
    assert page_a.locator("label", has_text="mode").count() >= 1

    # a second tab has its own session
    page_b, _ = open_viewer(browser, app)
    wait_for(lambda: len(app.sessions) == 2, what="session B")
    b_before = readout_eg(page_b)

    # change Δa in tab A: its readout follows kin, the scene changes, tab B does not move
    fid = page_a.locator("label", has_text="Δa [mm]").first.get_attribute("for")
    box = page_a.locator(f'[id="{fid}"]')
    box.fill("0.5")
    box.press("Enter")
    wait_for(lambda: readout_eg(page_a)[0] > acc + 0.5, what="the e_g readout to follow Δa")
    acc2, rep2 = readout_eg(page_a)
    tol2 = kin.Tolerances.from_mm_deg(a=0.5, d=0.05, alpha=0.01, theta=0.01)
    assert acc2 == pytest.approx(kin.worst_case(st.robot, st.q, tol2).global_error * 1e3, abs=1e-4)
    assert rep2 == pytest.approx(rep, abs=1e-9)
    time.sleep(1.0)
    second = page_a.screenshot(path=str(ARTIFACTS / "viewer-after-tolerance.png"))
    changed = np.abs(scene_pixels(first) - scene_pixels(second)).sum(-1) > 0.3
    assert changed.mean() > 1e-3, "the scene did not change with the tolerance"
    assert readout_eg(page_b) == b_before

    # a joint slider moved with the keyboard moves only its own tab's arm
    page_a.get_by_role("tab", name="Arm").click()
    sid = page_a.locator("label", has_text="q1 [deg]").first.get_attribute("for")
    thumb = page_a.locator(f'[id="{sid}"] [role=slider]').first
    thumb.focus()
    for _ in range(20):
        thumb.press("ArrowRight")
    wait_for(lambda: abs(session_a.state.q[0]) > np.radians(1.0), what="q1 to move")
    sessions = list(app.sessions.values())
    assert sessions[1].state.q[0] == 0.0
    page_b.close()
    page_a.close()


def test_calibration_panel_in_the_browser(browser, app):
    ARTIFACTS.mkdir(exist_ok=True)
    page, _ = open_viewer(browser, app)
    page.get_by_role("tab", name="Calibration").click()
    page.get_by_role("button", name="measure and calibrate").click()
    page.get_by_text("parameters identified").first.wait_for(timeout=30000)
    page.get_by_text("compensated arm").first.wait_for(timeout=30000)
    time.sleep(1.5)
    png = page.screenshot(path=str(ARTIFACTS / "viewer-calibration.png"))
    px = scene_pixels(png)
    green = ((px[..., 1] > 0.5) & (px[..., 0] < 0.45) & (px[..., 2] < 0.55)).mean()
    assert green > 1e-4, "the compensated (green) arm is not visible"
    page.close()


def test_token_less_url_is_refused_in_the_browser(browser, app):
    page = browser.new_page()
    response = page.goto(app.url.replace(f"{app.token}/", ""))
    assert response.status == 403
    assert "access token" in page.content()
    page.close()


def test_teacher_mode_shares_one_state(browser):
    app = ArmtolServer(kin.puma560(), host="127.0.0.1", port=0, shared=True)
    try:
        page_a, _ = open_viewer(browser, app)
        page_b, _ = open_viewer(browser, app)
        before = readout_eg(page_b)
        page_a.get_by_role("tab", name="Tolerances").click()
        fid = page_a.locator("label", has_text="Δd [mm]").first.get_attribute("for")
        box = page_a.locator(f'[id="{fid}"]')
        box.fill("0.4")
        box.press("Enter")
        wait_for(lambda: readout_eg(page_b)[0] > before[0] + 0.3, what="the other tab to follow")
        st = app.shared_session.state
        want = kin.worst_case(st.robot, st.q, kin.Tolerances.from_array(st.bounds)).global_error * 1e3
        assert readout_eg(page_b)[0] == pytest.approx(want, abs=1e-4)
        page_a.close()
        page_b.close()
    finally:
        app.stop()
