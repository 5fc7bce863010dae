"""kin.workspace.accuracy_map against kin.worst_case / kin.ellipsoid / the first-order covariance, its
reproducibility in-process, on a Dask LocalCluster and with other chunk sizes, its files, figures and CLI."""

from __future__ import annotations

import json
import subprocess
import sys
import tracemalloc

import numpy as np
import pytest

import kin
from kin import workspace as W

TOL = kin.Tolerances.from_mm_deg(a=0.05, d=0.05, alpha=0.01, theta=0.01)
TOL_ARGS = ["--da-mm", "0.05", "--dd-mm", "0.05", "--dalpha-deg", "0.01", "--dtheta-deg", "0.01"]


def armtol(*args, check=True, timeout=300):
    proc = subprocess.run([sys.executable, "-m", "armtol", *args], capture_output=True, text=True, timeout=timeout)
    if check and proc.returncode != 0:
        raise AssertionError(f"armtol {' '.join(args)} failed ({proc.returncode}):\n{proc.stderr}")
    return proc


@pytest.fixture(scope="module")
def puma_q():
    robot = kin.puma560()
    return robot, W.sample(robot, 300, method="uniform", seed=4)


def test_pointwise_equal_to_worst_case_and_ellipsoid(puma_q):
    robot, q = puma_q
    for mode, tol in (("accuracy", TOL), ("repeatability", TOL.repeatability(robot.joint_types))):
        m = W.accuracy_map(robot, q, TOL, mode=mode, confidence=0.9)
        wc = kin.worst_case(robot, q, tol)
        np.testing.assert_allclose(m.axis, wc.axis, rtol=1e-12, atol=1e-18)
        np.testing.assert_allclose(m.e_g, wc.global_error, rtol=1e-12)
        ell = kin.ellipsoid(kin.covariance(robot, q, tol)[:, :3, :3], 0.9)
        # closed-form eigenvalues: within 1e-9 of the largest semi-axis
        np.testing.assert_allclose(m.radii, ell.radii, rtol=0, atol=1e-9 * ell.radii.max())
        np.testing.assert_allclose(m.position, kin.fkine(robot, q)[:, :3, 3], rtol=0, atol=1e-15)
        assert m.mode == mode and m.mc_rms is None and m.mc_max is None


def test_standard_dh_robot_with_base_and_tool_and_normal_deviations():
    T = np.eye(4)
    T[:3, 3] = [0.1, -0.2, 0.3]
    tool = np.eye(4)
    tool[2, 3] = 0.1
    robot = kin.puma560("standard").replace(base=T, tool=tool)
    q = W.sample(robot, 50, seed=2)
    m = W.accuracy_map(robot, q, TOL, distribution="normal", k_sigma=2.0)
    cov = kin.covariance(robot, q, TOL, distribution="normal", k_sigma=2.0)[:, :3, :3]
    ell = kin.ellipsoid(cov, 0.95)
    np.testing.assert_allclose(m.radii, ell.radii, rtol=0, atol=1e-9 * ell.radii.max())
    np.testing.assert_allclose(m.e_g, kin.worst_case(robot, q, TOL).global_error, rtol=1e-12)
    # reach is measured from the base axis, not the world z axis
    np.testing.assert_allclose(m.reach, np.hypot(*(m.position - T[:3, 3])[:, :2].T))


def test_monte_carlo_rms_matches_first_order_covariance(puma_q):
    robot, q = puma_q
    q = q[:20]
    K = 4000
    m = W.accuracy_map(robot, q, TOL, n_samples=K, seed=11)
    cov = kin.covariance(robot, q, TOL)[:, :3, :3]
    tr = np.trace(cov, axis1=1, axis2=2)
    # E|e|² = tr Σ to first order; Var|e|² <= 2 tr(Σ²) (the Gaussian value; uniform errors have lighter tails)
    se = np.sqrt(2 * np.trace(cov @ cov, axis1=1, axis2=2) / K)
    assert np.all(np.abs(m.mc_rms**2 - tr) <= 4 * se)
    # no sample leaves the first-order box bound (up to second-order terms)
    assert np.all(m.mc_max <= m.e_g * (1 + 1e-4))
    assert np.all(m.mc_max > m.mc_rms)


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                                  env={"NUMBA_NUM_THREADS": "1"}, silence_logs=40) as lc:
        with distributed.Client(lc) as client:
            yield client


@pytest.mark.slow
def test_identical_in_process_on_a_cluster_and_with_another_chunk(puma_q, cluster):
    robot, q = puma_q
    ref = W.accuracy_map(robot, q, TOL, n_samples=50, seed=7)
    other_chunk = W.accuracy_map(robot, q, TOL, n_samples=50, seed=7, chunk=37)  # not a multiple of SEED_BLOCK
    on_cluster = W.accuracy_map(robot, q, TOL, n_samples=50, seed=7, chunk=100, client=cluster)
    assert len(cluster.scheduler_info()["workers"]) == 2
    for other in (other_chunk, on_cluster):
        for key in ("q", "position", "axis", "e_g", "radii", "mc_rms", "mc_max"):
            np.testing.assert_array_equal(getattr(other, key), getattr(ref, key), err_msg=key)
    different = W.accuracy_map(robot, q, TOL, n_samples=50, seed=8)
    assert not np.array_equal(different.mc_rms, ref.mc_rms)


def test_seed_blocks_are_spawned_seed_sequences():
    children = np.random.SeedSequence(123).spawn(5)
    for b in (0, 3, 4):
        a = W.block_rng(123, b).random(4)
        np.testing.assert_array_equal(a, np.random.default_rng(children[b]).random(4))


def test_seed_none_is_recorded_and_reproduces(puma_q):
    robot, q = puma_q
    m = W.accuracy_map(robot, q[:10], TOL, n_samples=20, seed=None)
    again = W.accuracy_map(robot, q[:10], TOL, n_samples=20, seed=m.seed)
    np.testing.assert_array_equal(m.mc_rms, again.mc_rms)


def test_memory_is_bounded_by_the_chunk_not_by_poses_times_samples(puma_q, monkeypatch):
    robot, _ = puma_q
    q = W.sample(robot, 2048, seed=1)
    K = 256  # 2048 x 256 perturbed poses would take 2048 * 256 * (24 + 16) * 8 B = 168 MB at once
    monkeypatch.setattr(W, "MC_BATCH", 1 << 13)
    W.accuracy_map(robot, q[:64], TOL, n_samples=K, chunk=256)  # compile and warm up
    tracemalloc.start()
    W.accuracy_map(robot, q, TOL, n_samples=K, chunk=256)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak < 25e6, f"peak {peak / 1e6:.1f} MB"


def test_summary_save_load_and_csv(puma_q, tmp_path):
    robot, q = puma_q
    m = W.accuracy_map(robot, q, TOL, n_samples=10, seed=1)
    s = m.summary()
    e = m.e_g * 1e3
    assert s["e_g_mm"]["p50"] == pytest.approx(np.percentile(e, 50))
    assert s["e_g_mm"]["p99"] == pytest.approx(np.percentile(e, 99))
    assert s["e_g_mm"]["max"] == pytest.approx(e.max())
    i = int(np.argmax(e))
    assert s["max_pose"]["index"] == i
    np.testing.assert_allclose(s["max_pose"]["q"], np.degrees(q[i]))
    assert s["worst_region"]["poses"] == 3 and s["monte_carlo"]["samples_per_pose"] == 10
    json.dumps(s)
    text = m.conclusion()
    assert f"{s['e_g_mm']['p50']:.4g} mm" in text and "base axis" in text
    back = W.AccuracyMap.load(m.save(tmp_path / "map.npz"))
    for key in ("q", "position", "axis", "e_g", "radii", "mc_rms", "mc_max", "base"):
        np.testing.assert_array_equal(getattr(back, key), getattr(m, key))
    assert back.tolerances == m.tolerances and back.seed == m.seed and back.joint_types == "RRRRRR"
    first_order = W.accuracy_map(robot, q[:5], TOL)
    assert W.AccuracyMap.load(first_order.save(tmp_path / "fo.npz")).mc_rms is None
    rows = np.loadtxt(m.to_csv(tmp_path / "map.csv"), delimiter=",", skiprows=1)
    head = (tmp_path / "map.csv").read_text().splitlines()[0].split(",")
    assert head[:2] == ["q1_deg", "q2_deg"] and head[-1] == "mc_max_mm" and rows.shape == (300, len(head))
    np.testing.assert_allclose(rows[:, head.index("e_g_mm")], e, rtol=1e-9)
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(ValueError, match="not an armtol accuracy map"):
        W.AccuracyMap.load(tmp_path / "other.npz")


def test_figures(puma_q, tmp_path):
    robot, q = puma_q
    m = W.accuracy_map(robot, q, TOL, n_samples=5)
    files = W.plot_map(m, tmp_path / "fig", section_z=0.1)
    assert set(files) == {"views", "section", "histogram", "reach"}
    assert all(p.stat().st_size > 10_000 for p in files.values())
    W.plot_map(m, tmp_path / "fig2", value="mc_rms")
    with pytest.raises(ValueError, match="value"):
        W.plot_map(W.accuracy_map(robot, q[:5], TOL), tmp_path / "fig3", value="mc_rms")


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"n_samples": 1}, "at least 2 samples"),
        ({"n_samples": -3}, "n_samples"),
        ({"chunk": 0}, "chunk"),
        ({"confidence": 1.0}, "confidence"),
        ({"mode": "best"}, "mode"),
        ({"seed": -1}, "seed"),
        ({"distribution": "cauchy"}, "distribution"),
    ],
)
def test_bad_arguments(puma_q, kwargs, match):
    robot, q = puma_q
    with pytest.raises(ValueError, match=match):
        W.accuracy_map(robot, q[:4], TOL, **kwargs)


def test_bad_poses(puma_q):
    robot, q = puma_q
    with pytest.raises(ValueError, match=r"shape \(N, 6\)"):
        W.accuracy_map(robot, q[0], TOL)
    with pytest.raises(ValueError, match="number of poses"):
        W.accuracy_map(robot, q[:0], TOL)
    with pytest.raises(TypeError, match="Tolerances"):
        W.accuracy_map(robot, q, {"a": 1})


# -- armtol workspace ----------------------------------------------------------------------------------


def test_cli_workspace_report_folder(tmp_path):
    out = tmp_path / "rep"
    proc = armtol("workspace", "--samples", "2000", "--mc", "20", *TOL_ARGS, "--csv", "--out", str(out))
    assert "workspace poses" in proc.stderr and "100%" in proc.stderr
    for name in ("map.npz", "summary.json", "report.md", "map.csv", "figures/views.png", "figures/section.png",
                 "figures/histogram.png", "figures/reach.png"):
        assert (out / name).exists(), name
    s = json.loads((out / "summary.json").read_text())
    m = W.AccuracyMap.load(out / "map.npz")
    assert s["poses"] == 2000 and s["e_g_mm"]["max"] == pytest.approx(m.e_g.max() * 1e3)
    report = (out / "report.md").read_text()
    first_paragraph = report.split("\n\n")[1]
    assert first_paragraph.startswith("Over 2,000 poses") and "99th percentile" in first_paragraph
    # the same folder again: refused, naming --force; with --force it is rewritten
    again = armtol("workspace", "--samples", "100", *TOL_ARGS, "--out", str(out), check=False)
    assert again.returncode == 2 and "--force" in again.stderr and "Traceback" not in again.stderr
    armtol("workspace", "--samples", "100", *TOL_ARGS, "--out", str(out), "--force")
    assert json.loads((out / "summary.json").read_text())["poses"] == 100


@pytest.mark.slow
def test_cli_workspace_on_local_workers_matches_in_process(tmp_path):
    args = ["workspace", "--samples", "256", "--mc", "16", *TOL_ARGS, "--chunk", "64"]
    armtol(*args, "--out", str(tmp_path / "a"))
    proc = armtol(*args, "--workers", "2", "--out", str(tmp_path / "b"))
    assert "100%" in proc.stderr
    a, b = W.AccuracyMap.load(tmp_path / "a" / "map.npz"), W.AccuracyMap.load(tmp_path / "b" / "map.npz")
    np.testing.assert_array_equal(a.mc_rms, b.mc_rms)
    assert "local Dask cluster of 2" in (tmp_path / "b" / "report.md").read_text()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--samples", "0"], "--samples: expected a whole number >= 1"),
        (["--samples", "20000000"], "--samples: at most 10,000,000"),
        (["--samples", "10", "--mc", "1"], "--mc"),
        (["--samples", "10", "--workers", "0"], "--workers"),
        (["--samples", "10", "--scheduler", "tcp://127.0.0.1:9"], "--scheduler tcp://127.0.0.1:9: cannot connect"),
    ],
)
def test_cli_workspace_bad_inputs(tmp_path, args, message):
    proc = armtol("workspace", *args, *TOL_ARGS, "--out", str(tmp_path / "x"), check=False, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr and "Traceback" not in proc.stderr


def test_cli_workspace_zero_tolerances(tmp_path):
    proc = armtol("workspace", "--samples", "10", "--out", str(tmp_path / "x"), check=False)
    assert proc.returncode == 2 and "all zero" in proc.stderr
