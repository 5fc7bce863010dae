"""ISO 9283-style pose characteristics from repeated visits of a commanded pose.

For ``n`` visits with attained positions ``p_j`` (ISO 9283:1998 §7.2–7.3, as implemented in public
code): barycentre ``p̄``; pose accuracy ``AP = p̄ - p_c`` and ``AP_P = |AP|``; pose repeatability
``RP_l = l̄ + 3 S_l`` with ``l_j = |p_j - p̄|`` and ``S_l`` the sample standard deviation of the
``l_j``. Orientation: the attained rotation relative to the commanded one as a rotation vector
(a, b, c, small angles about the world x, y, z), ``AP_a = mean(a_j)`` and ``RP_a = ±3 S_a``.

:func:`simulate_visits` produces such visits from tolerances the way the seed separates them: the
machining/assembly deviations are drawn once (one real robot), the joint-variable errors anew at
every visit.

:func:`cube` places the standard's test cube (ISO 9283:1998 §6.2–6.3) in the workspace and reaches
its five poses P1–P5 on a diagonal plane by inverse kinematics; :func:`cube_characteristics` and
:func:`iso_table` give AP/RP at those poses as the standard lays them out.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ._checks import count
from ._checks import rng as make_rng
from .kinematics import fkine, pose_error
from .propagation import sample_deviations
from .robot import DHRobot
from .tolerances import Tolerances


@dataclasses.dataclass(frozen=True)
class PoseCharacteristics:
    """ISO 9283 pose accuracy and repeatability (metres, radians), batched over poses.

    Attributes:
        barycentre: ``(..., 3)`` mean attained position.
        ap: ``(..., 3)`` APx, APy, APz.
        ap_p: ``(...)`` AP_P = |AP|.
        rp: ``(...)`` RP_l = l̄ + 3 S_l.
        ap_abc: ``(..., 3)`` orientation accuracy APa, APb, APc (``None`` for position-only data).
        rp_abc: ``(..., 3)`` orientation repeatability ±RPa, ±RPb, ±RPc = 3 S_a (or ``None``).
        n_cycles: number of visits.
    """

    barycentre: np.ndarray
    ap: np.ndarray
    ap_p: np.ndarray
    rp: np.ndarray
    ap_abc: np.ndarray | None
    rp_abc: np.ndarray | None
    n_cycles: int

    def summary(self) -> str:
        ap = self.ap.reshape(-1, 3)[0] * 1e3
        lines = [
            f"ISO 9283 pose characteristics over {self.n_cycles} cycles (first pose)",
            f"  AP x, y, z [mm]  {ap[0]:+.6f} {ap[1]:+.6f} {ap[2]:+.6f}",
            f"  AP_P [mm]        {float(np.ravel(self.ap_p)[0]) * 1e3:.6f}",
            f"  RP_l [mm]        {float(np.ravel(self.rp)[0]) * 1e3:.6f}",
        ]
        if self.ap_abc is not None:
            a = np.degrees(self.ap_abc.reshape(-1, 3)[0])
            r = np.degrees(self.rp_abc.reshape(-1, 3)[0])
            lines.append(f"  AP a, b, c [deg] {a[0]:+.6f} {a[1]:+.6f} {a[2]:+.6f}")
            lines.append(f"  RP a, b, c [deg] ±{r[0]:.6f} ±{r[1]:.6f} ±{r[2]:.6f}")
        return "\n".join(lines)


def pose_characteristics(attained, commanded) -> PoseCharacteristics:
    """AP and RP from ``attained (n_cycles, ..., 4, 4)`` poses or ``(n_cycles, ..., 3)`` positions.

    ``commanded`` is ``(..., 4, 4)`` or ``(..., 3)`` to match. At least 2 cycles (ISO uses 30).
    """
    A = np.asarray(attained, dtype=float)
    C = np.asarray(commanded, dtype=float)
    full = A.ndim >= 3 and A.shape[-2:] == (4, 4)
    if not full and (A.ndim < 2 or A.shape[-1] != 3):
        raise ValueError(f"attained: expected (n_cycles, ..., 3) positions or (n_cycles, ..., 4, 4) poses, got {A.shape}")
    if C.shape != A.shape[1:]:
        raise ValueError(f"commanded: expected shape {A.shape[1:]} to match attained {A.shape}, got {C.shape}")
    if A.shape[0] < 2:
        raise ValueError(f"attained: need at least 2 cycles for a repeatability, got {A.shape[0]}")
    if not (np.isfinite(A).all() and np.isfinite(C).all()):
        raise ValueError("attained/commanded: must be finite")
    n = A.shape[0]
    P = A[..., :3, 3] if full else A
    pc = C[..., :3, 3] if full else C
    bary = P.mean(axis=0)
    ap = bary - pc
    lj = np.linalg.norm(P - bary, axis=-1)
    rp = lj.mean(axis=0) + 3.0 * lj.std(axis=0, ddof=1)
    ap_abc = rp_abc = None
    if full:
        w = pose_error(A, np.broadcast_to(C, A.shape))[..., 3:]
        ap_abc = w.mean(axis=0)
        rp_abc = 3.0 * w.std(axis=0, ddof=1)
    return PoseCharacteristics(bary, ap, np.linalg.norm(ap, axis=-1), rp, ap_abc, rp_abc, n)


def simulate_visits(
    robot: DHRobot,
    q,
    tol: Tolerances,
    n_cycles: int = 30,
    distribution: str = "uniform",
    seed: int | np.random.Generator | None = 0,
) -> np.ndarray:
    """Attained tool poses ``(n_cycles, ..., 4, 4)`` of one simulated real robot visiting ``q`` repeatedly.

    The static deviations (``tol.static``) are drawn once; the joint-variable errors
    (``tol.repeatability``) at every visit.
    """
    n_cycles = count("n_cycles", n_cycles, 2)
    q = robot.check_q(q)
    rng = make_rng(seed)
    jt = robot.joint_types
    static = sample_deviations(robot, tol.static(jt), 1, distribution, rng)[0]
    visits = sample_deviations(robot, tol.repeatability(jt), n_cycles, distribution, rng)
    delta = (static + visits).reshape((n_cycles,) + (1,) * (q.ndim - 1) + (robot.n, 4))
    return fkine(robot, q, delta)


# -- the standard's test cube and its poses P1–P5 ------------------------------------------------------

CORNERS_UNIT = np.array([
    [0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],  # C1..C4: the lower face
    [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1],  # C5..C8: the upper face
], dtype=float)
"""Corners C1..C8 of the unit cube, numbered so that the standard's four diagonal planes
C1-C2-C7-C8, C2-C3-C8-C5, C3-C4-C5-C6 and C4-C1-C6-C7 each hold two opposite edges."""

PLANES = ("C1-C2-C7-C8", "C2-C3-C8-C5", "C3-C4-C5-C6", "C4-C1-C6-C7")
"""The measuring planes the standard allows (one is chosen; the first by default)."""

POSE_FRACTION = 0.1
"""P2–P5 lie on the plane's diagonals at this fraction of the diagonal's length from the corners
(the standard: (10 ± 2) %)."""

ORIENTATION_DOWN = np.diag([1.0, -1.0, -1.0])
"""Default tool orientation at every test pose: tool z axis pointing down the base z axis."""


def _plane_corners(plane: str) -> list[int]:
    if plane not in PLANES:
        raise ValueError(f"plane: expected one of {PLANES}, got {plane!r}")
    return [int(c[1:]) - 1 for c in plane.split("-")]


def cube_poses(corners: np.ndarray, plane: str = PLANES[0], fraction: float = POSE_FRACTION) -> np.ndarray:
    """``(5, 3)`` positions P1–P5 on ``plane`` of the cube with ``corners (8, 3)``.

    P1 is the centre of the cube (the intersection of the plane's diagonals); P2, P3, P4, P5 lie on
    the diagonals at ``fraction`` of the diagonal's length from the plane's corners, in the order the
    plane names them (P2 by its first corner, ..., P5 by its last).
    """
    if not (0.0 < fraction < 0.5):
        raise ValueError(f"fraction: expected 0 < fraction < 0.5, got {fraction!r}")
    idx = _plane_corners(plane)
    K = np.asarray(corners, dtype=float)[idx]  # the plane's 4 corners, in order around it
    centre = K.mean(axis=0)
    # each corner's diagonal runs through the centre to the opposite corner of the plane
    P = [centre] + [k + fraction * 2.0 * (centre - k) for k in K]
    return np.array(P)


@dataclasses.dataclass(frozen=True)
class TestCube:
    """The ISO 9283 test cube placed in a robot's workspace (world frame, metres).

    Attributes:
        corners: ``(8, 3)`` C1..C8 (see :data:`CORNERS_UNIT`); edges parallel to the base frame's axes.
        centre, size: the cube's centre and edge length.
        plane: the measuring plane, e.g. ``"C1-C2-C7-C8"``; plane_corners its four corner indices.
        poses: ``(5, 3)`` P1–P5; targets: ``(5, 4, 4)`` the commanded poses (position and orientation).
        orientation: ``(3, 3)`` tool orientation at every target, or ``None`` (position only).
        q: ``(5, n)`` joint values reaching P1–P5 (IK, within the joint limits); q_corners ``(8, n)``.
        condition: ``(5,)`` condition numbers of the (scaled) Jacobian at P1–P5: distance from singularity.
        ik_error: ``(13,)`` residual of the IK at P1–P5 then C1–C8 (m, or the pose error norm).
    """

    corners: np.ndarray
    centre: np.ndarray
    size: float
    plane: str
    plane_corners: list[int]
    poses: np.ndarray
    targets: np.ndarray
    orientation: np.ndarray | None
    q: np.ndarray
    q_corners: np.ndarray
    condition: np.ndarray
    ik_error: np.ndarray
    fraction: float

    @property
    def edges(self) -> list[tuple[int, int]]:
        """The 12 edges as pairs of corner indices (for drawing)."""
        E = []
        for i in range(8):
            for j in range(i + 1, 8):
                if np.abs(CORNERS_UNIT[i] - CORNERS_UNIT[j]).sum() == 1:
                    E.append((i, j))
        return E

    def summary(self) -> str:
        c = self.centre * 1e3
        lines = [f"ISO 9283 test cube: edge {self.size * 1e3:.1f} mm, centre ({c[0]:.1f}, {c[1]:.1f}, {c[2]:.1f}) mm, "
                 f"plane {self.plane}, P2–P5 at {self.fraction:.0%} of the diagonal from its corners",
                 f"{'pose':<5} {'x [mm]':>9} {'y [mm]':>9} {'z [mm]':>9}   cond"]
        for k in range(5):
            p = self.poses[k] * 1e3
            lines.append(f"P{k + 1:<4} {p[0]:9.1f} {p[1]:9.1f} {p[2]:9.1f}   {self.condition[k]:.1f}")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """Everything needed to draw the cube and its poses (mm, degrees)."""
        return {
            "corners_mm": (self.corners * 1e3).tolist(),
            "edges": self.edges,
            "centre_mm": (self.centre * 1e3).tolist(),
            "size_mm": self.size * 1e3,
            "plane": self.plane,
            "plane_corners": self.plane_corners,
            "poses_mm": (self.poses * 1e3).tolist(),
            "orientation": None if self.orientation is None else self.orientation.tolist(),
            "q": self.q.tolist(),
            "q_corners": self.q_corners.tolist(),
            "condition": self.condition.tolist(),
            "fraction": self.fraction,
        }


def _targets(points: np.ndarray, R: np.ndarray | None) -> np.ndarray:
    T = np.tile(np.eye(4), (points.shape[0], 1, 1))
    T[:, :3, 3] = points
    if R is not None:
        T[:, :3, :3] = R
    return T


class _Solver:
    """Batched IK to fixed-orientation targets from the nearest of many sampled configurations."""

    def __init__(self, robot: DHRobot, R: np.ndarray | None, cond_max: float, seed: int, starts: int = 4):
        from .workspace import sample

        self.robot = robot
        self.R = R
        self.cond_max = cond_max
        self.k = starts
        self.Q = sample(robot, 4096, seed=seed, margin=0.02)
        T = fkine(robot, self.Q)
        self.P = T[:, :3, 3]
        self.Rs = T[:, :3, :3]
        self.length = max(float(np.median(np.linalg.norm(self.P - robot.base[:3, 3], axis=-1))), 1e-3)

    def condition(self, q: np.ndarray) -> np.ndarray:
        from .kinematics import jacobian

        J = jacobian(self.robot, q)
        if self.R is None:
            J = J[..., :3, :]
        else:
            J = np.concatenate([J[..., :3, :], self.length * J[..., 3:, :]], axis=-2)
        s = np.linalg.svd(J, compute_uv=False)
        with np.errstate(divide="ignore"):
            return np.where(s[..., -1] > 0, s[..., 0] / s[..., -1], np.inf)

    def solve(self, points: np.ndarray, prefer: np.ndarray | None = None):
        """``(q, ok, err, cond)`` for ``points (m, 3)``; among converged starts inside the limits and
        away from singularities, the one nearest ``prefer`` in joint space (without ``prefer``: the
        one most central in the joint ranges, or the best conditioned when there are no limits)."""
        from .calibration import inverse_kinematics

        m = points.shape[0]
        d = np.linalg.norm(self.P[None] - points[:, None], axis=-1)
        if self.R is not None:
            tr = np.einsum("sij,ij->s", self.Rs, self.R)
            d = d + self.length * np.arccos(np.clip(0.5 * (tr - 1.0), -1.0, 1.0))[None]
        near = np.argsort(d, axis=1)[:, : self.k]
        q0 = self.Q[near]  # (m, k, n)
        if prefer is not None:
            q0 = np.concatenate([np.broadcast_to(prefer, (m, 1, self.robot.n)), q0], axis=1)
        k = q0.shape[1]
        T = np.broadcast_to(_targets(points, self.R)[:, None], (m, k, 4, 4))
        target = T[..., :3, 3] if self.R is None else T
        q, err = inverse_kinematics(self.robot, target, q0, position_only=self.R is None, tol=1e-11, max_iter=200)
        inside = self.robot.within_limits(q)
        cond = self.condition(q)
        good = (err < 1e-9) & inside & (cond <= self.cond_max)
        if prefer is not None:
            score = np.linalg.norm(q - prefer, axis=-1)
        elif self.robot.qlim is not None:  # the solution most central in the joint ranges
            lo, hi = self.robot.qlim[:, 0], self.robot.qlim[:, 1]
            span = np.where(np.isfinite(hi - lo) & (hi > lo), hi - lo, np.inf)
            score = -np.min(np.minimum(q - lo, hi - q) / span, axis=-1)
        else:
            score = cond
        score = np.where(good, score, np.inf)
        best = np.argmin(score, axis=1)
        rows = np.arange(m)
        return q[rows, best], good[rows, best], err[rows, best], cond[rows, best]


def _try_cube(solver: _Solver, centre: np.ndarray, size: float, plane: str, fraction: float):
    corners = centre + (CORNERS_UNIT - 0.5) * size
    P = cube_poses(corners, plane, fraction)
    q1, ok1, e1, c1 = solver.solve(P[:1])
    if not ok1[0]:
        return None
    qp, okp, ep, cp = solver.solve(P[1:], prefer=q1[0])
    qc, okc, ec, _ = solver.solve(corners, prefer=q1[0])
    if not (okp.all() and okc.all()):
        return None
    return corners, P, np.concatenate([q1, qp]), qc, np.concatenate([c1, cp]), np.concatenate([e1, ep, ec])


def cube(
    robot: DHRobot,
    centre=None,
    size: float | None = None,
    region=None,
    orientation="down",
    plane: str = PLANES[0],
    fraction: float = POSE_FRACTION,
    cond_max: float = 100.0,
    seed: int = 0,
) -> TestCube:
    """Place the ISO 9283 test cube and reach its poses P1–P5 (and its corners) by IK.

    Every corner and every pose must be reached with the tool ``orientation`` inside the joint
    limits and with the Jacobian's condition number at most ``cond_max`` (rotation rows scaled by a
    typical reach, so that it is unitless): away from singularities.

    Args:
        centre: ``(3,)`` world position [m] of the cube's centre; default: in front of the robot (the
            base frame's +x) at half its sampled reach, at the median height of its workspace.
        size: edge [m]. Default: the largest cube (bisection to 1 mm) around ``centre``, or within
            ``region``.
        region: ``(3, 2)`` world box ``[[xmin, xmax], [ymin, ymax], [zmin, zmax]]`` [m]: the largest
            cube inside it, its centre searched on a 3 × 3 × 3 grid (the standard asks for the cube
            of maximum volume in the part of the workspace most used).
        orientation: ``"down"`` (tool z along -z of the base), a ``(3, 3)`` rotation (world frame)
            or ``None`` (position only: the orientation is left free).
        plane: one of :data:`PLANES`.
    Raises:
        ValueError: when no such cube can be placed (e.g. a region outside the reach).
    """
    R = None
    if isinstance(orientation, str):
        if orientation != "down":
            raise ValueError(f"orientation: expected 'down', a 3x3 rotation or None, got {orientation!r}")
        R = robot.base[:3, :3] @ ORIENTATION_DOWN
    elif orientation is not None:
        R = np.asarray(orientation, dtype=float)
        if R.shape != (3, 3) or not np.allclose(R @ R.T, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
            raise ValueError("orientation: expected a proper 3x3 rotation matrix")
    if R is not None and robot.n < 6:
        raise ValueError(f"orientation: a {robot.n}-joint arm cannot hold an orientation everywhere; pass None")
    _plane_corners(plane)
    if not cond_max > 1:
        raise ValueError(f"cond_max: expected a number > 1, got {cond_max!r}")
    solver = _Solver(robot, R, cond_max, seed)
    if region is not None:
        box = np.asarray(region, dtype=float)
        if box.shape != (3, 2) or not np.isfinite(box).all() or np.any(box[:, 1] <= box[:, 0]):
            raise ValueError("region: expected [[xmin, xmax], [ymin, ymax], [zmin, zmax]] with min < max")
        if centre is not None:
            raise ValueError("give either centre or region, not both")
    if centre is not None:
        centre = np.asarray(centre, dtype=float)
        if centre.shape != (3,) or not np.isfinite(centre).all():
            raise ValueError(f"centre: expected 3 finite numbers, got {centre!r}")
    elif region is None:
        Pl = (solver.P - robot.base[:3, 3]) @ robot.base[:3, :3]
        reach = float(np.hypot(Pl[:, 0], Pl[:, 1]).max())
        local = np.array([0.5 * reach, 0.0, float(np.median(Pl[:, 2]))])
        centre = robot.base[:3, :3] @ local + robot.base[:3, 3]

    def candidates(s):
        if region is None:
            return [centre]
        lo, hi = box[:, 0] + s / 2, box[:, 1] - s / 2
        axes = [np.unique(np.linspace(lo[i], hi[i], 3)) for i in range(3)]
        mid = box.mean(axis=1)
        cs = np.array(np.meshgrid(*axes, indexing="ij")).reshape(3, -1).T
        return list(cs[np.argsort(np.linalg.norm(cs - mid, axis=1))])

    def attempt(s):
        for c in candidates(s):
            found = _try_cube(solver, c, s, plane, fraction)
            if found is not None:
                return c, found
        return None

    if size is not None:
        size = float(size)
        if not (size > 0 and math.isfinite(size)):
            raise ValueError(f"size: expected a positive edge length, got {size!r}")
        if region is not None and size > float((box[:, 1] - box[:, 0]).min()):
            raise ValueError(f"size: a {size * 1e3:.1f} mm cube does not fit in the region")
        best = attempt(size)
        if best is None:
            raise ValueError(f"no reachable {size * 1e3:.1f} mm cube there: a pose or corner is out of reach, outside "
                             "the joint limits or near a singularity (try a smaller size or another centre)")
    else:
        hi = float((box[:, 1] - box[:, 0]).min()) if region is not None else 2.0 * solver.length
        lo = 0.0
        best = None
        while hi - lo > 1e-3:
            mid = 0.5 * (lo + hi)
            found = attempt(mid)
            if found is not None:
                lo, best, size = mid, found, mid
            else:
                hi = mid
            if best is None and hi < 0.01:
                break
        if best is None:
            raise ValueError("no reachable test cube (not even 10 mm) there: out of reach, outside the joint limits "
                             "or near a singularity")
    c, (corners, P, q, qc, cond, err) = best
    return TestCube(corners=corners, centre=np.asarray(c, dtype=float), size=float(size), plane=plane,
                    plane_corners=_plane_corners(plane), poses=P, targets=_targets(P, R), orientation=R, q=q,
                    q_corners=qc, condition=cond, ik_error=err, fraction=fraction)


def cube_characteristics(robot: DHRobot, test_cube: TestCube, tol: Tolerances, n_cycles: int = 30,
                         distribution: str = "uniform", seed: int | np.random.Generator | None = 0) -> PoseCharacteristics:
    """AP and RP at P1–P5 from ``n_cycles`` simulated visits of one simulated real robot
    (:func:`simulate_visits`); the commanded poses are the nominal ones at ``test_cube.q``."""
    attained = simulate_visits(robot, test_cube.q, tol, n_cycles, distribution, seed)
    return pose_characteristics(attained, fkine(robot, test_cube.q))


def iso_table(pc: PoseCharacteristics, names=("P1", "P2", "P3", "P4", "P5")) -> str:
    """The pose characteristics as the standard's results table: per pose AP_P, APx, APy, APz [mm],
    APa, APb, APc [deg], RP_l [mm], ±RPa, ±RPb, ±RPc [deg]."""
    head = (f"{'pose':<5} {'AP_P':>9} {'APx':>9} {'APy':>9} {'APz':>9} {'APa':>9} {'APb':>9} {'APc':>9} "
            f"{'RP_l':>9} {'±RPa':>9} {'±RPb':>9} {'±RPc':>9}")
    units = f"{'':<5} {'[mm]':>9} {'[mm]':>9} {'[mm]':>9} {'[mm]':>9} {'[deg]':>9} {'[deg]':>9} {'[deg]':>9} " \
            f"{'[mm]':>9} {'[deg]':>9} {'[deg]':>9} {'[deg]':>9}"
    lines = [f"ISO 9283 pose accuracy and repeatability, {pc.n_cycles} cycles", head, units]
    ap = pc.ap.reshape(-1, 3) * 1e3
    app = np.ravel(pc.ap_p) * 1e3
    rp = np.ravel(pc.rp) * 1e3
    abc = np.degrees(pc.ap_abc.reshape(-1, 3)) if pc.ap_abc is not None else np.full_like(ap, np.nan)
    rabc = np.degrees(pc.rp_abc.reshape(-1, 3)) if pc.rp_abc is not None else np.full_like(ap, np.nan)
    for k, name in enumerate(names[: ap.shape[0]]):
        lines.append(f"{name:<5} {app[k]:9.4f} {ap[k, 0]:+9.4f} {ap[k, 1]:+9.4f} {ap[k, 2]:+9.4f} "
                     f"{abc[k, 0]:+9.5f} {abc[k, 1]:+9.5f} {abc[k, 2]:+9.5f} {rp[k]:9.4f} "
                     f"{rabc[k, 0]:9.5f} {rabc[k, 1]:9.5f} {rabc[k, 2]:9.5f}")
    return "\n".join(lines)
