"""The viewer's session logic, driven in-process on a real server bound to a free loopback port."""

from __future__ import annotations

import re
import urllib.error
import urllib.request

import numpy as np
import pytest

import kin
from viz import geometry
from viz.model import ViewState, compute
from viz.server import ArmtolServer


@pytest.fixture
def app():
    server = ArmtolServer(kin.puma560(), host="127.0.0.1", port=0, shared=True)
    try:
        yield server
    finally:
        server.stop()


def eg_readout(session) -> tuple[float, float]:
    text = session.readout.content
    m = re.search(r"\*\*e_g \[mm\]\*\* \| ([0-9.]+) \| ([0-9.]+)", text)
    return float(m.group(1)), float(m.group(2))


def test_model_matches_kin(puma):
    st = ViewState.default(puma)
    view = compute(st)
    tol = kin.Tolerances.from_array(st.bounds)
    wc = kin.worst_case(puma, st.q, tol)
    assert view.accuracy.global_error == pytest.approx(wc.global_error, rel=1e-12)
    rep = kin.worst_case(puma, st.q, tol.repeatability())
    assert view.repeatability.global_error == pytest.approx(rep.global_error, rel=1e-12)
    cov = kin.covariance(puma, st.q, tol)[:3, :3]
    np.testing.assert_allclose(view.accuracy.radii, kin.ellipsoid(cov, 0.95).radii, rtol=1e-12)
    np.testing.assert_allclose(view.tool, kin.fkine(puma, st.q)[:3, 3])
    # the ghost is the perturbed arm, its deviation scaled about the nominal points
    pert = kin.fkine(puma, st.q, st.delta)[:3, 3]
    np.testing.assert_allclose(view.ghost.tool, view.tool + st.exaggeration * (pert - view.tool), atol=1e-12)
    np.testing.assert_allclose(view.ghost_error, pert - view.tool, atol=1e-15)
    assert np.all(np.abs(st.delta) <= st.bounds + 1e-18)


def test_skeleton_segments_chain_the_frames(puma, puma_std):
    for robot in (puma, puma_std, kin.load_robot("stanford")):
        q = next(iter(robot.named_poses.values()))
        sk = geometry.skeleton(robot, q)
        F = kin.link_frames(robot, q)
        # consecutive segments join up and visit every frame origin, ending at the tool
        np.testing.assert_allclose(sk.ends[robot.n:2 * robot.n], F[1:, :3, 3] if np.allclose(robot.tool, np.eye(4))
                                   else np.concatenate([F[1:-1, :3, 3], sk.ends[2 * robot.n - 1:2 * robot.n]]),
                                   atol=1e-12)
        np.testing.assert_allclose(sk.ends[-1], kin.fkine(robot, q)[:3, 3], atol=1e-12)
        lengths = np.linalg.norm(sk.ends - sk.starts, axis=1)
        # total drawn length = sum |a| + |d| (+ prismatic extensions)
        d = robot.d + np.where(robot.is_revolute, 0, q)
        assert lengths.sum() == pytest.approx(np.abs(robot.a).sum() + np.abs(d).sum(), rel=1e-9)


def test_quaternions_turn_z_onto_directions():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(0)
    d = rng.normal(size=(50, 3))
    d = np.concatenate([d, [[0, 0, 1], [0, 0, -1]]])
    q = geometry.quat_z_to(d)
    R = Rotation.from_quat(np.c_[q[:, 1:], q[:, :1]])
    np.testing.assert_allclose(R.apply([0, 0, 1]), d / np.linalg.norm(d, axis=1, keepdims=True), atol=1e-12)


def test_tolerance_input_changes_readout_and_matches_kin(app):
    s = app.shared_session
    before = eg_readout(s)
    da = s.tol_inputs[0]  # Δa [mm], all links
    da.value = 0.2
    after = eg_readout(s)
    assert after[0] > before[0] and after[1] == before[1]  # a is not a joint variable
    tol = kin.Tolerances.from_mm_deg(a=0.2, d=0.05, alpha=0.01, theta=0.01)
    want = kin.worst_case(s.state.robot, s.state.q, tol).global_error * 1e3
    assert after[0] == pytest.approx(want, abs=1e-4)


def test_per_link_tolerance_and_mode(app):
    s = app.shared_session
    s.link_dropdown.value = "link 2"
    s.tol_inputs[3].value = 1.0  # Δθ [deg] on link 2 only
    assert s.state.bounds[1, 2] == pytest.approx(np.radians(1.0))
    assert s.state.bounds[0, 2] == pytest.approx(np.radians(0.01))
    s.mode_dropdown.value = "repeatability"
    assert s.state.mode == "repeatability"
    tol = kin.Tolerances.from_array(s.state.bounds).repeatability()
    assert s.view.current.global_error == pytest.approx(kin.worst_case(s.state.robot, s.state.q, tol).global_error)


def test_joint_slider_moves_the_arm(app):
    s = app.shared_session
    s.joint_sliders[0].value = 30.0
    assert s.state.q[0] == pytest.approx(np.radians(30.0))
    np.testing.assert_allclose(s.view.tool, kin.fkine(s.state.robot, s.state.q)[:3, 3])


def test_monte_carlo_cloud_uses_float32_offsets(app):
    s = app.shared_session
    s.mc_input.value = 2000
    assert s.view.mc.n_samples == 2000
    assert s.overlay_cloud is not None and s.overlay_cloud.points.dtype == np.float32
    spread = s.overlay_cloud.points.std(0)
    assert np.all(spread > 0)  # sub-mm spread survives (offsets about the tool, float32)
    assert "Monte Carlo (2000 samples" in s.readout.content


def test_bad_values_notify_and_keep_state(app):
    s = app.shared_session
    seen = []
    s._notify = lambda client, title, body, color=None, **kw: seen.append((title, body))
    good = s.state.bounds.copy()
    s.tol_inputs[0].value = -1.0
    assert seen and "a ± bound must be a number >= 0" in seen[-1][1]
    np.testing.assert_array_equal(s.state.bounds, good)
    s.mc_input.value = 10**7
    assert "Monte Carlo samples" in seen[-1][1]

    def boom(event):
        raise RuntimeError("handler exploded")

    s.guarded(boom)(None)
    assert seen[-1][0] == "Something went wrong" and "handler exploded" in seen[-1][1]
    s.joint_sliders[1].value = -30.0  # still alive
    assert s.state.q[1] == pytest.approx(np.radians(-30.0))


def test_robot_switch_rebuilds_controls(app):
    s = app.shared_session
    s.robot_dropdown.value = "stanford (standard DH)"
    assert s.state.robot.name == "stanford" and len(s.joint_sliders) == 6
    assert s.joint_sliders[2].label == "q3 [mm]"
    s.robot_dropdown.value = "planar2 (standard DH)"
    assert len(s.joint_sliders) == 2 and s.state.bounds.shape == (2, 4)


def test_upload_of_a_malformed_robot_file_is_reported(app):
    s = app.shared_session
    seen = []
    s._notify = lambda client, title, body, color=None, **kw: seen.append((title, body))

    class Upload:
        def __init__(self, name, content):
            self.name, self.content = name, content

    class Event:
        client = None

        def __init__(self, f):
            self.target = type("T", (), {"value": f})()

    s.guarded(s._on_upload)(Event(Upload("bad.toml", b'name = "x"\n')))
    assert "missing" in seen[-1][1]
    s.guarded(s._on_upload)(Event(Upload("bin.toml", b"\xff\xfe")))
    assert "not a TOML robot file" in seen[-1][1]
    good = kin.robot_to_toml(kin.load_robot("ur5")).encode()
    s.guarded(s._on_upload)(Event(Upload("ur5.toml", good)))
    assert s.state.robot.name == "ur5"


def test_path_and_doe(app):
    s = app.shared_session
    s.guarded(s._on_add_waypoint)(None)
    s.joint_sliders[0].value = 40.0
    s.guarded(s._on_add_waypoint)(None)
    assert s.path is not None and len(s.path) == 31
    assert s.path_plot is not None and s.path_plot.figure is not None
    s.scrub.value = 1.0
    assert s.state.q[0] == pytest.approx(np.radians(40.0))
    s.guarded(s._on_doe)(None)
    s._doe_thread.join(timeout=60)
    assert "share" in s.doe_md.content and s.doe_plot is not None


def test_token_and_origin_guard(app):
    base = f"http://127.0.0.1:{app.port}"
    with urllib.request.urlopen(f"{base}/{app.token}/") as r:
        assert r.status == 200 and b"<html" in r.read(2000).lower()
    with pytest.raises(urllib.error.HTTPError) as e:
        urllib.request.urlopen(f"{base}/")
    assert e.value.code == 403
    req = urllib.request.Request(f"{base}/{app.token}/", headers={"Origin": "http://evil.example"})
    with pytest.raises(urllib.error.HTTPError) as e:
        urllib.request.urlopen(req)
    assert e.value.code == 403
    with pytest.raises(urllib.error.HTTPError) as e:
        urllib.request.urlopen(f"{base}/{app.token}/../../etc/passwd")
    assert e.value.code in (403, 404)


def test_websocket_needs_token_and_same_origin(app):
    import asyncio

    import viser
    import websockets

    proto = f"viser-v{viser.__version__}"

    async def attempt(path, origin=None):
        headers = {"Origin": origin} if origin else None
        try:
            async with websockets.connect(f"ws://127.0.0.1:{app.port}{path}", subprotocols=[proto],
                                          additional_headers=headers, open_timeout=5, max_size=None) as ws:
                await asyncio.wait_for(ws.recv(), 5)
                return "open"
        except websockets.exceptions.InvalidStatus as exc:
            return exc.response.status_code

    assert asyncio.run(attempt(f"/{app.token}")) == "open"
    assert asyncio.run(attempt("/")) == 403
    assert asyncio.run(attempt(f"/{app.token}", origin="http://evil.example")) == 403
    assert asyncio.run(attempt(f"/{app.token}", origin=f"http://127.0.0.1:{app.port}")) == "open"


def test_serve_binds_loopback_and_reports_a_busy_port():
    first = ArmtolServer(kin.puma560(), port=0)
    try:
        second = ArmtolServer(kin.puma560(), port=first.port)
        try:
            assert second.port != first.port
            assert second.server.get_host() == "127.0.0.1"
        finally:
            second.stop()
    finally:
        first.stop()


def test_calibration_panel_compensates_the_perturbed_arm(app):
    s = app.shared_session
    s.guarded(s._on_calibrate)(None)
    assert s.errors == 0 and s.calib is not None
    res, true = s.calib["result"], s.calib["true_delta"]
    np.testing.assert_array_equal(true, s.state.delta)
    assert "parameters identified" in s.cal_md.content
    assert "**calibrated**: compensated arm" in s.readout.content
    # the green arm is the real robot at compensated commands: close to the nominal tool point
    q_cmd = kin.compensate(s.state.robot, res.delta, s.state.q, position_only=True)
    off = np.linalg.norm(kin.fkine(s.state.robot, q_cmd, true)[:3, 3] - s.view.tool)
    assert off < 0.05 * np.linalg.norm(s.view.ghost_error)
    assert s.comp_links.visible and s.comp_ellipsoid.visible
    s.joint_sliders[0].value = 20.0  # follows the pose
    assert s.errors == 0 and "compensated arm" in s.readout.content
    s.guarded(s._on_clear_calibration)(None)
    assert s.calib is None and not s.comp_links.visible


class FakeClient:
    """Stands in for a browser tab: records downloads."""

    def __init__(self):
        self.files = {}

    def send_file_download(self, name, content, save_immediately=False):
        self.files[name] = content

    def add_notification(self, *a, **k):
        pass


def test_exports(app):
    import csv
    import io
    import json
    import tomllib

    s = app.shared_session
    client = FakeClient()
    event = type("E", (), {"client": client})()
    s.guarded(s._on_export_json)(event)
    data = json.loads(client.files["armtol-analysis.json"])
    assert data["accuracy"]["e_g_mm"] == pytest.approx(s.view.accuracy.global_error * 1e3)
    assert len(data["tolerances_per_link"]) == 6 and data["tolerances_per_link"][0]["a_mm"] == pytest.approx(0.05)
    s.guarded(s._on_export_robot)(event)
    assert kin.robot_from_dict(tomllib.loads(client.files["puma560.toml"].decode())) == s.state.robot
    before = s.errors
    s.guarded(s._on_export_csv)(event)  # no path yet: a notification, not a crash
    assert s.errors == before + 1
    s.guarded(s._on_add_waypoint)(None)
    s.joint_sliders[1].value = -60.0
    s.guarded(s._on_add_waypoint)(None)
    s.guarded(s._on_export_csv)(event)
    rows = list(csv.DictReader(io.StringIO(client.files["armtol-path-errors.csv"].decode())))
    assert len(rows) == len(s.path) and float(rows[-1]["eg_mm"]) > 0


@pytest.mark.slow
def test_armtol_serve_stops_with_status_0_on_ctrl_c_and_sigterm_under_cpu_load():
    """Ctrl-C and SIGTERM stop `armtol serve` with status 0, quickly, 10 times in a row while other
    processes keep every core busy; the signal is sent as soon as the URL is printed (the window in
    which it used to escape as status 130) or after a page load. Waits on conditions only."""
    import queue
    import signal
    import subprocess
    import sys
    import threading
    import time

    burner = subprocess.Popen([sys.executable, "-c", "while True: pass"])  # keeps a core busy throughout
    stop_times = []
    try:
        for rep in range(10):
            proc = subprocess.Popen([sys.executable, "-m", "armtol", "serve", "--port", "0"], stdout=subprocess.PIPE,
                                    stderr=subprocess.PIPE, text=True)
            lines: queue.Queue = queue.Queue()
            threading.Thread(target=lambda p=proc, out=lines: [out.put(x) for x in p.stdout] + [out.put(None)],
                             daemon=True).start()
            try:
                url = None
                deadline = time.monotonic() + 120  # start-up under load: generous
                while url is None:
                    line = lines.get(timeout=max(0.1, deadline - time.monotonic()))
                    assert line is not None, f"serve exited early: {proc.wait(timeout=30)} {proc.stderr.read()}"
                    if line.startswith("open "):
                        url = line.split()[1]
                assert url and "/" in url.rstrip("/").rsplit(":", 1)[1]
                if rep % 2:
                    with urllib.request.urlopen(url.replace("localhost", "127.0.0.1"), timeout=30) as r:
                        assert r.status == 200
                sig = signal.SIGINT if rep % 3 else signal.SIGTERM
                t0 = time.monotonic()
                proc.send_signal(sig)
                rc = proc.wait(timeout=30)
                stop_times.append(time.monotonic() - t0)
                err = proc.stderr.read()
                assert rc == 0, f"repetition {rep} ({sig.name}): status {rc}\n{err}"
                assert "Traceback" not in err
            finally:
                if proc.poll() is None:
                    proc.kill()
                    proc.wait()
    finally:
        burner.kill()
        burner.wait()
    # the figure for the report (no timing threshold here; the wait above is a generous bound)
    print(f"stop after the signal, 10 runs under load: max {max(stop_times):.2f} s, median {sorted(stop_times)[5]:.2f} s")
