"""Workspace-scale benchmark: accuracy maps (first order, Monte Carlo, on Dask), Sobol, and the kernel.

Run:  .venv/bin/python -m bench.bench_workspace          (add --quick for a short run, --json for JSON)

Targets (issue 10): a first-order map of 10^6 PUMA poses <= 2 s in-process; a Monte Carlo map of
10^4 poses x 10^3 samples <= 10 s in-process; the same map on a LocalCluster of 1 and of 2
single-threaded workers (NUMBA_NUM_THREADS=1), parallel efficiency t1 / (2 t2) >= 0.8, and its
overhead against in-process; Sobol with n = 4096 on 24 parameters at one pose <= 2 s; kin.fkine
>= 0.6x a hand-unrolled PUMA loop (bench.bench_kin's reference, same run); Monte Carlo >= 2 M
perturbed poses/s. Every figure is the best of a few runs (the least disturbed by other load).
"""

from __future__ import annotations

import argparse
import json
import time

import numba
import numpy as np

import kin
from kin import sensitivity as S
from kin import workspace as W

from .bench_kin import best_of, reference_puma_fk

TOL = kin.Tolerances.from_mm_deg(a=0.05, d=0.05, alpha=0.01, theta=0.01)


def timed(fn, repeat: int) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def dask_runs(robot, q, n_samples: int, repeat: int) -> dict:
    """Best times on a LocalCluster of 1 and of 2 single-threaded workers, both clusters up at once
    and the runs alternated, so that both see the same background load."""
    import logging

    from distributed import Client, LocalCluster

    logging.getLogger("distributed").setLevel(logging.ERROR)
    ref = W.accuracy_map(robot, q[:64], TOL, n_samples=n_samples, seed=1)
    clusters, clients = {}, {}
    try:
        for workers in (1, 2):
            clusters[workers] = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                             dashboard_address=":0", env={"NUMBA_NUM_THREADS": "1"}, silence_logs=40)
            clients[workers] = Client(clusters[workers])
            # compile on every worker first (numba's cache makes it quick), and check the result
            clients[workers].run(lambda: W.accuracy_map(kin.puma560(), q[:4096], TOL, n_samples=2))
            small = W.accuracy_map(robot, q[:64], TOL, n_samples=n_samples, seed=1, client=clients[workers])
            assert np.array_equal(small.mc_rms, ref.mc_rms), "Dask result differs from in-process"
        times = {1: float("inf"), 2: float("inf")}
        for _ in range(repeat):
            for workers in (1, 2):
                t, _ = timed(lambda c=clients[workers]: W.accuracy_map(robot, q, TOL, n_samples=n_samples, seed=1,
                                                                        client=c), 1)
                times[workers] = min(times[workers], t)
    finally:
        for c in clients.values():
            c.close()
        for c in clusters.values():
            c.close()
    return times


def thread_scaling(robot, repeat: int) -> float:
    """Speed-up of the chain kernel alone (its parallel build, output preallocated) from 1 to 2 numba
    threads in this run: the machine's own ceiling for 2-way parallelism (about 2 on two idle cores,
    less when other work shares them)."""
    from kin import _kernels

    N = 1 << 19
    q = np.random.default_rng(2).uniform(-np.pi, np.pi, (N, robot.n))
    P = np.ascontiguousarray(robot.params).reshape(1, robot.n, 4)
    out = np.empty((N, 1, 4, 4))
    eye = np.eye(4)
    args = (P, np.zeros((1, robot.n, 4)), np.cos(P[:, :, 0]), np.sin(P[:, :, 0]), q, robot.is_revolute,
            robot.modified, eye, eye, True, True, N, out, False)
    _kernels._parallel(*args)
    best = {1: float("inf"), 2: float("inf")}
    threads = numba.get_num_threads()
    try:
        for _ in range(3 * repeat):
            for k in (1, 2):
                numba.set_num_threads(min(k, threads))
                best[k] = min(best[k], best_of(lambda: _kernels._parallel(*args), 1))
    finally:
        numba.set_num_threads(threads)
    return best[1] / best[2]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="smaller problems, fewer repeats")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON too")
    ap.add_argument("--no-dask", action="store_true", help="skip the LocalCluster runs")
    args = ap.parse_args(argv)
    repeat = 2 if args.quick else 3
    robot = kin.puma560()
    std = kin.puma560("standard")
    res: dict = {"numba_threads": numba.config.NUMBA_NUM_THREADS}

    # first-order map
    n_fo = 200_000 if args.quick else 1_000_000
    q_fo = W.sample(robot, n_fo, seed=0)
    W.accuracy_map(robot, q_fo[:5000], TOL)
    res["first_order_map"] = {"poses": n_fo, "seconds": timed(lambda: W.accuracy_map(robot, q_fo, TOL), repeat)[0]}

    # Monte Carlo map
    n_mc, k_mc = (2000, 1000) if args.quick else (10_000, 1000)
    q_mc = W.sample(robot, n_mc, seed=1)
    W.accuracy_map(robot, q_mc[:64], TOL, n_samples=16)
    t_in, _ = timed(lambda: W.accuracy_map(robot, q_mc, TOL, n_samples=k_mc, seed=1), max(1, repeat - 1))
    res["mc_map"] = {"poses": n_mc, "samples": k_mc, "seconds": t_in, "perturbed_per_s": n_mc * k_mc / t_in}

    res["thread_scaling"] = thread_scaling(robot, repeat)
    if not args.no_dask:
        d = dask_runs(robot, q_mc, k_mc, repeat)
        res["dask"] = {"t1": d[1], "t2": d[2], "efficiency": d[1] / (2 * d[2]), "in_process": t_in,
                       "overhead_2_workers_vs_in_process": d[2] / t_in - 1.0}

    # Sobol at one pose, 24 parameters
    q0 = np.radians([10, -40, 120, 15, 30, -20])
    S.sobol(robot, q0, TOL, "norm", n=64)
    for second in (False, True):
        t, r = timed(lambda s=second: S.sobol(robot, q0, TOL, "norm", n=4096, second_order=s), repeat)
        res["sobol_second_order" if second else "sobol"] = {"n": 4096, "parameters": len(r.names),
                                                            "model_runs": r.model_runs, "seconds": t}

    # the kernel: kin.fkine against the hand-unrolled PUMA loop, and Monte Carlo throughput
    N = 200_000 if args.quick else 1_000_000
    q = np.random.default_rng(0).uniform(-np.pi, np.pi, (N, 6))
    p = dict(d1=0.67183, a2=0.4318, a3=0.0203, d3=0.15005, d4=0.4318)
    reference_puma_fk(q[:10], **p)
    kin.fkine(std, q[:10])
    t_ref = t_k = float("inf")
    for _ in range(3 * repeat):  # interleaved, so both see the same load
        t_ref = min(t_ref, best_of(lambda: reference_puma_fk(q, **p), 1))
        t_k = min(t_k, best_of(lambda: kin.fkine(std, q), 1))
    res["kernel"] = {"poses": N, "reference_per_s": N / t_ref, "fkine_per_s": N / t_k, "ratio": t_ref / t_k}
    q_mc0 = np.radians([10, -40, 120, 0, 30, 0])
    kin.monte_carlo(std, q_mc0, TOL, n_samples=1000)
    t_mc = best_of(lambda: kin.monte_carlo(std, q_mc0, TOL, n_samples=N, seed=1, keep_errors=False), repeat)
    res["monte_carlo"] = {"samples": N, "seconds": t_mc, "per_s": N / t_mc}

    fo, mc = res["first_order_map"], res["mc_map"]
    print(f"machine: {res['numba_threads']} numba threads; the chain kernel runs {res['thread_scaling']:.2f}x faster "
          "on 2 threads than on 1 in this run (2.0 on two idle cores)")
    print(f"first-order map, {fo['poses']:,} PUMA poses        {fo['seconds']:8.2f} s   (target <= 2 s for 10^6)")
    print(f"Monte Carlo map, {mc['poses']:,} poses x {mc['samples']:,}   {mc['seconds']:8.2f} s   "
          f"(target <= 10 s for 10^4 x 10^3; {mc['perturbed_per_s'] / 1e6:.2f} M perturbed poses/s)")
    if "dask" in res:
        d = res["dask"]
        print(f"  on Dask LocalCluster, 1 worker             {d['t1']:8.2f} s")
        print(f"  on Dask LocalCluster, 2 workers            {d['t2']:8.2f} s   efficiency t1/(2 t2) = "
              f"{d['efficiency']:.2f} (target >= 0.8); vs in-process {d['overhead_2_workers_vs_in_process']:+.0%}")
    for key, label in (("sobol", "Sobol n=4096, S1+ST"), ("sobol_second_order", "Sobol n=4096, +S2")):
        s = res[key]
        print(f"{label}, {s['parameters']} params, {s['model_runs']:,} runs {s['seconds']:6.2f} s   (target <= 2 s)")
    k = res["kernel"]
    print(f"kin.fkine {k['fkine_per_s']:,.0f} poses/s, reference {k['reference_per_s']:,.0f}/s: "
          f"{k['ratio']:.2f} x   (target >= 0.6)")
    m = res["monte_carlo"]
    print(f"kin.monte_carlo {m['samples']:,} samples      {m['seconds']:8.3f} s   {m['per_s'] / 1e6:.2f} M perturbed "
          f"poses/s (target >= 2 M/s)")
    if args.json:
        print(json.dumps(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
