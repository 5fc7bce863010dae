"""The ISO 9283 test cube: its geometry, P1–P5 as the standard defines them, reachability by IK
within the joint limits away from singularities, the characteristics table and the CLI."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import kin
from kin import iso9283 as I

TOL = kin.Tolerances.from_mm_deg(a=0.05, d=0.05, alpha=0.01, theta=0.01)


@pytest.fixture(scope="module")
def puma_cube():
    robot = kin.puma560()
    return robot, I.cube(robot)


@pytest.mark.parametrize("plane", I.PLANES)
def test_p1_to_p5_geometry(plane):
    corners = np.array([0.3, -0.2, 0.1]) + I.CORNERS_UNIT * 0.25
    P = I.cube_poses(corners, plane)
    idx = [int(c[1:]) - 1 for c in plane.split("-")]
    K = corners[idx]
    np.testing.assert_allclose(P[0], corners.mean(0))  # P1: the centre of the cube
    # the plane holds two opposite edges of the cube: its diagonals run through the centre
    np.testing.assert_allclose(K[0] + K[2], 2 * P[0])
    np.testing.assert_allclose(K[1] + K[3], 2 * P[0])
    diag = np.linalg.norm(K[2] - K[0])
    assert diag == pytest.approx(0.25 * np.sqrt(3))  # a space diagonal... of the plane: edge * sqrt(3)
    n = np.cross(K[1] - K[0], K[3] - K[0])
    for k in range(4):
        assert np.linalg.norm(P[k + 1] - K[k]) == pytest.approx(0.1 * diag)  # 10 % of the diagonal from the corner
        assert abs(np.dot(P[k + 1] - K[0], n)) < 1e-12  # on the plane
        assert np.linalg.norm(np.cross(P[k + 1] - K[k], P[0] - K[k])) < 1e-12  # on the corner's diagonal
    # two edges of the plane are edges of the cube
    e = sorted(np.round([np.linalg.norm(K[(k + 1) % 4] - K[k]) for k in range(4)], 12))
    assert e[:2] == pytest.approx([0.25, 0.25]) and e[2:] == pytest.approx([0.25 * np.sqrt(2)] * 2)


def test_corner_numbering_gives_the_standards_four_planes():
    for plane in I.PLANES:
        K = I.CORNERS_UNIT[[int(c[1:]) - 1 for c in plane.split("-")]]
        # a diagonal plane of the cube: contains its centre, and its corners form a rectangle
        assert np.allclose(K.mean(0), 0.5)
        assert np.dot(K[1] - K[0], K[3] - K[0]) == pytest.approx(0)


def test_default_cube_is_reachable_inside_the_limits_away_from_singularities(puma_cube):
    robot, c = puma_cube
    assert c.size > 0.3  # the PUMA's reach is ~0.86 m
    np.testing.assert_allclose(c.corners.max(0) - c.corners.min(0), [c.size] * 3)  # axis-aligned cube
    assert len(c.edges) == 12
    T = kin.fkine(robot, c.q)
    np.testing.assert_allclose(T[:, :3, 3], c.poses, atol=1e-9)
    np.testing.assert_allclose(T[:, :3, :3], np.broadcast_to(I.ORIENTATION_DOWN, (5, 3, 3)), atol=1e-9)
    np.testing.assert_allclose(kin.fkine(robot, c.q_corners)[:, :3, 3], c.corners, atol=1e-9)
    assert robot.within_limits(c.q).all() and robot.within_limits(c.q_corners).all()
    assert np.all(c.condition < 100) and c.ik_error.max() < 1e-9
    # one configuration branch: neighbouring poses have nearby joint values
    assert np.abs(c.q - c.q[0]).max() < np.radians(120)
    assert c.centre[0] > 0.2 and abs(c.centre[1]) < 1e-9  # in front of the robot
    d = c.to_dict()
    json.dumps(d)
    assert len(d["poses_mm"]) == 5 and len(d["corners_mm"]) == 8


def test_given_centre_size_region_and_free_orientation():
    robot = kin.puma560()
    c = I.cube(robot, centre=[0.45, 0.1, 0.2], size=0.2, orientation=None, plane="C3-C4-C5-C6")
    assert c.size == pytest.approx(0.2) and c.orientation is None
    np.testing.assert_allclose(kin.fkine(robot, c.q)[:, :3, 3], c.poses, atol=1e-9)
    region = np.array([[0.3, 0.7], [-0.3, 0.3], [-0.1, 0.5]])
    r = I.cube(robot, region=region)
    assert np.all(r.corners >= region[:, 0] - 1e-12) and np.all(r.corners <= region[:, 1] + 1e-12)
    assert r.size > 0.2


def test_unreachable_cubes_are_clear_errors():
    robot = kin.puma560()
    with pytest.raises(ValueError, match="no reachable"):
        I.cube(robot, centre=[2.0, 0.0, 0.0], size=0.1)
    with pytest.raises(ValueError, match="no reachable test cube"):
        I.cube(robot, region=[[3.0, 3.5], [0, 0.5], [0, 0.5]])
    with pytest.raises(ValueError, match="plane"):
        I.cube(robot, plane="C1-C3-C5-C7")
    with pytest.raises(ValueError, match="cannot hold an orientation"):
        I.cube(kin.load_robot("planar2"))


def test_characteristics_at_the_cube_poses(puma_cube):
    robot, c = puma_cube
    pc = I.cube_characteristics(robot, c, TOL, n_cycles=30, seed=2)
    assert pc.ap.shape == (5, 3) and pc.rp.shape == (5,) and pc.n_cycles == 30
    # the static deviations are drawn once: AP is of the order of the accuracy, RP of the repeatability
    wc = kin.worst_case(robot, c.q, TOL).global_error
    rep = kin.worst_case(robot, c.q, TOL.repeatability()).global_error
    assert np.all(pc.ap_p < wc) and np.all(pc.rp < 2 * rep)
    table = I.iso_table(pc)
    lines = table.splitlines()
    assert "AP_P" in lines[1] and "RP_l" in lines[1] and "[mm]" in lines[2] and lines[3].startswith("P1")
    assert f"{pc.ap_p[2] * 1e3:9.4f}" in lines[5]
    zero = I.cube_characteristics(robot, c, kin.Tolerances(), n_cycles=5)
    assert np.allclose(zero.ap_p, 0, atol=1e-12) and np.allclose(zero.rp, 0, atol=1e-12)


def armtol(*args, check=True):
    proc = subprocess.run([sys.executable, "-m", "armtol", *args], capture_output=True, text=True, timeout=300)
    if check and proc.returncode != 0:
        raise AssertionError(f"armtol {' '.join(args)} failed ({proc.returncode}):\n{proc.stderr}")
    return proc


def test_cli_iso9283_prints_the_table():
    out = armtol("iso9283", "--da-mm", "0.05", "--dd-mm", "0.05", "--dalpha-deg", "0.01", "--dtheta-deg", "0.01")
    assert "ISO 9283 test cube" in out.stdout and "AP_P" in out.stdout
    assert [ln.split()[0] for ln in out.stdout.splitlines() if ln[:2] in ("P1", "P5")] == ["P1", "P5", "P1", "P5"]
    js = json.loads(armtol("iso9283", "--dtheta-deg", "0.01", "--size-mm", "200", "--json").stdout)
    assert js["cube"]["size_mm"] == pytest.approx(200) and len(js["poses"]) == 5


@pytest.mark.parametrize(
    "args, message",
    [
        (["--centre-mm", "3000", "0", "0", "--size-mm", "100"], "--size-mm: no reachable"),
        (["--region-mm", "3000", "3500", "0", "500", "0", "500"], "--region-mm: no reachable"),
        (["--region-mm", "1", "0", "0", "1", "0", "1"], "--region-mm: expected XMIN < XMAX"),
        (["--cycles", "1"], "--cycles"),
    ],
)
def test_cli_iso9283_bad_inputs(args, message):
    proc = armtol("iso9283", *args, check=False)
    assert proc.returncode == 2 and message in proc.stderr and "Traceback" not in proc.stderr
