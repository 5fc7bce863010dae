"""Kinematics benchmark: armtol against roboticstoolbox-python and a compiled reference loop.

Run:  .venv/bin/python -m bench.bench_kin            (add --quick for a short run)

Prints poses/s for each, measured in the same run, and the ratios the project targets:
fkine on 10^6 PUMA poses >= 100x roboticstoolbox and >= 0.6x the compiled loop; param_jacobian
>= 200 000 poses/s; Monte Carlo >= 2 M perturbed poses/s (10^6 in <= 0.5 s); 10^7 Monte Carlo samples within
2 GB peak memory (measured in a child process); a calibration from 100 poses < 1 s.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time

import numba
import numpy as np

import kin


def best_of(fn, repeat: int) -> float:
    """Smallest wall time of ``repeat`` calls (s): the least disturbed by other load."""
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


@numba.njit(parallel=True, fastmath=False, cache=True)
def _reference_puma_fk(q, d1, a2, a3, d3, d4, out):
    """Hand-unrolled standard-DH PUMA 560 position+rotation, both cores: the practical limit here."""
    for i in numba.prange(q.shape[0]):
        c1, s1 = np.cos(q[i, 0]), np.sin(q[i, 0])
        c2, s2 = np.cos(q[i, 1]), np.sin(q[i, 1])
        c3, s3 = np.cos(q[i, 2]), np.sin(q[i, 2])
        c4, s4 = np.cos(q[i, 3]), np.sin(q[i, 3])
        c5, s5 = np.cos(q[i, 4]), np.sin(q[i, 4])
        c6, s6 = np.cos(q[i, 5]), np.sin(q[i, 5])
        c23 = c2 * c3 - s2 * s3
        s23 = s2 * c3 + c2 * s3
        # wrist rotation R456 (standard DH alphas 90, -90, 0)
        r11 = c4 * c5 * c6 - s4 * s6
        r12 = -c4 * c5 * s6 - s4 * c6
        r13 = -c4 * s5
        r21 = s4 * c5 * c6 + c4 * s6
        r22 = -s4 * c5 * s6 + c4 * c6
        r23 = -s4 * s5
        r31 = s5 * c6
        r32 = -s5 * s6
        r33 = c5
        # R03 = Rz(q1)Rx(90) Rz(q2) Rz(q3)Rx(-90)
        m11 = c1 * c23
        m12 = -s1
        m13 = -c1 * s23
        m21 = s1 * c23
        m22 = c1
        m23 = -s1 * s23
        m31 = s23
        m32 = 0.0
        m33 = c23
        o = out[i]
        o[0, 0] = m11 * r11 + m12 * r21 + m13 * r31
        o[0, 1] = m11 * r12 + m12 * r22 + m13 * r32
        o[0, 2] = m11 * r13 + m12 * r23 + m13 * r33
        o[1, 0] = m21 * r11 + m22 * r21 + m23 * r31
        o[1, 1] = m21 * r12 + m22 * r22 + m23 * r32
        o[1, 2] = m21 * r13 + m22 * r23 + m23 * r33
        o[2, 0] = m31 * r11 + m32 * r21 + m33 * r31
        o[2, 1] = m31 * r12 + m32 * r22 + m33 * r32
        o[2, 2] = m31 * r13 + m32 * r23 + m33 * r33
        rx = a2 * c2 + a3 * c23 - d4 * s23
        o[0, 3] = c1 * rx + d3 * s1
        o[1, 3] = s1 * rx - d3 * c1
        o[2, 3] = d1 + a2 * s2 + a3 * s23 + d4 * c23
        o[3, 0] = 0.0
        o[3, 1] = 0.0
        o[3, 2] = 0.0
        o[3, 3] = 1.0


def reference_puma_fk(q, d1, a2, a3, d3, d4):
    """The reference as a function returns a fresh array, as ``kin.fkine`` does."""
    out = np.empty((q.shape[0], 4, 4))
    _reference_puma_fk(q, d1, a2, a3, d3, d4, out)
    return out


def mc_memory_child(n_samples: int) -> None:
    robot = kin.puma560()
    tol = kin.Tolerances.from_mm_deg(a=0.05, d=0.05, alpha=0.01, theta=0.01)
    t = time.perf_counter()
    kin.monte_carlo(robot, np.radians([10, -40, 120, 0, 30, 0]), tol, n_samples=n_samples, seed=1)
    dt = time.perf_counter() - t
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({"seconds": dt, "peak_mb": peak_mb}))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="smaller batches, fewer repeats")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON too")
    ap.add_argument("--mc-memory-child", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.mc_memory_child:
        mc_memory_child(args.mc_memory_child)
        return 0

    import roboticstoolbox as rtb

    N = 200_000 if args.quick else 1_000_000
    repeat = 3 if args.quick else 5
    rng = np.random.default_rng(0)
    robot = kin.puma560("standard")
    q = rng.uniform(-np.pi, np.pi, (N, 6))
    rows = {}

    # roboticstoolbox: its documented batched call, on a slice (it is ~100x slower)
    puma = rtb.models.DH.Puma560()
    n_rtb = 5_000 if args.quick else 20_000
    puma.fkine(q[:100])
    t = best_of(lambda: puma.fkine(q[:n_rtb]), 2)
    rows["rtb DHRobot.fkine"] = n_rtb / t

    p = dict(d1=0.67183, a2=0.4318, a3=0.0203, d3=0.15005, d4=0.4318)
    reference_puma_fk(q[:10], **p)
    t = best_of(lambda: reference_puma_fk(q, **p), repeat)
    rows["numba unrolled reference"] = N / t
    T_ref = reference_puma_fk(q[:1000], **p)

    kin.fkine(robot, q[:10])
    t = best_of(lambda: kin.fkine(robot, q), repeat)
    rows["armtol kin.fkine"] = N / t
    err = np.abs(kin.fkine(robot, q[:1000]) - T_ref[:1000]).max()

    M = N // 5
    kin.param_jacobian(robot, q[:10])
    t = best_of(lambda: kin.param_jacobian(robot, q[:M]), repeat)
    rows["armtol kin.param_jacobian"] = M / t
    t = best_of(lambda: kin.jacobian(robot, q[:M]), repeat)
    rows["armtol kin.jacobian"] = M / t

    tol = kin.Tolerances.from_mm_deg(a=0.05, d=0.05, alpha=0.01, theta=0.01)
    n_mc = N
    q0 = np.radians([10, -40, 120, 0, 30, 0])
    kin.monte_carlo(robot, q0, tol, n_samples=1000)
    t_mc = best_of(lambda: kin.monte_carlo(robot, q0, tol, n_samples=n_mc, seed=1), max(1, repeat - 2))

    # calibration of a 6-joint arm from 100 measured positions (target < 1 s)
    from kin import calibration as C

    tool = np.eye(4)
    tool[2, 3] = 0.1
    arm = robot.replace(tool=tool)
    q_cal = rng.uniform(arm.qlim[:, 0], arm.qlim[:, 1], (100, 6))
    data = C.simulate_measurements(arm, q_cal, kin.Tolerances.from_mm_deg(a=0.5, d=0.5, alpha=0.05, theta=0.05),
                                   seed=2)
    kin.calibrate(arm, data.q, data.measured)
    t_cal = best_of(lambda: kin.calibrate(arm, data.q, data.measured), repeat)

    n_mem = 10_000_000 if not args.quick else 2_000_000
    child = subprocess.run(
        [sys.executable, "-m", "bench.bench_kin", "--mc-memory-child", str(n_mem)],
        capture_output=True, text=True, check=True,
    )
    mem = json.loads(child.stdout.strip().splitlines()[-1])

    print(f"machine: {numba.config.NUMBA_NUM_THREADS} numba threads; batch {N} PUMA 560 poses (standard DH)")
    print(f"{'implementation':<30} {'poses/s':>14}")
    for k, v in rows.items():
        print(f"{k:<30} {v:>14,.0f}")
    r_rtb = rows["armtol kin.fkine"] / rows["rtb DHRobot.fkine"]
    r_ref = rows["armtol kin.fkine"] / rows["numba unrolled reference"]
    print(f"fkine / roboticstoolbox       {r_rtb:10.1f} x   (target >= 100)")
    print(f"fkine / compiled reference    {r_ref:10.2f} x   (target >= 0.6)")
    print(f"param_jacobian                {rows['armtol kin.param_jacobian']:10,.0f} poses/s (target >= 200,000)")
    print(f"monte_carlo {n_mc:,} samples  {t_mc:10.3f} s   {n_mc / t_mc / 1e6:.2f} M perturbed poses/s (target >= 2 M/s)")
    print(f"monte_carlo {n_mem:,} samples {mem['seconds']:9.2f} s, peak {mem['peak_mb']:.0f} MB (target <= 2048 MB for 10^7)")
    print(f"calibrate, 100 positions      {t_cal:10.3f} s   (target < 1 s)")
    print(f"max |fkine - reference| over 1000 poses: {err:.1e}")
    if args.json:
        print(json.dumps({"poses_per_s": rows, "fkine_vs_rtb": r_rtb, "fkine_vs_reference": r_ref,
                          "mc_seconds": t_mc, "mc_memory": mem, "calibrate_s": t_cal}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
