"""``armtol doe``: run a designed experiment on tolerances and write a report folder (headless)."""

from __future__ import annotations

STUDIES = ("seed-link1", "seed-arm", "seed-table5", "whole-arm", "custom")


def add_parser(sub) -> None:
    from .common import add_force_arg, add_robot_args

    p = sub.add_parser(
        "doe",
        help="design of experiments on DH tolerances, with a report folder",
        description="Studies: seed-link1 (the seed's 2^3 on link 1, response e_g^2 at frame 1), seed-arm (the "
        "same deviations on every link, at the tool), seed-table5 (the seed's Table 5 responses as printed), "
        "whole-arm (2^4 on the tolerances of all links at the tool), custom (--factor ...). "
        "An existing report folder with armtol's files in it is refused unless --force.",
    )
    p.add_argument("study", choices=STUDIES, help="which study to run (see above)")
    p.add_argument("--out", default=None, help="report folder (default reports/<study>)")
    add_force_arg(p)
    p.add_argument("--model", choices=("linear", "interactions", "full"), default="interactions",
                   help="terms fitted: main effects, + two-factor interactions (default), or all interactions")
    add_robot_args(p)
    p.add_argument("--factor", action="append", default=[], metavar="NAME:KIND:LOW:HIGH[:LINKS]",
                   help="custom factor, e.g. a:a:0.063:0.127 or t1:theta:0.005:0.01:1,2 (mm / degrees; "
                   "links 1-based, default all)")
    p.add_argument("--response", choices=("e_g", "e_g2"), default="e_g",
                   help="custom study's response: e_g (mm, default) or e_g squared (mm²)")
    p.add_argument("--frame", type=int, default=None, help="link frame number instead of the tool (1..n)")
    p.add_argument("--aggregate", choices=("max", "mean"), default="max",
                   help="over several poses: eq. (11) on the per-axis maxima (default) or the mean e_g")
    p.add_argument("--mode", choices=("accuracy", "repeatability"), default="accuracy",
                   help="accuracy: all tolerances (default); repeatability: joint variables only (seed 3.3)")
    p.add_argument("--levels", choices=("tolerance", "deviation"), default="tolerance",
                   help="factor levels read as ± tolerance bounds (first-order e_g, default) or signed deviations "
                   "(exact error)")
    p.add_argument("--center-points", type=int, default=0, help="centre runs added to the design (default 0)")
    p.add_argument("--design", default="full",
                   help="full (2^k), pb (Plackett-Burman) or a fractional generator such as 'a b c abc'")
    p.set_defaults(func=run)


def parse_factor(text: str):
    from doe.experiments import Factor

    parts = text.split(":")
    if len(parts) not in (4, 5):
        raise ValueError(f"--factor {text!r}: expected NAME:KIND:LOW:HIGH[:LINKS]")
    name, kind, low, high = parts[:4]
    try:
        lo, hi = float(low), float(high)
        links = tuple(int(x) for x in parts[4].split(",")) if len(parts) == 5 else None
    except ValueError as exc:
        raise ValueError(f"--factor {text!r}: levels must be numbers and links integers") from exc
    return Factor(name, kind, lo, hi, links)


def _design(spec: str, k: int):
    import doe

    if spec == "full":
        return None
    if spec == "pb":
        return doe.plackett_burman(k)
    ff = doe.fractional_factorial(spec)
    if ff.design.shape[1] != k:
        raise ValueError(f"--design {spec!r}: has {ff.design.shape[1]} columns for {k} factors")
    return ff.design


def run(args) -> int:
    import doe
    from doe import experiments as E
    from doe.report import conclusion, report_names, write_report

    from .common import check_count, joint_values, prepare_out_dir, robot_from_args, writing_to

    out_path = args.out or f"reports/{args.study}"
    prepare_out_dir(out_path, args.force, report_names(), create=False)  # refuse before the work, not after
    check_count("--center-points", args.center_points, 0, 1000)
    notes = ""
    if args.study == "seed-table5":
        D = doe.full_factorial(3)
        fit = doe.fit(D, E.SEED_TABLE5_Y, E.SEED_NAMES, args.model)
        experiment = None
        notes = ("The seed's Table 5 responses exactly as printed, rows in its order (α alternating fastest, "
                 "then a, then d). Run 3-6's 0.0020098 is a misprint of 0.020098 (= 0.063² + 0.127²): "
                 "see docs/paper-replication.md.")
        title = "The seed's Table 5, analysed as printed"
    else:
        robot = robot_from_args(args)
        if args.study == "seed-link1":
            experiment, title = E.seed_link1_study(robot), "The seed's 2³ on link 1 (e_g² at frame 1)"
        elif args.study == "seed-arm":
            q = joint_values(robot, args) if (args.q_deg or args.pose) else None
            experiment, title = E.seed_arm_study(robot, q), "The seed's deviations on every link (e_g² at the tool)"
        elif args.study == "whole-arm":
            q = joint_values(robot, args) if (args.q_deg or args.pose) else None
            experiment = E.whole_arm_tolerance_study(robot, q, mode=args.mode)
            title = "Tolerances of the whole arm (first-order e_g at the tool)"
        else:
            if args.frame is not None:
                check_count("--frame", args.frame, 1, robot.n)
            if not args.factor:
                raise ValueError("custom study: give at least one --factor NAME:KIND:LOW:HIGH[:LINKS]")
            factors = [parse_factor(f) for f in args.factor]
            q = joint_values(robot, args)
            experiment = E.tolerance_experiment(
                robot, q, factors, design=_design(args.design, len(factors)), response=args.response,
                frame=args.frame, aggregate=args.aggregate, mode=args.mode, levels=args.levels,
                center_points=args.center_points,
            )
            title = "Custom tolerance study"
        fit = experiment.fit(args.model)
    out = prepare_out_dir(out_path, args.force, report_names())
    with writing_to("--out", out):
        path = write_report(fit, out, experiment, title=title, notes=notes)
    print(fit.summary())
    print()
    print(conclusion(fit, experiment))
    print(f"\nreport: {path}")
    return 0
