"""``armtol iso9283``: the ISO 9283 test cube, its poses P1–P5 and their pose characteristics."""

from __future__ import annotations

import json


def add_parser(sub) -> None:
    from .common import add_robot_args, add_tolerance_args

    p = sub.add_parser(
        "iso9283",
        help="place the ISO 9283 test cube, reach P1-P5 by IK and print AP/RP as the standard lays them out",
        description="The largest test cube around --centre-mm (default: in front of the robot) or inside "
        "--region-mm, P1-P5 on its diagonal plane at 10 %% of the diagonal from the corners, reached by IK within "
        "the joint limits away from singularities; AP and RP from simulated visits of one simulated robot.",
    )
    add_robot_args(p)
    add_tolerance_args(p)
    p.add_argument("--centre-mm", type=float, nargs=3, metavar=("X", "Y", "Z"), help="cube centre, world frame, mm")
    p.add_argument("--size-mm", type=float, default=None, help="cube edge, mm (default: the largest reachable)")
    p.add_argument("--region-mm", type=float, nargs=6, metavar=("XMIN", "XMAX", "YMIN", "YMAX", "ZMIN", "ZMAX"),
                   help="the largest cube inside this box, mm")
    p.add_argument("--plane", default="C1-C2-C7-C8",
                   choices=("C1-C2-C7-C8", "C2-C3-C8-C5", "C3-C4-C5-C6", "C4-C1-C6-C7"))
    p.add_argument("--orientation", choices=("down", "free"), default="down",
                   help="tool orientation at the poses: tool z down (default), or free (position only)")
    p.add_argument("--cycles", type=int, default=30, help="visits of each pose (the standard: 30)")
    p.add_argument("--distribution", choices=("uniform", "normal"), default="uniform")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true", help="print the cube and the characteristics as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    import numpy as np

    from kin import iso9283 as I

    from .common import robot_from_args, tolerances_from_args

    robot = robot_from_args(args)
    tol = tolerances_from_args(args, robot)
    if args.cycles < 2:
        raise ValueError(f"--cycles: expected at least 2 visits, got {args.cycles}")
    if args.seed < 0:
        raise ValueError(f"--seed: expected a non-negative integer, got {args.seed}")
    if args.centre_mm is not None and args.region_mm is not None:
        raise ValueError("give either --centre-mm or --region-mm, not both")
    if args.size_mm is not None and not args.size_mm > 0:
        raise ValueError(f"--size-mm: expected a positive edge length, got {args.size_mm}")
    region = None
    if args.region_mm is not None:
        region = np.asarray(args.region_mm, dtype=float).reshape(3, 2) * 1e-3
        if np.any(region[:, 1] <= region[:, 0]):
            raise ValueError("--region-mm: expected XMIN < XMAX, YMIN < YMAX, ZMIN < ZMAX")
    centre = None if args.centre_mm is None else np.asarray(args.centre_mm, dtype=float) * 1e-3
    try:
        cube = I.cube(robot, centre=centre, size=None if args.size_mm is None else args.size_mm * 1e-3,
                      region=region, orientation="down" if args.orientation == "down" else None, plane=args.plane,
                      seed=args.seed)
    except ValueError as exc:
        option = "--region-mm" if region is not None else "--size-mm" if args.size_mm else "--centre-mm"
        raise ValueError(f"{option}: {exc}") from None
    pc = I.cube_characteristics(robot, cube, tol, n_cycles=args.cycles, distribution=args.distribution, seed=args.seed)
    if args.json:
        out = {"cube": cube.to_dict(), "tolerances": tol.to_mm_deg(), "cycles": args.cycles,
               "poses": [{"name": f"P{k + 1}", "AP_P_mm": float(pc.ap_p[k] * 1e3),
                          "AP_mm": (pc.ap[k] * 1e3).tolist(), "AP_abc_deg": np.degrees(pc.ap_abc[k]).tolist(),
                          "RP_l_mm": float(pc.rp[k] * 1e3), "RP_abc_deg": np.degrees(pc.rp_abc[k]).tolist()}
                         for k in range(5)]}
        print(json.dumps(out, indent=2))
        return 0
    print(cube.summary())
    print()
    print(I.iso_table(pc))
    return 0
