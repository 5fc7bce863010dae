"""Command-line pieces shared by the sub-commands: robot, pose and tolerance options in mm/deg."""

from __future__ import annotations

import sys
import time

import numpy as np

import kin


def add_robot_args(p) -> None:
    p.add_argument("--robot", default="puma560",
                   help=f"preset ({', '.join(kin.preset_names())}) or robot file (.toml); default puma560")
    p.add_argument("--convention", choices=("standard", "modified"), default=None,
                   help="table of a preset (puma560: modified, the default, or standard)")
    p.add_argument("--q-deg", type=float, nargs="+", metavar="Q",
                   help="joint values: degrees for revolute joints, mm for prismatic ones")
    p.add_argument("--pose", help="a named pose of the robot file instead of --q-deg (e.g. qz)")
    p.add_argument("--tool-mm", type=float, nargs=3, metavar=("X", "Y", "Z"),
                   help="a tool point offset in the last link frame, mm (replaces the file's tool)")


def add_tolerance_args(p) -> None:
    g = p.add_argument_group("tolerances (± bounds; one value for all links or one per link)")
    g.add_argument("--da-mm", type=float, nargs="+", default=[0.0], help="Δa in mm")
    g.add_argument("--dd-mm", type=float, nargs="+", default=[0.0], help="Δd in mm")
    g.add_argument("--dalpha-deg", type=float, nargs="+", default=[0.0], help="Δα in degrees")
    g.add_argument("--dtheta-deg", type=float, nargs="+", default=[0.0], help="Δθ (encoder) in degrees")


def robot_from_args(args) -> kin.DHRobot:
    robot = kin.load_robot(args.robot, convention=args.convention)
    if getattr(args, "tool_mm", None):
        T = np.eye(4)
        T[:3, 3] = np.asarray(args.tool_mm) * 1e-3
        robot = robot.replace(tool=T)
    return robot


def joint_values(robot: kin.DHRobot, args) -> np.ndarray:
    """``q`` in SI from ``--q-deg`` (deg / mm) or ``--pose``; default: the first named pose or zeros."""
    if args.q_deg is not None and args.pose is not None:
        raise ValueError("give either --q-deg or --pose, not both")
    if args.pose is not None:
        if args.pose not in robot.named_poses:
            names = ", ".join(robot.named_poses) or "none"
            raise ValueError(f"--pose: {args.pose!r} is not a named pose of {robot.name} (has: {names})")
        return robot.named_poses[args.pose].copy()
    if args.q_deg is None:
        return next(iter(robot.named_poses.values())).copy() if robot.named_poses else np.zeros(robot.n)
    if len(args.q_deg) != robot.n:
        raise ValueError(f"--q-deg: expected {robot.n} values for {robot.name}, got {len(args.q_deg)}")
    raw = np.asarray(args.q_deg, dtype=float)
    if not np.isfinite(raw).all():
        raise ValueError("--q-deg: values must be finite")
    return np.where(robot.is_revolute, np.radians(raw), raw * 1e-3)


def _per_link(name: str, values: list[float], n: int):
    if len(values) == 1:
        return values[0]
    if len(values) != n:
        raise ValueError(f"{name}: expected 1 value or {n} (one per link), got {len(values)}")
    return values


def tolerances_from_args(args, robot: kin.DHRobot) -> kin.Tolerances:
    n = robot.n
    try:
        return kin.Tolerances.from_mm_deg(
            a=_per_link("--da-mm", args.da_mm, n),
            d=_per_link("--dd-mm", args.dd_mm, n),
            alpha=_per_link("--dalpha-deg", args.dalpha_deg, n),
            theta=_per_link("--dtheta-deg", args.dtheta_deg, n),
        )
    except ValueError as exc:
        raise ValueError(f"{exc} (tolerances are ± bounds in mm / degrees)") from exc


def progress_bar(label: str, stream=None):
    """A ``progress(done, total)`` callback drawing a one-line bar on stderr."""
    stream = stream or sys.stderr
    start = time.perf_counter()

    def update(done: int, total: int) -> None:
        frac = done / total if total else 1.0
        width = 30
        filled = int(frac * width)
        rate = done / max(time.perf_counter() - start, 1e-9)
        stream.write(f"\r{label} [{'#' * filled}{'.' * (width - filled)}] {frac:6.1%} {rate:,.0f}/s")
        if done >= total:
            stream.write("\n")
        stream.flush()

    return update
