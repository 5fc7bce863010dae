"""The real PUMA 560 for the viewer: the link meshes of the ``rtb-data`` package on armtol's link frames.

``rtb-data`` (MIT licence, the data package of roboticstoolbox-python) ships one STL file per link of
the PUMA 560, ``meshes/UNIMATE/puma560/link0.stl ... link6.stl``, in metres. roboticstoolbox-python's
``models.DH.Puma560`` attaches ``link0`` to its base frame and ``link<j>`` to its standard-DH frame ``j``
(``DHRobot(meshdir=...)``; the poses are ``fkine_all(q)[j]``). armtol's standard preset has the same
table (``kin.puma560("standard")``), so there each mesh sits on ``kin.link_frames(robot, q)[..., j]``.

For modified DH (``kin.puma560()``, Craig's table, frame 0 at the shoulder) each mesh is attached
with the constant transform between the two frames that ride on the same link: the modified frame i
and the standard frame i of link i. The transform is computed numerically from Craig's table filled
with Corke's numbers (the same physical arm as the standard table), placed in the standard world by
``Tz(d1)`` (frame 0 at the shoulder, z up, so the pedestal stands below it), with the joint map

    q_modified = q_standard + (pi, pi, 0, 0, 0, 0)

found by requiring the offsets to be constant in q and the flange frames to coincide. (Rx(pi) with
q1 -> -q1 also reproduces the tool positions, but it would hang the arm from a pedestal above the
shoulder: Craig's "ready" pose would point the upper arm into the pedestal, outside the standard
joint-2 range; with the map above Craig's joint-2 range [-225, 45] deg is the standard [-45, 225].)
Craig's numbers differ from Corke's by up to 1.3 mm (d3, d4), so on armtol's modified preset the
meshes sit within that distance of where they sit on the physical arm.

Everything here is numpy (+ trimesh at load); no viser. Meshes are loaded once per face budget.
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path

import numpy as np

import kin

MESH_DIR = "meshes/UNIMATE/puma560"
"""The PUMA 560 folder inside the ``rtbdata`` package (the one roboticstoolbox-python's Puma560 uses)."""

N_MESHES = 7
DEFAULT_MAX_FACES = 8000
"""Default total triangle budget after decimation. The files hold 10 160 triangles, light already; at
8 000 every link's bounding box stays within 1.5 mm of the original, at 6 000 a pedestal foot (29 mm)
goes and at 5 000 the gripper fingers (155 mm)."""
MIN_FACES_PER_MESH = 200

LINK_RGB = (
    (150, 150, 158),  # link0: pedestal
    (205, 208, 214),  # link1: turret
    (222, 224, 230),  # link2: upper arm
    (222, 224, 230),  # link3: forearm
    (120, 124, 134),  # link4: wrist
    (120, 124, 134),  # link5: wrist
    (70, 72, 80),     # link6: flange
)
"""Suggested per-mesh colours (RGB 0-255), in the order of :attr:`ArmMeshes.names`."""

# Corke's standard table: d1 includes the pedestal (shoulder height above the mounting surface).
_SHOULDER_HEIGHT = 0.67183
_JOINT_MAP_OFFSET = np.array([np.pi, np.pi, 0.0, 0.0, 0.0, 0.0])
"""``q_modified = q_standard + _JOINT_MAP_OFFSET`` for the same physical PUMA 560 (see module docstring)."""

_LEN_TOL = 0.005   # m: "a PUMA 560" means a and d within 5 mm of a preset
_ANG_TOL = np.radians(1.0)


@dataclasses.dataclass(frozen=True, eq=False)
class ArmMeshes:
    """Link meshes and where they attach, for one robot (its convention and tool).

    Attributes:
        vertices: one ``float32 (V_k, 3)`` array per mesh, in the mesh's own frame [m].
        faces: one ``uint32 (F_k, 3)`` array per mesh.
        frame_index: per mesh, the index into ``kin.link_frames(robot, q)`` (``(..., n + 1, 4, 4)``)
            it rides on: 0 = base (world-fixed pedestal), i = link i.
        offsets: ``(k, 4, 4)`` constant transform from that link frame to the mesh frame [m]. The
            robot's tool is undone in the last link's offset (``link_frames`` applies it to frame n).
        triangles: total number of faces after decimation.
        names: one label per mesh (``"link0"`` ... ``"link6"``), for scene node names.
        convention: ``"standard"`` or ``"modified"``, the DH convention of the robot it was made for.
    """

    vertices: tuple[np.ndarray, ...]
    faces: tuple[np.ndarray, ...]
    frame_index: tuple[int, ...]
    offsets: np.ndarray
    triangles: int
    names: tuple[str, ...] = ()
    convention: str = "standard"

    def __post_init__(self) -> None:
        k = len(self.vertices)
        if len(self.faces) != k or len(self.frame_index) != k:
            raise ValueError(f"vertices/faces/frame_index: expected {k} entries each, got "
                             f"{len(self.vertices)}/{len(self.faces)}/{len(self.frame_index)}")
        offsets = np.array(self.offsets, dtype=float)
        if offsets.shape != (k, 4, 4):
            raise ValueError(f"offsets: expected shape ({k}, 4, 4), got {offsets.shape}")
        offsets.setflags(write=False)
        object.__setattr__(self, "offsets", offsets)
        if not self.names:
            object.__setattr__(self, "names", tuple(f"mesh{i}" for i in range(k)))
        elif len(self.names) != k:
            raise ValueError(f"names: expected {k} entries, got {len(self.names)}")

    def summary(self) -> str:
        sizes = ", ".join(f"{n} {len(f)}" for n, f in zip(self.names, self.faces, strict=True))
        return f"PUMA 560 meshes ({self.convention} DH): {self.triangles} triangles ({sizes})"


def _rtbdata_dir() -> Path | None:
    try:
        import rtbdata
    except ImportError:
        return None
    path = Path(rtbdata.__file__).resolve().parent / MESH_DIR
    return path if all((path / f"link{j}.stl").is_file() for j in range(N_MESHES)) else None


def _decimate(mesh, target: int):
    """``mesh`` reduced to about ``target`` faces (quadric decimation), or unchanged without the backend."""
    if len(mesh.faces) <= target:
        return mesh
    try:
        small = mesh.simplify_quadric_decimation(face_count=int(target))
    except ImportError:  # trimesh's decimation needs the optional fast-simplification package
        return mesh
    return small if len(small.faces) > 0 else mesh


def _fit_budget(raw: list, max_faces: int) -> list:
    """Decimate each mesh to its share of ``max_faces`` (by its face count, at least 200); meshes the
    decimator cannot shrink to their share keep what it reaches and the others absorb the excess
    (three rounds at most; below about 4 300 triangles in total the PUMA files stop shrinking)."""
    sizes = np.array([len(m.faces) for m in raw], dtype=float)
    target = np.maximum(np.minimum(MIN_FACES_PER_MESH, sizes), sizes * max_faces / sizes.sum())
    out = [_decimate(m, int(t)) for m, t in zip(raw, target, strict=True)]
    for _ in range(3):
        got = np.array([len(m.faces) for m in out], dtype=float)
        excess = got.sum() - max_faces
        shrinkable = (got <= target + 1) & (got > MIN_FACES_PER_MESH)
        if excess <= 0 or not shrinkable.any():
            break
        cut = excess * got * shrinkable / (got * shrinkable).sum()
        target = np.where(shrinkable, np.maximum(MIN_FACES_PER_MESH, got - np.ceil(cut)), got)
        out = [_decimate(m, int(t)) if s else o for m, o, t, s in zip(raw, out, target, shrinkable, strict=True)]
    return out


@functools.lru_cache(maxsize=4)
def load_link_meshes(max_faces: int = DEFAULT_MAX_FACES) -> tuple[tuple[np.ndarray, np.ndarray], ...] | None:
    """The seven PUMA 560 meshes ``((V, F), ...)`` in their standard-DH link frames, decimated to
    about ``max_faces`` triangles in total (each mesh keeps its share, at least 200). ``None`` when
    rtbdata is not installed. Cached per budget; arrays are read-only."""
    if max_faces < N_MESHES * 4:
        raise ValueError(f"max_faces: need at least {N_MESHES * 4} triangles for the {N_MESHES} meshes, got {max_faces}")
    folder = _rtbdata_dir()
    if folder is None:
        return None
    import trimesh

    raw = [trimesh.load_mesh(folder / f"link{j}.stl") for j in range(N_MESHES)]
    meshes = _fit_budget(raw, max_faces)
    out = []
    for m in meshes:
        m.remove_unreferenced_vertices()
        V = np.ascontiguousarray(m.vertices, dtype=np.float32)
        F = np.ascontiguousarray(m.faces, dtype=np.uint32)
        V.setflags(write=False)
        F.setflags(write=False)
        out.append((V, F))
    return tuple(out)


def _corke_numbers_craig_table() -> kin.DHRobot:
    """Craig's modified-DH PUMA table filled with Corke's standard-DH numbers: the physical arm of
    ``kin.puma560("standard")`` in modified DH, frame 0 at the shoulder."""
    std = kin.puma560("standard")
    deg = np.pi / 180
    return kin.DHRobot(
        name="puma560-craig-corke-numbers", convention="modified",
        alpha=np.array([0.0, -90.0, 0.0, -90.0, 90.0, -90.0]) * deg,
        a=[0.0, 0.0, std.a[1], std.a[2], 0.0, 0.0], theta=np.zeros(6),
        d=[0.0, 0.0, std.d[2], std.d[3], 0.0, 0.0],
    )


def modified_world_in_standard_world() -> np.ndarray:
    """``(4, 4)``: the modified preset's frame 0 (at the shoulder, z up) seen from the standard world."""
    W = np.eye(4)
    W[2, 3] = _SHOULDER_HEIGHT
    return W


def standard_to_modified_q(q_standard) -> np.ndarray:
    """Joint vector of the modified PUMA for the physical configuration ``q_standard`` (rad), ``(..., 6)``."""
    q = np.asarray(q_standard, dtype=float)
    return q + _JOINT_MAP_OFFSET


@functools.lru_cache(maxsize=1)
def _modified_offsets() -> np.ndarray:
    """``(7, 4, 4)``: modified frame i -> standard frame i of the same link (i = 0 the base frames)."""
    std = kin.puma560("standard")
    mdh = _corke_numbers_craig_table()
    q_s = np.array([0.3, -0.7, 0.9, 1.1, -0.5, 0.4])  # any q: the offsets are constant (tested)
    S = kin.link_frames(std.replace(tool=None, base=None), q_s)
    M = modified_world_in_standard_world() @ kin.link_frames(mdh, standard_to_modified_q(q_s))
    O = np.linalg.inv(M) @ S
    O[:, 3] = [0.0, 0.0, 0.0, 1.0]
    O.setflags(write=False)
    return O


@functools.lru_cache(maxsize=2)
def _preset_geometry(convention: str) -> tuple[str, np.ndarray, np.ndarray, np.ndarray]:
    p = kin.puma560(convention)
    return p.joint_types, p.a.copy(), p.d.copy(), p.alpha.copy()


def is_puma560(robot: kin.DHRobot) -> bool:
    """True when ``robot``'s a, d and alpha are within 5 mm / 1 deg of armtol's PUMA 560 preset of its
    convention (decided by geometry, not by name; joint offsets theta, base and tool are free)."""
    joint_types, a, d, alpha = _preset_geometry(robot.convention)
    return (
        robot.n == a.shape[0]
        and robot.joint_types == joint_types
        and bool(np.all(np.abs(robot.a - a) <= _LEN_TOL))
        and bool(np.all(np.abs(robot.d - d) <= _LEN_TOL))
        and bool(np.all(np.abs(np.angle(np.exp(1j * (robot.alpha - alpha)))) <= _ANG_TOL))
    )


def arm_meshes(robot: kin.DHRobot, max_faces: int = DEFAULT_MAX_FACES) -> ArmMeshes | None:
    """The PUMA 560 meshes attached to ``robot``'s link frames, or ``None`` when ``robot`` is not a
    PUMA 560 (see :func:`is_puma560`) or rtbdata is not installed.

    ``max_faces`` is the total triangle budget after decimation. The first call per budget loads and
    decimates the STL files (a fraction of a second); later calls reuse them.
    """
    if not isinstance(robot, kin.DHRobot):
        raise ValueError(f"robot: expected a kin.DHRobot, got {type(robot).__name__}")
    if not is_puma560(robot):
        return None
    links = load_link_meshes(int(max_faces))
    if links is None:
        return None
    offsets = np.tile(np.eye(4), (N_MESHES, 1, 1)) if robot.convention == "standard" else _modified_offsets().copy()
    offsets[-1] = np.linalg.inv(robot.tool) @ offsets[-1]  # link_frames' last entry carries the tool
    return ArmMeshes(
        vertices=tuple(v for v, _ in links),
        faces=tuple(f for _, f in links),
        frame_index=tuple(range(N_MESHES)),
        offsets=offsets,
        triangles=int(sum(len(f) for _, f in links)),
        names=tuple(f"link{j}" for j in range(N_MESHES)),
        convention=robot.convention,
    )


def mesh_poses(meshes: ArmMeshes, frames) -> np.ndarray:
    """World poses of the meshes, ``(..., k, 4, 4)``, from ``frames = kin.link_frames(robot, q[, delta])``
    of shape ``(..., n + 1, 4, 4)`` (the robot ``meshes`` was made for, or a perturbed copy of it)."""
    F = np.asarray(frames, dtype=float)
    need = max(meshes.frame_index) + 1
    if F.ndim < 3 or F.shape[-2:] != (4, 4) or F.shape[-3] < need:
        raise ValueError(f"frames: expected shape (..., >= {need}, 4, 4) from kin.link_frames, got {F.shape}")
    return F[..., list(meshes.frame_index), :, :] @ meshes.offsets


def exaggerate_frames(perturbed, nominal, factor: float) -> np.ndarray:
    """Frames ``(..., 4, 4)`` whose deviation from ``nominal`` is ``factor`` times that of ``perturbed``.

    Position ``p0 + k (p1 - p0)``; rotation ``R0 exp(k log(R0^T R1))`` (the relative rotation vector
    scaled by ``k``). ``factor = 1`` gives ``perturbed``, ``0`` gives ``nominal``.
    """
    from scipy.spatial.transform import Rotation

    T1 = np.asarray(perturbed, dtype=float)
    T0 = np.asarray(nominal, dtype=float)
    if T1.shape != T0.shape or T1.shape[-2:] != (4, 4):
        raise ValueError(f"perturbed, nominal: expected equal shapes (..., 4, 4), got {T1.shape} and {T0.shape}")
    k = float(factor)
    if not np.isfinite(k):
        raise ValueError(f"factor: must be finite, got {factor!r}")
    R0 = T0[..., :3, :3]
    dR = np.swapaxes(R0, -1, -2) @ T1[..., :3, :3]
    rv = Rotation.from_matrix(dR.reshape(-1, 3, 3)).as_rotvec() * k
    out = np.array(T0, copy=True)
    out[..., :3, :3] = R0 @ Rotation.from_rotvec(rv).as_matrix().reshape(dR.shape)
    out[..., :3, 3] = T0[..., :3, 3] + k * (T1[..., :3, 3] - T0[..., :3, 3])
    return out


def mesh_bounds(meshes: ArmMeshes, poses) -> tuple[np.ndarray, np.ndarray]:
    """World-axis bounding box ``(lo, hi)`` [m] of the meshes at ``poses`` ``(..., k, 4, 4)`` (from
    :func:`mesh_poses`), over every leading index: for the floor height and for framing the camera.
    Computed from each mesh's local box corners (a slightly larger box than the exact one)."""
    P = np.asarray(poses, dtype=float)
    k = len(meshes.vertices)
    if P.ndim < 3 or P.shape[-3:] != (k, 4, 4):
        raise ValueError(f"poses: expected shape (..., {k}, 4, 4) from mesh_poses, got {P.shape}")
    corners = []
    for V in meshes.vertices:
        lo, hi = V.min(0).astype(float), V.max(0).astype(float)
        corners.append(np.array([[(hi if (c >> b) & 1 else lo)[b] for b in range(3)] for c in range(8)]))
    C = np.stack(corners)  # (k, 8, 3)
    W = np.einsum("...kij,kcj->...kci", P[..., :3, :3], C) + P[..., None, :3, 3]
    W = W.reshape(-1, 3)
    return W.min(0), W.max(0)
