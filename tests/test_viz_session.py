"""A viewer session driven in-process on a real server (teacher mode, so the test owns the GUI handles).

Every GUI change is asynchronous (the session's worker computes): each test waits for the session to
be idle, then compares what it shows with a direct :mod:`kin` computation.
"""

from __future__ import annotations

import csv
import io
import json
import re
import tomllib

import numpy as np
import pytest

import kin
from viz import geometry, limits
from viz.model import AUTO_LARGEST, AUTO_SMALLEST, auto_exaggeration, nice_factor
from viz.server import ArmtolServer


@pytest.fixture
def app():
    server = ArmtolServer(kin.puma560(), host="127.0.0.1", port=0, shared=True)
    try:
        assert server.shared_session.wait_idle(60)
        yield server
    finally:
        server.stop()


@pytest.fixture
def s(app):
    session = app.shared_session
    session.seen = []
    session._notify = lambda client, title, body, color=None, **kw: session.seen.append((title, body))
    return session


def settle(session):
    assert session.wait_idle(60), "the session's worker did not finish"


def eg_readout(session) -> tuple[float, float]:
    m = re.search(r"\*\*e_g \[mm\]\*\* \| ([0-9.]+) \| ([0-9.]+)", session.readout.content)
    return float(m.group(1)), float(m.group(2))


def test_tolerance_input_changes_readout_and_matches_kin(s):
    before = eg_readout(s)
    s.panels["tolerances"].tol_inputs[0].value = 0.2  # Δa [mm], all links
    settle(s)
    after = eg_readout(s)
    assert after[0] > before[0] and after[1] == before[1]  # a is not a joint variable
    tol = kin.Tolerances.from_mm_deg(a=0.2, d=0.05, alpha=0.01, theta=0.01)
    assert after[0] == pytest.approx(kin.worst_case(s.state.robot, s.state.q, tol).global_error * 1e3, abs=1e-4)


def test_per_link_tolerance_and_mode(s):
    t = s.panels["tolerances"]
    t.link_dropdown.value = "link 2"
    t.tol_inputs[3].value = 1.0  # Δθ [deg] on link 2 only
    assert s.state.bounds[1, 2] == pytest.approx(np.radians(1.0))
    assert s.state.bounds[0, 2] == pytest.approx(np.radians(0.01))
    t.mode_dropdown.value = "repeatability"
    settle(s)
    tol = kin.Tolerances.from_array(s.state.bounds).repeatability()
    assert s.view.current.global_error == pytest.approx(kin.worst_case(s.state.robot, s.state.q, tol).global_error)


def test_joint_slider_moves_the_arm(s):
    s.panels["arm"].joint_sliders[0].value = 30.0
    settle(s)
    assert s.state.q[0] == pytest.approx(np.radians(30.0))
    np.testing.assert_allclose(s.view.tool, kin.fkine(s.state.robot, s.state.q)[:3, 3])


def test_monte_carlo_cloud_uses_float32_offsets(s):
    s.panels["layers"].switches["cloud"].value = True
    s.panels["tolerances"].mc_input.value = 2000
    settle(s)
    assert s.view.mc.n_samples == 2000
    cloud = s.scene.cloud
    assert cloud is not None and cloud.points.dtype == np.float32 and cloud.visible
    assert np.all(cloud.points.std(0) > 0)  # sub-mm spread survives (offsets about the tool, float32)
    np.testing.assert_allclose(cloud.points, s.view.mc.errors[:, :3] * s.view.exaggeration, rtol=1e-6)
    assert "Monte Carlo**, 2000 arms" in s.readout.content


# -- auto exaggeration -------------------------------------------------------------------------------

def test_nice_factors_read_as_plain_numbers():
    for x, want in ((0.3, 1.0), (1.0, 1.0), (1.49, 1.0), (1.5, 1.5), (289.0, 200.0), (420.0, 300.0),
                    (999.0, 700.0), (1e4, 1e4)):
        assert nice_factor(x) == want
    assert nice_factor(float("nan")) == 1.0


@pytest.mark.parametrize("setup", ["default", "repeatability", "large", "ur5", "planar2"])
def test_auto_exaggeration_keeps_overlays_a_readable_fraction_of_the_arm(s, setup):
    t = s.panels["tolerances"]
    if setup == "repeatability":
        t.mode_dropdown.value = "repeatability"
    elif setup == "large":
        t.tol_inputs[0].value = 0.5
    elif setup in ("ur5", "planar2"):
        s.panels["arm"].robot_dropdown.value = f"{setup} (standard DH)"
    settle(s)
    v = s.view
    reach = geometry.robot_scale(s.state.robot)
    sizes = [2 * v.current.radii.max() * v.exaggeration, 2 * v.current.axis.max() * v.exaggeration]
    assert v.auto and v.exaggeration == nice_factor(v.exaggeration)
    # the smallest overlay is at least 2/3 of its target (nice rounding), the largest within its cap
    assert min(sizes) >= AUTO_SMALLEST * reach / 1.5 or max(sizes) >= AUTO_LARGEST * reach / 1.5
    assert max(sizes) <= AUTO_LARGEST * reach * (1 + 1e-9)
    # one factor for every overlay of the view: scene nodes and readout say the same
    np.testing.assert_allclose(s.scene.ellipsoid.scale, v.current.radii * v.exaggeration, rtol=1e-6)
    assert f"drawn ×{v.exaggeration:g} (auto)" in s.readout.content
    assert t.exag_input.value == v.exaggeration  # the field shows the factor, not a logarithm


def test_fixed_exaggeration_and_refusals(s):
    t = s.panels["tolerances"]
    t.exag_input.value = 400.0  # while auto: refused, field put back
    settle(s)
    assert s.view.auto and "untick" in s.seen[-1][1]
    assert t.exag_input.value == s.view.exaggeration
    t.auto_box.value = False
    t.exag_input.value = 400.0
    settle(s)
    assert not s.view.auto and s.view.exaggeration == 400.0 and "drawn ×400" in s.readout.content
    t.exag_input.value = 1e9
    settle(s)
    assert s.view.exaggeration == 400.0 and t.exag_input.value == 400.0
    assert "exaggeration ×: expected a number from 1 to 100000" in s.seen[-1][1]


def test_auto_sizes_helper_handles_nothing_to_show():
    assert auto_exaggeration(1.0, []) == 1.0
    assert auto_exaggeration(1.0, [0.0, float("nan")]) == 1.0
    assert auto_exaggeration(1.0, [1e-3]) == nice_factor(AUTO_SMALLEST / 1e-3)


# -- bounds on every value ---------------------------------------------------------------------------

def test_every_bad_value_is_refused_and_the_field_restored(s):
    t, a, p = s.panels["tolerances"], s.panels["arm"], s.panels["path"]
    good_bounds, good_q = s.state.bounds.copy(), s.state.q.copy()
    cases = [
        (t.tol_inputs[0], -1.0, "Δa [mm]: expected a number from 0 to 10"),
        (t.tol_inputs[2], 90.0, "Δα [deg]: expected a number from 0 to 5"),
        (t.conf_slider, 100.0, "confidence [%]: expected a number from 50 to 99.9"),
        (t.k_input, 0.0, "k (Δ = kσ): expected a number from 0.5 to 10"),
        (t.mc_input, 10**7, "Monte Carlo samples (0 = off): expected a whole number from 0 to 20000"),
        (t.dist_dropdown, "bogus", "distribution: expected one of 'uniform', 'normal'"),
        (t.mode_dropdown, "bogus", "mode: expected one of"),
        (t.link_dropdown, "link 0", "apply to: expected one of"),
        (a.joint_sliders[0], 1e308, "q1 [deg]: expected a number from -160 to 160"),
        (a.robot_dropdown, "../../etc/passwd", "robot: expected one of"),
        (p.samples_input, 500_000, "samples per segment: expected a whole number from 2 to 500"),
        (p.speed_input, float("nan"), "speed [segments/s]: expected a number from 0.05 to 10"),
        (s.panels["calibration"].poses, 5, "measured poses: expected a whole number from 10 to 500"),
    ]
    for handle, bad, message in cases:
        before = handle.value
        handle.value = bad
        settle(s)
        assert message in s.seen[-1][1], (handle.label, s.seen[-1])
        assert handle.value == before or (before != before and handle.value != handle.value), handle.label
    np.testing.assert_array_equal(s.state.bounds, good_bounds)
    np.testing.assert_array_equal(s.state.q, good_q)
    assert s.state.distribution == "uniform" and s.state.mode == "accuracy" and s.state.mc_samples == 0
    assert s.errors == 0 and s.refused == len(cases)
    # the session goes on: a good value after bad ones is applied
    t.tol_inputs[1].value = 0.1
    settle(s)
    assert s.state.bounds[0, 3] == pytest.approx(1e-4)


def test_a_refused_confidence_does_not_block_later_changes(s):
    t = s.panels["tolerances"]
    t.conf_slider.value = 10.0
    t.tol_inputs[0].value = 0.3
    settle(s)
    assert s.state.confidence == 0.95 and s.state.bounds[0, 1] == pytest.approx(3e-4)


def test_waypoints_and_path_memory_are_bounded(s):
    p = s.panels["path"]
    for _ in range(limits.MAX_WAYPOINTS):
        p._on_add(None)
    s.guarded(p._on_add)(None)
    assert "at most 20" in s.seen[-1][1] and len(p.waypoints) == limits.MAX_WAYPOINTS
    p.samples_input.value = 500  # 19 × 500 poses: within the per-session budget
    settle(s)
    assert len(p.path) == 19 * 500 + 1 and s.errors == 0


def test_budget_refuses_work_before_it_is_allocated():
    with pytest.raises(limits.FieldError, match="256 MB a viewer session may use"):
        limits.check_budget("a huge path", limits.path_bytes(10**7, 6))


def test_handler_exceptions_become_notifications(s):
    def boom(event):
        raise RuntimeError("handler exploded")

    s.guarded(boom)(None)
    assert s.seen[-1][0] == "Something went wrong" and "handler exploded" in s.seen[-1][1]
    s.panels["arm"].joint_sliders[1].value = -30.0  # still alive
    settle(s)
    assert s.state.q[1] == pytest.approx(np.radians(-30.0))


# -- robot files -------------------------------------------------------------------------------------

class Upload:
    def __init__(self, name, content):
        self.name, self.content = name, content


class UploadEvent:
    client = None

    def __init__(self, f):
        self.target = type("T", (), {"value": f})()


def test_robot_switch_rebuilds_controls(s):
    a = s.panels["arm"]
    a.robot_dropdown.value = "stanford (standard DH)"
    settle(s)
    assert s.state.robot.name == "stanford" and len(a.joint_sliders) == 6
    assert a.joint_sliders[2].label == "q3 [mm]"
    a.robot_dropdown.value = "planar2 (standard DH)"
    settle(s)
    assert len(a.joint_sliders) == 2 and s.state.bounds.shape == (2, 4)
    assert s.panels["tolerances"].link_dropdown.options == ("all links", "link 1", "link 2")
    assert s.scene.robot is s.state.robot and s.errors == 0


def test_upload_of_toml_and_yaml_and_malformed_files(s):
    a = s.panels["arm"]
    up = s.guarded(a._on_upload)
    up(UploadEvent(Upload("bad.toml", b'name = "x"\n')))
    assert "missing" in s.seen[-1][1]
    up(UploadEvent(Upload("bin.toml", b"\xff\xfe")))
    assert "not a UTF-8 text file" in s.seen[-1][1]
    bomb = b'format: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n' + b"".join(
        f'l{i}: &{chr(98 + i)} [*{chr(97 + i)},*{chr(97 + i)},*{chr(97 + i)},*{chr(97 + i)},*{chr(97 + i)}]\n'.encode()
        for i in range(9))
    up(UploadEvent(Upload("bomb.yaml", bomb)))  # a "billion laughs": refused at once, nothing expanded
    assert "bomb.yaml" in s.seen[-1][1] and len(s.seen[-1][1]) < 400
    up(UploadEvent(Upload("big.toml", b"#" * (limits.UPLOAD_BYTES + 1))))
    assert "at most" in s.seen[-1][1]
    assert s.state.robot.name == "puma560"
    yaml_text = kin.robotfile.robot_to_yaml(kin.load_robot("ur5")).encode()
    up(UploadEvent(Upload("ur5.yaml", yaml_text)))
    settle(s)
    assert s.state.robot == kin.load_robot("ur5")
    assert a.robot_dropdown.value.startswith("ur5 (standard DH) from ur5.yaml")
    assert a.robot_dropdown.value in a.robot_dropdown.options  # the dropdown shows the uploaded robot
    good = kin.robot_to_toml(kin.load_robot("planar2")).encode()
    up(UploadEvent(Upload("p2.toml", good)))
    settle(s)
    assert s.state.robot.name == "planar2" and s.errors == 0


# -- one ghost per state ------------------------------------------------------------------------------

def test_same_settings_same_draw_and_draw_another_changes_it(s):
    d0 = s.state.delta.copy()
    t = s.panels["tolerances"]
    t.tol_inputs[0].value = 0.3
    t.tol_inputs[0].value = 0.05
    settle(s)
    np.testing.assert_array_equal(s.state.delta, d0)
    s.guarded(t._on_redraw)(None)
    settle(s)
    assert s.view.draw_seed == 1 and not np.array_equal(s.state.delta, d0)
    assert "draw #1" in t.draw_md.content and "(#1)" in s.readout.content
    assert np.all(np.abs(s.state.delta) <= s.state.bounds + 1e-18)


# -- scene ---------------------------------------------------------------------------------------------

def test_box_is_twelve_edges_and_labels_name_their_numbers(s):
    settle(s)
    v = s.view
    box = s.scene.box
    assert box.points.shape == (12, 2, 3) and box.visible
    np.testing.assert_allclose(box.position, v.tool, atol=1e-6)
    edges = (box.points[:, 1] - box.points[:, 0]) * np.asarray(box.scale)
    lengths = np.sort(np.linalg.norm(edges, axis=1))
    want = np.sort(np.repeat(2 * v.current.axis * v.exaggeration, 4))
    np.testing.assert_allclose(lengths, want, rtol=1e-5)  # edges only: no face diagonals
    text = s.scene.label.text
    assert f"e_g = {v.current.global_error * 1e3:.3f} mm" in text
    assert "95 % of arms, semi-axes" in text and f"×{v.exaggeration:g}" in text
    assert f"{np.linalg.norm(v.ghost_error) * 1e3:.3f} mm off" in text


def test_legend_names_every_visible_layer_and_switches_hide_them(s):
    settle(s)
    html = s.panels["layers"].html.content
    for name in ("nominal arm", "perturbed arm", "confidence ellipsoid", "worst-case box"):
        assert f"<b>{name}</b>:" in html
    assert "95 % of arms" in html and f"×{s.view.exaggeration:g}" in html
    s.panels["layers"].switches["ellipsoid"].value = False
    s.panels["layers"].switches["ghost"].value = False
    settle(s)
    assert not s.scene.ellipsoid.visible and not any(n.visible for n in s.scene.ghost.nodes)
    assert "<b>confidence ellipsoid</b> (hidden)" in s.panels["layers"].html.content
    assert "ellipsoid:" not in s.scene.label.text


def test_link_frames_are_scaled_and_labelled(s):
    s.panels["layers"].switches["frames"].value = True
    settle(s)
    assert s.scene.frames_node.visible and len(s.scene.frame_labels) == s.state.robot.n + 1
    assert s.scene.frame_labels[0].text == "frame 0 (base)" and s.scene.frame_labels[3].text == "frame 3"


# -- path, DOE, calibration, export -------------------------------------------------------------------

def test_path_plays_in_seconds_and_the_scrub_follows(s):
    p = s.panels["path"]
    s.guarded(p._on_add)(None)
    s.panels["arm"].joint_sliders[0].value = 40.0
    settle(s)
    s.guarded(p._on_add)(None)
    settle(s)
    assert p.path is not None and len(p.path) == 31
    assert p.plot_errors is not None and p.plot_projection is not None
    assert p.duration == pytest.approx(2.0)  # one segment at 0.5 segments/s
    assert p.scrub.max == pytest.approx(2.0)
    p.scrub.value = 2.0
    settle(s)
    assert s.state.q[0] == pytest.approx(np.radians(40.0))
    p.speed_input.value = 1.0
    settle(s)
    assert p.duration == pytest.approx(1.0) and p.scrub.value == pytest.approx(1.0)
    fig = p.plot_errors.figure
    assert "time [s]" in (fig.layout.xaxis.title.text or "")
    assert max(max(tr.x) for tr in fig.data) == pytest.approx(1.0)


def test_doe_studies_the_current_tolerances(s):
    d = s.panels["doe"]
    s.panels["tolerances"].tol_inputs[0].value = 0.2  # Δa
    settle(s)
    s.guarded(d._on_run)(None)
    settle(s)
    assert s.errors == 0 and d.result is not None
    levels = {f.name: (f.low, f.high) for f in d.result.factors}
    assert levels["a"] == pytest.approx((0.1, 0.2)) and levels["d"] == pytest.approx((0.025, 0.05))
    assert levels["alpha"] == pytest.approx((0.005, 0.01)) and levels["theta"] == pytest.approx((0.005, 0.01))
    assert "| Δa | 0.1 mm | 0.2 mm |" in d.md.content
    # the study's high-high run is the readout's e_g (all tolerances at the values set)
    assert d.result.y.max() == pytest.approx(s.view.accuracy.global_error * 1e3, rel=1e-9)
    assert d.plot_pareto is not None


def test_calibration_panel_compensates_the_perturbed_arm(s):
    c = s.panels["calibration"]
    s.guarded(c._on_run)(None)
    settle(s)
    assert s.errors == 0 and s.calib is not None
    res, true = s.calib["result"], s.calib["true_delta"]
    np.testing.assert_array_equal(true, s.state.delta)
    assert "parameters identified" in c.md.content
    assert "**Calibrated**: compensated arm" in s.readout.content
    q_cmd = kin.compensate(s.state.robot, res.delta, s.state.q, position_only=True)
    off = np.linalg.norm(kin.fkine(s.state.robot, q_cmd, true)[:3, 3] - s.view.tool)
    assert off < 0.05 * np.linalg.norm(s.view.ghost_error)
    # what calibration leaves: no smaller than repeatability, clearly smaller than accuracy
    cal = s.view.calibrated
    assert cal.radii.max() >= s.view.repeatability.radii.max() * (1 - 1e-9)
    assert cal.radii.max() < s.view.accuracy.radii.max()
    assert all(n.visible for n in s.scene.calibrated.nodes) and s.scene.calib_ellipsoid.visible
    assert "green: after calibration" in s.scene.label.text
    s.panels["arm"].joint_sliders[0].value = 20.0  # follows the pose
    settle(s)
    assert s.errors == 0 and "compensated arm" in s.readout.content
    s.guarded(c._on_clear)(None)
    settle(s)
    assert s.calib is None and not any(n.visible for n in s.scene.calibrated.nodes)
    s.panels["arm"].robot_dropdown.value = "ur5 (standard DH)"  # a new robot: built anew on first use
    settle(s)
    assert s.scene.calibrated is None


class FakeClient:
    """Stands in for a browser tab: records downloads."""

    def __init__(self):
        self.files = {}

    def send_file_download(self, name, content, save_immediately=False):
        self.files[name] = content

    def add_notification(self, *a, **k):
        pass


def test_exports(s):
    e = s.panels["export"]
    client = FakeClient()
    event = type("E", (), {"client": client})()
    s.guarded(e._on_json)(event)
    data = json.loads(client.files["armtol-analysis.json"])
    assert data["accuracy"]["e_g_mm"] == pytest.approx(s.view.accuracy.global_error * 1e3)
    assert data["exaggeration"] == s.view.exaggeration and data["perturbed_arm_draw"] == 0
    assert len(data["tolerances_per_link"]) == 6 and data["tolerances_per_link"][0]["a_mm"] == pytest.approx(0.05)
    s.guarded(e._on_robot)(event)
    assert kin.robot_from_dict(tomllib.loads(client.files["puma560.toml"].decode())) == s.state.robot
    before = s.refused
    s.guarded(e._on_csv)(event)  # no path yet: a notification, not a crash
    assert s.refused == before + 1 and "no path yet" in s.seen[-1][1] and s.errors == 0
    p = s.panels["path"]
    s.guarded(p._on_add)(None)
    s.panels["arm"].joint_sliders[1].value = -60.0
    settle(s)
    s.guarded(p._on_add)(None)
    settle(s)
    s.guarded(e._on_csv)(event)
    rows = list(csv.DictReader(io.StringIO(client.files["armtol-path-errors.csv"].decode())))
    assert len(rows) == len(p.path) and float(rows[-1]["eg_mm"]) > 0
    assert float(rows[-1]["t_s"]) == pytest.approx(p.duration)


def test_tour_steps_set_the_scene(s):
    tour = s.panels["tour"]
    tour.go(1)
    settle(s)
    assert s.state.mode == "repeatability" and s.view.current is s.view.repeatability
    tour.go(2)
    settle(s)
    assert s.state.mode == "accuracy" and s.view.mc is not None and s.state.layers["cloud"]
    tour.go(3)
    settle(s)
    assert s.panels["path"].path is not None and s.scene.path_line is not None
    tour.go(4)
    settle(s)
    assert s.panels["doe"].result is not None and s.errors == 0
    with pytest.raises(ValueError):
        tour.go(7)


def test_allocation_fills_the_fields_and_the_readout_shows_the_spec(s):
    t = s.panels["tolerances"]
    t.spec_input.value = 0.4
    s.guarded(t._on_allocate)(None)
    settle(s)
    al = t.allocation
    assert al is not None and s.errors == 0
    np.testing.assert_allclose(s.state.bounds, al.tolerances.as_array(6))
    # the allocation meets the spec at this pose, as kin recomputes it
    eg = kin.worst_case(s.state.robot, s.state.q, kin.Tolerances.from_array(s.state.bounds)).global_error
    assert eg == pytest.approx(0.4e-3, rel=1e-5)
    assert "**Spec 0.4 mm** (allocated): e_g here 0.400 mm, met ✓" in s.readout.content
    assert "saving" in t.alloc_md.content and al.saving >= 0
    assert t.link_dropdown.value == "link 1"
    assert t.tol_inputs[0].value == pytest.approx(s.state.bounds[0, 1] * 1e3)
    t.over.value = "the path"
    s.guarded(t._on_allocate)(None)
    assert "add at least two waypoints" in s.seen[-1][1]


def test_workspace_map_sensitivity_and_iso_cube(s):
    from kin import iso9283, sensitivity, workspace

    w = s.panels["workspace"]
    w.n_input.value = 64
    s.guarded(w._on_map)(None)
    settle(s)
    assert s.errors == 0 and w.map is not None and len(w.map) == 64
    # the map is kin's: the same e_g as kin.worst_case at a sampled pose
    q = workspace.sample(s.state.robot, 64, seed=0)
    np.testing.assert_allclose(w.map.q, q)
    tol = kin.Tolerances.from_array(s.state.bounds)
    assert w.map.e_g[7] == pytest.approx(kin.worst_case(s.state.robot, q[7], tol).global_error, rel=1e-9)
    node = s.scene.workspace_node
    assert node is not None and node.batched_positions.shape == (64, 3) and node.visible
    assert "median" in w.bar.content and "max" in w.md.content
    # a section shows only the points near the height; a click picks the point nearest the ray
    w.section_box.value = True
    z0 = float(np.median(w.map.position[:, 2]))
    w.section.value = round(z0 * 1e3)
    settle(s)
    shown = s.scene.workspace_node.batched_positions
    assert 0 < len(shown) < 64 and np.all(np.abs(shown[:, 2] - round(z0 * 1e3) * 1e-3) <= 0.025 + 1e-6)
    target = shown[0].astype(float)
    i = int(np.flatnonzero(np.all(np.isclose(w.map.position, target, atol=1e-6), axis=1))[0])
    click = type("E", (), {"client": None, "ray_origin": tuple(target + [0, 0, 1.0]), "ray_direction": (0, 0, -1.0)})()
    w._on_point_click(click)
    settle(s)
    np.testing.assert_allclose(s.view.tool, w.map.position[i], atol=1e-3)  # within the sliders' 0.1° rounding
    # Sobol indices at the current pose: what kin.sensitivity computes
    s.guarded(w._on_sobol)(None)
    settle(s)
    assert s.errors == 0 and w.sobol_plot is not None and "Top five" in w.sobol_md.content
    want = sensitivity.sobol(s.state.robot, s.state.q, s.state.tolerances, output="norm", n=512, seed=0)
    top = want.names[int(np.argmax(want.ST))]
    assert f"{top} {want.ST.max():.2f}" in w.sobol_md.content
    # the ISO 9283 cube
    s.guarded(w._on_cube)(None)
    settle(s)
    assert s.errors == 0 and w.cube is not None, s.seen[-3:]
    c = iso9283.cube(s.state.robot)
    np.testing.assert_allclose(w.cube.corners, c.corners)
    assert len(s.scene.cube_nodes) == 1 + 2 * 5 and "| P5 |" in w.cube_md.content
    html = s.panels["layers"].html.content
    assert "<b>workspace map</b>:" in html and "<b>ISO 9283 cube</b>:" in html
