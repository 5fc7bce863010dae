"""Command-line pieces shared by the sub-commands: robot, pose and tolerance options in mm/deg,
checks that name the option a user typed, report folders that are never silently overwritten,
and progress lines."""

from __future__ import annotations

import contextlib
import math
import os
import sys
import time
from collections.abc import Iterable
from pathlib import Path

import numpy as np

import kin
from kin._checks import count, excerpt


class CLIError(ValueError):
    """A bad command line or an unusable path: ``armtol <cmd>: error: <message>``, status 2."""


# -- checks that name the option -------------------------------------------------------------------


def check_count(option: str, value: int, minimum: int = 1, maximum: int | None = None) -> int:
    """An integer option within bounds, e.g. ``--samples``; the message names ``option``."""
    try:
        return count(option, value, minimum, maximum)
    except ValueError as exc:
        raise CLIError(str(exc)) from None


def check_positive(option: str, value: float, allow_zero: bool = False) -> float:
    """A finite number > 0 (or >= 0), e.g. ``--k-sigma``, ``--noise-mm``."""
    if not math.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        raise CLIError(f"{option}: expected a finite number {'>= 0' if allow_zero else '> 0'}, got {value:g}")
    return float(value)


def check_seed(value: int) -> int:
    """``--seed``: an integer >= 0 (what numpy's generators accept)."""
    return check_count("--seed", value, 0)


def add_force_arg(p) -> None:
    p.add_argument("--force", action="store_true",
                   help="overwrite armtol's own files in an existing report folder (nothing else there is touched)")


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
        if not np.isfinite(args.tool_mm).all():
            raise CLIError(f"--tool-mm: values must be finite, got {' '.join(f'{v:g}' for v in args.tool_mm)}")
        T = np.eye(4)
        T[:3, 3] = np.asarray(args.tool_mm) * 1e-3
        robot = robot.replace(tool=T)
    return robot


def joint_values(robot: kin.DHRobot, args) -> np.ndarray:
    """``q`` in SI from ``--q-deg`` (deg / mm) or ``--pose``; default: the robot's home pose (its
    first named pose, or zeros)."""
    if args.q_deg is not None and args.pose is not None:
        raise CLIError("give either --q-deg or --pose, not both")
    if args.pose is not None:
        if args.pose not in robot.named_poses:
            names = ", ".join(robot.named_poses) or "none"
            raise CLIError(f"--pose: {excerpt(args.pose)} is not a named pose of {robot.name} (has: {names})")
        return robot.named_poses[args.pose].copy()
    if args.q_deg is None:
        return robot.home_pose()
    if len(args.q_deg) != robot.n:
        raise CLIError(f"--q-deg: expected {robot.n} values for {robot.name}, got {len(args.q_deg)}")
    raw = np.asarray(args.q_deg, dtype=float)
    if not np.isfinite(raw).all():
        raise CLIError("--q-deg: values must be finite")
    return robot.from_display(raw, "--q-deg")


TOLERANCE_OPTIONS = (("--da-mm", "da_mm", "a"), ("--dd-mm", "dd_mm", "d"),
                     ("--dalpha-deg", "dalpha_deg", "alpha"), ("--dtheta-deg", "dtheta_deg", "theta"))


def tolerances_from_args(args, robot: kin.DHRobot) -> kin.Tolerances:
    """The ± bounds of ``--da-mm``, ``--dd-mm``, ``--dalpha-deg``, ``--dtheta-deg`` (one value, or one per link)."""
    n = robot.n
    given = {}
    for option, attr, field in TOLERANCE_OPTIONS:
        values = getattr(args, attr)
        if len(values) not in (1, n):
            raise CLIError(f"{option}: expected 1 value or {n} (one per link), got {len(values)}")
        for v in values:
            if not math.isfinite(v):
                raise CLIError(f"{option}: must be finite, got {v:g}")
            if v < 0:
                raise CLIError(f"{option}: a ± bound must be >= 0, got {v:g} (tolerances are ± bounds in mm / degrees)")
        given[field] = values[0] if len(values) == 1 else values
    return kin.Tolerances.from_mm_deg(**given)


def progress_reporter(label: str, stream=None, step: float = 0.1):
    """A ``progress(done, total)`` callback for long runs, on stderr.

    On a terminal: a one-line bar redrawn in place. Otherwise (a log file, a pipe, CI): one line
    each time another ``step`` (10 %) of the work is done, with the elapsed time and the rate.
    """
    stream = stream or sys.stderr
    start = time.perf_counter()
    try:
        tty = stream.isatty()
    except (AttributeError, ValueError):
        tty = False
    shown = [0]

    def update(done: int, total: int) -> None:
        frac = done / total if total else 1.0
        elapsed = time.perf_counter() - start
        rate = done / max(elapsed, 1e-9)
        if tty:
            width = 30
            filled = int(frac * width)
            stream.write(f"\r{label} [{'#' * filled}{'.' * (width - filled)}] {frac:6.1%} {rate:,.0f}/s")
            if done >= total:
                stream.write("\n")
        else:
            tick = int(frac / step + 1e-9)
            if tick <= shown[0]:
                return
            shown[0] = tick
            stream.write(f"{label}: {frac:.0%} ({done:,} of {total:,}, {elapsed:.1f} s, {rate:,.0f}/s)\n")
        stream.flush()

    return update


progress_bar = progress_reporter  # the former name


# -- output paths ----------------------------------------------------------------------------------


def _why(exc: OSError) -> str:
    where = f" ({exc.filename})" if getattr(exc, "filename", None) else ""
    return f"{exc.strerror or exc}{where}"


@contextlib.contextmanager
def writing_to(option: str, path) -> Iterable[None]:
    """Turn any ``OSError`` raised inside into ``CLIError("<option> <path>: cannot write: ...")``."""
    try:
        yield
    except OSError as exc:
        raise CLIError(f"{option} {path}: cannot write: {_why(exc)}") from None


def prepare_out_dir(path, force: bool, own_names: Iterable[str], option: str = "--out", create: bool = True) -> Path:
    """The report folder ``path``, created if need be, for writing the files ``own_names`` into.

    The one rule for every command that writes a folder: a folder that already holds any of
    ``own_names`` (armtol's output) is refused unless ``force`` — the message names ``--force`` —
    and even then only those names are overwritten; nothing else in the folder is read, moved or
    deleted. An own name that is a symbolic link or a folder is refused (armtol never writes
    through a link). Problems with the path (a regular file, a read-only or virtual file system …)
    raise :class:`CLIError` naming ``option``. ``create=False`` only checks (call it before long
    work, then again with ``create=True`` to write).
    """
    out = Path(path)
    own = list(own_names)
    if out.exists() and not out.is_dir():
        raise CLIError(f"{option} {out}: exists and is not a folder")
    if out.is_dir():
        links = [n for n in own if (out / n).is_symlink()]
        if links:
            raise CLIError(f"{option} {out}: {links[0]} is a symbolic link; armtol does not write through links")
        present = [n for n in own if (out / n).exists()]
        if present and not force:
            shown = ", ".join(present[:4]) + (f" and {len(present) - 4} more" if len(present) > 4 else "")
            raise CLIError(f"{option} {out}: already holds armtol output ({shown}); pass --force to overwrite "
                           "those files (nothing else in the folder is touched), or choose another --out")
        dirs = [n for n in present if (out / n).is_dir()]
        if dirs:
            raise CLIError(f"{option} {out}: {dirs[0]} is a folder, not a file armtol wrote")
    if not create:
        return out
    with writing_to(option, out):
        out.mkdir(parents=True, exist_ok=True)
        for n in own:
            (out / n).parent.mkdir(parents=True, exist_ok=True)
        if not os.access(out, os.W_OK):
            raise PermissionError(13, "Permission denied", str(out))
    return out


def prepare_out_file(path, force: bool, option: str) -> Path:
    """A single output file (e.g. ``--simulate-to``): refused if it exists, unless ``force``."""
    out = Path(path)
    if out.is_symlink() or (out.exists() and not out.is_file()):
        raise CLIError(f"{option} {out}: not a regular file")
    if out.exists() and not force:
        raise CLIError(f"{option} {out}: exists; pass --force to overwrite it, or choose another name")
    with writing_to(option, out):
        out.parent.mkdir(parents=True, exist_ok=True)
    return out
