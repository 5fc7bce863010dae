"""Write assets/measurements/puma560_tracker.csv: the example measurement file of the README.

A simulated laser-tracker session on the PUMA 560 preset (modified DH, no tool): 60 joint vectors
drawn inside the joint limits, the "real" robot off by deviations within ±0.5 mm / ±0.05° on every
DH parameter, a tracker frame 3 mm and 0.05° away from the robot file's base, and 0.01 mm of
measurement noise. The file is what `armtol calibrate --measurements` reads:

    armtol calibrate --measurements assets/measurements/puma560_tracker.csv --estimate-base

Run from the repository: `python scripts/make_example_data.py [OUT_DIR]` (default assets/measurements).
The test suite regenerates it and compares (tests/test_calibration.py).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import kin
from kin import calibration as C

NAME = "puma560_tracker.csv"
SEED = 2024


def example_measurements() -> C.Measurements:
    robot = kin.puma560()
    rng = np.random.default_rng(SEED)
    tol = kin.Tolerances.from_mm_deg(a=0.5, d=0.5, alpha=0.05, theta=0.05)
    delta = kin.sample_deviations(robot, tol, 1, seed=rng)[0]
    tracker = np.array([3e-3, -2e-3, 1e-3, *np.radians([0.05, -0.03, 0.04])])  # base shift (m), turn (rad)
    real = C._with_frames(robot, ("base",), tracker)
    q = C.random_poses(robot, 60, rng)
    return C.simulate_measurements(real, q, tol, position_noise=1e-5, seed=rng, true_delta=delta)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0]) if argv else Path(__file__).resolve().parent.parent / "assets" / "measurements"
    out.mkdir(parents=True, exist_ok=True)
    path = C.save_measurements(out / NAME, kin.puma560(), example_measurements())
    print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
