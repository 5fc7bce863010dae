"""Start-up and bounded-memory benchmark: what a user waits for before anything is computed, and
that a Monte Carlo's memory does not grow with its sample count.

Run:  .venv/bin/python -m bench.bench_import            (add --quick for fewer repeats)

Each figure is the median wall time of several fresh subprocesses (a cold interpreter every time):

- ``python -c "import kin"`` and ``armtol --help``: target < 1 s each on this project's 2-core machine;
- for reference in the same run, ``python -c pass`` (the interpreter alone) and ``import numpy``;
- ``import scipy.stats`` and ``import scipy.optimize``: what ``import kin`` no longer pays for.

Then ``armtol analyze --method monte-carlo`` with 3·10^6 and 3·10^7 samples, in a child process
each: peak memory (ru_maxrss) must not grow with the count (target: within 10 % of each other).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time


def wall(argv: list[str], repeat: int) -> float:
    """Median wall time (s) of ``repeat`` fresh runs of ``argv``."""
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def mc_peak(samples: int) -> dict:
    """Peak RSS (MB) and wall time of one ``armtol analyze`` Monte Carlo in a child process."""
    code = (
        "import resource, sys, time; from armtol.cli import main; t = time.perf_counter(); "
        f"rc = main(['analyze', '--method', 'monte-carlo', '--samples', '{samples}', '--mode', 'accuracy', "
        "'--da-mm', '0.05', '--dd-mm', '0.05', '--dalpha-deg', '0.01', '--dtheta-deg', '0.01', '--json']); "
        "sys.stderr.write(f'RESULT {time.perf_counter() - t} "
        "{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}\\n')"
    )
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    line = next(x for x in out.stderr.splitlines() if x.startswith("RESULT "))
    seconds, peak = map(float, line.split()[1:])
    return {"samples": samples, "seconds": seconds, "peak_mb": peak}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="3 repeats instead of 7, Monte Carlo 3e6 and 6e6 samples")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON too")
    args = ap.parse_args(argv)
    repeat = 3 if args.quick else 7
    py = sys.executable
    armtol = [py, "-m", "armtol"]
    rows = {
        "python -c pass": wall([py, "-c", "pass"], repeat),
        "import numpy": wall([py, "-c", "import numpy"], repeat),
        "import scipy.stats": wall([py, "-c", "import scipy.stats"], repeat),
        "import scipy.optimize": wall([py, "-c", "import scipy.optimize"], repeat),
        "import kin": wall([py, "-c", "import kin"], repeat),
        "armtol --help": wall([*armtol, "--help"], repeat),
    }
    print(f"start-up, median of {repeat} fresh processes ({os.cpu_count()} cores; other load on the machine counts)")
    for name, t in rows.items():
        print(f"  {name:<24}{t:8.3f} s")
    print(f"import kin       {rows['import kin']:.3f} s (target < 1 s)")
    print(f"armtol --help    {rows['armtol --help']:.3f} s (target < 1 s)")
    # from 2.6e6 samples on, the chunks have their full size (2^17): compare counts beyond that
    sizes = (3_000_000, 6_000_000) if args.quick else (3_000_000, 30_000_000)
    mc = [mc_peak(n) for n in sizes]
    print("Monte Carlo through the CLI (keep_errors=False), one child process each:")
    for m in mc:
        print(f"  {m['samples']:>12,} samples  {m['seconds']:8.2f} s  peak {m['peak_mb']:7.0f} MB")
    ratio = mc[1]["peak_mb"] / mc[0]["peak_mb"]
    print(f"peak memory at {sizes[1] // sizes[0]}x the samples: {ratio:.2f} x (target <= 1.10)")
    if args.json:
        print(json.dumps({"startup_s": rows, "monte_carlo": mc}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
