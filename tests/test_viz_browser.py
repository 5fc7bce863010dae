"""The viewer in a real browser: Debian's headless Chromium driven by playwright.

Screenshots are kept in ``artifacts/`` (see :data:`SHOTS`); each test that writes one also checks
what a person would check on it (pixels of a layer, texts in the page).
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
SHOTS = {
    "viewer-initial.png": "the PUMA 560 at its first named pose, default tolerances, accuracy, auto exaggeration",
    "viewer-repeatability.png": "the same pose in repeatability mode: smaller overlays, larger factor",
    "viewer-large-tolerances.png": "Δa = 0.5 mm: the factor drops so the overlays still fit",
    "viewer-path.png": "a path with its ellipsoids in the scene and its plots in the Path tab",
    "viewer-doe.png": "the DOE tab after a study of the current tolerances",
    "viewer-calibration.png": "after calibration: the green arm and ellipsoid beside the red one",
    "viewer-ur5.png": "after switching to the UR5: the camera re-framed on the new arm",
    "viewer-1280x720.png": "the initial view at a projector's 1280×720",
}

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def browser():
    if not os.path.exists(CHROMIUM):
        pytest.fail("Debian's chromium is missing: run the README's test command (bash scripts/test.sh), "
                    "which installs it")
    from playwright.sync_api import sync_playwright

    ARTIFACTS.mkdir(exist_ok=True)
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


def wait_for(pred, timeout=30.0, what="condition"):
    t = time.time()
    while time.time() - t < timeout:
        v = pred()
        if v:
            return v
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


def pixels(png: bytes) -> np.ndarray:
    import matplotlib.image

    return matplotlib.image.imread(io.BytesIO(png))[..., :3]


def scene_box(page) -> tuple[int, int]:
    """Width of the 3-D area left of the control panel, in CSS pixels (the panel floats on the right)."""
    vp = page.viewport_size
    panel = page.locator(".mantine-Paper-root").first
    box = panel.bounding_box() if panel.count() else None
    left = int(box["x"]) if box and box["x"] > vp["width"] * 0.4 else int(vp["width"] * 0.68)
    return left, vp["height"]


def scene_pixels(page, png: bytes) -> np.ndarray:
    left, _ = scene_box(page)
    return pixels(png)[:, :left]


def settled(page, timeout=30.0) -> bytes:
    """A screenshot once two consecutive ones are identical (nothing left to draw)."""
    last = page.screenshot()
    t = time.time()
    while time.time() - t < timeout:
        time.sleep(0.4)
        now = page.screenshot()
        if now == last:
            return now
        last = now
    return last


def dismiss_notifications(page) -> None:
    for btn in page.locator(".mantine-Notification-root button").all():
        try:
            btn.click(timeout=2000)
        except Exception:  # noqa: BLE001 - a notification may close by itself meanwhile
            pass


def open_viewer(browser, app, size=(1400, 900)):
    page = browser.new_page(viewport={"width": size[0], "height": size[1]})
    page.goto(app.url)
    page.get_by_text("e_g [mm]").first.wait_for(timeout=60000)
    page.locator("canvas").first.wait_for(timeout=60000)
    return page


def session_of(app, count: int):
    wait_for(lambda: len(app.sessions) >= count, what=f"{count} sessions")
    s = list(app.sessions.values())[count - 1]
    assert s.wait_idle(60)
    return s


def open_and_press(browser, app, tab: str, button: str, done_text: str, timeout: float = 60000):
    """A fresh tab of the viewer: open ``tab``, press ``button``, wait for ``done_text`` and an idle session."""
    page = open_viewer(browser, app)
    s = session_of(app, 1)
    dismiss_notifications(page)
    page.get_by_role("tab", name=tab).click()
    page.get_by_role("button", name=button).click()
    page.get_by_text(done_text).first.wait_for(timeout=timeout)
    assert s.wait_idle(60)
    return page, s


def set_layers(s, **on) -> None:
    s.state.layers.update(on)
    s.panels["layers"].sync()
    s.request("view")
    assert s.wait_idle(60)


def fill(page, label: str, value: str) -> None:
    fid = page.locator("label", has_text=label).first.get_attribute("for")
    box = page.locator(f'[id="{fid}"]')
    box.fill(value)
    box.press("Enter")


def red_footprint(page, s) -> float:
    """Fraction of the 3-D area covered by the ellipsoid: screenshots with its layer on minus off."""
    set_layers(s, ellipsoid=True)
    on = scene_pixels(page, settled(page))
    set_layers(s, ellipsoid=False)
    off = scene_pixels(page, settled(page))
    set_layers(s, ellipsoid=True)
    return float((np.abs(on - off).sum(-1) > 0.15).mean())


def test_viewer_renders_the_arm_and_reacts_per_tab(browser, app):
    page_a = open_viewer(browser, app)
    session_a = session_of(app, 1)

    def drawn():
        px = scene_pixels(page_a, page_a.screenshot())
        dark = (px.sum(-1) < 2.0).mean()  # arm, overlays (not the white background / light grid)
        red = ((px[..., 0] > 0.6) & (px[..., 1] < 0.45) & (px[..., 2] < 0.5)).mean()
        return (dark > 0.01 and red > 2e-4) and (dark, red)

    wait_for(drawn, timeout=60, what="a rendered arm with its ellipsoid")
    dismiss_notifications(page_a)
    first = settled(page_a)
    (ARTIFACTS / "viewer-initial.png").write_bytes(first)

    acc, rep = readout_eg(page_a)
    st = session_a.state
    tol = kin.Tolerances.from_array(st.bounds)
    assert acc == pytest.approx(kin.worst_case(st.robot, st.q, tol).global_error * 1e3, abs=1e-4)
    assert rep == pytest.approx(kin.worst_case(st.robot, st.q, tol.repeatability()).global_error * 1e3, abs=1e-4)

    page_a.get_by_role("tab", name="Tolerances").click()
    for label in ("Δa [mm]", "Δd [mm]", "Δα [deg]", "Δθ [deg]", "confidence [%]", "Monte Carlo samples (0 = off)"):
        assert page_a.locator("label", has_text=label).count() >= 1, label
    # the exaggeration field shows the factor as a plain number, the same as the scene and the readout
    k = session_a.view.exaggeration
    fid = page_a.locator("label", has_text="exaggeration ×").first.get_attribute("for")
    assert float(page_a.locator(f'[id="{fid}"]').input_value()) == k
    assert f"drawn ×{k:g} (auto)" in page_a.locator("body").inner_text()
    # "k" is offered only for a normal distribution
    assert page_a.locator("label", has_text="k (Δ = kσ)").count() == 0

    page_b = open_viewer(browser, app)
    session_of(app, 2)
    b_before = readout_eg(page_b)

    fill(page_a, "Δa [mm]", "0.5")
    wait_for(lambda: readout_eg(page_a)[0] > acc + 0.5, what="the e_g readout to follow Δa")
    acc2, rep2 = readout_eg(page_a)
    tol2 = kin.Tolerances.from_mm_deg(a=0.5, d=0.05, alpha=0.01, theta=0.01)
    assert acc2 == pytest.approx(kin.worst_case(st.robot, st.q, tol2).global_error * 1e3, abs=1e-4)
    assert rep2 == pytest.approx(rep, abs=1e-9)
    second = settled(page_a)
    changed = np.abs(scene_pixels(page_a, first) - scene_pixels(page_a, second)).sum(-1) > 0.3
    assert changed.mean() > 1e-3, "the scene did not change with the tolerance"
    assert readout_eg(page_b) == b_before

    # a refused value puts the field back to the value in force and says why
    fill(page_a, "Δd [mm]", "-1")
    page_a.get_by_text("Δd [mm]: expected a number from 0 to 10").first.wait_for(timeout=20000)
    fid = page_a.locator("label", has_text="Δd [mm]").first.get_attribute("for")
    wait_for(lambda: page_a.locator(f'[id="{fid}"]').input_value() == "0.05", what="Δd to revert")

    page_a.get_by_role("tab", name="Arm").click()
    sid = page_a.locator("label", has_text="q1 [deg]").first.get_attribute("for")
    thumb = page_a.locator(f'[id="{sid}"] [role=slider]').first
    thumb.focus()
    for _ in range(20):
        thumb.press("ArrowRight")
    wait_for(lambda: abs(session_a.state.q[0]) > np.radians(1.0), what="q1 to move")
    assert list(app.sessions.values())[1].state.q[0] == 0.0
    page_b.close()
    page_a.close()


def test_overlays_scale_themselves_in_every_mode(browser, app):
    page = open_viewer(browser, app)
    s = session_of(app, 1)
    dismiss_notifications(page)
    footprints = {}
    footprints["accuracy"] = red_footprint(page, s)
    s.panels["tolerances"].set_mode("repeatability")
    assert s.wait_idle(60)
    footprints["repeatability"] = red_footprint(page, s)
    (ARTIFACTS / "viewer-repeatability.png").write_bytes(settled(page))
    s.panels["tolerances"].set_mode("accuracy")
    s.panels["tolerances"].tol_inputs[0].value = 0.5
    assert s.wait_idle(60)
    footprints["large"] = red_footprint(page, s)
    (ARTIFACTS / "viewer-large-tolerances.png").write_bytes(settled(page))
    print(f"\nellipsoid footprint (fraction of the 3-D area): {footprints}")
    for mode, f in footprints.items():
        assert 0.01 <= f <= 0.25, (mode, f)
    # the legend names every visible layer with its meaning
    legend = page.locator("[data-layer]")
    names = {legend.nth(i).get_attribute("data-layer"): legend.nth(i).inner_text() for i in range(legend.count())}
    assert set(names) == set(s.state.layers)
    for key in ("nominal", "ghost", "ellipsoid", "box"):
        assert "(hidden)" not in names[key], names[key]
    assert "95 % of arms" in names["ellipsoid"] and "eq. (10)" in names["box"]
    page.close()


def test_projector_size_keeps_the_label_left_of_the_panel(browser, app):
    page = open_viewer(browser, app, size=(1280, 720))
    s = session_of(app, 1)
    dismiss_notifications(page)
    png = settled(page)
    (ARTIFACTS / "viewer-1280x720.png").write_bytes(png)
    left, _ = scene_box(page)
    # the headline label is drawn in the 3-D area, not under the panel: find its dark text pixels
    px = pixels(png)
    label_rows = slice(0, int(px.shape[0] * 0.5))
    text = (px[label_rows].sum(-1) < 0.6)
    cols = np.flatnonzero(text.any(axis=0))
    assert cols.size and cols.min() < left, "no label text in the scene"
    assert "ellipsoid:" in s.scene.label.text
    page.close()


def test_path_plots_and_full_size(browser, app):
    page = open_viewer(browser, app)
    s = session_of(app, 1)
    dismiss_notifications(page)
    path = s.panels["path"]
    with s.lock:
        path.add_waypoints([s.state.q, s.state.q + np.radians([-40, 20, -30, 10, 10, 0])])
    assert s.wait_idle(60)
    page.get_by_role("tab", name="Path").click()
    page.locator(".js-plotly-plot").first.wait_for(timeout=60000)
    wait_for(lambda: page.locator(".js-plotly-plot").count() >= 2, what="both path plots")
    titles = page.locator(".js-plotly-plot [class$=title] text")
    texts = [titles.nth(i).text_content() or "" for i in range(titles.count())]
    assert any("[s]" in t for t in texts) and any("[mm]" in t for t in texts), texts
    page.locator(".js-plotly-plot").first.scroll_into_view_if_needed()
    png = settled(page)
    (ARTIFACTS / "viewer-path.png").write_bytes(png)
    px = scene_pixels(page, png)
    purple = ((px[..., 2] > 0.55) & (px[..., 0] > 0.35) & (px[..., 0] < 0.7) & (px[..., 1] < 0.4)).mean()
    assert purple > 1e-4, f"the path line is not in view ({purple:.5f})"
    # viser's expand control opens a plot full size
    plot = page.locator(".js-plotly-plot").first
    plot.hover()
    page.locator("button:has(svg.tabler-icon-maximize)").first.click(timeout=10000)
    page.locator(".mantine-Modal-content .js-plotly-plot").first.wait_for(timeout=30000)
    page.close()


def test_doe_panel_in_the_browser(browser, app):
    page, s = open_and_press(browser, app, "DOE", "run at the current pose", "low (½ × set)")
    wait_for(lambda: page.locator(".js-plotly-plot").count() >= 2, timeout=60, what="DOE plots")
    body = page.locator("body").inner_text()
    assert "Δa" in body and "0.025 mm" in body  # levels of the current tolerances: low = half of 0.05 mm
    assert "| factor |" not in body  # the levels table is rendered as a table, not as its markdown
    page.locator(".js-plotly-plot").first.evaluate("e => e.scrollIntoView({block: 'center'})")
    (ARTIFACTS / "viewer-doe.png").write_bytes(settled(page))
    page.close()


def test_calibration_panel_in_the_browser(browser, app):
    page, s = open_and_press(browser, app, "Calibration", "measure and calibrate", "parameters identified")
    page.get_by_text("compensated arm").first.wait_for(timeout=60000)
    assert s.wait_idle(60)
    png = settled(page)
    (ARTIFACTS / "viewer-calibration.png").write_bytes(png)
    px = scene_pixels(page, png)
    green = ((px[..., 1] > 0.45) & (px[..., 0] < 0.4) & (px[..., 2] < 0.5)).mean()
    assert green > 2e-3, f"the compensated (green) arm and ellipsoid are hardly visible ({green:.4f})"
    # the identifiability report wraps inside the panel instead of running off its right edge
    report = page.locator("div[style*='pre-wrap']").first
    left, _ = scene_box(page)
    box = report.bounding_box()
    assert box["x"] + box["width"] <= page.viewport_size["width"] + 1
    page.close()


def test_robot_switch_reframes_the_camera(browser, app):
    page = open_viewer(browser, app)
    s = session_of(app, 1)
    dismiss_notifications(page)
    page.get_by_role("tab", name="Arm").click()
    page.locator("label", has_text="robot").first.wait_for()
    s.panels["arm"].robot_dropdown.value = "ur5 (standard DH)"
    assert s.wait_idle(60)
    wait_for(lambda: "q6 [deg]" in page.locator("body").inner_text(), what="UR5 sliders")
    png = settled(page)
    (ARTIFACTS / "viewer-ur5.png").write_bytes(png)
    px = scene_pixels(page, png)
    arm = ((px.sum(-1) < 2.2) & (np.ptp(px, axis=-1) < 0.12)).mean()  # grey arm pixels
    assert arm > 0.01, f"the UR5 is not in view after the switch ({arm:.4f})"
    page.close()


def test_token_less_url_is_refused_in_the_browser(browser, app):
    page = browser.new_page()
    response = page.goto(app.url.replace(f"{app.token}/", ""))
    assert response.status == 403
    assert "access token" in page.content()
    page.close()


def test_teacher_mode_shares_one_state_pushes_the_camera_and_presents(browser):
    app = ArmtolServer(kin.puma560(), host="127.0.0.1", port=0, shared=True)
    try:
        page_a = open_viewer(browser, app)
        page_b = open_viewer(browser, app)
        wait_for(lambda: len(app.server.get_clients()) == 2, what="two tabs")
        before = readout_eg(page_b)
        page_a.get_by_role("tab", name="Tolerances").click()
        fill(page_a, "Δd [mm]", "0.4")
        wait_for(lambda: readout_eg(page_b)[0] > before[0] + 0.3, what="the other tab to follow")
        st = app.shared_session.state
        want = kin.worst_case(st.robot, st.q, kin.Tolerances.from_array(st.bounds)).global_error * 1e3
        assert readout_eg(page_b)[0] == pytest.approx(want, abs=1e-4)

        clients = list(app.server.get_clients().values())
        a, b = clients[0], clients[1]
        a.camera.position = (2.0, 0.5, 1.2)
        wait_for(lambda: np.allclose(a.camera.position, (2.0, 0.5, 1.2), atol=1e-3), what="tab A's camera")
        app.shared_session.panels["teacher"]._on_push(type("E", (), {"client": a})())
        wait_for(lambda: np.allclose(b.camera.position, a.camera.position, atol=1e-3), what="the camera push")

        page_a.get_by_role("tab", name="Teacher").click()
        page_a.get_by_text("present (minimise the panel on other tabs)").click()
        wait_for(lambda: not page_b.get_by_text("Legend and layers").first.is_visible(), what="B's panel to close")
        assert page_a.get_by_text("Legend and layers").first.is_visible()
        page_a.close()
        page_b.close()
    finally:
        app.stop()


def test_workspace_map_in_the_browser(browser, app):
    page, s = open_and_press(browser, app, "Workspace", "map the workspace", "99th percentile", timeout=120000)
    page.get_by_text("median").first.wait_for()
    png = settled(page)
    (ARTIFACTS / "viewer-workspace.png").write_bytes(png)
    px = scene_pixels(page, png)
    # viridis points: from dark purple to yellow; yellow-green ones are easy to find on white and grey
    yellowish = ((px[..., 0] > 0.55) & (px[..., 1] > 0.7) & (px[..., 2] < 0.4)).mean()
    purple = ((px[..., 0] > 0.2) & (px[..., 0] < 0.45) & (px[..., 1] < 0.25) & (px[..., 2] > 0.3)).mean()
    assert yellowish + purple > 5e-4, (yellowish, purple)
    page.close()
