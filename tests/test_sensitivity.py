"""kin.sensitivity: Sobol against the first-order linear shares and against SALib itself, interactions
at large tolerances, Morris against Sobol, groups, several poses, figures and the CLI."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import kin
from kin import sensitivity as S
from kin import workspace as W

Q = np.radians([10, -40, 120, 15, 30, -20])
SMALL = kin.Tolerances.from_mm_deg(a=0.05, d=0.05, alpha=0.01, theta=0.01)
LARGE = kin.Tolerances.from_mm_deg(a=1.0, d=1.0, alpha=1.0, theta=1.0)


@pytest.fixture(scope="module")
def puma():
    return kin.puma560()


def test_names_follow_the_table_and_leave_fixed_parameters_out(puma):
    tol = kin.Tolerances.from_mm_deg(a=0.05, theta=[0.01, 0, 0.01, 0, 0, 0])
    r = S.sobol(puma, Q, tol, "x", n=64)
    assert r.names == ["a1", "theta1", "a2", "a3", "theta3", "a4", "a5", "a6"]
    assert r.S1.shape == r.ST.shape == r.S1_conf.shape == r.ST_conf.shape == (8,)
    assert S.linear_shares(puma, Q, tol, "x").names == r.names
    assert S.parameter_labels(puma)[:5] == ["alpha1", "a1", "theta1", "d1", "alpha2"]


@pytest.mark.parametrize("output", ["x", "y", "z"])
def test_sobol_agrees_with_linear_shares_at_small_tolerances(puma, output):
    r = S.sobol(puma, Q, SMALL, output, n=4096, seed=1)
    ls = S.linear_shares(puma, Q, SMALL, output)
    tol1 = np.maximum(r.S1_conf, 0.02)
    tolT = np.maximum(r.ST_conf, 0.02)
    assert np.all(np.abs(r.S1 - ls.shares) <= tol1)
    assert np.all(np.abs(r.ST - ls.shares) <= tolT)
    assert r.S1.sum() == pytest.approx(1.0, abs=0.03)
    # no interactions to first order: ST = S1 (the same estimator noise enters both)
    assert np.abs(r.ST - r.S1).max() < 0.01
    assert r.ranking()[:3] == ls.ranking()[:3]
    assert ls.shares.sum() == pytest.approx(1.0)


def test_interactions_of_the_norm_and_at_large_tolerances(puma):
    """|e_p| is not additive at any scale (the length of a linear function of δ): ΣS1 ≈ 0.06 and
    ΣST ≈ 2.2 at the README's tolerances; at 1 mm / 1° the angular tolerances dominate, ΣS1 ≈ 0.23 and
    ΣST ≈ 1.8. The components x, y, z stay additive even at 1 mm / 1° (ΣST - ΣS1 < 0.01): the
    kinematics' own second-order terms are ~1e-3 of the variance there."""
    small = S.sobol(puma, Q, SMALL, "norm", n=2048, seed=2)
    large = S.sobol(puma, Q, LARGE, "norm", n=2048, seed=2)
    for r in (small, large):
        assert r.ST.sum() - r.S1.sum() > 1.0
        top = np.argsort(-r.ST)[:5]
        assert np.all(r.ST[top] > r.S1[top] + r.ST_conf[top])
    assert small.S1.sum() < 0.15 and 0.15 < large.S1.sum() < 0.35
    x = S.sobol(puma, Q, LARGE, "x", n=2048, seed=2)
    assert abs(x.ST.sum() - x.S1.sum()) < 0.01
    assert x.ranking()[:3] == S.linear_shares(puma, Q, LARGE, "x").ranking()[:3] == ["theta2", "theta1", "theta3"]


@pytest.mark.parametrize("output, tol, k", [("x", SMALL, 5), ("norm", SMALL, 2), ("norm", LARGE, 2)])
def test_morris_ranks_the_top_parameters_as_sobol(puma, output, tol, k):
    m = S.morris(puma, Q, tol, output, trajectories=200, seed=3)
    r = S.sobol(puma, Q, tol, output, n=2048, seed=3)
    assert set(m.ranking()[:k]) == set(r.ranking()[:k])  # the top k, as sets (close values may swap)
    assert m.mu_star.shape == m.sigma.shape == (24,)


def test_vectorised_design_and_estimators_equal_salib(puma):
    from SALib.analyze import sobol as salib_analyze
    from SALib.sample import sobol as salib_sample

    for groups in (None, "link"):
        for second in (False, True):
            pb = S._problem(puma, Q, SMALL, "norm", "uniform", 3.0, groups)
            problem = pb.salib()
            X = S._saltelli_sample(problem, 64, second, 5)
            np.testing.assert_array_equal(X, salib_sample.sample(problem, 64, calc_second_order=second, seed=5))
            Y = S._evaluate(pb, X)[:, 0]
            ours = S._sobol_indices(len(pb.factor_names()), Y, 100, 0.95, 9, second)
            ref = salib_analyze.analyze(problem, Y, calc_second_order=second, num_resamples=100, seed=9)
            keys = ("S1", "ST", "S1_conf", "ST_conf") + (("S2", "S2_conf") if second else ())
            for key, value in zip(keys, ours, strict=False):
                np.testing.assert_allclose(value, np.asarray(ref[key]), rtol=1e-10, atol=1e-12, err_msg=key)


def test_groups_by_kind_and_by_link(puma):
    kind = S.sobol(puma, Q, SMALL, "z", n=2048, groups="kind")
    assert kind.names == ["alpha", "a", "theta", "d"]
    ls = S.linear_shares(puma, Q, SMALL, "z", groups="kind")
    assert ls.names == kind.names and ls.shares.sum() == pytest.approx(1.0)
    np.testing.assert_allclose(kind.S1, ls.shares, atol=0.03)
    link = S.sobol(puma, Q, SMALL, "z", n=1024, groups="link")
    assert link.names == [f"link{i}" for i in range(1, 7)]
    full = S.linear_shares(puma, Q, SMALL, "z")
    grouped = S.linear_shares(puma, Q, SMALL, "z", groups="link")
    np.testing.assert_allclose(grouped.shares, full.shares.reshape(6, 4).sum(1))


def test_several_poses_give_per_pose_indices_and_their_mean(puma):
    q = W.sample(puma, 4, seed=1)
    r = S.sobol(puma, q, SMALL, "y", n=512)
    assert r.S1.shape == r.ST.shape == (4, 24) and r.per_pose
    np.testing.assert_allclose(r.S1_mean, r.S1.mean(0))
    for j in range(4):
        one = S.sobol(puma, q[j], SMALL, "y", n=512)
        np.testing.assert_allclose(r.S1[j], one.S1, rtol=1e-10, atol=1e-12)
    ls = S.linear_shares(puma, q, SMALL, "y")
    assert ls.shares.shape == (4, 24)
    m = S.morris(puma, q, SMALL, "y", trajectories=10)
    assert m.mu_star.shape == (4, 24)
    assert "mean over 4 poses" in r.table()


def test_orientation_output_and_normal_deviations(puma):
    r = S.sobol(puma, Q, SMALL, "orientation", n=512, distribution="normal")
    ls = S.linear_shares(puma, Q, SMALL, "orientation", distribution="normal")
    # a, d do not turn the tool: no share, no index
    lin = dict(zip(ls.names, ls.shares, strict=True))
    assert lin["a2"] == pytest.approx(0.0, abs=1e-20) and lin["d3"] == pytest.approx(0.0, abs=1e-20)
    idx = dict(zip(r.names, r.ST, strict=True))
    assert abs(idx["a2"]) < 1e-6 and idx["alpha1"] > 0.05


def test_figures(puma, tmp_path):
    r = S.sobol(puma, Q, SMALL, "x", n=256)
    assert S.plot_indices(r, tmp_path / "bars.png").stat().st_size > 10_000
    many = S.sobol(puma, W.sample(puma, 3), SMALL, "x", n=256)
    assert S.plot_heatmap(many, tmp_path / "heat.png").stat().st_size > 5_000
    with pytest.raises(ValueError, match="several poses"):
        S.plot_heatmap(r, tmp_path / "x.png")


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"n": 100}, "power of two"),
        ({"n": 1}, "n: expected"),
        ({"output": "speed"}, "output"),
        ({"groups": "joint"}, "groups"),
        ({"distribution": "beta"}, "distribution"),
    ],
)
def test_bad_arguments(puma, kwargs, match):
    with pytest.raises(ValueError, match=match):
        S.sobol(puma, Q, SMALL, **kwargs)


def test_zero_tolerances_and_bad_q(puma):
    with pytest.raises(ValueError, match="every tolerance is zero"):
        S.sobol(puma, Q, kin.Tolerances(), n=64)
    with pytest.raises(ValueError, match="shape"):
        S.linear_shares(puma, np.zeros(5), SMALL)


# -- armtol sensitivity --------------------------------------------------------------------------------


def armtol(*args, check=True):
    proc = subprocess.run([sys.executable, "-m", "armtol", *args], capture_output=True, text=True, timeout=300)
    if check and proc.returncode != 0:
        raise AssertionError(f"armtol {' '.join(args)} failed ({proc.returncode}):\n{proc.stderr}")
    return proc


TOL_ARGS = ["--da-mm", "0.05", "--dd-mm", "0.05", "--dalpha-deg", "0.01", "--dtheta-deg", "0.01"]


def test_cli_sensitivity(tmp_path):
    out = tmp_path / "s"
    proc = armtol("sensitivity", "--q-deg", "10", "-40", "120", "15", "30", "-20", *TOL_ARGS, "--output", "x",
                  "--n", "512", "--out", str(out))
    assert "Sobol indices of x" in proc.stdout and "Morris" in proc.stdout
    s = json.loads((out / "summary.json").read_text())
    r = S.sobol(kin.puma560(), Q, SMALL, "x", n=512)
    np.testing.assert_allclose(s["sobol"]["ST"], r.ST, rtol=1e-12)
    assert (out / "figures" / "sobol.png").exists()
    assert (out / "report.md").read_text().splitlines()[2].startswith("Sobol's total indices rank")
    again = armtol("sensitivity", *TOL_ARGS, "--out", str(out), check=False)
    assert again.returncode == 2 and "--force" in again.stderr
    armtol("sensitivity", "--workspace", "3", *TOL_ARGS, "--method", "sobol", "--n", "128", "--groups", "kind",
           "--out", str(tmp_path / "w"))
    assert (tmp_path / "w" / "figures" / "heatmap.png").exists()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--n", "1000", *TOL_ARGS], "--n: expected a power of two"),
        (["--workspace", "0", *TOL_ARGS], "--workspace"),
        (["--workspace", "3", "--pose", "qz", *TOL_ARGS], "not both"),
        ([], "all zero"),
    ],
)
def test_cli_sensitivity_bad_inputs(tmp_path, args, message):
    proc = armtol("sensitivity", *args, "--out", str(tmp_path / "x"), check=False)
    assert proc.returncode == 2 and message in proc.stderr and "Traceback" not in proc.stderr


def test_sensitivity_page_is_current():
    from pathlib import Path

    from doe.sensitivity_comparison import tables

    page = (Path(__file__).resolve().parents[1] / "docs" / "sensitivity.md").read_text(encoding="utf-8")
    assert tables() in page
