"""Tolerance propagation: first-order bounds, exact worst case, covariance, Monte Carlo."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

import kin
from tests.test_kinematics import central_difference_param_jacobian

TOL = kin.Tolerances.from_mm_deg(a=0.05, d=0.05, alpha=0.01, theta=0.01)
Q = np.radians([10, -40, 120, 15, 30, -20])


def test_tolerances_units_and_arrays():
    t = kin.Tolerances.from_mm_deg(a=0.1, d=[0.1, 0.2], alpha=1.0, theta=0.5)
    assert t.a == pytest.approx(1e-4)
    assert t.alpha == pytest.approx(np.pi / 180)
    B = t.as_array(2)
    np.testing.assert_allclose(B[:, 3], [1e-4, 2e-4])
    np.testing.assert_allclose(B[:, 2], np.radians(0.5))
    assert t.to_mm_deg()["d_mm"] == pytest.approx([0.1, 0.2])
    with pytest.raises(ValueError, match="tolerance d: has 2 values but the robot has 6 links"):
        t.as_array(6)


def test_repeatability_keeps_joint_variables_only():
    t = kin.Tolerances.from_mm_deg(a=0.1, d=0.2, alpha=0.3, theta=0.4)
    r = t.repeatability()
    assert (r.alpha, r.a, r.d) == (0.0, 0.0, 0.0) and r.theta == t.theta
    rp = t.repeatability("RRP")
    B = rp.as_array(3)
    np.testing.assert_allclose(B[:, 2], [t.theta, t.theta, 0])
    np.testing.assert_allclose(B[:, 3], [0, 0, t.d])
    np.testing.assert_allclose(t.static("RRP").as_array(3) + B, t.as_array(3))


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(a=-0.1), "tolerance a: a ± bound must be >= 0"),
        (dict(theta=np.nan), "tolerance theta: must be finite"),
        (dict(d=[[0.1]]), "tolerance d: expected a scalar or one value per link"),
        (dict(alpha="x"), "tolerance alpha: expected a number"),
    ],
)
def test_bad_tolerances_are_clear_errors(kw, match):
    with pytest.raises(ValueError, match=match):
        kin.Tolerances.from_mm_deg(**kw)
    with pytest.raises(ValueError, match=match):
        kin.Tolerances(**kw)


def test_worst_case_is_sum_of_absolute_finite_difference_terms(puma):
    G = central_difference_param_jacobian(puma, Q)
    want = (np.abs(G) * TOL.as_array(6)).sum(axis=(-2, -1))
    wc = kin.worst_case(puma, Q, TOL)
    np.testing.assert_allclose(wc.axis, want[:3], rtol=1e-6)
    np.testing.assert_allclose(wc.orientation, want[3:], rtol=1e-6)
    assert wc.global_error == pytest.approx(np.sqrt((want[:3] ** 2).sum()), rel=1e-6)
    np.testing.assert_allclose(wc.contributions.sum(axis=(-2, -1)), np.concatenate([wc.axis, wc.orientation]))


def test_worst_case_planar_closed_form():
    robot = kin.load_robot("planar2")
    q = np.radians([[30, 60], [100, -20]])
    tol = kin.Tolerances(a=1e-4)
    wc = kin.worst_case(robot, q, tol)
    c1, s1 = np.cos(q[:, 0]), np.sin(q[:, 0])
    c12, s12 = np.cos(q.sum(1)), np.sin(q.sum(1))
    np.testing.assert_allclose(wc.axis[:, 0], 1e-4 * (np.abs(c1) + np.abs(c12)), rtol=1e-12)
    np.testing.assert_allclose(wc.axis[:, 1], 1e-4 * (np.abs(s1) + np.abs(s12)), rtol=1e-12)
    # position is affine in a: the exact worst case equals the first-order one
    ex = kin.exact_worst_case(robot, q, tol)
    np.testing.assert_allclose(ex.axis, wc.axis, rtol=1e-9, atol=1e-15)


def test_exact_worst_case_against_brute_force_grid_at_large_tolerance():
    """At ±20° on both joints first order is wrong; a dense grid over the box is the reference."""
    robot = kin.load_robot("planar2")
    q = np.radians([30.0, 60.0])
    tol = kin.Tolerances.from_mm_deg(theta=20.0)
    ex = kin.exact_worst_case(robot, q, tol, method="vertices")
    g = np.radians(np.linspace(-20, 20, 401))
    t1, t2 = np.meshgrid(g, g, indexing="ij")
    delta = np.zeros(t1.shape + (2, 4))
    delta[..., 0, 2], delta[..., 1, 2] = t1, t2
    e = kin.fkine(robot, q, delta)[..., :3, 3] - kin.fkine(robot, q)[:3, 3]
    brute = np.abs(e).reshape(-1, 3).max(0)
    np.testing.assert_allclose(ex.axis[:2], brute[:2], rtol=1e-4)
    assert ex.norm == pytest.approx(np.linalg.norm(e, axis=-1).max(), rel=1e-4)
    assert np.abs(ex.ratio[:2] - 1).max() > 0.5  # first order misses half of the y error here
    same = kin.exact_worst_case(robot, q, tol, method="optimize")
    np.testing.assert_allclose(same.axis[:2], brute[:2], rtol=1e-3)


def test_exact_worst_case_bounds_every_sample_and_is_close_to_first_order(puma):
    tol = kin.Tolerances.from_mm_deg(a=0.05, d=0.05, alpha=0.01)
    ex = kin.exact_worst_case(puma, Q, tol, method="vertices")  # 2^18 corners in one batched call
    assert ex.method == "vertices"
    deltas = kin.sample_deviations(puma, tol, 20_000, seed=3)
    e = kin.fkine(puma, Q, deltas)[:, :3, 3] - kin.fkine(puma, Q)[:3, 3]
    assert np.all(ex.axis >= np.abs(e).max(0) - 1e-15)
    assert ex.norm >= np.linalg.norm(e, axis=-1).max() - 1e-15
    assert ex.norm <= ex.global_error + 1e-15
    np.testing.assert_allclose(ex.ratio, 1.0, atol=2e-3)
    # the reported arguments reach the reported maxima
    for i in range(3):
        reach = kin.fkine(puma, Q, ex.arg_delta[i])[i, 3] - kin.fkine(puma, Q)[i, 3]
        assert abs(reach) == pytest.approx(ex.axis[i], rel=1e-9)


def test_exact_worst_case_all_24_parameters_uses_the_optimiser(puma):
    ex = kin.exact_worst_case(puma, Q, TOL)
    assert ex.method == "optimize"
    np.testing.assert_allclose(ex.ratio, 1.0, atol=2e-3)
    with pytest.raises(ValueError, match="2\\^24 corners"):
        kin.exact_worst_case(puma, Q, TOL, method="vertices")


def test_first_order_covariance_matches_monte_carlo_at_small_tolerance(puma):
    cov = kin.covariance(puma, Q, TOL)
    mc = kin.monte_carlo(puma, Q, TOL, n_samples=40_000, seed=1)
    sd_fo = np.sqrt(np.diag(cov))
    sd_mc = np.sqrt(np.diag(mc.covariance))
    np.testing.assert_allclose(sd_mc, sd_fo, rtol=0.02)
    corr = mc.covariance[:3, :3] / np.outer(sd_mc[:3], sd_mc[:3])
    np.testing.assert_allclose(corr, cov[:3, :3] / np.outer(sd_fo[:3], sd_fo[:3]), atol=0.02)
    # the sample maxima never exceed the first-order bound by more than second-order terms
    assert np.all(mc.axis_max <= kin.worst_case(puma, Q, TOL).axis * 1.001)


def test_normal_reads_bound_as_k_sigma(puma):
    cov_u = kin.covariance(puma, Q, TOL, "uniform")
    cov_n = kin.covariance(puma, Q, TOL, "normal", k_sigma=2.0)
    np.testing.assert_allclose(cov_n, cov_u * 3 / 4, rtol=1e-12)  # (Δ/2)² vs Δ²/3
    mc = kin.monte_carlo(puma, Q, TOL, n_samples=40_000, distribution="normal", k_sigma=2.0, seed=2)
    np.testing.assert_allclose(np.sqrt(np.diag(mc.covariance)), np.sqrt(np.diag(cov_n)), rtol=0.02)


def test_ellipsoid_of_a_known_covariance():
    R = stats.special_ortho_group.rvs(3, random_state=0)
    cov = R @ np.diag([4.0, 1.0, 0.25]) @ R.T
    ell = kin.ellipsoid(cov, 0.95)
    k = np.sqrt(stats.chi2.ppf(0.95, 3))
    np.testing.assert_allclose(ell.radii, k * np.array([2.0, 1.0, 0.5]), rtol=1e-12)
    np.testing.assert_allclose(np.abs(ell.axes.T @ R), np.eye(3), atol=1e-12)
    assert ell.scale == pytest.approx(np.sqrt(7.8147279), rel=1e-6)
    ell2 = kin.ellipsoid(cov[:2, :2], 0.95)
    assert ell2.scale == pytest.approx(np.sqrt(stats.chi2.ppf(0.95, 2)))


def test_monte_carlo_coverage_of_the_first_order_ellipsoid(puma):
    """At small normal tolerances, ~95 % of exact samples fall inside the 95 % ellipsoid."""
    tol = TOL.scaled(0.1)
    cov = kin.covariance(puma, Q, tol, "normal")[:3, :3]
    mc = kin.monte_carlo(puma, Q, tol, n_samples=20_000, distribution="normal", seed=4)
    e = mc.errors[:, :3]
    m2 = np.einsum("ki,ij,kj->k", e, np.linalg.inv(cov), e)
    inside = np.mean(m2 <= kin.ellipsoid(cov, 0.95).scale ** 2)
    assert inside == pytest.approx(0.95, abs=0.006)


def test_monte_carlo_is_reproducible_and_chunk_independent(puma):
    a = kin.monte_carlo(puma, Q, TOL, n_samples=5000, seed=7)
    b = kin.monte_carlo(puma, Q, TOL, n_samples=5000, seed=7, chunk_size=333)
    np.testing.assert_array_equal(a.errors, b.errors)
    np.testing.assert_allclose(a.covariance, b.covariance, rtol=1e-9)
    c = kin.monte_carlo(puma, Q, TOL, n_samples=5000, seed=8)
    assert not np.array_equal(a.errors, c.errors)
    calls = []
    kin.monte_carlo(puma, Q, TOL, n_samples=1000, chunk_size=300, progress=lambda d, t: calls.append((d, t)))
    assert calls[-1] == (1000, 1000) and len(calls) == 4


def test_monte_carlo_batched_poses_share_the_robots(puma):
    q = np.stack([Q, Q * 0.5])
    mc = kin.monte_carlo(puma, q, TOL, n_samples=2000, seed=9)
    assert mc.errors.shape == (2000, 2, 6) and mc.covariance.shape == (2, 6, 6)
    single = kin.monte_carlo(puma, Q * 0.5, TOL, n_samples=2000, seed=9)
    np.testing.assert_allclose(mc.errors[:, 1], single.errors, atol=1e-15)


def test_sobol_sampler_is_uniform_within_the_box(puma):
    d = kin.sample_deviations(puma, TOL, 4096, sampler="sobol", seed=0)
    B = TOL.as_array(6)
    assert np.all(np.abs(d) <= B)
    np.testing.assert_allclose(d.std(0), B / np.sqrt(3), rtol=0.01)
    mc = kin.monte_carlo(puma, Q, TOL, n_samples=4096, sampler="sobol", seed=0)
    np.testing.assert_allclose(np.sqrt(np.diag(mc.covariance)), np.sqrt(np.diag(kin.covariance(puma, Q, TOL))), rtol=0.02)


def test_zero_tolerances_give_zero_errors(puma):
    zero = kin.Tolerances()
    assert kin.worst_case(puma, Q, zero).global_error == 0
    mc = kin.monte_carlo(puma, Q, zero, n_samples=10)
    assert np.all(mc.errors == 0)
    assert np.all(kin.exact_worst_case(puma, Q, zero).axis == 0)


def test_quantiles_of_the_error_norm(puma):
    mc = kin.monte_carlo(puma, Q, TOL, n_samples=10_000, seed=5)
    q50, q99 = mc.quantile([0.5, 0.99])
    assert 0 < q50 < q99 <= np.linalg.norm(mc.axis_max)
    assert "Monte Carlo" in mc.summary()


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda r: kin.monte_carlo(r, Q, TOL, n_samples=0), "n_samples: expected an integer in \\[2, "),
        (lambda r: kin.monte_carlo(r, Q, TOL, n_samples=2.5), "n_samples"),
        (lambda r: kin.monte_carlo(r, Q, TOL, distribution="cauchy"), "distribution: expected one of"),
        (lambda r: kin.monte_carlo(r, Q, TOL, sampler="lhs"), "sampler: expected"),
        (lambda r: kin.covariance(r, Q, TOL, "normal", k_sigma=0), "k_sigma"),
        (lambda r: kin.ellipsoid(np.eye(3), confidence=1.5), "confidence: expected a probability"),
        (lambda r: kin.ellipsoid(np.ones((3, 2))), r"cov: expected shape \(\.\.\., k, k\)"),
        (lambda r: kin.ellipsoid(np.full((3, 3), np.nan)), "cov: must be finite"),
        (lambda r: kin.worst_case(r, Q, {"a": 1}), "tol: expected kin.Tolerances"),
        (lambda r: kin.exact_worst_case(r, Q, TOL, method="brute"), "method: expected"),
        (lambda r: kin.worst_case(r, Q, kin.Tolerances(a=[1e-4, 1e-4])), "has 2 values but the robot has 6"),
    ],
)
def test_bad_propagation_inputs_are_clear_errors(puma, call, match):
    with pytest.raises((ValueError, TypeError), match=match):
        call(puma)


# -- Monte Carlo in bounded memory ------------------------------------------------------------------


@pytest.mark.parametrize("distribution", ["uniform", "normal"])
def test_streaming_monte_carlo_matches_the_kept_samples(puma, monkeypatch, distribution):
    """keep_errors=False past the exact limit: the same moments and maxima to rounding, and
    histogram quantiles within the documented 0.11 % of the exact quantiles of the same samples."""
    import kin.propagation as P

    full = kin.monte_carlo(puma, Q, TOL, n_samples=60_000, seed=4, distribution=distribution, chunk_size=7000)
    monkeypatch.setattr(P, "EXACT_NORM_VALUES", 1000)
    lean = kin.monte_carlo(puma, Q, TOL, n_samples=60_000, seed=4, distribution=distribution, chunk_size=7000,
                           keep_errors=False)
    assert lean.errors is None and lean.position_norm is None and lean.quantile_method == "histogram"
    np.testing.assert_allclose(lean.mean, full.mean, rtol=1e-9, atol=1e-18)
    np.testing.assert_allclose(lean.covariance, full.covariance, rtol=1e-9, atol=1e-20)
    np.testing.assert_array_equal(lean.axis_max, full.axis_max)
    assert lean.norm_max == pytest.approx(full.position_norm.max(), rel=1e-15)
    p = [0.01, 0.5, 0.95, 0.99]
    np.testing.assert_allclose(lean.quantile(p), np.quantile(full.position_norm, p), rtol=1.2e-3)
    assert lean.quantile(1.0) == pytest.approx(full.position_norm.max())
    assert "Monte Carlo" in lean.summary()


def test_streaming_quantiles_over_several_poses(puma, monkeypatch):
    import kin.propagation as P

    Qs = np.stack([Q, 0.5 * Q, np.zeros(6)])
    full = kin.monte_carlo(puma, Qs, TOL, n_samples=20_000, seed=2)
    monkeypatch.setattr(P, "EXACT_NORM_VALUES", 10)
    lean = kin.monte_carlo(puma, Qs, TOL, n_samples=20_000, seed=2, keep_errors=False)
    assert lean.quantile([0.5, 0.95]).shape == (2, 3)
    np.testing.assert_allclose(lean.quantile([0.5, 0.95]), full.quantile([0.5, 0.95]), rtol=1.2e-3)
    zero = kin.monte_carlo(puma, Qs, kin.Tolerances(), n_samples=50, keep_errors=False)
    assert np.all(zero.quantile([0.5, 1.0]) == 0)


def test_monte_carlo_ceiling_and_kept_memory_are_refused_up_front(puma):
    import kin.propagation as P

    with pytest.raises(ValueError, match=r"n_samples: expected an integer in \[2, 1,000,000,000\]"):
        kin.monte_carlo(puma, Q, TOL, n_samples=P.MAX_SAMPLES + 1, keep_errors=False)
    with pytest.raises(ValueError, match=r"n_samples: expected an integer in \[2, 500,000,000\]"):
        kin.monte_carlo(puma, np.stack([Q, Q]), TOL, n_samples=P.MAX_SAMPLES // 2 + 1, keep_errors=False)
    with pytest.raises(ValueError, match="keep_errors=False"):
        kin.monte_carlo(puma, Q, TOL, n_samples=100_000_000)  # 4.5 GiB of kept error vectors


def test_import_kin_stays_light():
    """scipy.stats / scipy.optimize (1.4 s) and the viewer load only where they are used."""
    import subprocess
    import sys

    code = ("import sys, kin; import numpy as np; "
            "kin.ellipsoid(kin.covariance(kin.puma560(), np.zeros(6), kin.Tolerances(a=1e-4))[:3, :3]); "
            "print([m for m in ('scipy.stats', 'scipy.optimize', 'viser', 'viz') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_chi2_quantile_matches_scipy_stats():
    from scipy import stats

    from kin.propagation import chi2_quantile

    for k in (1, 2, 3, 6):
        for p in (0.5, 0.9, 0.95, 0.997):
            assert chi2_quantile(p, k) == pytest.approx(stats.chi2.ppf(p, k), rel=1e-12)
