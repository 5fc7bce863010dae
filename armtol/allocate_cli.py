"""``armtol allocate``: the cheapest tolerances that meet an accuracy spec over a set of poses, with a
report folder (headless: never imports the viewer)."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

KINDS = (("a", "mm"), ("d", "mm"), ("alpha", "deg"), ("theta", "deg"))
OUTPUTS = ("report.md", "summary.json", "allocation.csv", "poses.csv", "pareto.png", "pareto.csv", "graded.csv")


def add_parser(sub) -> None:
    p = sub.add_parser(
        "allocate",
        help="the cheapest DH tolerances that meet an accuracy spec over a set of poses",
        description="Tolerance allocation: minimise the cost of the tolerances (default Σ Δref/Δ: each parameter "
        "costs 1 at its reference) such that the first-order worst-case e_g (eq. 11), or the position-ellipsoid "
        "radius at a confidence (--method statistical), stays within the spec at every pose. A convex program, "
        "solved to its global optimum with a duality-gap certificate. Lengths in mm, angles in degrees.",
    )
    p.add_argument("--robot", default="puma560", help="preset or robot file (default puma560)")
    p.add_argument("--convention", choices=("standard", "modified"), default=None)
    p.add_argument("--tool-mm", type=float, nargs=3, metavar=("X", "Y", "Z"), default=None,
                   help="tool point offset in the last link frame, mm")
    p.add_argument("--spec-mm", type=float, required=True, help="the accuracy spec S, mm")
    p.add_argument("--method", choices=("worst_case", "worst-case", "statistical"), default="worst_case",
                   help="worst_case: first-order e_g <= S (default); statistical: ellipsoid radius at --confidence <= S")
    p.add_argument("--confidence", type=float, default=0.95, help="confidence of the statistical spec (default 0.95)")
    p.add_argument("--orientation-spec-deg", type=float, default=None, help="also bound the orientation error, deg")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--poses", default="named",
                     help="'named' (the robot's named poses, default) or a CSV file of joint values, one pose a row "
                     "(deg for revolute joints, mm for prismatic; a header line is allowed)")
    src.add_argument("--workspace", type=int, metavar="N", help="N joint vectors sampled within the limits (Sobol)")
    p.add_argument("--seed", type=int, default=0, help="seed of the workspace sample and the Monte Carlo check")
    p.add_argument("--cost", choices=("reciprocal", "power", "exponential"), default="reciprocal",
                   help="cost model per parameter: reciprocal Δref/Δ (default), power (Δref/Δ)^p, "
                   "exponential exp(-b (Δ/Δref - 1))")
    p.add_argument("--cost-param", type=float, default=None, help="p of the power model (2) or b of the exponential (1)")
    g = p.add_argument_group("reference, bounds, fixed tolerances and weights (± bounds)")
    for kind, unit in KINDS:
        default = 0.05 if unit == "mm" else 0.01
        g.add_argument(f"--ref-{kind}-{unit}", type=float, nargs="+", default=[default], metavar="X",
                       help=f"reference Δ{kind} [{unit}], one value or one per link (default {default}; 0 = certain)")
    for kind, unit in KINDS:
        g.add_argument(f"--bounds-{kind}-{unit}", type=float, nargs=2, metavar=("MIN", "MAX"), default=None,
                       help=f"allowed range of every Δ{kind} [{unit}] (process capability)")
    for kind, unit in KINDS:
        g.add_argument(f"--fixed-d{kind}-{unit}", type=float, nargs="+", default=None, metavar="X",
                       help=f"fix Δ{kind} [{unit}] (one value or one per link; it counts in the error, not in the cost)")
    for kind, unit in KINDS:
        g.add_argument(f"--grades-{kind}-{unit}", type=float, nargs="+", default=None, metavar="X",
                       help=f"available Δ{kind} grades [{unit}]: round the optimum to these (tightening where needed)")
    g.add_argument("--weight", action="append", default=[], metavar="NAME=W",
                   help="cost weight of a kind or parameter, e.g. theta=2 or a2=0.5 (repeatable; default 1)")
    p.add_argument("--pareto", type=float, nargs=3, metavar=("S1_MM", "S2_MM", "N"), default=None,
                   help="cost against spec for N specs from S1 to S2 mm (default: 0.5 S to 2 S, 7 specs)")
    p.add_argument("--samples", type=int, default=20_000, help="Monte Carlo draws of the statistical check (default 20000)")
    p.add_argument("--out", default="reports/allocation", help="report folder (default reports/allocation)")
    p.add_argument("--force", action="store_true", help="overwrite a report folder that already holds armtol output")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=run)


def _si(kind: str, unit: str, value):
    v = np.asarray(value, dtype=float)
    return np.radians(v) if unit == "deg" else v * 1e-3


def _per_link(option: str, values, n: int):
    if not np.isfinite(values).all():
        raise ValueError(f"{option}: values must be finite")
    if len(values) == 1:
        return values[0]
    if len(values) != n:
        raise ValueError(f"{option}: expected 1 value or {n} (one per link), got {len(values)}")
    return list(values)


def _poses(robot, args) -> tuple[np.ndarray, str, list[str] | None]:
    from kin import workspace

    if args.workspace is not None:
        if args.workspace < 1:
            raise ValueError(f"--workspace: expected a number of poses >= 1, got {args.workspace}")
        return workspace.sample(robot, args.workspace, seed=args.seed), f"a {args.workspace}-pose workspace sample", None
    if args.poses == "named":
        if not robot.named_poses:
            raise ValueError(f"--poses named: {robot.name} has no named poses; give a CSV file or --workspace N")
        names = list(robot.named_poses)
        return np.array([robot.named_poses[k] for k in names]), f"the named poses ({', '.join(names)})", names
    path = Path(args.poses)
    if not path.is_file():
        raise ValueError(f"--poses: {args.poses!r} is neither 'named' nor a readable file")
    rows = []
    for lineno, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        cells = [c.strip() for c in line.replace(";", ",").split(",") if c.strip()]
        if not cells or line.lstrip().startswith("#"):
            continue
        try:
            rows.append([float(c) for c in cells])
        except ValueError:
            if rows or lineno > 1:
                raise ValueError(f"--poses {path.name}: line {lineno} is not {robot.n} numbers: {line!r}") from None
            continue  # a header
        if len(rows[-1]) != robot.n:
            raise ValueError(f"--poses {path.name}: line {lineno} has {len(rows[-1])} values, expected {robot.n} (one per joint)")
    if not rows:
        raise ValueError(f"--poses {path.name}: no poses in the file")
    raw = np.array(rows)
    if not np.isfinite(raw).all():
        raise ValueError(f"--poses {path.name}: values must be finite")
    q = np.where(robot.is_revolute, np.radians(raw), raw * 1e-3)
    return q, f"the {len(rows)} poses of {path.name}", None


def _options(robot, args) -> dict:
    import kin

    n = robot.n
    if not (args.spec_mm > 0 and math.isfinite(args.spec_mm)):
        raise ValueError(f"--spec-mm: expected a positive number of mm, got {args.spec_mm}")
    if not (0 < args.confidence < 1):
        raise ValueError(f"--confidence: expected a probability in (0, 1), got {args.confidence}")
    if args.orientation_spec_deg is not None and not (args.orientation_spec_deg > 0 and math.isfinite(args.orientation_spec_deg)):
        raise ValueError(f"--orientation-spec-deg: expected a positive number of degrees, got {args.orientation_spec_deg}")
    if args.samples < 100:
        raise ValueError(f"--samples: expected at least 100 Monte Carlo draws, got {args.samples}")
    ref = {}
    for kind, unit in KINDS:
        opt = f"--ref-{kind}-{unit}"
        vals = getattr(args, f"ref_{kind}_{unit}")
        v = _per_link(opt, vals, n)
        if np.any(np.asarray(v) < 0):
            raise ValueError(f"{opt}: a reference tolerance is >= 0, got {vals}")
        ref[kind] = _si(kind, unit, v)
    reference = kin.Tolerances(**ref)
    bounds = {}
    for kind, unit in KINDS:
        b = getattr(args, f"bounds_{kind}_{unit}")
        if b is None:
            continue
        opt = f"--bounds-{kind}-{unit}"
        if not np.isfinite(b).all() or b[0] < 0 or b[0] > b[1]:
            raise ValueError(f"{opt}: expected 0 <= MIN <= MAX, got {b[0]:g} {b[1]:g}")
        bounds[kind] = (float(_si(kind, unit, b[0])), float(_si(kind, unit, b[1])))
    fixed = {}
    for kind, unit in KINDS:
        vals = getattr(args, f"fixed_d{kind}_{unit}")
        if vals is None:
            continue
        opt = f"--fixed-d{kind}-{unit}"
        v = _per_link(opt, vals, n)
        if np.any(np.asarray(v) < 0):
            raise ValueError(f"{opt}: a tolerance is >= 0, got {vals}")
        fixed[kind] = _si(kind, unit, v)
    weights = {}
    for item in args.weight:
        name, sep, value = item.partition("=")
        try:
            w = float(value)
        except ValueError:
            w = float("nan")
        if not sep or not (w >= 0 and math.isfinite(w)):
            raise ValueError(f"--weight {item!r}: expected NAME=W with a kind (a, d, alpha, theta) or a parameter (a2) "
                             "and a weight >= 0")
        weights[name.strip()] = w
    cost = args.cost if args.cost_param is None else (args.cost, args.cost_param)
    if args.cost == "reciprocal" and args.cost_param is not None:
        raise ValueError("--cost-param: the reciprocal cost takes no parameter")
    return dict(method=args.method.replace("-", "_"), confidence=args.confidence,
                orientation_spec=None if args.orientation_spec_deg is None else math.radians(args.orientation_spec_deg),
                reference=reference, cost=cost, weights=weights or None, bounds=bounds or None, fixed=fixed or None)


def _check_out(out: Path, force: bool) -> None:
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out: {str(out)!r} exists and is not a folder")
    if out.is_dir() and not force:
        held = [name for name in ("report.md", "summary.json", *OUTPUTS[2:]) if (out / name).exists()]
        if held:
            raise ValueError(f"--out: {str(out)!r} already holds an armtol report ({', '.join(held[:3])}); "
                             "pass --force to overwrite it, or choose another folder")


def run(args) -> int:
    import kin
    from kin import allocation as A

    from .common import robot_from_args

    out = Path(args.out)
    _check_out(out, args.force)
    robot = robot_from_args(args)
    q, where, names = _poses(robot, args)
    opts = _options(robot, args)
    spec = args.spec_mm * 1e-3
    if args.pareto is not None:
        s1, s2, npts = args.pareto
        if not (0 < s1 < s2 and math.isfinite(s2)) or npts != int(npts) or not 2 <= npts <= 50:
            raise ValueError(f"--pareto: expected 0 < S1 < S2 (mm) and a whole N from 2 to 50, got {s1:g} {s2:g} {npts:g}")
        specs = np.linspace(s1, s2, int(npts)) * 1e-3
    else:
        specs = np.linspace(0.5, 2.0, 7) * spec
    try:
        al = kin.allocate(robot, q, spec, n_samples=args.samples, seed=args.seed, **opts)
    except A.InfeasibleSpecError as exc:
        raise ValueError(f"--spec-mm: {exc}") from None
    grades = {}
    for kind, unit in KINDS:
        vals = getattr(args, f"grades_{kind}_{unit}")
        if vals is not None:
            if not np.isfinite(vals).all() or min(vals) <= 0:
                raise ValueError(f"--grades-{kind}-{unit}: expected positive tolerances, got {vals}")
            grades[kind] = _si(kind, unit, vals)
    graded = None
    if grades:
        try:
            graded = A.round_to_grades(al, grades)
        except A.InfeasibleSpecError as exc:
            raise ValueError(f"--grades: {exc}") from None
    par = kin.pareto(robot, q, specs, **{k: v for k, v in opts.items()})
    out.mkdir(parents=True, exist_ok=True)
    summary = _write(out, al, par, where, robot, args, graded, names)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(al.conclusion(where))
        print()
        print(al.summary())
        if graded is not None:
            print(graded.summary())
        print(f"\nreport: {out / 'report.md'}")
    return 0


def _write(out: Path, al, par, where: str, robot, args, graded=None, names=None) -> dict:
    from kin.allocation import param_labels

    ver = al.verification
    table = al.table()
    base = al.baseline.as_array(robot.n)
    with (out / "allocation.csv").open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        head = ["link", "dalpha_deg", "da_mm", "dtheta_deg", "dd_mm", "ref_dalpha_deg", "ref_da_mm", "ref_dtheta_deg",
                "ref_dd_mm", "baseline_dalpha_deg", "baseline_da_mm", "baseline_dtheta_deg", "baseline_dd_mm",
                "alpha_status", "a_status", "theta_status", "d_status"]
        w.writerow(head)
        for i, row in enumerate(table):
            bl = [math.degrees(base[i, 0]), base[i, 1] * 1e3, math.degrees(base[i, 2]), base[i, 3] * 1e3]
            w.writerow([row["link"], *(f"{row[k]:.8g}" for k in head[1:9]), *(f"{v:.8g}" for v in bl),
                        *(row[k] for k in head[13:])])
    with (out / "poses.csv").open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        qcols = [f"q{j + 1}_{'deg' if robot.is_revolute[j] else 'mm'}" for j in range(robot.n)]
        w.writerow(["pose", "name", *qcols, "error_mm", "active", "shadow_price_per_um"])
        qd = np.where(robot.is_revolute, np.degrees(al.q), al.q * 1e3)
        act = set(al.active.tolist())
        for k in range(al.q.shape[0]):
            w.writerow([k, names[k] if names else "", *(f"{v:.6g}" for v in qd[k]), f"{al.per_pose_error[k] * 1e3:.8g}", int(k in act),
                        f"{al.shadow_price[k] * 1e-6:.6g}"])
    with (out / "pareto.csv").open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["spec_mm", "cost", "baseline_cost", "saving"])
        for s, c, b in zip(par.specs, par.cost, par.baseline_cost, strict=True):
            w.writerow([f"{s * 1e3:.6g}", f"{c:.8g}", f"{b:.8g}", f"{1 - c / b:.6g}"])
    import matplotlib.pyplot as plt

    fig = par.figure(out / "pareto.png", mark=al.spec)
    plt.close(fig)
    labels = param_labels(robot)
    summary = {
        "robot": robot.name, "convention": robot.convention, "poses": int(al.q.shape[0]), "where": where,
        "method": al.method, "spec_mm": al.spec * 1e3, "confidence": al.confidence if al.method == "statistical" else None,
        "orientation_spec_deg": None if al.orientation_spec is None else math.degrees(al.orientation_spec),
        "cost_model": al.cost_model.label, "cost": al.cost, "baseline_cost": al.baseline_cost,
        "baseline_factor": al.baseline_factor, "saving": al.saving, "saving_effective": al.saving_effective,
        "duality_gap": al.duality_gap, "lower_bound": al.lower_bound, "solver": al.solver,
        "active_poses": al.active.tolist(),
        "active_pose_names": [names[k] for k in al.active] if names else None, "shadow_price_per_um": al.total_shadow_price * 1e-6,
        "no_effect": [str(x) for x in labels[al.status == "no effect"]],
        "tolerances": al.tolerances.to_mm_deg(), "baseline": al.baseline.to_mm_deg(), "conclusion": al.conclusion(where),
        "verification": {
            "first_order_max_over_spec": ver.first_order_max,
            "poses": ver.poses.tolist(),
            "first_order_mm": (ver.first_order * 1e3).tolist(),
            "exact_e_g_mm": None if not np.isfinite(ver.exact).any() else (ver.exact * 1e3).tolist(),
            "exact_over_first_order": None if not np.isfinite(ver.exact).any() else ver.exact_ratio.tolist(),
            "mc_coverage": None if ver.coverage is None else ver.coverage.tolist(),
            "mc_ellipsoid_coverage": None if ver.ellipsoid_coverage is None else ver.ellipsoid_coverage.tolist(),
            "mc_samples": ver.n_samples, "mc_se": ver.coverage_se,
        },
        "pareto": {"spec_mm": (par.specs * 1e3).tolist(), "cost": par.cost.tolist(),
                   "baseline_cost": par.baseline_cost.tolist()},
    }
    spec_txt = (f"{al.spec * 1e3:g} mm on the first-order worst-case e_g (eq. 11)" if al.method == "worst_case"
                else f"{al.spec * 1e3:g} mm on the {al.confidence:g} position-ellipsoid radius (uniform deviations, σ = Δ/√3)")
    tool = (", tool " + " ".join(f"{v:g}" for v in args.tool_mm) + " mm") if args.tool_mm else ""
    md = [f"# Tolerance allocation: {robot.name}, {al.spec * 1e3:g} mm over {where}", "", al.conclusion(where), "",
          "## Set-up", "",
          f"- robot: {robot.name} ({robot.convention} DH){tool}",
          f"- spec: {spec_txt}" + (f"; orientation {math.degrees(al.orientation_spec):g}°" if al.orientation_spec else ""),
          f"- poses: {where} ({al.q.shape[0]})",
          f"- cost model: {al.cost_model.label} (each parameter costs its weight at its reference tolerance)",
          "", "## Allocated tolerances (± bounds)", "",
          "| link | Δα [deg] | Δa [mm] | Δθ [deg] | Δd [mm] |", "|---|---|---|---|---|"]
    for i, row in enumerate(table):
        cells = []
        for kind, unit in (("alpha", "deg"), ("a", "mm"), ("theta", "deg"), ("d", "mm")):
            v, r, st = row[f"d{kind}_{unit}"], row[f"ref_d{kind}_{unit}"], row[f"{kind}_status"]
            ratio = f" (×{v / r:.3g})" if r > 0 else ""
            note = "" if st == "free" else f" *{st}*"
            cells.append(f"{v:.5g}{ratio}{note}")
        md.append(f"| {i + 1} | " + " | ".join(cells) + " |")
    md += ["", "(×: against the reference tolerance.)", "", "## Cost", "",
           f"- allocated: {al.cost:.6g}",
           f"- baseline, the reference uniformly scaled by {al.baseline_factor:.4g} to just meet the spec: {al.baseline_cost:.6g}",
           f"- saving against uniform scaling: {al.saving:.1%}"
           + (f" ({al.saving_effective:.1%} counting only the parameters that affect the spec; "
              f"{', '.join(summary['no_effect'])} {'has' if len(summary['no_effect']) == 1 else 'have'} no effect at these "
              "poses to first order and is not tightened)" if summary["no_effect"] else ""),
           f"- optimality: dual lower bound {al.lower_bound:.6g}, duality gap {al.duality_gap:.1e} (global optimum to that precision)",
           f"- relaxing the spec by 1 µm saves {al.total_shadow_price * 1e-6:.4g}",
           "", "## Active poses", "", "| pose | joints [deg/mm] | error [mm] | shadow price [/µm] |", "|---|---|---|---|"]
    qd = np.where(robot.is_revolute, np.degrees(al.q), al.q * 1e3)
    for k in al.active:
        label = f"{int(k)} ({names[k]})" if names else f"{int(k)}"
        md.append(f"| {label} | {' '.join(f'{v:.1f}' for v in qd[k])} | {al.per_pose_error[k] * 1e3:.5f} | "
                  f"{al.shadow_price[k] * 1e-6:.4g} |")
    if graded is not None:
        gt = graded.tolerances.as_array(robot.n)
        with (out / "graded.csv").open("w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(["link", "dalpha_deg", "da_mm", "dtheta_deg", "dd_mm"])
            for i in range(robot.n):
                w.writerow([i + 1, f"{math.degrees(gt[i, 0]):.8g}", f"{gt[i, 1] * 1e3:.8g}",
                            f"{math.degrees(gt[i, 2]):.8g}", f"{gt[i, 3] * 1e3:.8g}"])
        md += ["", "## Rounded to the available grades", "",
               f"Graded cost {graded.cost:.6g} against the continuous optimum's {graded.continuous_cost:.6g}: rounding costs "
               f"{graded.extra_cost:+.6g} ({graded.extra_cost / graded.continuous_cost:+.1%}); largest error "
               f"{graded.per_pose_error.max() * 1e3:.5f} mm; tightened past the nearest grade to keep the spec: "
               f"{', '.join(graded.tightened) or 'none'}. Table: `graded.csv`.", "",
               "| link | Δα [deg] | Δa [mm] | Δθ [deg] | Δd [mm] |", "|---|---|---|---|---|"]
        for i in range(robot.n):
            md.append(f"| {i + 1} | {math.degrees(gt[i, 0]):.5g} | {gt[i, 1] * 1e3:.5g} | {math.degrees(gt[i, 2]):.5g} | "
                      f"{gt[i, 3] * 1e3:.5g} |")
        summary["graded"] = {"tolerances": graded.tolerances.to_mm_deg(), "cost": graded.cost,
                             "continuous_cost": graded.continuous_cost, "extra_cost": graded.extra_cost,
                             "tightened": list(graded.tightened)}
    md += ["", "## Verification", "", "```", ver.summary(), "```", "", "## Cost against spec", "",
           "![Pareto](pareto.png)", "", "Files: `allocation.csv` (per link, mm/deg, with reference and baseline), "
           "`poses.csv` (every pose: error, active, shadow price), `pareto.csv`, `summary.json`.", ""]
    (out / "report.md").write_text("\n".join(md), encoding="utf-8")
    (out / "summary.json").write_text(json.dumps(summary, indent=2), encoding="utf-8")
    return summary
