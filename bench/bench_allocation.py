"""Tolerance-allocation benchmark: kin.allocate on the PUMA 560 (standard DH, 100 mm tool), 24 uncertain
parameters, against a generic NLP solver on the same problem in the same run.

Run:  .venv/bin/python -m bench.bench_allocation            (add --quick for a short run)

Targets (the issue's): worst case over 100 poses <= 2 s and over 2000 poses <= 20 s; statistical over
100 poses <= 10 s. Timed: one kin.allocate call (problem set-up, compile, solve, polish, certificate,
baseline) without the verification, best of a few runs after a warm-up; the verification (exact
worst case / Monte Carlo at the active poses) is timed on its own. Reference: scipy's SLSQP with
analytic gradients on the same worst-case problem (100 poses), started from the uniform baseline.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy import optimize

import kin
from kin import allocation as A
from kin import workspace


def best_of(fn, repeat: int):
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), out


def slsqp_reference(robot, q, spec):
    """The same worst-case problem with scipy SLSQP (analytic gradients); cost over the variables."""
    prob = A._Problem(robot, q, "worst_case", 0.95, False, None, "reciprocal", None, None, None)
    vm = prob.var_mask.ravel()
    G = np.abs(kin.param_jacobian(robot, q)[:, :3]).reshape(q.shape[0], 3, -1)[:, :, vm]
    M = G * prob.ref.ravel()[vm] / spec
    m = int(vm.sum())
    x0 = np.full(m, 1.0 / np.linalg.norm(M.sum(-1), axis=1).max() * (1 - 1e-9))

    def cons(x):
        return 1.0 - np.linalg.norm(M @ x, axis=1)

    def jac(x):
        v = M @ x
        return -np.einsum("ki,kij->kj", v / np.linalg.norm(v, axis=1)[:, None], M)

    res = optimize.minimize(lambda x: np.sum(1 / x), x0, jac=lambda x: -1 / x**2, method="SLSQP",
                            bounds=[(1e-3, 1e3)] * m, constraints=[{"type": "ineq", "fun": cons, "jac": jac}],
                            options={"maxiter": 2000, "ftol": 1e-12})
    return res.fun + prob.noeff_cost(), res.success


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one repeat, 500 instead of 2000 poses")
    args = ap.parse_args(argv)
    repeat = 1 if args.quick else 3
    robot = kin.puma560("standard")
    T = np.eye(4)
    T[2, 3] = 0.1
    robot = robot.replace(tool=T)
    spec = 0.5e-3
    A.allocate(robot, workspace.sample(robot, 4, seed=9), spec, verify=False)  # warm-up: imports, first compile
    A.allocate(robot, workspace.sample(robot, 4, seed=9), spec, method="statistical", verify=False)
    big = 500 if args.quick else 2000
    rows = []
    print("tolerance allocation, PUMA 560 (standard DH, 100 mm tool), 24 uncertain parameters, spec 0.5 mm")
    print("(2-core machine shared with other work while measured: figures are upper bounds)")
    print(f"{'case':<34}{'time s':>9}{'target s':>10}{'cost':>10}{'saving':>9}{'gap':>10}{'active':>8}")
    for K, method, target in ((100, "worst_case", 2.0), (big, "worst_case", 20.0), (100, "statistical", 10.0)):
        q = workspace.sample(robot, K, seed=0)
        t, al = best_of(lambda q=q, method=method: A.allocate(robot, q, spec, method=method, verify=False), repeat)
        rows.append((K, method, t, target, al))
        print(f"{f'{method}, {K} poses':<34}{t:>9.3f}{target:>10.1f}{al.cost:>10.4f}{al.saving:>9.2%}"
              f"{al.duality_gap:>10.1e}{al.active.size:>8}")
    # verification on its own
    for K, method, _t, _target, al in rows:
        if K != 100:
            continue
        t0 = time.perf_counter()
        v = A.verify_allocation(al, n_samples=20_000, seed=0)
        print(f"verification, {method}, {K} poses: {time.perf_counter() - t0:.2f} s "
              f"({v.poses.size} active poses; exact worst case or 20000 Monte Carlo draws each)")
    # reference: a generic local NLP solver on the same 100-pose worst-case problem
    q = workspace.sample(robot, 100, seed=0)
    t_ref, (c_ref, ok) = best_of(lambda: slsqp_reference(robot, q, spec), 1)
    al = rows[0][4]
    print(f"reference scipy SLSQP, worst case 100 poses: {t_ref:.3f} s, cost {c_ref:.6f} (success {ok}); "
          f"kin.allocate {rows[0][2]:.3f} s, cost {al.cost:.6f}: {t_ref / rows[0][2]:.1f}x faster, "
          f"cost difference {(al.cost - c_ref) / c_ref:+.1e}")
    fails = [f"{m} {k} poses {t:.2f} s > {tg} s" for k, m, t, tg, _ in rows if t > tg]
    print("targets met" if not fails else "TARGETS MISSED: " + "; ".join(fails))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
