"""``armtol calibrate``: simulate or load measurements, identify, validate on held-out poses,
compensate, and write a report folder (headless: never imports the viewer)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

import kin
from kin import calibration as C
from kin._checks import rng as make_rng

from .common import (
    CLIError,
    add_force_arg,
    add_tolerance_args,
    check_count,
    check_positive,
    check_seed,
    prepare_out_dir,
    prepare_out_file,
    robot_from_args,
    tolerances_from_args,
    writing_to,
)

REPORT_FILES = ("report.md", "identified.csv", "summary.json", "before_after.png")
"""What ``armtol calibrate`` writes into its ``--out`` folder."""


def add_parser(sub) -> None:
    p = sub.add_parser(
        "calibrate",
        help="identify DH deviations from measured poses and compensate them",
        description="Identify the DH deviations of a robot from measured tool positions (or full poses) at known "
        "joint values, report what the poses can identify, validate on held-out poses before/after, and "
        "compare model-based compensation with the mirror method. Lengths in mm, angles in degrees.",
    )
    p.add_argument("--robot", default="puma560", help="preset or robot file (default puma560)")
    p.add_argument("--convention", choices=("standard", "modified"), default=None)
    p.add_argument("--tool-mm", type=float, nargs=3, metavar=("X", "Y", "Z"), default=None,
                   help="tool point offset in the last link frame, mm")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--simulate", action="store_true", help="simulate a real robot and its measurements (default)")
    src.add_argument("--measurements", metavar="FILE",
                     help="CSV: q1..qn [deg|mm], x_mm, y_mm, z_mm (+ rx_deg, ry_deg, rz_deg); "
                     "--simulate-to writes one, kin.calibration.save_measurements too")
    p.add_argument("--simulate-to", metavar="FILE",
                   help="also write the simulated measurements of the --poses identification poses to this CSV, "
                   "in the format --measurements reads (refused if it exists, unless --force)")
    p.add_argument("--poses", type=int, default=100, help="measured poses for identification (simulation)")
    p.add_argument("--holdout", type=int, default=50, help="held-out validation poses (simulation), or for a "
                   "file the number of its rows kept for validation (default 50, at most a third)")
    p.add_argument("--full-pose", action="store_true", help="simulate full-pose measurements (default: positions)")
    p.add_argument("--select-from", type=int, default=0,
                   help="choose the --poses measurement poses from this many random candidates (observability)")
    p.add_argument("--estimate-base", action="store_true",
                   help="also identify the base transform (where the tracker sees the robot): a small correction "
                   "of the robot file's [base], not a registration from scratch (see the README)")
    p.add_argument("--estimate-tool", action="store_true", help="also identify the tool transform")
    p.add_argument("--noise-mm", type=float, default=0.01, help="measurement noise, mm (1 sigma, > 0)")
    p.add_argument("--noise-deg", type=float, default=0.001, help="orientation measurement noise, deg (1 sigma, > 0)")
    add_tolerance_args(p)
    p.add_argument("--seed", type=int, default=0, help="random seed (an integer >= 0)")
    p.add_argument("--out", default="reports/calibration", help="report folder (default reports/calibration)")
    add_force_arg(p)
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=run)


def _well_conditioned(robot: kin.DHRobot, q: np.ndarray, ratio: float = 0.02) -> np.ndarray:
    """Poses whose position Jacobian keeps σ_min / σ_max above ``ratio`` (away from singularities)."""
    s = np.linalg.svd(kin.jacobian(robot, q)[:, :3], compute_uv=False)
    return q[s[:, min(2, s.shape[1] - 1)] > ratio * s[:, 0]]


def _coefficient(fixed: str, partner: str, c: float) -> dict:
    """A confounding coefficient in display units: 1 unit of ``fixed`` acts like ``c`` units of ``partner``."""
    u, k = C.parameter_unit(fixed)
    up, kp = C.parameter_unit(partner)
    return {"parameter": partner, "coefficient": c * kp / k, "unit": f"{up}/{u}"}


def _stats(e: np.ndarray) -> dict:
    n = np.linalg.norm(e, axis=-1) * 1e3
    return {"rms_mm": float(np.sqrt(np.mean(n**2))), "mean_mm": float(n.mean()), "max_mm": float(n.max()),
            "e_g_mm": float(np.sqrt((np.abs(e).max(axis=0) ** 2).sum()) * 1e3)}


MAX_POSES = 100_000
"""Bound of --poses, --holdout and --select-from (the identification Jacobian grows with them)."""


def run(args) -> int:
    robot = robot_from_args(args)
    pn = check_positive("--noise-mm", args.noise_mm) * 1e-3
    on = np.radians(check_positive("--noise-deg", args.noise_deg))
    rng = make_rng(check_seed(args.seed))
    check_count("--holdout", args.holdout, 1, MAX_POSES)
    prepare_out_dir(args.out, args.force, REPORT_FILES, create=False)  # refuse before the work, not after
    frames = tuple(f for f, on_ in (("base", args.estimate_base), ("tool", args.estimate_tool)) if on_)
    true_delta = None
    if args.measurements:
        if args.simulate_to:
            raise CLIError("--simulate-to: writes simulated measurements; it does not go with --measurements")
        data = kin.load_measurements(args.measurements, robot)
        m = data.q.shape[0]
        n_hold = min(args.holdout, m // 3)
        order = rng.permutation(m)
        train = C.Measurements(data.q[order[n_hold:]], data.measured[order[n_hold:]])
        hold = C.Measurements(data.q[order[:n_hold]], data.measured[order[:n_hold]])
        if n_hold < 1:
            raise CLIError(f"--measurements {args.measurements}: {m} rows; need at least 3 (a third is held out)")
        source = f"--measurements {args.measurements}: {train.q.shape[0]} rows (after {n_hold} held out)"
    else:
        check_count("--poses", args.poses, 2, MAX_POSES)
        if args.select_from:
            check_count("--select-from", args.select_from, args.poses, MAX_POSES)
        tol = tolerances_from_args(args, robot)
        if tol.is_zero():
            tol = kin.Tolerances.from_mm_deg(a=0.5, d=0.5, alpha=0.05, theta=0.05)
        if args.select_from:
            cand = C.random_poses(robot, args.select_from, rng)
            q_train = cand[C.select_poses(robot, cand, args.poses, args.full_pose, position_noise=pn,
                                          orientation_noise=on)]
        else:
            q_train = C.random_poses(robot, args.poses, rng)
        train = C.simulate_measurements(robot, q_train, tol, pn, on, args.full_pose, rng)
        true_delta = train.true_delta
        # held-out targets away from singularities, where a compensation can be judged at all
        q_hold = _well_conditioned(robot, C.random_poses(robot, 4 * args.holdout, rng))[: args.holdout]
        hold = C.simulate_measurements(robot, q_hold, tol, pn, on, False, rng, true_delta=true_delta)
        source = f"--poses {args.poses}"
        if args.simulate_to:
            path = prepare_out_file(args.simulate_to, args.force, "--simulate-to")
            with writing_to("--simulate-to", path):
                C.save_measurements(path, robot, train)
    # enough equations for the parameters these poses can identify?
    ident = C.identifiability(robot, train.q, train.full_pose, position_noise=pn, orientation_noise=on, frames=frames)
    rows = 6 if train.full_pose else 3
    if train.q.shape[0] * rows <= ident.rank:
        # how many parameters poses of this robot identify in general (a few poses see fewer)
        generic = C.identifiability(robot, C.random_poses(robot, 200, 0), train.full_pose, position_noise=pn,
                                    orientation_noise=on, frames=frames).rank
        raise CLIError(f"{source}: {train.q.shape[0]} poses give {train.q.shape[0] * rows} equations, not more than "
                       f"the parameters to identify (up to {generic} for {robot.name}); give at least "
                       f"{generic // rows + 1} poses")
    try:
        res = kin.calibrate(robot, train.q, train.measured, position_noise=pn, orientation_noise=on, frames=frames)
    except ValueError as exc:
        raise CLIError(f"{source}: {exc}") from None
    identified = res.robot(robot)
    P_hold = hold.measured[:, :3, 3] if hold.full_pose else hold.measured
    before = P_hold - kin.fkine(robot, hold.q)[:, :3, 3]
    after = P_hold - kin.fkine(identified, hold.q)[:, :3, 3]
    summary = {
        "robot": robot.name, "convention": robot.convention,
        "data": "simulated" if true_delta is not None else str(args.measurements),
        "full_pose": bool(train.full_pose), "poses": int(train.q.shape[0]), "holdout": int(hold.q.shape[0]),
        "identified": int(sum(res.identifiability.parameters.values())),
        "of": len(res.identifiability.parameters), "frames": list(frames),
        "condition_number": res.identifiability.condition_number,
        "observability": res.identifiability.indices,
        "held_fixed": {k: [_coefficient(k, p, c) for p, c in v] for k, v in res.identifiability.confounded.items()},
        "holdout_before": _stats(before), "holdout_after": _stats(after),
        "noise_rms_mm": float(pn * np.sqrt(3) * 1e3), "sigma": res.sigma,
    }
    if true_delta is not None:
        # compensation on the true (simulated) robot, at the held-out targets
        goal = kin.fkine(robot, hold.q)[:, :3, 3]
        q_cmd = kin.compensate(robot, res, hold.q, position_only=True, unreached="keep")
        comp_missed = C.compensation_unreached(robot, res, hold.q, q_cmd, position_only=True)
        comp = (kin.fkine(robot, q_cmd, true_delta)[:, :3, 3] - goal)[~comp_missed]

        def measure(q):
            return kin.fkine(robot, q, true_delta)[:, :3, 3] + rng.normal(0, pn, (q.shape[0], 3))

        mirror = kin.mirror_compensate(robot, hold.q, measure, iterations=3)
        summary["compensated_model_true_robot"] = _stats(comp)
        summary["compensation_unreached"] = int(comp_missed.sum())  # left out of the figures above
        # the same comparison along a joint-space path through four of the held-out targets
        from kin.trajectory import joint_path

        path = joint_path(hold.q[:4], samples_per_segment=20)
        p_goal = kin.fkine(robot, path.q)[:, :3, 3]
        p_raw = kin.fkine(robot, path.q, true_delta)[:, :3, 3] - p_goal
        q_path = kin.compensate(robot, res, path.q, position_only=True, unreached="keep")
        path_missed = C.compensation_unreached(robot, res, path.q, q_path, position_only=True)
        p_model = (kin.fkine(robot, q_path, true_delta)[:, :3, 3] - p_goal)[~path_missed]
        p_mirror = kin.mirror_compensate(robot, path.q, measure, iterations=3)
        ok_path = ~p_mirror.unreached
        summary["path"] = {
            "samples": int(path.q.shape[0]),
            "uncompensated": _stats(p_raw), "model_based": _stats(p_model),
            "mirror_rms_mm": float(np.sqrt(np.mean(p_mirror.errors[-1][ok_path] ** 2)) * 1e3),
            "mirror_unreached": int(p_mirror.unreached.sum()),
            "model_based_unreached": int(path_missed.sum()),
        }
        ok = ~mirror.unreached  # targets whose re-aimed points the nominal model could not reach are left out
        summary["mirror_rms_mm_by_iteration"] = [float(np.sqrt(np.mean(e[ok] ** 2)) * 1e3) for e in mirror.errors]
        summary["mirror_unreached"] = int(mirror.unreached.sum())
    out = prepare_out_dir(args.out, args.force, REPORT_FILES)
    with writing_to("--out", out):
        _write_report(out, robot, res, summary, before, after, true_delta)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(res.summary())
        hb, ha = summary["holdout_before"], summary["holdout_after"]
        print(f"held-out {summary['holdout']} poses [mm]: before rms {hb['rms_mm']:.4f} max {hb['max_mm']:.4f} "
              f"e_g {hb['e_g_mm']:.4f} | after rms {ha['rms_mm']:.4f} max {ha['max_mm']:.4f} e_g {ha['e_g_mm']:.4f} "
              f"| noise rms {summary['noise_rms_mm']:.4f}")
        if "compensated_model_true_robot" in summary:
            c = summary["compensated_model_true_robot"]
            missed = summary["compensation_unreached"]
            print(f"model-based compensation on the true robot: rms {c['rms_mm']:.4f} mm, max {c['max_mm']:.4f} mm"
                  + (f" ({missed} target(s) the identified robot cannot reach, left out)" if missed else "") + "; "
                  "mirror method rms by iteration [mm]: "
                  + ", ".join(f"{v:.4f}" for v in summary["mirror_rms_mm_by_iteration"])
                  + (f" ({summary['mirror_unreached']} target(s) it could not re-aim)" if summary["mirror_unreached"] else ""))
        if "path" in summary:
            pth = summary["path"]
            print(f"along a {pth['samples']}-sample path [mm rms]: uncompensated {pth['uncompensated']['rms_mm']:.4f}, "
                  f"model-based {pth['model_based']['rms_mm']:.4f}"
                  + (f" ({pth['model_based_unreached']} samples unreachable, left out)" if pth["model_based_unreached"] else "")
                  + f", mirror (3 iterations) {pth['mirror_rms_mm']:.4f}")
        print(f"report: {out / 'report.md'}")
    return 0


def _write_report(out: Path, robot, res, summary, before, after, true_delta) -> None:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    names = C.parameter_names(robot)
    units = [C.parameter_unit(nm)[0] for nm in names]
    to_disp = np.array([C.parameter_unit(nm)[1] for nm in names])
    est = res.delta.ravel() * to_disp
    se = res.std_errors.ravel() * to_disp
    rows = ["| parameter | unit | identified | ± SE |" + (" true |" if true_delta is not None else ""),
            "|---|---|---:|---:|" + ("---:|" if true_delta is not None else "")]
    with (out / "identified.csv").open("w", encoding="utf-8") as fh:
        fh.write("parameter,unit,identified,std_error,identifiable" + (",true" if true_delta is not None else "") + "\n")
        for i, nm in enumerate(names):
            u = units[i]
            t = f",{true_delta.ravel()[i] * to_disp[i]:.6g}" if true_delta is not None else ""
            fh.write(f"{nm},{u},{est[i]:.6g},{se[i]:.3g},{bool(res.identifiable.ravel()[i])}{t}\n")
            fixed = "held fixed" if not res.identifiable.ravel()[i] else f"{se[i]:.3g}"
            tt = f" {true_delta.ravel()[i] * to_disp[i]:+.5f} |" if true_delta is not None else ""
            rows.append(f"| {nm} | {u} | {est[i]:+.5f} | {fixed} |{tt}")
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    nb, na = np.linalg.norm(before, axis=1) * 1e3, np.linalg.norm(after, axis=1) * 1e3
    bins = np.logspace(np.log10(max(min(na.min(), nb.min()), 1e-5)), np.log10(max(nb.max(), na.max())), 30)
    axes[0].hist(nb, bins=bins, alpha=0.7, label="nominal model")
    axes[0].hist(na, bins=bins, alpha=0.7, label="calibrated model")
    axes[0].axvline(summary["noise_rms_mm"], color="k", ls=":", label="noise rms")
    axes[0].set_xscale("log")
    axes[0].set_xlabel("held-out position error [mm]")
    axes[0].set_ylabel("poses")
    axes[0].legend(fontsize=8)
    axes[0].set_title("Before / after calibration (held-out poses)", fontsize=10)
    x = np.arange(len(names))
    axes[1].errorbar(x, est, yerr=np.nan_to_num(se), fmt="o", ms=3, label="identified ± SE")
    if true_delta is not None:
        axes[1].plot(x, true_delta.ravel() * to_disp, "x", color="C3", label="true (simulated)")
    axes[1].set_xticks(x, names, rotation=90, fontsize=7)
    axes[1].set_ylabel("deviation [mm or deg]")
    axes[1].axhline(0, color="0.7", lw=0.8)
    axes[1].legend(fontsize=8)
    axes[1].set_title("Identified deviations", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "before_after.png", dpi=110)
    plt.close(fig)
    hb, ha = summary["holdout_before"], summary["holdout_after"]
    md = [
        "# Calibration report", "", "## Conclusion", "",
        f"On {summary['holdout']} held-out poses the position error goes from {hb['rms_mm']:.4f} mm rms "
        f"(max {hb['max_mm']:.4f}) with the nominal model to {ha['rms_mm']:.4f} mm rms (max {ha['max_mm']:.4f}) "
        f"with the identified one; the measurement noise alone is {summary['noise_rms_mm']:.4f} mm rms. "
        f"{summary['identified']} of {summary['of']} DH parameters were identifiable from "
        f"{summary['poses']} {'full poses' if summary['full_pose'] else 'positions'}.", "",
        "## Identifiability", "", "```", res.identifiability.report(), "```", "",
        "## Held-out validation [mm]", "", "| | rms | mean (AP_P, one visit each) | max | e_g (eq. 11) |",
        "|---|---:|---:|---:|---:|",
        f"| nominal | {hb['rms_mm']:.4f} | {hb['mean_mm']:.4f} | {hb['max_mm']:.4f} | {hb['e_g_mm']:.4f} |",
        f"| calibrated | {ha['rms_mm']:.4f} | {ha['mean_mm']:.4f} | {ha['max_mm']:.4f} | {ha['e_g_mm']:.4f} |",
    ]
    if "compensated_model_true_robot" in summary:
        c = summary["compensated_model_true_robot"]
        md += ["", "## Compensation (on the simulated true robot, held-out targets)", "",
               f"- model-based (identified robot, inverse kinematics): rms {c['rms_mm']:.4f} mm, max {c['max_mm']:.4f} mm",
               "- mirror method, rms by iteration [mm]: "
               + ", ".join(f"{v:.4f}" for v in summary["mirror_rms_mm_by_iteration"])
               + f" (targets it could not re-aim, left out: {summary['mirror_unreached']})"]
        pth = summary["path"]
        md += ["", f"Along a {pth['samples']}-sample joint path through four held-out targets [mm]:", "",
               "| | rms | max |", "|---|---:|---:|",
               f"| uncompensated | {pth['uncompensated']['rms_mm']:.4f} | {pth['uncompensated']['max_mm']:.4f} |",
               f"| model-based | {pth['model_based']['rms_mm']:.4f} | {pth['model_based']['max_mm']:.4f} |",
               f"| mirror, 3 iterations | {pth['mirror_rms_mm']:.4f} | |"]
    md += ["", "## Identified deviations", ""] + rows + ["", "![before and after](before_after.png)", ""]
    (out / "report.md").write_text("\n".join(md), encoding="utf-8")
    (out / "summary.json").write_text(json.dumps(summary, indent=2), encoding="utf-8")
