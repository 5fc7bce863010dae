"""kin.allocate: feasibility (kin.worst_case / kin.covariance), optimality against closed forms, a
generic global search and a local NLP solver, monotonicity, bounds/fixed, infeasible specs, Monte
Carlo coverage, shadow prices against finite differences, grades, and the ``armtol allocate`` CLI."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy import optimize

import kin
from kin import allocation as A
from kin import workspace

S = 0.5e-3
REF = kin.Tolerances.from_mm_deg(a=0.05, d=0.05, alpha=0.01, theta=0.01)


@pytest.fixture(scope="module")
def puma():
    r = kin.puma560("standard")
    T = np.eye(4)
    T[2, 3] = 0.1
    return r.replace(tool=T)


@pytest.fixture(scope="module")
def named(puma):
    return np.array(list(puma.named_poses.values()))


@pytest.fixture(scope="module")
def sample(puma):
    return workspace.sample(puma, 30, seed=1)


@pytest.fixture(scope="module")
def planar():
    return kin.load_robot("planar2")


def _fo(robot, q, tol):
    return kin.worst_case(robot, q, tol).global_error


# -- feasibility and the certificate -------------------------------------------------------------------


def test_meets_the_spec_at_every_pose_recomputed_with_worst_case(puma, sample):
    al = A.allocate(puma, sample, S, verify=False)
    e = _fo(puma, sample, al.tolerances)
    assert e.max() <= S
    assert e.max() == pytest.approx(S, rel=1e-6)  # the optimum uses the whole spec
    np.testing.assert_allclose(al.per_pose_error, e, rtol=1e-12)
    assert al.active.size >= 1 and np.all(e[al.active] >= S * (1 - A.ACTIVE_RTOL))
    assert al.duality_gap < 1e-6
    assert isinstance(al.tolerances, kin.Tolerances) and np.shape(al.tolerances.a) == (6,)
    text = al.summary()
    assert "Δa [mm]" in text and "Δθ [deg]" in text and "duality gap" in text and "saving" in text
    row2 = next(line for line in text.splitlines() if line.startswith("   2  "))
    assert f"{al.tolerances.a[1] * 1e3:.5f}" in row2 and f"{math.degrees(al.tolerances.theta[1]):.5f}" in row2


def test_statistical_meets_the_ellipsoid_spec(puma, sample):
    al = A.allocate(puma, sample[:12], S, method="statistical", confidence=0.9, verify=False)
    cov = kin.covariance(puma, sample[:12], al.tolerances)
    r = kin.ellipsoid(cov[:, :3, :3], 0.9).radii[:, 0]
    assert r.max() <= S and r.max() == pytest.approx(S, rel=1e-6)
    assert al.duality_gap < 1e-6


def test_orientation_spec_is_met(puma, sample):
    ospec = math.radians(0.02)
    al = A.allocate(puma, sample[:10], S, orientation_spec=ospec, verify=False)
    wc = kin.worst_case(puma, sample[:10], al.tolerances)
    assert np.linalg.norm(wc.orientation, axis=-1).max() <= ospec
    assert wc.global_error.max() <= S
    assert al.active.size + al.active_orientation.size >= 1
    assert al.duality_gap < 1e-6


# -- optimality, independently ----------------------------------------------------------------------------


def test_lagrange_closed_form_linear_constraint(planar):
    """θ1, θ2 of planar2 stretched along x both move the tool along y: e_g = 0.9 Δθ1 + 0.4 Δθ2, so
    min Σ w_j r_j/Δ_j s.t. Σ c_j Δ_j ≤ S has Δ_j ∝ sqrt(w_j r_j / c_j) (Lagrange)."""
    q = np.zeros(2)
    ref = kin.Tolerances(theta=[1e-4, 2e-4])
    w = np.array([1.0, 3.0])
    al = A.allocate(planar, q, 1e-4, reference=ref, weights={"theta": w}, verify=False)
    c = np.array([0.9, 0.4])
    r = np.array([1e-4, 2e-4])
    d = np.sqrt(w * r / c)
    d *= 1e-4 / (c @ d)
    np.testing.assert_allclose(al.tolerances.theta, d, rtol=1e-6)
    assert al.cost == pytest.approx(np.sum(w * r / d), rel=1e-8)
    assert al.lower_bound <= al.cost * (1 + 1e-12)


def test_lagrange_closed_form_euclidean_constraint(planar):
    """a1 (along x), θ1 (along y, lever 0.9 m) and d1 (along z) at one pose: e_g = ‖diag(c) Δ‖, so the
    optimum of Σ w r/Δ has Δ_j ∝ (w_j r_j / c_j²)^(1/3)."""
    ref = kin.Tolerances(a=[5e-5, 0], theta=[1e-4, 0], d=[5e-5, 0])
    w = {"a": 2.0, "theta": 1.0, "d": 0.5}
    al = A.allocate(planar, np.zeros(2), 1e-4, reference=ref, weights=w, verify=False)
    c = np.array([1.0, 0.9, 1.0])
    r = np.array([5e-5, 1e-4, 5e-5])
    wv = np.array([2.0, 1.0, 0.5])
    d = np.cbrt(wv * r / c**2)
    d *= 1e-4 / np.linalg.norm(c * d)
    got = np.array([al.tolerances.a[0], al.tolerances.theta[0], al.tolerances.d[0]])
    np.testing.assert_allclose(got, d, rtol=1e-6)
    assert al.status[1].tolist() == ["certain"] * 4


def _relative_cost(al, prob, y):
    """Cost of the direction y (relative tolerances of the variables) scaled onto the spec (the error
    is positively homogeneous without fixed tolerances, and the cost decreasing: the best point of a
    ray lies on the boundary)."""
    B = prob.full(np.exp(y), prob.var_mask)
    r = prob.worst_ratio(B, al.spec, al.orientation_spec)
    return prob.cost_of(prob.full(np.exp(y) / r, prob.var_mask))


def test_not_beaten_by_differential_evolution_on_planar2(planar):
    q = np.radians([[0, 0], [30, 60], [-50, 100]])
    al = A.allocate(planar, q, 0.2e-3, verify=False)
    prob = A._Problem(planar, q, "worst_case", 0.95, False, None, "reciprocal", None, None, None)
    m = int(prob.var_mask.sum())
    res = optimize.differential_evolution(lambda y: _relative_cost(al, prob, y), [(-6, 6)] * m, seed=3,
                                          tol=1e-10, maxiter=3000, polish=True)
    assert res.fun >= al.cost * (1 - 1e-7)
    assert res.fun == pytest.approx(al.cost, rel=1e-3)  # and the global search finds the same optimum


def test_not_beaten_by_random_feasible_starts_or_slsqp_on_puma(puma, named):
    al = A.allocate(puma, named[:3], S, verify=False)
    prob = A._Problem(puma, named[:3], "worst_case", 0.95, False, None, "reciprocal", None, None, None)
    m = int(prob.var_mask.sum())
    rng = np.random.default_rng(5)
    costs = [_relative_cost(al, prob, rng.normal(0, 1, m)) for _ in range(300)]
    assert min(costs) >= al.cost * (1 - 1e-9)
    # a local NLP solver from random starts: a convex problem's local optimum is the global one
    G = np.abs(kin.param_jacobian(puma, named[:3])[:, :3]).reshape(3, 3, -1)[:, :, prob.var_mask.ravel()]
    M = G * prob.ref[prob.var_mask] / S

    def cons(x):
        return 1.0 - np.linalg.norm(M @ x, axis=1)

    def cons_jac(x):
        v = M @ x
        return -np.einsum("ki,kij->kj", v / np.linalg.norm(v, axis=1)[:, None], M)

    for _ in range(3):
        x0 = np.exp(rng.normal(-1, 0.3, m))
        x0 /= 1.01 * np.linalg.norm(M @ x0, axis=1).max()
        res = optimize.minimize(lambda x: np.sum(1 / x), x0, jac=lambda x: -1 / x**2, method="SLSQP",
                                bounds=[(1e-3, 1e3)] * m, constraints=[{"type": "ineq", "fun": cons, "jac": cons_jac}],
                                options={"maxiter": 1000, "ftol": 1e-12})
        assert res.success
        own = al.cost - _noeff_cost(prob)  # θ6 has no effect on the tool point and is not a variable
        assert res.fun >= own * (1 - 1e-6)
        assert res.fun == pytest.approx(own, rel=1e-4)


def test_statistical_not_beaten_by_random_feasible_directions(puma, sample):
    # the ellipsoid radius is positively homogeneous in Δ too: every ray has its feasible cost
    al = A.allocate(puma, sample[:6], S, method="statistical", verify=False)
    prob = A._Problem(puma, sample[:6], "statistical", 0.95, False, None, "reciprocal", None, None, None)
    m = int(prob.var_mask.sum())
    rng = np.random.default_rng(8)
    y_opt = np.log(al.tolerances.as_array(6)[prob.var_mask] / prob.ref[prob.var_mask])
    costs = [_relative_cost(al, prob, y_opt + rng.normal(0, sd, m)) for sd in (0.01, 0.1, 1.0) for _ in range(100)]
    assert min(costs) >= al.cost * (1 - 1e-9)
    assert al.lower_bound <= al.cost and al.duality_gap < 1e-6


def _noeff_cost(prob):
    return prob.noeff_cost()


def _optimised_cost(al):
    """The cost without the no-effect parameters (they follow the baseline's scale when it is looser)."""
    m = al.status == "no effect"
    B, ref = al.tolerances.as_array(al.robot.n), al.reference.as_array(al.robot.n)
    return al.cost - float(np.sum(al.weights[m] * al.cost_model.value(B[m] / ref[m])))


def test_shadow_prices_match_finite_differences(puma, sample):
    for method in ("worst_case", "statistical"):
        q = sample[:8]
        a0 = A.allocate(puma, q, S, method=method, verify=False)
        h = 1e-3 * S
        a1 = A.allocate(puma, q, S + h, method=method, verify=False)
        am = A.allocate(puma, q, S - h, method=method, verify=False)
        fd = (_optimised_cost(am) - _optimised_cost(a1)) / (2 * h)
        assert a0.total_shadow_price == pytest.approx(fd, rel=2e-3), method
        assert np.all(a0.shadow_price >= 0)


def test_cost_models_and_callable(puma, named):
    import cvxpy as cp

    rec = A.allocate(puma, named, S, verify=False)
    same = A.allocate(puma, named, S, cost=lambda x: cp.inv_pos(x), verify=False)
    assert same.cost == pytest.approx(rec.cost, rel=1e-6)
    for cost in ("power", ("power", 1.5), "exponential", ("exponential", 2.0)):
        al = A.allocate(puma, named, S, cost=cost, verify=False)
        assert _fo(puma, named, al.tolerances).max() <= S
        assert al.duality_gap < 1e-5, cost
        assert 0 <= al.saving < 1
    # a power cost p weights the same problem differently: it cannot be cheaper under its own model
    p2 = A.allocate(puma, named, S, cost=("power", 2.0), verify=False)
    prob = A._Problem(puma, named, "worst_case", 0.95, False, None, ("power", 2.0), None, None, None)
    assert p2.cost <= prob.cost_of(rec.tolerances.as_array(6)) * (1 + 1e-7)


# -- monotonicity, bounds, fixed, infeasible -----------------------------------------------------------------


def test_tighter_spec_costs_more_and_more_poses_never_cost_less(puma, sample):
    costs = [A.allocate(puma, sample[:10], s, verify=False).cost for s in (0.3e-3, 0.5e-3, 0.8e-3)]
    assert costs[0] > costs[1] > costs[2]
    c5, c10, c30 = (A.allocate(puma, sample[:k], S, verify=False).cost for k in (5, 10, 30))
    assert c5 <= c10 * (1 + 1e-7) and c10 <= c30 * (1 + 1e-7)


def test_bounds_and_fixed_are_respected(puma, sample):
    fixed_theta = math.radians(0.004)
    bounds = {"a": (0.03e-3, 0.04e-3), "alpha2": (None, math.radians(0.003)), "d": (0.02e-3, None)}
    al = A.allocate(puma, sample[:10], S, fixed={"theta": fixed_theta}, bounds=bounds, verify=False)
    t = al.tolerances
    np.testing.assert_array_equal(t.theta, np.full(6, fixed_theta))
    assert np.all(al.status[:, 2] == "fixed")
    assert np.all(t.a >= 0.03e-3 * (1 - 1e-9)) and np.all(t.a <= 0.04e-3 * (1 + 1e-9))
    assert t.alpha[1] <= math.radians(0.003) * (1 + 1e-9)
    assert np.all(t.d >= 0.02e-3 * (1 - 1e-9))
    assert _fo(puma, sample[:10], t).max() <= S  # the fixed θ still counts in the error
    assert al.duality_gap < 1e-6
    assert 0 <= al.saving


def test_infeasible_spec_names_the_smallest_achievable(puma, named):
    fixed = {"theta": math.radians(0.02)}
    smallest = _fo(puma, named, kin.Tolerances(theta=math.radians(0.02))).max()
    with pytest.raises(A.InfeasibleSpecError, match="smallest achievable") as info:
        A.allocate(puma, named, 0.9 * smallest, fixed=fixed)
    assert info.value.smallest == pytest.approx(smallest, rel=1e-12)
    assert f"{smallest * 1e3:.6g} mm" in str(info.value)
    # minimum bounds count as well
    lo = kin.Tolerances.from_mm_deg(a=0.05, d=0.05, alpha=0.01, theta=0.01)
    with pytest.raises(ValueError, match="smallest achievable"):
        A.allocate(puma, named, 0.99 * _fo(puma, named, lo).max(), bounds=(lo, lo.scaled(10)))
    A.allocate(puma, named, 1.1 * smallest, fixed=fixed, verify=False)  # just above it works
    # statistical: the smallest achievable ellipsoid radius with the fixed tolerances alone
    cov = kin.covariance(puma, named, kin.Tolerances(theta=math.radians(0.02)))
    r_min = kin.ellipsoid(cov[:, :3, :3], 0.95).radii[:, 0].max()
    with pytest.raises(A.InfeasibleSpecError, match="smallest achievable") as info:
        A.allocate(puma, named, 0.95 * r_min, method="statistical", fixed=fixed)
    assert info.value.smallest == pytest.approx(r_min, rel=1e-9)


def test_saving_is_non_negative_and_positive_on_puma(puma, named, sample):
    al = A.allocate(puma, named, S, verify=False)
    assert al.saving > 0.05  # 10.9 % on the README's named poses
    assert al.saving_effective > 0.05  # and 9.6 % without θ6, which has no first-order effect on the tool point
    rng = np.random.default_rng(0)
    for _ in range(4):
        w = rng.uniform(0.2, 5.0, (6, 4))
        for method in ("worst_case", "statistical"):
            a = A.allocate(puma, sample[:6], S, method=method, weights=w, verify=False)
            assert a.saving >= -1e-9
            assert _relerr_ok(a)


def test_saving_is_non_negative_when_the_spec_is_loose(planar):
    # a 1 m spec: every tolerance ends at its max, as does the baseline; α2 has no effect at this pose
    for method in ("worst_case", "statistical"):
        al = A.allocate(planar, np.radians([30, 60]), 1.0, method=method, verify=False)
        assert al.saving >= 0 and al.saving_effective >= -1e-12
        assert al.status[1, 0] == "no effect"
        assert al.tolerances.alpha[1] == pytest.approx(al.baseline.alpha[1])  # scaled like the baseline: looser


def _relerr_ok(a):
    return a.duality_gap < 1e-5


def test_baseline_is_uniform_scaling_meeting_the_spec(puma, sample):
    al = A.allocate(puma, sample[:10], S, verify=False)
    np.testing.assert_allclose(al.baseline.as_array(6), REF.as_array(6) * al.baseline_factor, rtol=1e-12)
    assert _fo(puma, sample[:10], al.baseline).max() == pytest.approx(S, rel=1e-6)
    assert al.cost <= al.baseline_cost


# -- verification -------------------------------------------------------------------------------------------------


def test_statistical_monte_carlo_coverage_at_the_active_poses(puma, sample):
    conf = 0.95
    al = A.allocate(puma, sample[:10], S, method="statistical", confidence=conf, n_samples=5000)
    assert al.active.size >= 1
    n = 20_000
    mc = kin.monte_carlo(puma, sample[al.active], al.tolerances, n_samples=n, seed=11, keep_errors=False)
    cover = (mc.position_norm <= S).mean(axis=0)
    se = math.sqrt(conf * (1 - conf) / n)
    assert np.all(cover >= conf - 3 * se)
    v = al.verification
    assert v.first_order_max <= 1 and np.all(v.coverage >= conf - 3 * v.coverage_se)
    assert "Monte Carlo" in al.summary()


def test_worst_case_verification_reports_the_exact_worst_case(puma, named):
    al = A.allocate(puma, named, S)
    v = al.verification
    assert v.first_order_max <= 1
    ex = kin.exact_worst_case(puma, named[v.poses], al.tolerances, method="optimize")
    np.testing.assert_allclose(v.exact, ex.global_error, rtol=1e-9)
    # the exact worst case stays within a few percent of first order at 0.01 deg tolerances
    assert np.all(np.abs(v.exact_ratio - 1) < 0.05)
    text = al.summary()
    assert "optimistic" in text or "pessimistic" in text


# -- Pareto and grades ------------------------------------------------------------------------------------------


def test_pareto_costs_fall_with_the_spec(puma, named, tmp_path):
    fixed = {"theta": math.radians(0.005)}
    smallest = _fo(puma, named, kin.Tolerances(theta=math.radians(0.005))).max()
    specs = [0.5 * smallest, 0.3e-3, 0.5e-3, 1e-3]
    par = A.pareto(puma, named, specs, fixed=fixed)
    assert np.isnan(par.cost[0]) and par.smallest == pytest.approx(smallest)
    c = par.cost[1:]
    assert np.all(np.diff(c) < 0) and np.all(c <= par.baseline_cost[1:])
    one = A.allocate(puma, named, 0.5e-3, fixed=fixed, verify=False)
    assert par.cost[2] == pytest.approx(one.cost, rel=1e-7)
    fig = par.figure(tmp_path / "p.png", mark=0.5e-3)
    assert (tmp_path / "p.png").stat().st_size > 10_000
    fig.clf()


def test_grades_meet_the_spec_and_report_the_extra_cost(puma, sample):
    al = A.allocate(puma, sample[:10], S, verify=False)
    grades = {"a": np.array([5, 10, 20, 40, 80]) * 1e-6, "d": np.array([5, 10, 20, 40, 80]) * 1e-6,
              "alpha": np.radians([0.001, 0.002, 0.005, 0.01, 0.02]), "theta": np.radians([0.001, 0.002, 0.005, 0.01, 0.02])}
    gr = A.round_to_grades(al, grades)
    assert _fo(puma, sample[:10], gr.tolerances).max() <= S
    t = gr.tolerances
    for kind in ("a", "d", "alpha"):
        assert np.all(np.isin(np.round(getattr(t, kind), 15), np.round(grades[kind], 15)))
    assert gr.extra_cost >= 0 and gr.cost >= al.cost * (1 - 1e-9)
    # per-link grades (as IT grades by nominal size) and grade costs
    it = np.array([[8, 30, 8, 8, 8, 8], [12, 46, 12, 12, 12, 12], [20, 72, 20, 20, 20, 20]]) * 1e-6
    gr2 = A.round_to_grades(al, {"a": it}, grade_costs={"a": [3.0, 2.0, 1.0]})
    assert _fo(puma, sample[:10], gr2.tolerances).max() <= S
    assert "rounding" in gr2.summary()


# -- bad input -----------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kwargs, message", [
    (dict(spec=0.0), "spec: expected a positive"),
    (dict(spec=float("nan")), "spec: expected a positive"),
    (dict(method="robust"), "method: expected one of"),
    (dict(confidence=1.5), "confidence"),
    (dict(weights={"theta": -1.0}), "weights: must be >= 0"),
    (dict(weights={"q7": 1.0}), "parameter 'q7'"),
    (dict(bounds={"a": (2e-5, 1e-5)}), "min .* exceeds max"),
    (dict(bounds={"a": 3}), r"bounds\['a'\]: expected \(min, max\)"),
    (dict(bounds={"d2": (0, 0)}), "max of d2 must be > 0"),
    (dict(bounds={"d": (-1e-5, 1e-4)}), "tolerances are >= 0"),
    (dict(fixed={"a": -1e-5}), "fixed: tolerances are >= 0"),
    (dict(fixed={"theta9": 1e-5}), "parameter 'theta9'"),
    (dict(cost="quadratic"), "cost: expected one of"),
    (dict(cost=("power", -1)), "positive number"),
    (dict(cost=lambda x: x**0.5), "DCP"),
    (dict(reference=kin.Tolerances()), "nothing to allocate"),
    (dict(orientation_spec=-1.0), "orientation_spec"),
])
def test_bad_inputs_raise_clear_errors(puma, named, kwargs, message):
    args = dict(spec=S)
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        A.allocate(puma, named, args.pop("spec"), verify=False, **args)


def test_no_parameter_with_an_effect_is_an_error(planar):
    # α2 rotates about the x2 axis, which passes through the tool point of planar2
    with pytest.raises(ValueError, match="no uncertain parameter has a first-order effect.*α2"):
        A.allocate(planar, np.radians([30, 60]), S, reference=kin.Tolerances(alpha=[0, 1e-4]))


def test_import_kin_does_not_import_cvxpy():
    code = "import sys, kin; print('cvxpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# -- CLI ------------------------------------------------------------------------------------------------------------


def armtol(*args):
    """The command as a user runs it (a subprocess, like a shell)."""
    return subprocess.run([sys.executable, "-m", "armtol", *args], capture_output=True, text=True)


def main(capsys, *args):
    """The command in-process (faster): exit status, stdout, stderr."""
    from armtol.cli import main as cli_main

    try:
        code = cli_main(list(args))
    except SystemExit as exc:  # argparse usage errors
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


PUMA = ["--robot", "puma560", "--convention", "standard", "--tool-mm", "0", "0", "100"]


def test_cli_writes_the_report_folder(puma, named, tmp_path):
    out = tmp_path / "rep"
    proc = armtol("allocate", *PUMA, "--spec-mm", "0.5", "--out", str(out), "--pareto", "0.3", "1.0", "4", "--json")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    al = A.allocate(puma, named, S, verify=False)
    assert summary["cost"] == pytest.approx(al.cost, rel=1e-6)
    assert summary["saving"] == pytest.approx(al.saving, rel=1e-5)
    md = (out / "report.md").read_text(encoding="utf-8").splitlines()
    assert md[0].startswith("# Tolerance allocation") and md[2].startswith("To meet 0.5 mm over the named poses")
    assert "against uniform scaling" in md[2]
    rows = (out / "allocation.csv").read_text().splitlines()
    assert rows[0].startswith("link,dalpha_deg,da_mm,dtheta_deg,dd_mm") and len(rows) == 7
    np.testing.assert_allclose([float(r.split(",")[2]) for r in rows[1:]], al.tolerances.a * 1e3, rtol=1e-6)
    for name in ("poses.csv", "pareto.png", "pareto.csv", "summary.json"):
        assert (out / name).exists()
    assert len((out / "pareto.csv").read_text().splitlines()) == 5


def test_cli_poses_file_workspace_and_statistical(tmp_path, capsys):
    f = tmp_path / "poses.csv"
    f.write_text("q1,q2\n0,0\n30,60\n-50,100\n", encoding="utf-8")
    code, out, err = main(capsys, "allocate", "--robot", "planar2", "--poses", str(f), "--spec-mm", "0.3", "--out",
                          str(tmp_path / "a"), "--fixed-dtheta-deg", "0.002", "--bounds-a-mm", "0.01", "0.2",
                          "--weight", "d=2", "--json")
    assert code == 0, err
    s = json.loads(out)
    assert s["poses"] == 3 and s["tolerances"]["theta_deg"] == pytest.approx([0.002, 0.002])
    assert all(0.01 - 1e-9 <= v <= 0.2 + 1e-9 for v in s["tolerances"]["a_mm"])
    code, out, err = main(capsys, "allocate", *PUMA, "--workspace", "8", "--method", "statistical", "--samples", "2000",
                          "--spec-mm", "0.5", "--out", str(tmp_path / "b"))
    assert code == 0, err
    assert "Monte Carlo" in out


def test_cli_refuses_to_overwrite_without_force(tmp_path, capsys):
    out = tmp_path / "rep"
    out.mkdir()
    (out / "report.md").write_text("an earlier report\n", encoding="utf-8")
    proc = armtol("allocate", "--robot", "planar2", "--spec-mm", "0.5", "--out", str(out))
    assert proc.returncode == 2 and "--force" in proc.stderr and "Traceback" not in proc.stderr
    assert proc.stderr.startswith("armtol allocate: error: --out")
    assert (out / "report.md").read_text(encoding="utf-8") == "an earlier report\n"
    assert sorted(p.name for p in out.iterdir()) == ["report.md"]
    code, _, err = main(capsys, "allocate", "--robot", "planar2", "--spec-mm", "0.5", "--out", str(out), "--force")
    assert code == 0, err
    assert (out / "report.md").read_text(encoding="utf-8").startswith("# Tolerance allocation")


@pytest.mark.parametrize("args, message", [
    (["--spec-mm", "0"], "--spec-mm: expected a positive"),
    (["--spec-mm", "0.001", "--fixed-dtheta-deg", "0.05"], "smallest achievable"),
    (["--spec-mm", "0.5", "--bounds-a-mm", "0.2", "0.1"], "--bounds-a-mm: expected 0 <= MIN <= MAX"),
    (["--spec-mm", "0.5", "--fixed-dtheta-deg", "0.01", "0.01", "0.01"], "--fixed-dtheta-deg: expected 1 value or 2"),
    (["--spec-mm", "0.5", "--weight", "theta"], "--weight 'theta'"),
    (["--spec-mm", "0.5", "--weight", "q9=1"], "parameter 'q9'"),
    (["--spec-mm", "0.5", "--poses", "nosuchfile.csv"], "--poses: 'nosuchfile.csv' is neither"),
    (["--spec-mm", "0.5", "--workspace", "0"], "--workspace: expected"),
    (["--spec-mm", "0.5", "--pareto", "1", "0.5", "3"], "--pareto: expected"),
    (["--spec-mm", "0.5", "--confidence", "1.2"], "--confidence"),
    (["--spec-mm", "0.5", "--cost", "reciprocal", "--cost-param", "2"], "--cost-param"),
    (["--spec-mm", "0.5", "--ref-a-mm", "-1"], "--ref-a-mm"),
])
def test_cli_bad_inputs_exit_2_without_traceback_and_write_nothing(tmp_path, capsys, args, message):
    out = tmp_path / "rep"
    code, _, err = main(capsys, "allocate", "--robot", "planar2", *args, "--out", str(out))
    assert code == 2, err
    assert err.startswith("armtol allocate: error:")
    assert message in err
    assert not out.exists()


def test_cli_bad_poses_file_and_usage_errors(tmp_path, capsys):
    f = tmp_path / "p.csv"
    f.write_text("0,0\n1,2,3\n", encoding="utf-8")
    code, _, err = main(capsys, "allocate", "--robot", "planar2", "--poses", str(f), "--spec-mm", "0.5", "--out",
                        str(tmp_path / "o"))
    assert code == 2 and "line 2 has 3 values, expected 2" in err
    code, _, err = main(capsys, "allocate", "--robot", "planar2", "--out", str(tmp_path / "o"))
    assert code == 2 and "--spec-mm" in err  # required
    code, _, err = main(capsys, "allocate", "--spec-mm", "x", "--out", str(tmp_path / "o"))
    assert code == 2 and "--spec-mm" in err
    assert not (tmp_path / "o").exists()


def test_cli_grades(tmp_path, capsys):
    out = tmp_path / "g"
    code, stdout, err = main(capsys, "allocate", "--robot", "planar2", "--spec-mm", "0.3", "--out", str(out),
                             "--grades-a-mm", "0.01", "0.02", "0.05", "--grades-theta-deg", "0.001", "0.002", "0.005",
                             "--json")
    assert code == 0, err
    g = json.loads(stdout)["graded"]
    assert set(np.round(g["tolerances"]["a_mm"], 9)) <= {0.01, 0.02, 0.05}
    assert set(np.round(g["tolerances"]["theta_deg"], 9)) <= {0.001, 0.002, 0.005}
    assert g["extra_cost"] >= 0
    robot = kin.load_robot("planar2")
    tol = kin.Tolerances.from_mm_deg(**{k[:-3] if k.endswith("_mm") else k[:-4]: v for k, v in g["tolerances"].items()})
    assert _fo(robot, np.array(list(robot.named_poses.values())), tol).max() <= 0.3e-3 * (1 + 1e-9)
    assert "## Rounded to the available grades" in (out / "report.md").read_text(encoding="utf-8")
    code, _, err = main(capsys, "allocate", "--robot", "planar2", "--spec-mm", "0.3", "--out", str(tmp_path / "h"),
                        "--grades-theta-deg", "0", "0.1")
    assert code == 2 and "--grades-theta-deg" in err and not (tmp_path / "h").exists()
