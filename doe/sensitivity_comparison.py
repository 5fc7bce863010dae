"""The numbers of docs/sensitivity.md: the seed's PUMA, the DOE ranking of issue 3's whole-arm study
against Sobol's indices and the first-order linear shares.

Run:  python -m doe.sensitivity_comparison     (prints the tables the page shows)
"""

from __future__ import annotations

import numpy as np

import kin
from kin import sensitivity as S

from . import experiments as E

KINDS = ("a", "d", "alpha", "theta")
HIGH = kin.Tolerances.from_mm_deg(a=0.127, d=0.127, alpha=0.005, theta=0.005)
"""The whole-arm study's high levels: the tolerances at which Sobol and the shares are evaluated."""
README_Q = np.radians([10, -40, 120, 15, 30, -20])
README_TOL = kin.Tolerances.from_mm_deg(a=0.05, d=0.05, alpha=0.01, theta=0.01)
N = 4096
SEED = 0


def _kind_share(values: np.ndarray, names: list[str]) -> dict[str, float]:
    return {k: float(values[names.index(k)]) for k in KINDS}


def worst_case_shares(robot: kin.DHRobot, q: np.ndarray, tol: kin.Tolerances) -> np.ndarray:
    """``(m, 4)``: each kind's share of the first-order worst-case bound Σ_axes Σ_k |∂p/∂k| Δ_k (the
    L1 measure the DOE's e_g response is built from), per pose, kinds in :data:`KINDS` order."""
    c = kin.worst_case(robot, q, tol).contributions[:, :3]  # (m, 3, n, 4): |G| Δ
    col = {"alpha": 0, "a": 1, "theta": 2, "d": 3}
    per = np.stack([c[..., col[k]].sum(axis=(1, 2)) for k in KINDS], axis=1)
    return per / per.sum(axis=1, keepdims=True)


def tables() -> str:
    robot = kin.puma560()
    study = E.whole_arm_tolerance_study(robot)
    fit = study.fit("full")
    an = fit.anova()
    q = study.q  # the named poses the study takes its worst e_g over
    pose_names = list(robot.named_poses)
    out = ["### The DOE: 2⁴ on the tolerance bounds, response e_g at the tool, worst over the named poses", "",
           "| term | effect on e_g [mm] | share of SS |", "|---|---|---|"]
    for i, t in enumerate(an.terms):
        if an.share[i] >= 0.001:
            out.append(f"| {t} | {fit.effects[i + 1]:+.4f} | {an.share[i]:.1%} |")
    out.append(f"| (the other {sum(an.share < 0.001)} interactions) | | {an.share[an.share < 0.001].sum():.1%} |")

    out += ["", "### Why a leads d in the DOE: eq. (10)–(11) with only Δa or only Δd = 0.127 mm on every link", "",
            "| pose | Δa only: e_x, e_y, e_z → e_g [mm] | Δd only: e_x, e_y, e_z → e_g [mm] |", "|---|---|---|"]
    for j, name in enumerate(pose_names):
        cells = []
        for tol in (kin.Tolerances.from_mm_deg(a=0.127), kin.Tolerances.from_mm_deg(d=0.127)):
            wc = kin.worst_case(robot, q[j], tol)
            ax = wc.axis * 1e3
            cells.append(f"{ax[0]:.3f}, {ax[1]:.3f}, {ax[2]:.3f} → {float(wc.global_error) * 1e3:.3f}")
        out.append(f"| {name} | {cells[0]} | {cells[1]} |")

    sob = S.sobol(robot, q, HIGH, "norm", n=N, seed=SEED, groups="kind")
    lin = S.linear_shares(robot, q, HIGH, "norm", groups="kind")
    wcs = worst_case_shares(robot, q, HIGH)
    out += ["", "### Per kind, at the study's high levels (Δa = Δd = 0.127 mm, Δα = Δθ = 0.005°), output |e_p|", "",
            "| pose | measure | a | d | alpha | theta |", "|---|---|---|---|---|---|"]
    for j, name in enumerate(pose_names):
        rows = [("Sobol S1", _kind_share(sob.S1[j], sob.names)), ("Sobol ST", _kind_share(sob.ST[j], sob.names)),
                ("linear share", _kind_share(lin.shares[j], lin.names)),
                ("worst-case share", dict(zip(KINDS, wcs[j].tolist(), strict=True)))]
        for label, v in rows:
            out.append(f"| {name} | {label} | " + " | ".join(f"{v[k]:.3f}" for k in KINDS) + " |")
    out.append("")
    out.append(f"Sobol: n = {N} base samples per pose, {sob.model_runs:,} model runs, seed {SEED}; bootstrap 95 % "
               f"half-widths at most {max(sob.S1_conf.max(), sob.ST_conf.max()):.3f}.")

    # per parameter at the README's pose and tolerances
    out += ["", "### Per parameter at the README's pose and tolerances (q = 10, −40, 120, 15, 30, −20°; "
            "Δa = Δd = 0.05 mm, Δα = Δθ = 0.01°)", ""]
    res = {o: S.sobol(robot, README_Q, README_TOL, o, n=N, seed=SEED) for o in ("norm", "x", "y", "z")}
    shares = {o: S.linear_shares(robot, README_Q, README_TOL, o) for o in ("norm", "x", "y", "z")}
    out += ["| output | ΣS1 | ΣST | top five by ST (S1 / ST) | top five by linear share |", "|---|---|---|---|---|"]
    for o, r in res.items():
        top = np.argsort(-r.ST, kind="stable")[:5]
        ls = shares[o]
        lt = np.argsort(-ls.shares, kind="stable")[:5]
        out.append(f"| {o} | {r.S1.sum():.3f} | {r.ST.sum():.3f} | "
                   + ", ".join(f"{r.names[i]} ({r.S1[i]:.3f} / {r.ST[i]:.3f})" for i in top) + " | "
                   + ", ".join(f"{ls.names[i]} ({ls.shares[i]:.3f})" for i in lt) + " |")
    big = S.sobol(robot, README_Q, kin.Tolerances.from_mm_deg(a=1, d=1, alpha=1, theta=1), "norm", n=N, seed=SEED)
    bigx = S.sobol(robot, README_Q, kin.Tolerances.from_mm_deg(a=1, d=1, alpha=1, theta=1), "x", n=N, seed=SEED)
    out += ["", f"At 1 mm / 1° on every parameter (same pose): |e_p| has ΣS1 = {big.S1.sum():.3f}, "
            f"ΣST = {big.ST.sum():.3f}; x has ΣS1 = {bigx.S1.sum():.3f}, ΣST = {bigx.ST.sum():.3f}."]
    return "\n".join(out)


if __name__ == "__main__":
    print(tables())
