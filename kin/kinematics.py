"""Forward kinematics and first-order derivatives, batched over leading dimensions.

All functions take joint values ``q`` of shape ``(..., n)`` (rad for revolute joints, m for
prismatic) and optional DH deviations ``delta`` of shape ``(..., n, 4)`` (columns alpha, a, theta,
d; rad and m) that are added to ``robot.params``; the two broadcast against each other, so a
thousand perturbed robots at a hundred poses is ``q (100, n)`` with ``delta (1000, 1, n, 4)``.

Frames are expressed in the world frame, i.e. after the robot's ``base`` transform.
"""

from __future__ import annotations

import math

import numpy as np

from . import _kernels
from .robot import DHRobot

_CHUNK = 1 << 12
"""Poses per chunk of the frame-based kernels: small enough that the scratch arrays (~4 MB) stay in
the allocator's heap and the caches (larger ones were fresh pages every chunk, ~2x slower)."""


def _c(x: np.ndarray) -> np.ndarray:
    """C-contiguous, writeable float64 (one compiled signature for the kernels)."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    return x if x.flags.writeable else x.copy()


def check_delta(robot: DHRobot, delta, name: str = "delta") -> np.ndarray:
    """``delta`` as a float array of shape ``(..., n, 4)``; raises ``ValueError`` otherwise."""
    try:
        arr = np.asarray(delta, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected numbers of shape (..., {robot.n}, 4), got {delta!r}") from exc
    if arr.ndim < 2 or arr.shape[-2:] != (robot.n, 4):
        raise ValueError(f"{name}: expected shape (..., {robot.n}, 4) (alpha, a, theta, d per link), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name}: must be finite (found NaN or inf)")
    return arr


def _flatten(x: np.ndarray, batch: tuple[int, ...], tail: tuple[int, ...]) -> np.ndarray:
    """``x (b..., *tail)`` as ``(1 or N, *tail)``: broadcast (copying) only when it must."""
    lead = x.shape[: x.ndim - len(tail)]
    if math.prod(lead) == 1:
        return _c(x.reshape((1,) + tail))
    if lead != batch:
        x = np.broadcast_to(x, batch + tail)
    return _c(x.reshape((-1,) + tail))


def _prepare(robot: DHRobot, q, delta):
    """``(batch, q (1 or N, n), delta (1 or N, n, 4) or None)``, broadcast only where they must."""
    q = robot.check_q(q)
    if delta is None:
        batch = q.shape[:-1]
        df = None
    else:
        delta = check_delta(robot, delta)
        try:
            batch = np.broadcast_shapes(q.shape[:-1], delta.shape[:-2])
        except ValueError as exc:
            raise ValueError(
                f"q {q.shape} and delta {delta.shape}: batch dimensions do not broadcast"
            ) from exc
        df = _flatten(delta, batch, (robot.n, 4))
    qf = _flatten(q, batch, (robot.n,))
    return batch, qf, df


def _run(robot: DHRobot, qf: np.ndarray, df: np.ndarray | None, n_out: int, frames: bool) -> np.ndarray:
    return _kernels.chain(
        robot.params,
        df,
        qf,
        robot.is_revolute,
        robot.modified,
        _c(robot.base),
        _c(robot.tool),
        n_out,
        frames,
    )


def fkine(robot: DHRobot, q, delta=None) -> np.ndarray:
    """Tool pose in the world frame, ``(..., 4, 4)`` (metres).

    ``T = base @ A_1(q_1) ... A_n(q_n) @ tool`` with the link transforms of ``robot.convention`` and
    the table ``robot.params + delta``.
    """
    batch, qf, df = _prepare(robot, q, delta)
    return _run(robot, qf, df, math.prod(batch), frames=False).reshape(batch + (4, 4))


def _raw_frames(robot: DHRobot, qf: np.ndarray, df: np.ndarray | None, n_out: int) -> np.ndarray:
    """``(N, n + 2, 4, 4)``: base, link frames 1..n (without tool), tool frame."""
    return _run(robot, qf, df, n_out, frames=True)


def link_frames(robot: DHRobot, q, delta=None) -> np.ndarray:
    """World poses of the base and every link frame, ``(..., n + 1, 4, 4)``.

    Entry 0 is ``base``, entry ``i`` is frame ``i`` (``base @ A_1 ... A_i``); the tool transform is
    applied to the last one, so ``link_frames(...)[..., -1, :, :] == fkine(...)``.
    """
    batch, qf, df = _prepare(robot, q, delta)
    F = _raw_frames(robot, qf, df, math.prod(batch))
    F = np.concatenate([F[:, : robot.n], F[:, robot.n + 1 :]], axis=1)
    return F.reshape(batch + (robot.n + 1, 4, 4))


def _chunked(robot: DHRobot, q, delta, fill, tail: tuple[int, ...]) -> np.ndarray:
    """Allocate ``(..., *tail)`` and let ``fill(raw_frames, out_rows)`` write it chunk by chunk.

    Chunking bounds the raw-frame scratch memory to ``_CHUNK`` poses whatever the batch size.
    """
    batch, qf, df = _prepare(robot, q, delta)
    N = math.prod(batch)
    out = np.empty((N,) + tail)
    for s in range(0, N, _CHUNK):
        e = min(N, s + _CHUNK)
        qs = qf if qf.shape[0] == 1 else qf[s:e]
        ds = df if df is None or df.shape[0] == 1 else df[s:e]
        fill(_raw_frames(robot, qs, ds, e - s), out[s:e])
    return out.reshape(batch + tail)


def param_jacobian(robot: DHRobot, q, delta=None) -> np.ndarray:
    """Analytic first-order sensitivity of the tool pose to every DH parameter, ``(..., 6, n, 4)``.

    ``G[..., :3, i, k]`` is d(tool position)/d(param k of link i) in metres per unit (m/rad or
    m/m); ``G[..., 3:, i, k]`` is the small rotation (rotation vector, world frame) per unit. Columns
    k follow ``(alpha, a, theta, d)``; row i is the i-th row of ``robot.params``. Evaluated at
    ``robot.params + delta`` when ``delta`` is given. This is the seed's eq. (8) done exactly: each
    parameter moves the chain by a unit twist about or along a known axis.
    """
    return _chunked(robot, q, delta, lambda F, out: _kernels.twists(F, robot.modified, out), (6, robot.n, 4))


def jacobian(robot: DHRobot, q, delta=None) -> np.ndarray:
    """Geometric Jacobian in the world frame, ``(..., 6, n)``, rows (v, omega).

    Column j is d(tool position, small rotation)/d q_j: the theta column of
    :func:`param_jacobian` for a revolute joint and the d column for a prismatic one.
    """
    k = np.where(robot.is_revolute, 2, 3)
    cols = np.arange(robot.n)

    def fill(F, out):
        G = np.empty((F.shape[0], 6, robot.n, 4))
        _kernels.twists(F, robot.modified, G)
        out[...] = G[:, :, cols, k]

    return _chunked(robot, q, delta, fill, (6, robot.n))


def _rotation_error_numpy(E: np.ndarray) -> np.ndarray:
    """Rotation vector of ``E (..., 3, 3)`` (the reference formulas, used near pi)."""
    v = 0.5 * np.stack([E[..., 2, 1] - E[..., 1, 2], E[..., 0, 2] - E[..., 2, 0], E[..., 1, 0] - E[..., 0, 1]], -1)
    s = np.linalg.norm(v, axis=-1)
    c = 0.5 * (np.trace(E, axis1=-2, axis2=-1) - 1.0)
    angle = np.arctan2(s, c)
    small = s < 1e-12
    scale = np.where(small, 1.0, angle / np.where(small, 1.0, s))
    w = v * scale[..., None]
    near_pi = c < -0.99  # sin(angle) loses precision near pi: take the axis from the symmetric part
    if np.any(near_pi):
        from scipy.spatial.transform import Rotation

        w[near_pi] = Rotation.from_matrix(E[near_pi]).as_rotvec()
    return w


def _error(A: np.ndarray, B: np.ndarray, k: int, position: bool) -> np.ndarray:
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    for name, x in (("first", A), ("second", B)):
        if x.ndim < 2 or x.shape[-2:] != (k, k):
            raise ValueError(f"{name} argument: expected shape (..., {k}, {k}), got {x.shape}")
    batch = np.broadcast_shapes(A.shape[:-2], B.shape[:-2])
    N = math.prod(batch)
    Af = _flatten(A, batch, (k, k))
    Bf = _flatten(B, batch, (k, k))
    out, near_pi = _kernels.pose_error(Af, Bf, position, N)
    if near_pi.any():
        idx = np.flatnonzero(near_pi)
        Ra = Af[idx if Af.shape[0] > 1 else 0, :3, :3]
        Rb = Bf[idx if Bf.shape[0] > 1 else 0, :3, :3]
        E = Ra @ np.swapaxes(Rb, -1, -2)
        out[idx, 3 if position else 0:] = _rotation_error_numpy(np.broadcast_to(E, (idx.size, 3, 3)))
    return out.reshape(batch + out.shape[-1:])


def rotation_error(R: np.ndarray, R0: np.ndarray) -> np.ndarray:
    """Rotation vector ``log(R @ R0^T)`` of shape ``(..., 3)`` (rad, world frame).

    The small rotation that takes ``R0`` to ``R``: for a perturbed pose ``R ≈ (I + [w]x) R0``.
    Compiled (:func:`kin._kernels.pose_error`); near a half turn the axis comes from scipy's
    ``Rotation.as_rotvec``.
    """
    return _error(R, R0, 3, position=False)


def pose_error(T: np.ndarray, T0: np.ndarray) -> np.ndarray:
    """``(..., 6)``: position difference (m) and rotation vector (rad) of ``T`` relative to ``T0``."""
    return _error(T, T0, 4, position=True)
