"""``armtol analyze``: tool error of one pose from DH tolerances (headless: never imports the viewer)."""

from __future__ import annotations

import json

import numpy as np

import kin

from .common import (
    CLIError,
    add_robot_args,
    add_tolerance_args,
    check_count,
    check_positive,
    check_seed,
    joint_values,
    progress_reporter,
    robot_from_args,
    tolerances_from_args,
)

METHODS = ("first-order", "exact", "monte-carlo", "all")


def add_parser(sub) -> None:
    p = sub.add_parser(
        "analyze",
        help="tool position/orientation error of one pose from DH tolerances",
        description="First-order worst case (seed eq. 10-11), covariance and error ellipsoid; optionally the "
        "exact worst case over the tolerance box and a Monte Carlo on the exact kinematics. "
        "Lengths in mm, angles in degrees.",
    )
    add_robot_args(p)
    add_tolerance_args(p)
    p.add_argument("--mode", choices=("accuracy", "repeatability", "both"), default="both",
                   help="accuracy: all tolerances; repeatability: joint variables only (seed 3.3)")
    p.add_argument("--method", choices=METHODS, default="first-order",
                   help="first-order (default), exact worst case, monte-carlo, or all")
    p.add_argument("--samples", type=int, default=10_000,
                   help=f"Monte Carlo samples (default 10000, at most {kin.propagation.MAX_SAMPLES:,}: about 8 min); "
                   "memory does not grow with the count, progress is shown on stderr from 200000")
    p.add_argument("--sampler", choices=("random", "sobol"), default="random",
                   help="pseudo-random draws (default) or a scrambled Sobol sequence")
    p.add_argument("--distribution", choices=("uniform", "normal"), default="uniform",
                   help="uniform on ±Δ (σ = Δ/√3) or normal with ±Δ = ±k·σ")
    p.add_argument("--k-sigma", type=float, default=3.0, help="k for the normal distribution (default 3, > 0)")
    p.add_argument("--confidence", type=float, default=0.95, help="ellipsoid confidence, in (0, 1) (default 0.95)")
    p.add_argument("--seed", type=int, default=0, help="random seed of the Monte Carlo (an integer >= 0)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=run)


def _mm(x) -> list[float] | float:
    v = np.asarray(x) * 1e3
    return float(v) if v.ndim == 0 else v.tolist()


def _deg(x) -> list[float] | float:
    v = np.degrees(np.asarray(x))
    return float(v) if v.ndim == 0 else v.tolist()


def _echo(x):
    """An input echoed back in the user's units, rounded to 12 significant digits so that the
    round trip mm/deg → SI → mm/deg gives back what was typed (120, not 119.99999999999999)."""
    if isinstance(x, dict):
        return {k: _echo(v) for k, v in x.items()}
    if isinstance(x, list | tuple | np.ndarray):
        return [_echo(v) for v in x]
    return float(f"{float(x):.12g}") + 0.0


def _cells(values, width: int = 12) -> list[str]:
    """Right-aligned cells for one row that never run into each other: 6 decimals while the numbers
    are small, fewer as they grow (same for the whole row), exponent form beyond 10^9; always at
    least one space between cells."""
    v = [float(x) for x in np.atleast_1d(values)]
    big = max((abs(x) for x in v if np.isfinite(x)), default=0.0)
    digits = len(f"{big:.0f}")
    if digits > 9:
        texts = [f"{x:.4e}" for x in v]
    else:
        decimals = max(0, min(6, width - 3 - digits))
        texts = [f"{x:.{decimals}f}" for x in v]
    return [t.rjust(width) if len(t) < width else " " + t for t in texts]


def analyse(robot: kin.DHRobot, q: np.ndarray, tol: kin.Tolerances, args, progress=None) -> dict:
    """All requested figures for one tolerance set, in mm and degrees."""
    out: dict = {}
    wc = kin.worst_case(robot, q, tol)
    cov = kin.covariance(robot, q, tol, args.distribution, args.k_sigma)
    ell = kin.ellipsoid(cov[:3, :3], args.confidence)
    ell_o = kin.ellipsoid(cov[3:, 3:], args.confidence)
    out["first_order"] = {
        "e_axis_mm": _mm(wc.axis),
        "e_g_mm": _mm(wc.global_error),
        "orientation_deg": _deg(wc.orientation),
        "std_mm": _mm(np.sqrt(np.diag(cov)[:3])),
        "ellipsoid_radii_mm": _mm(ell.radii),
        "ellipsoid_axes": ell.axes.T.tolist(),
        "orientation_ellipsoid_radii_deg": _deg(ell_o.radii),
        "confidence": args.confidence,
    }
    if args.method in ("exact", "all"):
        ex = kin.exact_worst_case(robot, q, tol)
        out["exact"] = {
            "e_axis_mm": _mm(ex.axis),
            "e_g_mm": _mm(ex.global_error),
            "max_norm_mm": _mm(ex.norm),
            "ratio_to_first_order": np.nan_to_num(ex.ratio, nan=1.0).tolist(),
            "method": ex.method,
        }
    if args.method in ("monte-carlo", "all"):
        mc = kin.monte_carlo(robot, q, tol, n_samples=args.samples, distribution=args.distribution,
                             seed=args.seed, sampler=args.sampler, k_sigma=args.k_sigma,
                             keep_errors=False, progress=progress,
                             chunk_size=max(4096, min(1 << 17, args.samples // 20)))  # >= 20 chunks: 10 % steps
        q50, q95, q99 = mc.quantile([0.5, 0.95, 0.99])
        out["monte_carlo"] = {
            "samples": mc.n_samples,
            "sampler": mc.sampler,
            "e_axis_max_mm": _mm(mc.axis_max),
            "e_g_mm": _mm(mc.global_error),
            "std_mm": _mm(np.sqrt(np.diag(mc.covariance)[:3])),
            "mean_mm": _mm(mc.mean[:3]),
            "norm_quantiles_mm": {"50%": _mm(q50), "95%": _mm(q95), "99%": _mm(q99)},
            "orientation_max_deg": _deg(mc.orientation_max),
        }
    return out


def format_table(report: dict) -> str:
    lines = [
        f"robot {report['robot']} ({report['convention']} DH), q [deg|mm] = "
        + ", ".join(f"{v:g}" for v in report["q"]),
        "tolerances: " + ", ".join(f"{k} {v}" for k, v in report["tolerances"].items()),
    ]
    p = report["tool_position_mm"]
    lines.append(f"nominal tool position [mm]: {p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}")
    for mode, res in report["results"].items():
        fo = res["first_order"]
        lines += ["", f"== {mode} ==", f"{'':32}{'x':>12}{'y':>12}{'z':>12}"]

        def row(label, v, lines=lines):
            lines.append(f"{label:<32}" + "".join(_cells(v)))

        row("first-order bound e_i [mm]", fo["e_axis_mm"])
        row("first-order e_g (eq. 11) [mm]", fo["e_g_mm"])
        row("orientation bound [deg]", fo["orientation_deg"])
        row("std dev [mm]", fo["std_mm"])
        if "exact" in res:
            ex = res["exact"]
            row(f"exact worst case [mm] ({ex['method']})", ex["e_axis_mm"])
            row("exact / first-order", ex["ratio_to_first_order"])
            row("exact e_g [mm]", ex["e_g_mm"])
            row("exact max |e| [mm]", ex["max_norm_mm"])
        if "monte_carlo" in res:
            mc = res["monte_carlo"]
            row(f"MC max |e_i| [mm] (n={mc['samples']})", mc["e_axis_max_mm"])
            row("MC std dev [mm]", mc["std_mm"])
            row("MC e_g [mm]", mc["e_g_mm"])
            qs = mc["norm_quantiles_mm"]
            row("MC |e| 50% / 95% / 99% [mm]", [qs["50%"], qs["95%"], qs["99%"]])
        # the semi-axes are sorted, largest first, along the ellipsoid's own axes: not x, y, z
        radii = ", ".join(c.strip() for c in _cells(fo["ellipsoid_radii_mm"]))
        lines.append(f"{fo['confidence']:.0%} ellipsoid semi-axes [mm], largest first (not x/y/z): {radii}")
    return "\n".join(lines)


PROGRESS_FROM = 200_000
"""Monte Carlo runs of at least this many samples report their progress on stderr."""


def run(args) -> int:
    robot = robot_from_args(args)
    q = joint_values(robot, args)
    tol = tolerances_from_args(args, robot)
    if not (0 < args.confidence < 1):
        raise CLIError(f"--confidence: expected a probability in (0, 1), got {args.confidence:g}")
    check_positive("--k-sigma", args.k_sigma)
    check_seed(args.seed)
    monte_carlo = args.method in ("monte-carlo", "all")
    if monte_carlo:
        check_count("--samples", args.samples, 2, kin.propagation.MAX_SAMPLES)
    modes = ["accuracy", "repeatability"] if args.mode == "both" else [args.mode]
    report = {
        "robot": robot.name,
        "convention": robot.convention,
        "q": _echo(args.q_deg if args.q_deg is not None else robot.to_display(q)),
        "tolerances": _echo(tol.to_mm_deg()),
        "distribution": args.distribution,
        "tool_position_mm": _mm(kin.fkine(robot, q)[:3, 3]),
        "results": {},
    }
    for mode in modes:
        t = tol if mode == "accuracy" else tol.repeatability(robot.joint_types)
        show = monte_carlo and args.samples >= PROGRESS_FROM
        progress = progress_reporter(f"Monte Carlo ({mode})") if show else None
        report["results"][mode] = analyse(robot, q, t, args, progress=progress)
    if args.json:
        print(json.dumps(report, indent=2, allow_nan=False, default=_json_default))
    else:
        print(format_table(report))
    return 0


def _json_default(x):
    if isinstance(x, np.generic):
        return x.item()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")

