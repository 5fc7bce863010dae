"""viz.meshes: the PUMA 560 meshes of rtb-data on armtol's link frames, checked against
roboticstoolbox-python (which attaches the same files to its standard-DH links)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import kin
from viz import meshes as vm

pytest.importorskip("rtbdata")

RNG_SEED = 20261214


@pytest.fixture(scope="module")
def rtb_puma():
    rtb = pytest.importorskip("roboticstoolbox")
    return rtb.models.DH.Puma560()


def _random_q(rng, m=8):
    return rng.uniform(-np.pi, np.pi, (m, 6))


def test_standard_mesh_poses_equal_roboticstoolbox(rtb_puma):
    """rtb puts link0.stl on its base and link<j>.stl on fkine_all(q)[j]; ours must land there too."""
    robot = kin.puma560("standard")
    arm = vm.arm_meshes(robot)
    assert arm is not None and arm.names == tuple(f"link{j}" for j in range(7))
    assert str(rtb_puma.basemesh).endswith("puma560/link0.stl")
    assert [str(link.mesh).split("/")[-1] for link in rtb_puma.links] == [f"link{j}.stl" for j in range(1, 7)]
    rng = np.random.default_rng(RNG_SEED)
    Q = _random_q(rng)
    ours = vm.mesh_poses(arm, kin.link_frames(robot, Q))
    for q, P in zip(Q, ours, strict=True):
        ref = np.array([T.A for T in rtb_puma.fkine_all(q)])
        assert ref.shape == (7, 4, 4)
        np.testing.assert_allclose(P, ref, atol=1e-9)


def test_modified_meshes_land_on_the_physical_arm(rtb_puma):
    """Craig's preset at the mapped joint vector carries the meshes where rtb's standard Puma560 does
    (shifted down by the shoulder height: frame 0 of the preset is at the shoulder), within the
    1.3 mm by which Craig's and Corke's numbers differ."""
    robot = kin.puma560()
    arm = vm.arm_meshes(robot)
    assert arm is not None and arm.convention == "modified"
    rng = np.random.default_rng(RNG_SEED + 1)
    Q = _random_q(rng)
    shift = np.linalg.inv(vm.modified_world_in_standard_world())
    ours = vm.mesh_poses(arm, kin.link_frames(robot, vm.standard_to_modified_q(Q)))
    worst = 0.0
    for q, P in zip(Q, ours, strict=True):
        ref = shift @ np.array([T.A for T in rtb_puma.fkine_all(q)])
        np.testing.assert_allclose(P[:, :3, :3], ref[:, :3, :3], atol=1e-9)  # only lengths differ
        worst = max(worst, float(np.abs(P[:, :3, 3] - ref[:, :3, 3]).max()))
    assert 1e-4 < worst < 3e-3  # the mm difference of the numbers, no more


def test_modified_offsets_are_constant_in_q():
    """The offset between the modified and the standard frame of one link does not depend on q."""
    std = kin.puma560("standard")
    corke_craig = vm._corke_numbers_craig_table()
    W = vm.modified_world_in_standard_world()
    rng = np.random.default_rng(RNG_SEED + 2)
    Q = _random_q(rng, 50)
    O = np.linalg.inv(W @ kin.link_frames(corke_craig, vm.standard_to_modified_q(Q))) @ kin.link_frames(std, Q)
    np.testing.assert_allclose(O, np.broadcast_to(O[0], O.shape), atol=1e-12)
    arm = vm.arm_meshes(kin.puma560())
    np.testing.assert_allclose(arm.offsets, O[0], atol=1e-12)
    # same tool positions as the position-only rule Tz(d1) Rx(pi) MDH(-q1, q2, ...) of the standard arm
    Rx = np.diag([1.0, -1.0, -1.0, 1.0])
    p_flip = (W @ Rx @ kin.fkine(corke_craig, Q * [-1, 1, 1, 1, 1, 1]))[:, :3, 3]
    np.testing.assert_allclose(p_flip, kin.fkine(std, Q)[:, :3, 3], atol=1e-12)


def test_meshes_follow_perturbed_frames_and_tool_is_undone():
    """A perturbed copy still gets meshes; a tool does not move the link-6 mesh."""
    robot = kin.puma560("standard")
    rng = np.random.default_rng(RNG_SEED + 3)
    tool = np.eye(4)
    tool[:3, :3] = Rotation.from_rotvec([0.2, -0.1, 0.3]).as_matrix()
    tool[:3, 3] = [0.01, 0.02, 0.1]
    with_tool = robot.replace(tool=tool)
    q = _random_q(rng, 3)
    P0 = vm.mesh_poses(vm.arm_meshes(robot), kin.link_frames(robot, q))
    P1 = vm.mesh_poses(vm.arm_meshes(with_tool), kin.link_frames(with_tool, q))
    np.testing.assert_allclose(P1, P0, atol=1e-12)
    delta = rng.normal(0, [1e-4, 1e-3, 1e-4, 1e-3], (6, 4))
    ghost = robot.perturbed(delta)
    assert vm.arm_meshes(ghost) is not None
    # the perturbed link-6 mesh sits on the perturbed flange: compare with rtb-independent fkine
    P2 = vm.mesh_poses(vm.arm_meshes(robot), kin.link_frames(robot, q, delta))
    np.testing.assert_allclose(P2[:, 6], kin.fkine(ghost, q), atol=1e-12)


@pytest.mark.parametrize("name", ["ur5", "planar2", "stanford"])
def test_other_robots_have_no_meshes(name):
    assert vm.arm_meshes(kin.load_robot(name)) is None


def test_geometry_decides_not_the_name():
    std = kin.puma560("standard")
    renamed = std.replace(name="my-arm")
    assert vm.arm_meshes(renamed) is not None
    longer = std.replace(a=std.a + np.array([0, 0.02, 0, 0, 0, 0]))  # 20 mm longer upper arm
    assert vm.arm_meshes(longer) is None
    # the standard numbers in the modified convention are not a modified PUMA
    assert vm.arm_meshes(std.replace(convention="modified")) is None
    # Corke's numbers in Craig's table are (within 1.3 mm of Craig's)
    assert vm.arm_meshes(vm._corke_numbers_craig_table()) is not None


def test_triangle_budget_and_arrays():
    arm = vm.arm_meshes(kin.puma560())
    assert arm.triangles == sum(len(f) for f in arm.faces) <= vm.DEFAULT_MAX_FACES
    bigger = vm.arm_meshes(kin.puma560(), max_faces=9000)
    full = vm.load_link_meshes(10**6)
    assert arm.triangles < bigger.triangles <= 9000 < sum(len(f) for _, f in full) == 10160
    for V, F in zip(arm.vertices, arm.faces, strict=True):
        assert V.dtype == np.float32 and V.ndim == 2 and V.shape[1] == 3
        assert F.dtype == np.uint32 and F.shape[1] == 3 and F.max() < len(V)
        assert not V.flags.writeable
    assert vm.load_link_meshes(vm.DEFAULT_MAX_FACES) is vm.load_link_meshes(vm.DEFAULT_MAX_FACES)  # cached
    # decimation keeps the shape: every link's bounding box within 2 mm of the full-resolution file's
    for (V, _), (Vf, _) in zip(vm.load_link_meshes(vm.DEFAULT_MAX_FACES), full, strict=True):
        np.testing.assert_allclose(V.min(0), Vf.min(0), atol=0.002)
        np.testing.assert_allclose(V.max(0), Vf.max(0), atol=0.002)


def test_mesh_bounds_contain_every_vertex_and_the_pedestal_foot():
    robot = kin.puma560()
    arm = vm.arm_meshes(robot)
    rng = np.random.default_rng(RNG_SEED + 5)
    poses = vm.mesh_poses(arm, kin.link_frames(robot, _random_q(rng, 3)))
    lo, hi = vm.mesh_bounds(arm, poses)
    pts = np.concatenate([V.astype(float) @ P[k, :3, :3].T + P[k, :3, 3]
                          for P in poses for k, V in enumerate(arm.vertices)])
    assert (pts >= lo - 1e-9).all() and (pts <= hi + 1e-9).all()
    # the pedestal stands on the mounting surface, d1 = 671.83 mm below the shoulder (frame 0)
    assert lo[2] == pytest.approx(-0.67183, abs=1e-6)
    with pytest.raises(ValueError, match="poses"):
        vm.mesh_bounds(arm, np.zeros((3, 4, 4)))


def test_bad_inputs():
    with pytest.raises(ValueError, match="max_faces"):
        vm.arm_meshes(kin.puma560(), max_faces=10)
    with pytest.raises(ValueError, match="robot"):
        vm.arm_meshes("puma560")
    arm = vm.arm_meshes(kin.puma560())
    with pytest.raises(ValueError, match="frames"):
        vm.mesh_poses(arm, np.zeros((3, 4, 4)))
    with pytest.raises(ValueError, match="perturbed, nominal"):
        vm.exaggerate_frames(np.eye(4), np.zeros((2, 4, 4)), 2.0)
    with pytest.raises(ValueError, match="factor"):
        vm.exaggerate_frames(np.eye(4), np.eye(4), float("nan"))


def test_exaggerate_frames():
    rng = np.random.default_rng(RNG_SEED + 4)
    robot = kin.puma560()
    q = _random_q(rng, 4)
    delta = rng.normal(0, [2e-4, 2e-4, 2e-4, 2e-4], (6, 4))
    F0 = kin.link_frames(robot, q)
    F1 = kin.link_frames(robot, q, delta)
    np.testing.assert_allclose(vm.exaggerate_frames(F1, F0, 1.0), F1, atol=1e-12)
    np.testing.assert_allclose(vm.exaggerate_frames(F1, F0, 0.0), F0, atol=1e-15)
    # small rotations: the rotation error (kin.rotation_error, first order) and the position error scale by k
    k = 37.0
    Fk = vm.exaggerate_frames(F1, F0, k)
    np.testing.assert_allclose(Fk[..., :3, 3] - F0[..., :3, 3], k * (F1[..., :3, 3] - F0[..., :3, 3]), atol=1e-12)
    e1 = kin.rotation_error(F1[..., :3, :3], F0[..., :3, :3])
    ek = kin.rotation_error(Fk[..., :3, :3], F0[..., :3, :3])
    np.testing.assert_allclose(ek, k * e1, rtol=2e-2, atol=1e-9)
    # exaggerated frames are proper rotations
    R = Fk[..., :3, :3]
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    np.testing.assert_allclose(Fk[..., 3, :], np.broadcast_to([0, 0, 0, 1.0], Fk.shape[:-2] + (4,)))


def test_look_pictures(tmp_path):
    """The look-test renders (matplotlib) run; the PNGs in artifacts/ come from scripts/render_meshes."""
    pytest.importorskip("matplotlib")
    from scripts import render_meshes

    paths = render_meshes.main(["--out", str(tmp_path)])
    assert [p.name for p in paths] == ["meshes-standard.png", "meshes-modified.png", "meshes-modified-named.png",
                                     "meshes-ghost.png"]
    assert all(p.stat().st_size > 20_000 for p in paths)
