"""``armtol sensitivity``: Sobol indices, Morris screening and linear shares of the DH tolerances."""

from __future__ import annotations

import json


def add_parser(sub) -> None:
    from .common import add_robot_args, add_tolerance_args

    p = sub.add_parser(
        "sensitivity",
        help="global sensitivity of the tool error to the tolerances (Sobol, Morris, linear shares)",
        description="Sobol first-order and total indices (SALib's design and estimators) of one output of the "
        "exact tool error, at one pose (--q-deg / --pose) or at --workspace N poses sampled within the limits, "
        "with Morris screening and the first-order linear shares; writes summary.json, figures and report.md.",
    )
    add_robot_args(p)
    add_tolerance_args(p)
    p.add_argument("--workspace", type=int, default=None, metavar="N",
                   help="N poses sampled within the joint limits instead of one pose")
    p.add_argument("--output", choices=("norm", "x", "y", "z", "orientation"), default="norm")
    p.add_argument("--method", choices=("sobol", "morris", "both"), default="both")
    p.add_argument("--n", type=int, default=1024, help="Sobol base samples, a power of two (default 1024)")
    p.add_argument("--trajectories", type=int, default=50, help="Morris trajectories (default 50)")
    p.add_argument("--groups", choices=("none", "link", "kind"), default="none",
                   help="indices per parameter, per link or per kind (alpha, a, theta, d)")
    p.add_argument("--distribution", choices=("uniform", "normal"), default="uniform")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="reports/sensitivity", help="report folder (default reports/sensitivity)")
    p.add_argument("--force", action="store_true", help="overwrite a report folder that holds armtol output")
    p.set_defaults(func=run)


def run(args) -> int:
    import numpy as np

    from kin import sensitivity as S
    from kin import workspace as W

    from .common import joint_values, robot_from_args, tolerances_from_args
    from .workspace_cli import prepare_out

    robot = robot_from_args(args)
    if args.workspace is not None:
        if args.q_deg is not None or args.pose is not None:
            raise ValueError("give either --workspace or --q-deg/--pose, not both")
        if not (1 <= args.workspace <= 4096):
            raise ValueError(f"--workspace: expected 1..4096 poses, got {args.workspace}")
        q = W.sample(robot, args.workspace, seed=args.seed, margin=0.05)
    else:
        q = joint_values(robot, args)
    if args.n < 2 or args.n & (args.n - 1):
        raise ValueError(f"--n: expected a power of two >= 2, got {args.n}")
    if args.trajectories < 2:
        raise ValueError(f"--trajectories: expected at least 2, got {args.trajectories}")
    if args.seed < 0:
        raise ValueError(f"--seed: expected a non-negative integer, got {args.seed}")
    tol = tolerances_from_args(args, robot)
    if tol.is_zero():
        raise ValueError("tolerances: all zero; give at least one of --da-mm, --dd-mm, --dalpha-deg, --dtheta-deg")
    groups = None if args.groups == "none" else args.groups
    folder = prepare_out(args.out, args.force)
    (folder / "figures").mkdir(exist_ok=True)
    kw = dict(output=args.output, distribution=args.distribution, groups=groups)
    summary = {"robot": robot.name, "output": args.output, "tolerances": tol.to_mm_deg(),
               "poses": int(np.atleast_2d(q).shape[0])}
    lines = []
    ls = S.linear_shares(robot, q, tol, **kw)
    summary["linear_shares"] = ls.to_dict()
    sob = mor = None
    if args.method in ("sobol", "both"):
        sob = S.sobol(robot, q, tol, n=args.n, seed=args.seed, **kw)
        summary["sobol"] = sob.to_dict()
        S.plot_indices(sob, folder / "figures" / "sobol.png")
        if sob.per_pose:
            S.plot_heatmap(sob, folder / "figures" / "heatmap.png")
        print(sob.table(top=10))
    if args.method in ("morris", "both"):
        mor = S.morris(robot, q, tol, trajectories=args.trajectories, seed=args.seed, **kw)
        summary["morris"] = mor.to_dict()
        print()
        print(mor.table(top=10))
    conclusion = _conclusion(sob, mor, ls)
    (folder / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    where = f"{summary['poses']} poses sampled within the limits" if args.workspace else \
        "q = [" + ", ".join(f"{v:.2f}" for v in np.degrees(np.atleast_1d(q))) + "] deg"
    lines = [f"# Sensitivity of {args.output} to the tolerances: {robot.name}", "", conclusion, "",
             f"Pose(s): {where}. Tolerances (± bounds, {args.distribution}): {json.dumps(tol.to_mm_deg())}.", ""]
    if sob is not None:
        lines += ["## Sobol", "", "```", sob.table(), "```", "", "![Sobol indices](figures/sobol.png)", ""]
        if sob.per_pose:
            lines += ["![ST per pose](figures/heatmap.png)", ""]
    if mor is not None:
        lines += ["## Morris", "", "```", mor.table(), "```", ""]
    lines += ["## First-order linear shares", "", "| parameter | share |", "|---|---|"]
    lines += [f"| {ls.names[i]} | {ls.shares_mean[i]:.4f} |" for i in np.argsort(-ls.shares_mean, kind="stable")]
    report = folder / "report.md"
    report.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print()
    print(conclusion)
    print(f"\nreport: {report}")
    return 0


def _conclusion(sob, mor, ls) -> str:
    import numpy as np

    parts = []
    if sob is not None:
        top = np.argsort(-sob.ST_mean, kind="stable")[:5]
        parts.append("Sobol's total indices rank " + ", ".join(
            f"{sob.names[i]} (S1 {sob.S1_mean[i]:.3f}, ST {sob.ST_mean[i]:.3f})" for i in top) + " first; "
            f"ΣS1 = {sob.S1_mean.sum():.3f}, ΣST = {sob.ST_mean.sum():.3f}"
            + (" — the output is far from additive, so interactions carry most of its variance."
               if sob.S1_mean.sum() < 0.8 else "."))
    parts.append("The first-order linear shares rank " + ", ".join(ls.ranking()[:5]) + " first.")
    if mor is not None:
        parts.append("Morris μ* ranks " + ", ".join(mor.ranking()[:5]) + " first.")
    return " ".join(parts)
