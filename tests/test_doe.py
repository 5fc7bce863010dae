"""Designs, factorial analysis (against statsmodels), Lenth, and experiments on kin models."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

import doe
import kin
from doe import experiments as E


def test_full_factorial_yates_order():
    for k in range(1, 7):
        D = doe.full_factorial(k)
        assert D.shape == (2**k, k)
        for j in range(k):
            period = 2 ** (j + 1)
            want = np.where((np.arange(2**k) % period) < period // 2, -1.0, 1.0)
            np.testing.assert_array_equal(D[:, j], want)
        np.testing.assert_array_equal(D.T @ D, 2**k * np.eye(k))  # orthogonal and balanced


def test_fractional_half_fraction_resolution_iv():
    ff = doe.fractional_factorial("a b c abc")
    D = ff.design
    assert D.shape == (8, 4)
    np.testing.assert_array_equal(D[:, 3], D[:, 0] * D[:, 1] * D[:, 2])
    np.testing.assert_array_equal(D[:, :3], doe.full_factorial(3))
    assert ff.words == ("abcd",) and ff.resolution == 4
    al = ff.aliases()
    assert al["a"] == ["bcd"] and al["ab"] == ["cd"]
    np.testing.assert_array_equal(np.asarray(ff), D)


def test_fractional_quarter_fraction_resolution_iii_and_signs():
    ff = doe.fractional_factorial("a b c ab -ac")
    D = ff.design
    np.testing.assert_array_equal(D[:, 3], D[:, 0] * D[:, 1])
    np.testing.assert_array_equal(D[:, 4], -D[:, 0] * D[:, 2])
    assert set(ff.words) == {"abd", "-ace", "-bcde"}
    assert ff.resolution == 3
    # verify every defining word is the identity column (up to its sign)
    idx = {c: i for i, c in enumerate(ff.letters)}
    for w in ff.words:
        sign = -1 if w.startswith("-") else 1
        prod = np.prod(D[:, [idx[c] for c in w.lstrip("-")]], axis=1)
        np.testing.assert_array_equal(prod, sign * np.ones(len(D)))


def test_plackett_burman_for_all_24_tolerances():
    D = doe.plackett_burman(24)
    assert D.shape == (28, 24)
    np.testing.assert_array_equal(D.T @ D, 28 * np.eye(24))
    assert set(np.unique(D)) == {-1.0, 1.0}


def test_center_points_replicates_decode():
    D = doe.add_center_points(doe.full_factorial(2), 3)
    assert D.shape == (7, 2) and np.all(D[4:] == 0)
    assert doe.replicate(doe.full_factorial(2), 2).shape == (8, 2)
    X = doe.decode(doe.full_factorial(2), [0.063, -0.005], [0.127, 0.0025])
    np.testing.assert_allclose(X[:, 0], [0.063, 0.127, 0.063, 0.127])
    np.testing.assert_allclose(doe.encode(X, [0.063, -0.005], [0.127, 0.0025]), doe.full_factorial(2))


def _random_replicated(seed, k=3, reps=3, center=0):
    rng = np.random.default_rng(seed)
    D = doe.add_center_points(doe.replicate(doe.full_factorial(k), reps), center)
    beta = rng.normal(0, 1, 1 + k + k * (k - 1) // 2)
    y = doe.analysis.model_matrix(D, doe.analysis.model_terms([f"x{i}" for i in range(k)], "interactions")) @ beta
    return D, y + rng.normal(0, 0.3, len(D))


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
@pytest.mark.parametrize("center", [0, 3])
def test_fit_matches_statsmodels_ols(seed, center):
    import statsmodels.api as sm

    D, y = _random_replicated(seed, center=center)
    names = ["a", "b", "c"]
    f = doe.fit(D, y, names, "interactions")
    X = doe.analysis.model_matrix(D, f.term_index)
    ols = sm.OLS(y, X).fit()
    np.testing.assert_allclose(f.coefficients, ols.params, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(f.se, ols.bse, rtol=1e-10)
    np.testing.assert_allclose(f.t_values, np.abs(ols.tvalues), rtol=1e-10)
    np.testing.assert_allclose(f.p_values, ols.pvalues, rtol=1e-8)
    np.testing.assert_allclose(f.confidence_intervals(0.05), ols.conf_int(0.05), rtol=1e-10)
    np.testing.assert_allclose(f.confidence_intervals(0.01), ols.conf_int(0.01), rtol=1e-10)
    assert f.dof == int(ols.df_resid) and f.s2 == pytest.approx(ols.scale)
    assert f.r2 == pytest.approx(ols.rsquared)
    assert f.t_crit(0.05) == pytest.approx(stats.t.ppf(0.975, f.dof))
    assert f.terms == ["mean", "a", "b", "c", "a:b", "a:c", "b:c"]
    np.testing.assert_allclose(f.effects[1:], 2 * f.coefficients[1:])
    assert np.isnan(f.effects[0])


def test_anova_matches_statsmodels_type1():
    import pandas as pd
    import statsmodels.formula.api as smf
    from statsmodels.stats.anova import anova_lm

    D, y = _random_replicated(7)
    f = doe.fit(D, y, ["a", "b", "c"], "interactions")
    df = pd.DataFrame(D, columns=["a", "b", "c"]).assign(y=y)
    ref = anova_lm(smf.ols("y ~ a + b + c + a:b + a:c + b:c", df).fit(), typ=1)
    an = f.anova()
    np.testing.assert_allclose(an.ss, ref["sum_sq"].values[:-1], rtol=1e-9)
    np.testing.assert_allclose(an.f, ref["F"].values[:-1], rtol=1e-9)
    np.testing.assert_allclose(an.p, ref["PR(>F)"].values[:-1], rtol=1e-7)
    assert an.residual_ss == pytest.approx(ref["sum_sq"].values[-1])
    total = an.ss.sum() + an.residual_ss
    assert an.share.sum() + an.residual_ss / total == pytest.approx(1.0)
    # orthogonal design: SS of a term is n * a_i^2
    np.testing.assert_allclose(an.ss, len(y) * f.coefficients[1:] ** 2, rtol=1e-9)


def test_seed_table5_as_printed_reproduces_table6_on_the_right_labels():
    f = doe.fit(doe.full_factorial(3), E.SEED_TABLE5_Y, E.SEED_NAMES, "interactions")
    c = dict(zip(f.terms, f.coefficients, strict=True))
    assert c["mean"] == pytest.approx(0.0110539, abs=5e-8)
    assert c["a"] == pytest.approx(0.00608, abs=5e-8)
    assert c["d"] == pytest.approx(0.00608, abs=5e-8)
    assert c["a:d"] == pytest.approx(0.0090441, abs=5e-8)
    for t in ("alpha", "alpha:a", "alpha:d"):
        assert abs(c[t]) < 1e-15
    # one residual degree of freedom, and it is round-off: no t-test is offered
    assert f.dof == 1 and not f.has_error_estimate
    assert "round-off" in f.error_estimate
    assert np.all(f.t_values[[0, 2, 3, 6]] > 1e6) and not f.significant().any()  # round-off "t-values"
    assert np.all(np.isnan(f.confidence_intervals()))
    assert "NO ERROR ESTIMATE" in f.summary() and "t_crit" not in f.summary()


def test_saturated_fit_says_no_dof():
    f = doe.fit(doe.full_factorial(3), E.SEED_TABLE5_Y, E.SEED_NAMES, "full")
    assert f.dof == 0 and "ν = 0" in f.error_estimate and np.isnan(f.t_crit())


def test_lenth_hand_example():
    c = np.array([10.0, -8.0, 1.0, -0.5, 0.3, 0.2, -0.1])
    ln = doe.lenth(c)
    # s0 = 1.5 * 0.5 = 0.75; keep |c| < 1.875 -> {1, .5, .3, .2, .1}, median .3; PSE = .45
    assert ln.pse == pytest.approx(0.45)
    assert ln.dof == pytest.approx(7 / 3)
    assert ln.me / ln.pse == pytest.approx(3.76, abs=0.005)
    assert ln.sme / ln.pse == pytest.approx(9.01, abs=0.01)
    assert ln.active == ["c0", "c1"]
    ln15 = doe.lenth(np.r_[c, np.zeros(8) + 0.2])
    assert ln15.me / ln15.pse == pytest.approx(2.57, abs=0.005)
    assert ln15.sme / ln15.pse == pytest.approx(5.22, abs=0.01)


def test_reduced_model_and_half_normal():
    rng = np.random.default_rng(3)
    D = doe.replicate(doe.full_factorial(3), 2)
    y = 5 + 2 * D[:, 0] - 1.5 * D[:, 2] + rng.normal(0, 0.05, len(D))
    f = doe.fit(D, y, ["a", "b", "c"])
    r = f.reduced()
    assert r.terms == ["mean", "a", "c"]
    assert r.reduced(["b"]).terms == ["mean", "b"]
    names, e, z = f.half_normal()
    assert names[-2:] == ["c", "a"] and np.all(np.diff(e) >= 0) and np.all(np.diff(z) > 0)
    with pytest.raises(ValueError, match="unknown factor"):
        f.reduced(["zeta"])


def test_curvature_from_center_points():
    rng = np.random.default_rng(4)
    D = doe.add_center_points(doe.full_factorial(2), 4)
    y = 1 + D[:, 0] + 0.5 * (D[:, 0] ** 2 + D[:, 1] ** 2) + rng.normal(0, 0.01, len(D))
    cur = doe.fit(D, y, ["a", "b"]).curvature()
    assert cur.difference == pytest.approx(1.0, abs=0.03) and cur.p < 1e-4
    assert doe.fit(doe.full_factorial(2), y[:4], ["a", "b"]).curvature() is None


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: doe.fit(np.ones(8), np.ones(8)), r"design: expected a \(runs, factors\) array"),
        (lambda: doe.fit(doe.full_factorial(3), np.ones(7)), "y: expected 8 responses"),
        (lambda: doe.fit(doe.full_factorial(3), np.r_[np.ones(7), np.nan]), r"y\[7\]: responses must be finite"),
        (lambda: doe.fit(doe.full_factorial(3), np.ones(8), ["a", "a", "d"]), "duplicate factor names"),
        (lambda: doe.fit(doe.full_factorial(3), np.ones(8), ["a", "d"]), "expected 3 factor names"),
        (lambda: doe.fit(doe.full_factorial(3), np.ones(8), ["a", "b:c", "d"]), "not usable factor names"),
        (lambda: doe.fit(doe.full_factorial(2)[:3], np.ones(3), model="interactions"), "3 runs cannot fit"),
        (lambda: doe.fit(doe.full_factorial(3), np.ones(8), model="cubic"), "model: expected one of"),
        (lambda: doe.fit(doe.full_factorial(3) * 2, np.ones(8)), "coded levels must lie in"),
        (lambda: doe.fit(doe.full_factorial(3), np.ones(8)).t_crit(1.5), "alpha: expected a risk"),
        (lambda: doe.full_factorial(0), "k: expected an integer"),
        (lambda: doe.fractional_factorial("a b c abz"), "not base factors"),
        (lambda: doe.fractional_factorial(""), "generator: expected"),
        (lambda: doe.lenth([1.0]), "at least 2 effects"),
    ],
)
def test_bad_doe_inputs_are_clear_errors(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_aliased_model_terms_are_rejected():
    ff = doe.fractional_factorial("a b c d abc")  # 16 runs, resolution IV: ab = ce
    assert ff.resolution == 4
    with pytest.raises(ValueError, match="aliased"):
        doe.fit(ff.design, np.arange(16.0), list("abcde"), "interactions")
    five = doe.fractional_factorial("a b c d abcd")  # resolution V: the interaction model fits
    assert five.resolution == 5
    assert doe.fit(five.design, np.arange(16.0), list("abcde"), "interactions").dof == 0


# -- experiments on kin models -------------------------------------------------------------------------


def test_seed_link1_study_is_a_squared_plus_d_squared():
    ex = E.seed_link1_study()
    a, d = ex.levels[:, 1], ex.levels[:, 2]
    np.testing.assert_allclose(ex.y, a**2 + d**2, rtol=1e-12)
    # the seed's printed values, with runs 3-6 read as 0.020098 (its misprint corrected)
    corrected = E.SEED_TABLE5_Y.copy()
    corrected[2:6] = 0.020098
    np.testing.assert_allclose(ex.y, corrected, rtol=1e-12)
    f = ex.fit()
    c = dict(zip(f.terms, f.coefficients, strict=True))
    assert c["a"] == pytest.approx(0.00608) and c["d"] == pytest.approx(0.00608)
    assert abs(c["a:d"]) < 1e-15 and abs(c["alpha"]) < 1e-15  # no interaction, no α effect at frame 1
    assert f.deterministic and not f.has_error_estimate


def test_tolerance_runs_equal_independent_worst_case_calls(puma):
    q = np.radians([[10, -40, 120, 15, 30, -20], [0, -90, 90, 0, 0, 0]])
    ex = E.whole_arm_tolerance_study(puma, q)
    for r in (0, 5, 15):
        lv = dict(zip(ex.names, ex.levels[r], strict=True))
        tol = kin.Tolerances.from_mm_deg(a=lv["a"], d=lv["d"], alpha=lv["alpha"], theta=lv["theta"])
        ax = kin.worst_case(puma, q, tol).axis  # (2, 3)
        assert ex.y[r] == pytest.approx(np.sqrt((ax.max(0) ** 2).sum()) * 1e3, rel=1e-12)
    rep = E.whole_arm_tolerance_study(puma, q, mode="repeatability")
    f = rep.fit("full")
    c = dict(zip(f.terms, f.coefficients, strict=True))
    assert all(abs(c[t]) < 1e-12 for t in ("a", "d", "alpha")) and c["theta"] > 0


def test_deviation_levels_at_the_tool_are_exact_kinematics(puma):
    q = np.radians([10, -40, 120, 15, 30, -20])
    ex = E.seed_arm_study(puma, q)
    lv = ex.levels[3]
    delta = np.zeros((6, 4))
    delta[:, 0], delta[:, 1], delta[:, 3] = np.radians(lv[0]), lv[1] * 1e-3, lv[2] * 1e-3
    e = kin.fkine(puma, q, delta)[:3, 3] - kin.fkine(puma, q)[:3, 3]
    assert ex.y[3] == pytest.approx((e @ e) * 1e6, rel=1e-12)


def test_mean_aggregate_over_a_path(puma):
    from kin.trajectory import joint_path

    path = joint_path(np.radians([[0, -45, 120, 0, 30, 0], [40, -30, 100, 20, 10, 5]]), 10)
    f = [E.Factor("a", "a", 0.05, 0.1), E.Factor("t", "theta", 0.005, 0.01, links=(1, 2))]
    ex = E.tolerance_experiment(puma, path.q, f, aggregate="mean")
    tol = kin.Tolerances.from_mm_deg(a=0.1, theta=[0.01, 0.01, 0, 0, 0, 0])
    assert ex.y[-1] == pytest.approx(kin.worst_case(puma, path.q, tol).global_error.mean() * 1e3, rel=1e-12)


def test_screening_all_24_tolerances_with_plackett_burman(puma):
    q = np.radians([10, -40, 120, 15, 30, -20])
    factors = [E.Factor(f"{k}{i}", k, 0.0, 0.1 if k in "ad" else 0.01, links=(i,))
               for i in range(1, 7) for k in ("alpha", "a", "theta", "d")]
    ex = E.tolerance_experiment(puma, q, factors, design=doe.plackett_burman(24))
    f = ex.fit("linear")
    assert f.y.size == 28 and len(f.terms) == 25
    # independent ranking: e_g with each parameter alone at its high level
    alone = []
    for fac in factors:
        B = np.zeros((6, 4))
        B[fac.links[0] - 1, ("alpha", "a", "theta", "d").index(fac.kind)] = fac.high * fac.to_si
        alone.append(kin.worst_case(puma, q, kin.Tolerances.from_array(B)).global_error)
    alone, eff = np.array(alone), np.abs(f.effects[1:])
    # the wrist parameters that cannot move the tool point (it lies on their axes) screen out below
    # every parameter that moves it by 0.03 mm or more, despite the aliasing of PB main effects
    idle = alone < 1e-15
    assert {factors[i].name for i in np.flatnonzero(idle)} == {"theta4", "alpha5", "theta5", "alpha6", "theta6"}
    assert eff[idle].max() < eff[alone > 3e-5].min()
    assert stats.spearmanr(eff, alone).statistic > 0.7


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(factors=[E.Factor("a", "a", -0.1, 0.1)]), "must be >= 0"),
        (dict(factors=[E.Factor("a", "a", 0, 0.1), E.Factor("b", "a", 0, 0.1, (2,))]), "both set Δa of link 2"),
        (dict(factors=[E.Factor("a", "a", 0, 0.1, (7,))]), "link 7 does not exist"),
        (dict(factors=[E.Factor("a", "a", 0, 0.1)], frame=9), "frame: expected a link frame number"),
        (dict(factors=[E.Factor("a", "a", 0, 0.1)], levels="deviation", mode="repeatability"), "applies to tolerance"),
        (dict(factors=[E.Factor("a", "a", 0, 0.1)], response="e_x"), "response: expected"),
        (dict(factors=[]), "at least one Factor"),
        (dict(factors=[E.Factor("a", "a", 0, 0.1)], design=doe.full_factorial(2)), "2 columns for 1 factors"),
    ],
)
def test_bad_experiments_are_clear_errors(puma, kw, match):
    with pytest.raises(ValueError, match=match):
        E.tolerance_experiment(puma, np.zeros(6), **kw)


@pytest.mark.parametrize(
    "args, match",
    [(("x", "beta", 0, 1), "kind must be one of"), (("x", "a", 1, 1), "are equal"),
     (("x", "a", 0, float("nan")), "finite"), (("a:b", "a", 0, 1), "factor name")],
)
def test_bad_factors(args, match):
    with pytest.raises(ValueError, match=match):
        E.Factor(*args)


def test_report_folder(tmp_path):
    from doe.report import write_report

    ex = E.seed_link1_study()
    path = write_report(ex.fit(), tmp_path / "rep", ex, title="seed")
    text = path.read_text()
    assert text.startswith("# seed\n\n## Conclusion") and "a 50.0%" in text
    for name in ("design.csv", "fit.txt", "anova.txt"):
        assert (tmp_path / "rep" / name).stat().st_size > 0
    pngs = sorted((tmp_path / "rep" / "figures").glob("*.png"))
    assert len(pngs) == 6 and all(p.stat().st_size > 10_000 for p in pngs)
    rows = (tmp_path / "rep" / "design.csv").read_text().splitlines()
    assert rows[0].startswith("run,alpha_coded,alpha_deg,a_coded,a_mm") and len(rows) == 9
