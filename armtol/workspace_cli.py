"""``armtol workspace``: the accuracy map over the whole workspace, in-process or on a Dask cluster."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

OUTPUT_MARKERS = ("report.md", "summary.json", "map.npz", "design.csv", "fit.txt", "identified.csv")
"""Files that mark a folder as holding armtol output."""


def prepare_out(out: str, force: bool) -> Path:
    """The report folder, created; refuses (``ValueError``) one that already holds armtol output
    unless ``force``."""
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise ValueError(f"--out {out}: exists and is not a folder")
    if path.is_dir() and not force:
        found = [m for m in OUTPUT_MARKERS if (path / m).exists()]
        if found:
            raise ValueError(f"--out {out}: already holds armtol output ({', '.join(found)}); "
                             "pass --force to overwrite it, or choose another folder")
    path.mkdir(parents=True, exist_ok=True)
    return path


def add_parser(sub) -> None:
    from .common import add_robot_args, add_tolerance_args

    p = sub.add_parser(
        "workspace",
        help="accuracy map over the whole workspace (first order, optional Monte Carlo), with a report folder",
        description="Samples joint vectors within the limits, evaluates the first-order bounds (eq. 10-11), the "
        "ellipsoid and optionally a Monte Carlo at every pose, and writes map.npz, summary.json, figures and "
        "report.md. --workers N runs the chunks on a local Dask cluster, --scheduler URL on an existing one.",
    )
    add_robot_args(p)
    add_tolerance_args(p)
    p.add_argument("--samples", type=int, required=True, help="number of poses (joint vectors)")
    p.add_argument("--sampler", choices=("sobol", "uniform"), default="sobol", help="how poses are drawn")
    p.add_argument("--margin", type=float, default=0.0, help="fraction of each joint range left free at both ends")
    p.add_argument("--mc", type=int, default=0, metavar="K", help="Monte Carlo samples per pose (0: none)")
    p.add_argument("--mode", choices=("accuracy", "repeatability"), default="accuracy")
    p.add_argument("--distribution", choices=("uniform", "normal"), default="uniform")
    p.add_argument("--confidence", type=float, default=0.95, help="ellipsoid probability (default 0.95)")
    p.add_argument("--seed", type=int, default=0, help="seed of the poses and of the Monte Carlo")
    p.add_argument("--chunk", type=int, default=None, help="poses per task (default: automatic)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, default=None, metavar="N",
                   help="start a local Dask cluster of N single-threaded worker processes")
    g.add_argument("--scheduler", default=None, metavar="URL", help="use a running Dask cluster, e.g. tcp://host:8786")
    p.add_argument("--section-mm", type=float, default=None, metavar="Z",
                   help="height of the section figure, mm (default: the median height)")
    p.add_argument("--csv", action="store_true", help="also write map.csv (one row a pose)")
    p.add_argument("--out", default="reports/workspace", help="report folder (default reports/workspace)")
    p.add_argument("--force", action="store_true", help="overwrite a report folder that holds armtol output")
    p.set_defaults(func=run)


class cluster_client:
    """Context manager: ``None`` (in-process), a ``LocalCluster`` of ``workers`` single-threaded
    processes (``NUMBA_NUM_THREADS=1`` in each), or a client of the scheduler at ``url``."""

    def __init__(self, workers: int | None, url: str | None):
        self.workers, self.url = workers, url
        self.cluster = self.client = None

    def __enter__(self):
        if self.workers is None and self.url is None:
            return None
        option = "--workers" if self.workers is not None else "--scheduler"
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise ValueError(f"{option}: needs Dask (pip install 'armtol[cluster]')") from None
        import logging

        logging.getLogger("distributed").setLevel(logging.ERROR)  # no INFO chatter on stderr, at start or close
        if self.workers is not None:
            self.cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                        dashboard_address=":0",  # any free port: no clash with a running 8787
                                        env={"NUMBA_NUM_THREADS": "1"},
                                        silence_logs=40)
            self.client = Client(self.cluster)
        else:
            try:
                self.client = Client(self.url, timeout=5)
            except (OSError, TimeoutError, ValueError) as exc:
                raise ValueError(f"--scheduler {self.url}: cannot connect to a Dask scheduler there ({exc})") from None
        return self.client

    def __exit__(self, *exc):
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        return False


def _check(args, robot) -> None:
    from kin.workspace import MAX_POSES

    if args.samples < 1:
        raise ValueError(f"--samples: expected a whole number >= 1, got {args.samples}")
    if args.samples > MAX_POSES:
        raise ValueError(f"--samples: at most {MAX_POSES:,} poses, got {args.samples:,}")
    if args.mc < 0 or args.mc == 1:
        raise ValueError(f"--mc: expected 0 (no Monte Carlo) or at least 2 samples a pose, got {args.mc}")
    if args.samples * max(args.mc, 1) > 10**10:
        raise ValueError(f"--samples x --mc = {args.samples * args.mc:,} perturbed poses is too many (at most 1e10)")
    if args.workers is not None and not (1 <= args.workers <= 256):
        raise ValueError(f"--workers: expected 1..256, got {args.workers}")
    if args.chunk is not None and args.chunk < 1:
        raise ValueError(f"--chunk: expected a whole number >= 1, got {args.chunk}")
    if not (0.0 <= args.margin < 0.5):
        raise ValueError(f"--margin: expected 0 <= margin < 0.5, got {args.margin}")
    if not (0.0 < args.confidence < 1.0):
        raise ValueError(f"--confidence: expected a probability in (0, 1), got {args.confidence}")
    if args.seed < 0:
        raise ValueError(f"--seed: expected a non-negative integer, got {args.seed}")


def write_report(result, folder: Path, figures: dict, elapsed: float, where: str) -> Path:
    """``report.md`` for an accuracy map, opening with the conclusion."""
    s = result.summary()
    e, w = s["e_g_mm"], s["worst_region"]
    lines = [f"# Accuracy over the workspace: {result.robot_name}", "", result.conclusion(s), "",
             "## Settings", "",
             f"- {len(result):,} poses, {result.mode}; tolerances {json.dumps(result.tolerances)} (± bounds, "
             f"{result.distribution})",
             f"- ellipsoid confidence {result.confidence:g}; Monte Carlo: "
             + (f"{result.n_samples} samples a pose, seed {result.seed}" if result.n_samples else "none"),
             f"- computed {where} in {elapsed:.1f} s", "",
             "## Percentiles [mm]", "", "| quantity | median | 90 % | 99 % | max |", "|---|---|---|---|---|",
             f"| e_g (eq. 11) | {e['p50']:.4g} | {e['p90']:.4g} | {e['p99']:.4g} | {e['max']:.4g} |"]
    r = s["largest_radius_mm"]
    lines.append(f"| largest ellipsoid semi-axis | {r['p50']:.4g} | {r['p90']:.4g} | {r['p99']:.4g} | {r['max']:.4g} |")
    if "monte_carlo" in s:
        for key, name in (("rms_mm", "Monte Carlo rms \\|e\\|"), ("max_mm", "Monte Carlo max \\|e\\|")):
            m = s["monte_carlo"][key]
            lines.append(f"| {name} | {m['p50']:.4g} | {m['p90']:.4g} | {m['p99']:.4g} | {m['max']:.4g} |")
    mp = s["max_pose"]
    lines += ["", "## Where", "",
              f"- largest e_g {mp['e_g_mm']:.4g} mm at pose {mp['index']}: q = "
              f"[{', '.join(f'{v:.2f}' for v in mp['q'])}] ({mp['q_units']}), tool at "
              f"({', '.join(f'{v:.1f}' for v in mp['position_mm'])}) mm",
              f"- the worst {w['fraction']:.0%} ({w['poses']:,} poses, e_g ≥ {w['e_g_from_mm']:.4g} mm): reach "
              f"{w['reach_mm']['min']:.0f}–{w['reach_mm']['max']:.0f} mm (all: {w['reach_all_mm']['min']:.0f}–"
              f"{w['reach_all_mm']['max']:.0f}), height {w['height_mm']['min']:.0f}–{w['height_mm']['max']:.0f} mm "
              f"(all: {w['height_all_mm']['min']:.0f}–{w['height_all_mm']['max']:.0f})",
              f"- Spearman correlation of e_g with the distance from the base axis {w['spearman_e_g_reach']:.2f}, "
              f"from the base origin {w['spearman_e_g_distance']:.2f}", "", "## Figures", ""]
    for name, path in figures.items():
        lines.append(f"![{name}](figures/{path.name})")
    lines += ["", "Files: `map.npz` (kin.workspace.AccuracyMap.load), `summary.json`"
              + (", `map.csv`" if (folder / "map.csv").exists() else "") + "."]
    path = folder / "report.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def run(args) -> int:
    from kin import workspace as W

    from .common import progress_bar, robot_from_args, tolerances_from_args

    robot = robot_from_args(args)
    _check(args, robot)
    tol = tolerances_from_args(args, robot)
    tol_used = tol.repeatability(robot.joint_types) if args.mode == "repeatability" else tol
    if tol_used.is_zero():
        raise ValueError("tolerances: all zero for this mode; give at least one of --da-mm, --dd-mm, --dalpha-deg, "
                         "--dtheta-deg")
    folder = prepare_out(args.out, args.force)
    q = W.sample(robot, args.samples, method=args.sampler, seed=args.seed, margin=args.margin)
    where = "in-process"
    t0 = time.perf_counter()
    with cluster_client(args.workers, args.scheduler) as client:
        if client is not None:
            n = len(client.scheduler_info().get("workers", {}))
            where = (f"on a local Dask cluster of {args.workers} single-threaded workers" if args.workers
                     else f"on the Dask cluster at {args.scheduler} ({n} workers)")
        result = W.accuracy_map(robot, q, tol, mode=args.mode, n_samples=args.mc, confidence=args.confidence,
                                chunk=args.chunk, client=client, seed=args.seed, distribution=args.distribution,
                                progress=progress_bar("workspace poses", sys.stderr))
    elapsed = time.perf_counter() - t0
    result.save(folder / "map.npz")
    if args.csv:
        result.to_csv(folder / "map.csv")
    summary = result.summary()
    summary["elapsed_s"] = elapsed
    summary["computed"] = where
    (folder / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    figures = W.plot_map(result, folder / "figures",
                         section_z=None if args.section_mm is None else args.section_mm * 1e-3)
    report = write_report(result, folder, figures, elapsed, where)
    print(result.conclusion(summary))
    print(f"\nreport: {report}")
    return 0
