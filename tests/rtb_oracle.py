"""roboticstoolbox-python as an independent oracle (test-only dependency)."""

from __future__ import annotations

import warnings

import numpy as np

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    import roboticstoolbox as rtb
    from spatialmath import SE3


def to_rtb(robot) -> rtb.DHRobot:
    """The same robot built from roboticstoolbox's own link classes."""
    links = []
    for i in range(robot.n):
        alpha, a, theta, d = robot.params[i]
        if robot.convention == "standard":
            if robot.joint_types[i] == "R":
                links.append(rtb.RevoluteDH(d=d, a=a, alpha=alpha, offset=theta))
            else:
                links.append(rtb.PrismaticDH(theta=theta, a=a, alpha=alpha, offset=d))
        else:
            if robot.joint_types[i] == "R":
                links.append(rtb.RevoluteMDH(d=d, a=a, alpha=alpha, offset=theta))
            else:
                links.append(rtb.PrismaticMDH(theta=theta, a=a, alpha=alpha, offset=d))
    return rtb.DHRobot(links, base=SE3(robot.base, check=False), tool=SE3(robot.tool, check=False))


def fkine(robot, q) -> np.ndarray:
    r = to_rtb(robot)
    return np.array([r.fkine(x).A for x in np.atleast_2d(q)])


def jacob0(robot, q) -> np.ndarray:
    r = to_rtb(robot)
    return np.array([r.jacob0(x) for x in np.atleast_2d(q)])
