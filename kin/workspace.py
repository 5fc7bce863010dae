"""Sampling a robot's joint space (the workspace questions start here).

:func:`sample` draws joint vectors within the joint limits: scrambled Sobol points
(:class:`scipy.stats.qmc.Sobol`, low discrepancy, reproducible from ``seed``) or plain uniform ones.
"""

from __future__ import annotations

import math

import numpy as np

from .robot import DHRobot

SAMPLE_METHODS = ("sobol", "uniform")


def joint_box(robot: DHRobot) -> np.ndarray:
    """``(n, 2)`` joint ranges to sample from [rad or m]: the robot's limits, with revolute ranges
    clipped to one turn (±π where a revolute joint has no limits). A prismatic joint without limits
    has no natural range and raises ``ValueError``."""
    if robot.qlim is not None:
        lim = np.array(robot.qlim, dtype=float)
    else:
        lim = np.tile([-math.pi, math.pi], (robot.n, 1))
        if not robot.is_revolute.all():
            bad = [i + 1 for i in np.flatnonzero(~robot.is_revolute)]
            raise ValueError(f"robot {robot.name!r}: prismatic joint(s) {bad} have no qlim to sample within")
    rev = robot.is_revolute
    span = lim[:, 1] - lim[:, 0]
    over = rev & (span > 2 * math.pi)
    centre = 0.5 * (lim[:, 0] + lim[:, 1])
    lim[over, 0] = centre[over] - math.pi
    lim[over, 1] = centre[over] + math.pi
    return lim


def sample(robot: DHRobot, n: int, method: str = "sobol", seed: int | np.random.Generator | None = 0,
           margin: float = 0.0) -> np.ndarray:
    """``(n, dof)`` joint vectors within the joint limits [rad or m].

    Args:
        robot: the arm.
        n: number of joint vectors (≥ 1). Sobol points are balanced for powers of two; other
            counts are allowed (the first ``n`` points of the scrambled sequence).
        method: ``"sobol"`` (scrambled, :mod:`scipy.stats.qmc`) or ``"uniform"`` (independent draws).
        seed: an int, a ``numpy.random.Generator`` or ``None``; the same seed gives the same points.
        margin: fraction of each joint range left free at both ends (0 ≤ margin < 0.5), to keep away
            from the joint stops.
    """
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise ValueError(f"n: expected a whole number >= 1, got {n!r}")
    if method not in SAMPLE_METHODS:
        raise ValueError(f"method: expected one of {SAMPLE_METHODS}, got {method!r}")
    margin = float(margin)
    if not (0.0 <= margin < 0.5):
        raise ValueError(f"margin: expected 0 <= margin < 0.5, got {margin!r}")
    lim = joint_box(robot)
    lo = lim[:, 0] + margin * (lim[:, 1] - lim[:, 0])
    hi = lim[:, 1] - margin * (lim[:, 1] - lim[:, 0])
    if method == "sobol":
        from scipy.stats import qmc

        m = max(0, math.ceil(math.log2(n)))  # draw a balanced 2^m block, keep its first n points
        u = qmc.Sobol(d=robot.n, scramble=True, seed=seed).random_base2(m)[: int(n)]
    else:
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        u = rng.random((int(n), robot.n))
    return lo + u * (hi - lo)
