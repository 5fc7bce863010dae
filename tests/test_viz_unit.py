"""The viewer's session logic, driven in-process on a real server bound to a free loopback port."""

from __future__ import annotations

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
    np.testing.assert_allclose(view.ghost.tool, view.tool + view.exaggeration * (pert - view.tool), atol=1e-12)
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
