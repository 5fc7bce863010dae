"""Arm bodies from DH geometry: cylinders along the common normals/offsets and along the joint axes.

Any robot file gets a sensible body without meshes: for each link the chain of points
``o_{i-1} → (offset point) → o_i`` is drawn as cylinders, and each joint as a short, thicker
cylinder on its axis. Everything is computed in the world frame from :func:`kin.link_frames`, so
one batched mesh per arm is updated per frame (instance poses and scales only).

Standard DH ``Rz(θ) Tz(d) Tx(a) Rx(α)``: the offset point is ``o_{i-1} + d_i z_{i-1}`` and joint i
turns about ``z_{i-1}`` at ``o_{i-1}``. Modified DH ``Rx(α) Tx(a) Rz(θ) Tz(d)``: the offset point is
``o_{i-1} + a_{i-1} x_{i-1}`` and joint i turns about ``z_i`` at ``o_i``.
"""

from __future__ import annotations

import dataclasses
from functools import lru_cache

import numpy as np
import trimesh

import kin


@lru_cache(maxsize=1)
def unit_cylinder() -> tuple[np.ndarray, np.ndarray]:
    """Vertices/faces of a radius-1 cylinder from z = 0 to z = 1."""
    m = trimesh.creation.cylinder(radius=1.0, height=1.0, sections=24)
    m.apply_translation((0, 0, 0.5))
    return np.asarray(m.vertices, dtype=np.float32), np.asarray(m.faces, dtype=np.uint32)


@lru_cache(maxsize=1)
def unit_joint() -> tuple[np.ndarray, np.ndarray]:
    """A radius-1 cylinder centred on the origin, from z = −0.5 to z = 0.5 (a joint housing)."""
    m = trimesh.creation.cylinder(radius=1.0, height=1.0, sections=28)
    return np.asarray(m.vertices, dtype=np.float32), np.asarray(m.faces, dtype=np.uint32)


def quat_z_to(direction: np.ndarray) -> np.ndarray:
    """``(..., 4)`` unit quaternions (w, x, y, z) rotating +z onto each ``direction (..., 3)``."""
    d = np.asarray(direction, dtype=float)
    n = np.linalg.norm(d, axis=-1, keepdims=True)
    u = np.where(n > 1e-12, d / np.where(n > 1e-12, n, 1.0), [0.0, 0.0, 1.0])
    # half-way vector between z and u; the antiparallel case turns about x
    w = 1.0 + u[..., 2]
    q = np.stack([w, -u[..., 1], u[..., 0], np.zeros_like(w)], axis=-1)
    flip = w < 1e-9
    q[flip] = [0.0, 1.0, 0.0, 0.0]
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_from_matrix(R: np.ndarray) -> np.ndarray:
    """``(..., 4)`` (w, x, y, z) of rotation matrices ``(..., 3, 3)`` (scipy, scalar-last converted)."""
    from scipy.spatial.transform import Rotation

    R = np.asarray(R, dtype=float)
    q = Rotation.from_matrix(R.reshape(-1, 3, 3)).as_quat()
    return np.concatenate([q[:, 3:], q[:, :3]], axis=-1).reshape(R.shape[:-2] + (4,))


@dataclasses.dataclass(frozen=True)
class Skeleton:
    """World-frame drawing primitives of one arm pose.

    Attributes:
        starts, ends: ``(S, 3)`` segment end points (zero-length segments are kept, scale 0).
        joint_origins, joint_axes: ``(n, 3)`` where each joint sits and the unit axis it turns on.
        tool: ``(3,)`` the tool point.
        frames: ``(n + 1, 4, 4)`` base and link frames (tool applied to the last).
    """

    starts: np.ndarray
    ends: np.ndarray
    joint_origins: np.ndarray
    joint_axes: np.ndarray
    tool: np.ndarray
    frames: np.ndarray


def skeleton(robot: kin.DHRobot, q, delta=None) -> Skeleton:
    """The drawing primitives of ``robot`` at ``q`` (with optional DH deviations)."""
    F = kin.link_frames(robot, q, delta)  # (n+1, 4, 4), tool applied to the last
    n = robot.n
    raw = F.copy()
    raw[n] = raw[n] @ np.linalg.inv(robot.tool)  # frame n itself
    O, X, Z = raw[:, :3, 3], raw[:, :3, 0], raw[:, :3, 2]
    P = robot.params if delta is None else robot.params + np.asarray(delta)
    d = P[:, 3] + np.where(robot.is_revolute, 0.0, np.asarray(q, dtype=float))
    if robot.modified:
        mid = O[:-1] + P[:, 1, None] * X[:-1]
        joint_o, joint_z = O[1:], Z[1:]
    else:
        mid = O[:-1] + d[:, None] * Z[:-1]
        joint_o, joint_z = O[:-1], Z[:-1]
    starts = np.concatenate([O[:-1], mid, O[-1:]])
    ends = np.concatenate([mid, O[1:], F[-1:, :3, 3]])
    return Skeleton(starts, ends, joint_o, joint_z, F[-1, :3, 3], F)


def exaggerate(ghost: Skeleton, nominal: Skeleton, factor: float) -> Skeleton:
    """The ghost's deviation from the nominal arm scaled by ``factor`` point by point."""

    def s(a, b):
        return b + factor * (a - b)

    axes = s(ghost.joint_axes, nominal.joint_axes)
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    return Skeleton(s(ghost.starts, nominal.starts), s(ghost.ends, nominal.ends),
                    s(ghost.joint_origins, nominal.joint_origins), axes, s(ghost.tool, nominal.tool),
                    ghost.frames)


def segment_instances(sk: Skeleton, radius: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Batched-mesh instances (positions, wxyz, per-axis scales) of the unit cylinder for each segment."""
    v = sk.ends - sk.starts
    length = np.linalg.norm(v, axis=-1)
    scales = np.stack([np.full_like(length, radius), np.full_like(length, radius), length], axis=-1)
    scales[length < 1e-9] = 0.0
    return sk.starts.astype(np.float32), quat_z_to(v).astype(np.float32), scales.astype(np.float32)


def joint_instances(sk: Skeleton, radius: float, length: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Batched-mesh instances of the joint housings: centred on each joint, along its axis."""
    k = sk.joint_origins.shape[0]
    scales = np.tile(np.array([radius, radius, length], dtype=np.float32), (k, 1))
    return sk.joint_origins.astype(np.float32), quat_z_to(sk.joint_axes).astype(np.float32), scales


def robot_scale(robot: kin.DHRobot) -> float:
    """A length for sizing bodies and overlays: the sum of |a| and |d| (and the tool offset), m."""
    reach = float(np.abs(robot.a).sum() + np.abs(robot.d).sum() + np.linalg.norm(robot.tool[:3, 3]))
    if robot.qlim is not None:
        prismatic = ~robot.is_revolute
        reach += float(np.abs(robot.qlim[prismatic]).max(axis=1).sum()) if prismatic.any() else 0.0
    return max(reach, 0.2)


def floor_height(robot: kin.DHRobot) -> float:
    """A floor below the arm: the lowest key point over its named poses (and zero), minus a margin."""
    poses = list(robot.named_poses.values()) or [np.zeros(robot.n)]
    zs = [robot.base[2, 3]]
    for q in poses:
        sk = skeleton(robot, q)
        zs += [float(sk.starts[:, 2].min()), float(sk.ends[:, 2].min())]
    return min(zs) - 0.03 * robot_scale(robot)


def ellipsoid_pose(axes: np.ndarray) -> np.ndarray:
    """``(..., 4)`` wxyz orientation of an ellipsoid whose principal directions are the columns of
    ``axes (..., 3, 3)`` (made right-handed first: eigenvector signs are arbitrary)."""
    R = np.array(axes, dtype=float)
    flip = np.linalg.det(R) < 0
    R[flip, :, 2] *= -1
    return quat_from_matrix(R)


def box_edges(center: np.ndarray, half: np.ndarray) -> np.ndarray:
    """``(12, 2, 3)`` the edges of the axis-aligned box ``center ± half`` (no face diagonals)."""
    c = np.asarray(center, dtype=float)
    h = np.asarray(half, dtype=float)
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    edges = [(i, j) for i in range(8) for j in range(i + 1, 8) if np.abs(corners[i] - corners[j]).sum() == 2]
    pts = c + corners * h
    return np.array([[pts[i], pts[j]] for i, j in edges])


def ellipse_rings(center: np.ndarray, radii: np.ndarray, axes: np.ndarray, n: int = 48) -> np.ndarray:
    """``(3 n, 2, 3)`` line segments of an ellipsoid's three principal sections (its outline)."""
    t = np.linspace(0.0, 2 * np.pi, n + 1)
    c, s = np.cos(t), np.sin(t)
    segs = []
    for i, j in ((0, 1), (0, 2), (1, 2)):
        pts = center + (c[:, None] * radii[i] * axes[:, i] + s[:, None] * radii[j] * axes[:, j])
        segs.append(np.stack([pts[:-1], pts[1:]], axis=1))
    return np.concatenate(segs)
