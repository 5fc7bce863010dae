"""The seed's DOE (§7–8, Tables 5–10, eq. 20–21) checked number by number.

Run:  python -m doe.replication        (prints the Markdown tables of docs/paper-replication.md)

Every figure printed here is computed: the seed's printed values are constants below, armtol's
come from :mod:`doe` and :mod:`kin`.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

import kin

from . import experiments as E
from .analysis import fit
from .designs import full_factorial

# the seed's printed numbers
TABLE6 = {"mean": 0.0110539, "alpha": 4.65661e-10, "a": 0.00608, "d": 0.00608,
          "alpha:a": 4.80682e-10, "alpha:d": 2.103e-10, "a:d": 0.0090441}
TABLE9_T = {"mean": 164.781, "alpha": 0.06941, "a": 9063534.41, "d": 9063534.41,
            "alpha:a": 0.07165, "alpha:d": 0.03134, "a:d": 1348215.61}
SEED_S2_T = 3.6e-17      # eq. (18), used for the t-tests
SEED_S2_CI = 0.01805     # §8, used for the confidence intervals
SEED_CI_HALF = 12.706 * 0.0475   # §8.1: a_i ± 12.706 · 0.0475


def printed_table5_fit():
    return fit(full_factorial(3), E.SEED_TABLE5_Y, E.SEED_NAMES, "interactions")


def implied_si_from_table9() -> dict[str, float]:
    """S_i = |a_i| / t_i for each printed pair (Table 6 over Table 9)."""
    return {t: TABLE6[t] / TABLE9_T[t] for t in TABLE6}


def tables() -> str:
    out = []
    f = printed_table5_fit()
    coef = dict(zip(f.terms, f.coefficients, strict=True))
    out += ["### Table 6 from the printed Table 5", "",
            "| term | seed a_i | armtol a_i (printed Table 5) |", "|---|---|---|"]
    out += [f"| {t} | {TABLE6[t]:.7g} | {coef[t]:.7g} |" for t in f.terms]

    ex = E.seed_link1_study()
    out += ["", "### Table 5 recomputed from the kinematics (e_g² at link frame 1, mm²)", "",
            "| run | Δα [deg] | Δa [mm] | Δd [mm] | seed Y | armtol Y | Δa² + Δd² |", "|---|---|---|---|---|---|---|"]
    for r in range(8):
        al, a, d = ex.levels[r]
        out.append(f"| {r + 1} | {al:g} | {a:g} | {d:g} | {E.SEED_TABLE5_Y[r]:.7g} | {ex.y[r]:.7g} | {a * a + d * d:.7g} |")
    fk = ex.fit()
    ck = dict(zip(fk.terms, fk.coefficients, strict=True))
    out += ["", "| term | seed a_i | armtol a_i (kinematics) |", "|---|---|---|"]
    out += [f"| {t} | {TABLE6[t]:.7g} | {ck[t]:.7g} |" for t in fk.terms]

    si = implied_si_from_table9()
    si_from_s2 = math.sqrt(SEED_S2_T / 8)
    out += ["", "### Table 9: what the printed t-values imply", "",
            f"Eq. (18)–(19) give S² = {SEED_S2_T:g}, S_i = √(S²/8) = {si_from_s2:.4g}.", "",
            "| term | seed t_i | implied S_i = a_i / t_i | t_i with S_i from eq. (19) |", "|---|---|---|---|"]
    out += [f"| {t} | {TABLE9_T[t]:.7g} | {si[t]:.4g} | {abs(TABLE6[t]) / si_from_s2:.4g} |" for t in TABLE6]
    tcrit = stats.t.ppf(0.975, 1)
    out += ["", f"t(0.975, ν = 1) = {tcrit:.4f}. With S² = {SEED_S2_CI} (§8) S_i = {math.sqrt(SEED_S2_CI / 8):.4f} and "
            f"every interval a_i ± {SEED_CI_HALF:.4f} contains 0 (Table 10)."]

    arm = E.seed_arm_study()
    fa = arm.fit("full")
    an = fa.anova()
    out += ["", "### The same deviations on every link, e_g² at the tool (PUMA 560 at q = 0, mm²)", "",
            "| term | a_i | effect | share of SS |", "|---|---|---|---|"]
    def g(x):  # round-off (|x| < 1e-12 mm², the last bits of the kinematics) is printed as the 0 it is
        return "0" if abs(x) < 1e-12 else f"{x:.4g}"

    out += [f"| {t} | {g(fa.coefficients[i + 1])} | {g(fa.effects[i + 1])} | {an.share[i]:.1%} |"
            for i, t in enumerate(an.terms)]

    link1_tool = E.tolerance_experiment(kin.puma560(), np.zeros(6), E.seed_factors((1,)), response="e_g2",
                                        levels="deviation")
    f1 = link1_tool.fit("full")
    a1 = f1.anova()
    out += ["", "### Link 1's deviations, e_g² at the tool (q = 0, mm²)", "",
            "| term | a_i | share of SS |", "|---|---|---|"]
    out += [f"| {t} | {f1.coefficients[i + 1]:.4g} | {a1.share[i]:.1%} |" for i, t in enumerate(a1.terms)]

    whole = E.whole_arm_tolerance_study()
    fw = whole.fit("full")
    aw = fw.anova()
    out += ["", "### Tolerances of the whole arm, first-order e_g at the tool (worst over the named poses, mm)", "",
            f"Range of e_g over the 16 runs: {whole.y.min():.4f} – {whole.y.max():.4f} mm.", "",
            "| term | effect [mm] | share of SS |", "|---|---|---|"]
    order = np.argsort(aw.share)[::-1]
    out += [f"| {aw.terms[i]} | {fw.effects[i + 1]:+.4f} | {aw.share[i]:.2%} |" for i in order if aw.share[i] > 1e-4]
    return "\n".join(out)


def main() -> int:
    print(tables())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
