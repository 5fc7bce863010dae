"""Joint-space paths through waypoints, and tool errors along them (the seed's Tables 2–3, Figs. 4–5).

A path is sampled in time; every error analysis of :mod:`kin.propagation` broadcasts over its
samples, and :func:`path_errors` gathers what the seed plots: nominal tool positions, per-axis
first-order errors and e_g for accuracy and repeatability, and the position ellipsoid with its
projections on the XY and XZ planes.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.interpolate import CubicSpline

from ._checks import count
from .kinematics import fkine, param_jacobian
from .propagation import (
    Ellipsoid,
    WorstCase,
    covariance_from_jacobian,
    ellipsoid,
    parameter_covariance,
    worst_case_from_jacobian,
)
from .robot import DHRobot
from .tolerances import Tolerances

PROFILES = ("quintic", "linear", "spline")


@dataclasses.dataclass(frozen=True)
class JointPath:
    """A sampled joint-space path.

    Attributes:
        t: ``(T,)`` times in seconds (the waypoints are one ``segment_time`` apart).
        q: ``(T, n)`` joint values (rad or m).
        waypoints: ``(m, n)`` the waypoints it passes through.
        waypoint_index: ``(m,)`` the sample index of each waypoint.
        profile: how segments are interpolated.
    """

    t: np.ndarray
    q: np.ndarray
    waypoints: np.ndarray
    waypoint_index: np.ndarray
    profile: str

    def __len__(self) -> int:
        return self.q.shape[0]


def joint_path(
    waypoints, samples_per_segment: int = 50, profile: str = "quintic", segment_time: float = 1.0
) -> JointPath:
    """A path through ``waypoints (m, n)``, ``m >= 2``, sampled ``samples_per_segment`` times a segment.

    Profiles: ``"quintic"`` — straight joint-space segments with a rest-to-rest quintic time
    scaling (zero velocity and acceleration at each waypoint; the usual point-to-point move);
    ``"linear"`` — constant joint velocity on each segment; ``"spline"`` — a C² cubic spline
    through all waypoints with zero end velocities (it does not stop at intermediate waypoints).
    """
    W = np.asarray(waypoints, dtype=float)
    if W.ndim != 2 or W.shape[0] < 2:
        raise ValueError(f"waypoints: expected shape (m >= 2, n), got {W.shape}")
    if not np.isfinite(W).all():
        raise ValueError("waypoints: must be finite")
    if profile not in PROFILES:
        raise ValueError(f"profile: expected one of {PROFILES}, got {profile!r}")
    samples_per_segment = count("samples_per_segment", samples_per_segment)
    if not (segment_time > 0 and np.isfinite(segment_time)):
        raise ValueError(f"segment_time: expected a positive number of seconds, got {segment_time!r}")
    m = W.shape[0]
    k = samples_per_segment
    s = np.arange((m - 1) * k + 1) / k  # segment coordinate: waypoint j at s = j
    if profile == "spline":
        q = CubicSpline(np.arange(m), W, axis=0, bc_type="clamped")(s)
    else:
        seg = np.minimum(np.floor(s).astype(int), m - 2)
        u = s - seg
        if profile == "quintic":
            u = u**3 * (10 - 15 * u + 6 * u**2)
        q = W[seg] + u[:, None] * (W[seg + 1] - W[seg])
    q[::k] = W  # exact waypoints
    return JointPath(
        t=s * segment_time, q=q, waypoints=W, waypoint_index=np.arange(m) * k, profile=profile
    )


@dataclasses.dataclass(frozen=True)
class PathErrors:
    """Errors along a path, one row per sample (metres).

    Attributes:
        position: ``(T, 3)`` nominal tool positions.
        accuracy, repeatability: first-order :class:`WorstCase` along the path for all
            tolerances and for the joint-variable tolerances only.
        ellipsoid: 3-D position ellipsoid (accuracy) at each sample.
        ellipse_xy, ellipse_xz: its projections on the XY and XZ planes (χ² with 2 dof).
    """

    position: np.ndarray
    accuracy: WorstCase
    repeatability: WorstCase
    ellipsoid: Ellipsoid
    ellipse_xy: Ellipsoid
    ellipse_xz: Ellipsoid

    def __len__(self) -> int:
        return self.position.shape[0]

    def take(self, idx) -> PathErrors:
        """The errors at the samples ``idx`` only (an index array or slice), e.g. every k-th for a plot."""

        def wc(w):
            return dataclasses.replace(w, axis=w.axis[idx], global_error=w.global_error[idx],
                                       orientation=w.orientation[idx], contributions=w.contributions[idx])

        def el(e):
            return dataclasses.replace(e, radii=e.radii[idx], axes=e.axes[idx])

        return PathErrors(self.position[idx], wc(self.accuracy), wc(self.repeatability), el(self.ellipsoid),
                          el(self.ellipse_xy), el(self.ellipse_xz))

    def table(self) -> list[dict[str, float]]:
        """One dict per sample in mm: x, y, z, e_x, e_y, e_z, e_g (accuracy), e_g_rep (repeatability)."""
        rows = []
        for i in range(self.position.shape[0]):
            p, e = self.position[i] * 1e3, self.accuracy.axis[i] * 1e3
            rows.append({
                "x_mm": p[0], "y_mm": p[1], "z_mm": p[2],
                "ex_mm": e[0], "ey_mm": e[1], "ez_mm": e[2],
                "eg_mm": float(self.accuracy.global_error[i]) * 1e3,
                "eg_rep_mm": float(self.repeatability.global_error[i]) * 1e3,
            })
        return rows


def path_errors(
    robot: DHRobot,
    path: JointPath | np.ndarray,
    tol: Tolerances,
    confidence: float = 0.95,
    distribution: str = "uniform",
    k_sigma: float = 3.0,
) -> PathErrors:
    """First-order errors along a path (or any ``(T, n)`` array of joint vectors); ``distribution``
    and ``k_sigma`` as in :func:`kin.covariance`."""
    q = path.q if isinstance(path, JointPath) else robot.check_q(path)
    G = param_jacobian(robot, q)  # once for all three figures
    cov = covariance_from_jacobian(G, parameter_covariance(robot, tol, distribution, k_sigma))[..., :3, :3]
    return PathErrors(
        position=fkine(robot, q)[..., :3, 3],
        accuracy=worst_case_from_jacobian(G, tol.as_array(robot.n)),
        repeatability=worst_case_from_jacobian(G, tol.repeatability(robot.joint_types).as_array(robot.n)),
        ellipsoid=ellipsoid(cov, confidence),
        ellipse_xy=ellipsoid(cov[..., :2, :2], confidence),
        ellipse_xz=ellipsoid(cov[..., ::2, ::2], confidence),
    )
