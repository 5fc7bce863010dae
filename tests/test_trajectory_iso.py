"""Joint paths, errors along them, and ISO 9283 pose characteristics."""

from __future__ import annotations

import numpy as np
import pytest

import kin
from kin.iso9283 import pose_characteristics, simulate_visits
from kin.trajectory import joint_path, path_errors

W = np.radians([[0, -45, 120, 0, 30, 0], [40, -30, 100, 20, 10, 5], [-20, -60, 140, -10, 45, 0]])
TOL = kin.Tolerances.from_mm_deg(a=0.05, d=0.05, alpha=0.01, theta=0.01)


@pytest.mark.parametrize("profile", ["quintic", "linear", "spline"])
def test_path_passes_through_waypoints(profile):
    path = joint_path(W, samples_per_segment=20, profile=profile)
    assert path.q.shape == (41, 6) and len(path) == 41
    np.testing.assert_allclose(path.q[path.waypoint_index], W, atol=1e-15)
    assert path.t[-1] == pytest.approx(2.0)


def test_quintic_stops_at_waypoints_and_linear_does_not():
    path = joint_path(W, samples_per_segment=200, profile="quintic")
    v = np.gradient(path.q, path.t, axis=0)
    peak = np.abs(v).max()
    for i in path.waypoint_index:
        assert np.abs(v[i]).max() < 1e-3 * peak
    lin = joint_path(W, samples_per_segment=200, profile="linear")
    v_lin = np.gradient(lin.q, lin.t, axis=0)
    np.testing.assert_allclose(v_lin[50], W[1] - W[0], rtol=1e-9)


def test_path_errors_along_a_path(puma):
    path = joint_path(W, samples_per_segment=10)
    pe = path_errors(puma, path, TOL)
    T = len(path)
    assert pe.position.shape == (T, 3) and pe.accuracy.axis.shape == (T, 3)
    np.testing.assert_allclose(pe.position, kin.fkine(puma, path.q)[:, :3, 3])
    np.testing.assert_allclose(pe.accuracy.global_error, kin.worst_case(puma, path.q, TOL).global_error)
    assert np.all(pe.repeatability.global_error < pe.accuracy.global_error)
    # projections: the XY ellipse of a 3-D Gaussian is the ellipse of its 2x2 marginal
    cov = kin.covariance(puma, path.q, TOL)[:, :2, :2]
    np.testing.assert_allclose(pe.ellipse_xy.radii, kin.ellipsoid(cov, 0.95).radii)
    rows = pe.table()
    assert len(rows) == T and rows[0]["eg_mm"] == pytest.approx(pe.accuracy.global_error[0] * 1e3)


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(waypoints=W[:1]), r"waypoints: expected shape \(m >= 2, n\)"),
        (dict(waypoints=np.full((2, 6), np.nan)), "waypoints: must be finite"),
        (dict(waypoints=W, profile="bezier"), "profile: expected one of"),
        (dict(waypoints=W, samples_per_segment=0), "samples_per_segment"),
        (dict(waypoints=W, segment_time=-1.0), "segment_time"),
    ],
)
def test_bad_paths(kw, match):
    with pytest.raises(ValueError, match=match):
        joint_path(**kw)


def test_iso9283_formulas_on_a_hand_example():
    commanded = np.array([1.0, 2.0, 3.0])
    offsets = np.array([[0.1, 0, 0], [-0.1, 0, 0], [0, 0.2, 0], [0, -0.2, 0], [0, 0, 0.3]])
    attained = commanded + np.array([0.01, 0.02, 0.03]) + offsets
    pc = pose_characteristics(attained, commanded)
    bary = attained.mean(0)
    np.testing.assert_allclose(pc.barycentre, bary)
    np.testing.assert_allclose(pc.ap, bary - commanded)
    lj = np.sqrt(((attained - bary) ** 2).sum(1))
    lbar = lj.sum() / 5
    S = np.sqrt(((lj - lbar) ** 2).sum() / 4)
    assert pc.rp == pytest.approx(lbar + 3 * S)
    assert pc.ap_p == pytest.approx(np.linalg.norm(bary - commanded))
    assert pc.ap_abc is None


def test_simulated_visits_separate_accuracy_from_repeatability(puma):
    q = W[0]
    T0 = kin.fkine(puma, q)
    # static tolerances only: every visit lands on the same (wrong) point: RP = 0, AP > 0
    static = simulate_visits(puma, q, TOL.static(), n_cycles=30, seed=1)
    pc = pose_characteristics(static, T0)
    assert pc.rp == pytest.approx(0.0, abs=1e-12) and pc.ap_p > 1e-5
    # encoder errors only: visits scatter about the commanded pose
    rep = simulate_visits(puma, q, TOL.repeatability(), n_cycles=200, seed=1)
    pr = pose_characteristics(rep, T0)
    assert pr.rp > 0 and pr.ap_p < pr.rp / 3
    # RP from visits stays within the first-order repeatability bound e_g
    assert pr.rp <= kin.worst_case(puma, q, TOL.repeatability()).global_error
    assert "RP_l" in pr.summary()


def test_bad_iso_inputs():
    with pytest.raises(ValueError, match="at least 2 cycles"):
        pose_characteristics(np.zeros((1, 3)), np.zeros(3))
    with pytest.raises(ValueError, match="commanded: expected shape"):
        pose_characteristics(np.zeros((5, 3)), np.zeros(4))
    with pytest.raises(ValueError, match="must be finite"):
        pose_characteristics(np.full((5, 3), np.nan), np.zeros(3))
    with pytest.raises(ValueError, match="n_cycles"):
        simulate_visits(kin.puma560(), np.zeros(6), TOL, n_cycles=1)
