"""Forward kinematics and Jacobians against independent references."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import kin
from tests import rtb_oracle
from tests.conftest import random_q, random_robots


def eq5(robot, q):
    """The seed's closed form eq. (5) for the PUMA 560 position (modified DH, no pedestal)."""
    t1, t2, t3 = q[..., 0], q[..., 1], q[..., 2]
    a2, a3, d3, d4 = robot.a[2], robot.a[3], robot.d[2], robot.d[3]
    r = a2 * np.cos(t2) + a3 * np.cos(t2 + t3) - d4 * np.sin(t2 + t3)
    return np.stack(
        [
            np.cos(t1) * r - d3 * np.sin(t1),
            np.sin(t1) * r + d3 * np.cos(t1),
            -a3 * np.sin(t2 + t3) - a2 * np.sin(t2) - d4 * np.cos(t2 + t3),
        ],
        axis=-1,
    )


def test_puma_modified_equals_seed_closed_form(puma):
    q = np.random.default_rng(0).uniform(-np.pi, np.pi, (500, 6))
    np.testing.assert_allclose(kin.fkine(puma, q)[:, :3, 3], eq5(puma, q), atol=1e-14)


def test_puma_craig_numbers(puma):
    assert puma.convention == "modified"
    np.testing.assert_allclose(np.degrees(puma.alpha), [0, -90, 0, -90, 90, -90])
    np.testing.assert_allclose(puma.a * 1e3, [0, 0, 431.8, 20.32, 0, 0])
    np.testing.assert_allclose(puma.d * 1e3, [0, 0, 149.09, 433.07, 0, 0])


@pytest.mark.parametrize(
    "name, xyz",
    [
        ("qz", (0.4521, -0.15005, 1.10363)),
        ("qr", (0.0203, -0.15005, 1.53543)),
        ("qs", (0.8636, -0.15005, 0.65153)),
        ("qn", (0.596303, -0.15005, 0.657476)),
    ],
)
def test_puma_standard_named_poses(puma_std, name, xyz):
    """Tool positions of Corke's standard-DH PUMA at its named poses (REFERENCES.md)."""
    np.testing.assert_allclose(kin.fkine(puma_std, puma_std.named_poses[name])[:3, 3], xyz, atol=1e-6)


def test_puma_standard_matches_rtb_model(puma_std):
    import roboticstoolbox as rtb

    ref = rtb.models.DH.Puma560()
    q = np.random.default_rng(1).uniform(-np.pi, np.pi, (50, 6))
    got = kin.fkine(puma_std, q)
    want = np.array([ref.fkine(x).A for x in q])
    np.testing.assert_allclose(got, want, atol=1e-12)
    np.testing.assert_allclose(kin.jacobian(puma_std, q), np.array([ref.jacob0(x) for x in q]), atol=1e-12)
    np.testing.assert_allclose(puma_std.qlim, ref.qlim.T, atol=1e-12)


def test_same_robot_in_both_conventions(puma_std):
    """Craig-MDH with Corke's numbers = Tz(d1) Rx(pi) MDH(-q1, q2, ...) (REFERENCES.md)."""
    craig = kin.DHRobot(
        name="puma-mdh-corke",
        convention="modified",
        alpha=np.radians([0, -90, 0, -90, 90, -90]),
        a=[0, 0, 0.4318, 0.0203, 0, 0],
        theta=np.zeros(6),
        d=[0, 0, 0.15005, 0.4318, 0, 0],
    )
    base = np.eye(4)
    base[:3, :3] = Rotation.from_euler("x", np.pi).as_matrix()
    base[2, 3] = 0.67183
    craig = craig.replace(base=base)
    q = np.random.default_rng(2).uniform(-np.pi, np.pi, (200, 6))
    qm = q.copy()
    qm[:, 0] *= -1
    np.testing.assert_allclose(kin.fkine(craig, qm)[:, :3, 3], kin.fkine(puma_std, q)[:, :3, 3], atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(robot=random_robots(), seed=st.integers(0, 2**31))
def test_fkine_and_jacobian_match_rtb_on_random_robots(robot, seed):
    q = random_q(robot, np.random.default_rng(seed), 4)
    np.testing.assert_allclose(kin.fkine(robot, q), rtb_oracle.fkine(robot, q), atol=1e-9)
    np.testing.assert_allclose(kin.jacobian(robot, q), rtb_oracle.jacob0(robot, q), atol=1e-9)


def central_difference_param_jacobian(robot, q, h=1e-6):
    T0 = kin.fkine(robot, q)
    G = np.zeros((6, robot.n, 4))
    for i in range(robot.n):
        for k in range(4):
            d = np.zeros((robot.n, 4))
            d[i, k] = h
            plus = kin.pose_error(kin.fkine(robot, q, d), T0)
            minus = kin.pose_error(kin.fkine(robot, q, -d), T0)
            G[:, i, k] = (plus - minus) / (2 * h)
    return G


@settings(max_examples=40, deadline=None)
@given(robot=random_robots(), seed=st.integers(0, 2**31))
def test_param_jacobian_matches_central_differences(robot, seed):
    q = random_q(robot, np.random.default_rng(seed))
    np.testing.assert_allclose(kin.param_jacobian(robot, q), central_difference_param_jacobian(robot, q), atol=1e-7)


@settings(max_examples=25, deadline=None)
@given(robot=random_robots(), seed=st.integers(0, 2**31))
def test_param_jacobian_at_perturbed_table(robot, seed):
    """With ``delta``, the derivative is taken at the perturbed table (used by calibration)."""
    rng = np.random.default_rng(seed)
    q = random_q(robot, rng)
    delta = rng.normal(0, 0.05, (robot.n, 4))
    got = kin.param_jacobian(robot, q, delta)
    want = central_difference_param_jacobian(robot.perturbed(delta), q)
    np.testing.assert_allclose(got, want, atol=1e-7)


@settings(max_examples=25, deadline=None)
@given(robot=random_robots(), seed=st.integers(0, 2**31))
def test_jacobian_matches_joint_differences(robot, seed):
    q = random_q(robot, np.random.default_rng(seed))
    T0, h = kin.fkine(robot, q), 1e-6
    J = np.zeros((6, robot.n))
    for j in range(robot.n):
        e = np.zeros(robot.n)
        e[j] = h
        J[:, j] = (kin.pose_error(kin.fkine(robot, q + e), T0) - kin.pose_error(kin.fkine(robot, q - e), T0)) / (2 * h)
    np.testing.assert_allclose(kin.jacobian(robot, q), J, atol=1e-7)


def test_planar_two_link_closed_forms():
    robot = kin.load_robot("planar2")
    l1, l2 = 0.5, 0.4
    q = np.random.default_rng(3).uniform(-np.pi, np.pi, (100, 2))
    c1, s1 = np.cos(q[:, 0]), np.sin(q[:, 0])
    c12, s12 = np.cos(q.sum(1)), np.sin(q.sum(1))
    p = kin.fkine(robot, q)[:, :3, 3]
    np.testing.assert_allclose(p, np.stack([l1 * c1 + l2 * c12, l1 * s1 + l2 * s12, 0 * c1], -1), atol=1e-15)
    J = kin.jacobian(robot, q)
    np.testing.assert_allclose(J[:, 0, 0], -l1 * s1 - l2 * s12, atol=1e-15)
    np.testing.assert_allclose(J[:, 1, 1], l2 * c12, atol=1e-15)
    np.testing.assert_allclose(J[:, 5], 1.0)
    G = kin.param_jacobian(robot, q)
    # d p / d a_1 is the unit vector along link 1; d p / d a_2 along link 2
    np.testing.assert_allclose(G[:, :2, 0, 1], np.stack([c1, s1], -1), atol=1e-15)
    np.testing.assert_allclose(G[:, :2, 1, 1], np.stack([c12, s12], -1), atol=1e-15)


def test_golden_sensitivities_with_100mm_tool(puma_std):
    """REFERENCES.md: standard PUMA, 100 mm tool along z6, at qn."""
    tool = np.eye(4)
    tool[2, 3] = 0.1
    robot = puma_std.replace(tool=tool)
    G = kin.param_jacobian(robot, robot.named_poses["qn"])
    moves = np.linalg.norm(G[:3], axis=0)  # (n, 4): metres per unit
    np.testing.assert_allclose(moves[:, 1] * 1e-4, 1e-4, rtol=1e-12)
    np.testing.assert_allclose(moves[:, 3] * 1e-4, 1e-4, rtol=1e-12)
    theta_mm = moves[:4, 2] * np.radians(0.01) * 1e3
    np.testing.assert_allclose(theta_mm, [0.124, 0.122, 0.088, 0.012], atol=6e-4)
    bare = kin.param_jacobian(puma_std, puma_std.named_poses["qn"])
    bare_mm = np.linalg.norm(bare[:3], axis=0)[:4, 2] * np.radians(0.01) * 1e3
    np.testing.assert_allclose(bare_mm, [0.107, 0.104, 0.075, 0.000], atol=6e-4)


def test_link_frames_shape_and_consistency(puma):
    q = np.random.default_rng(4).uniform(-1, 1, (3, 5, 6))
    F = kin.link_frames(puma, q)
    assert F.shape == (3, 5, 7, 4, 4)
    np.testing.assert_allclose(F[..., -1, :, :], kin.fkine(puma, q), atol=1e-15)
    np.testing.assert_allclose(F[..., 0, :, :], np.broadcast_to(np.eye(4), (3, 5, 4, 4)))
    # frame 3 of the modified PUMA sits at a2 along x1-ish: |o3 - o2| = sqrt(a2^2 + d3^2)
    np.testing.assert_allclose(np.linalg.norm(F[..., 3, :3, 3] - F[..., 2, :3, 3], axis=-1), np.hypot(0.4318, 0.14909))


def test_delta_broadcasts_a_thousand_robots_at_a_hundred_poses(puma):
    rng = np.random.default_rng(5)
    q = rng.uniform(-1, 1, (100, 6))
    delta = rng.normal(0, 1e-3, (1000, 1, 6, 4))
    T = kin.fkine(puma, q, delta)
    assert T.shape == (1000, 100, 4, 4)
    for i, j in [(0, 0), (17, 42), (999, 99)]:
        np.testing.assert_allclose(T[i, j], kin.fkine(puma.perturbed(delta[i, 0]), q[j]), atol=1e-15)


def test_large_batch_uses_parallel_kernel_consistently(puma):
    q = np.random.default_rng(6).uniform(-3, 3, (5000, 6))
    big = kin.fkine(puma, q)
    small = np.array([kin.fkine(puma, x) for x in q[::250]])
    np.testing.assert_array_equal(big[::250], small)


def test_parallel_kernels_run_on_threads():
    # numba's disk cache once served the serial build of a kernel as its parallel one as well
    code = ("import numpy as np, numba, kin; r = kin.puma560(); q = np.zeros((5000, 6)); kin.fkine(r, q); "
            "print(numba.threading_layer())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() in ("omp", "tbb", "workqueue")


def test_vectorised_sincos_is_within_an_ulp_of_libm():
    from kin import _kernels

    rng = np.random.default_rng(11)
    x = np.concatenate([rng.uniform(-4, 4, 200_000), rng.uniform(-1e5, 1e5, 50_000),
                        [0.0, -0.0, np.pi / 2, np.pi, -np.pi / 4, 1e5, -1e5, 2e5, 1e300, np.inf, np.nan]])
    co, so = np.empty_like(x), np.empty_like(x)
    _kernels._sincos_nb(x, co, so, x.size)
    with np.errstate(invalid="ignore"):
        c_ref, s_ref = np.cos(x), np.sin(x)
    finite = np.isfinite(x)
    assert np.abs(co - c_ref)[finite].max() <= 1.2e-16 and np.abs(so - s_ref)[finite].max() <= 1.2e-16
    assert np.isnan(co[~finite]).all() and np.isnan(so[~finite]).all()


def test_pose_error_kernel_matches_the_numpy_formulas(puma):
    from kin.kinematics import _rotation_error_numpy

    rng = np.random.default_rng(12)
    T0 = kin.fkine(puma, rng.uniform(-2, 2, (3000, 6)))
    T = kin.fkine(puma, rng.uniform(-2, 2, (3000, 6)))
    e = kin.pose_error(T, T0)
    np.testing.assert_array_equal(e[:, :3], T[:, :3, 3] - T0[:, :3, 3])
    E = T[:, :3, :3] @ np.swapaxes(T0[:, :3, :3], -1, -2)
    np.testing.assert_allclose(e[:, 3:], _rotation_error_numpy(E), atol=1e-12)
    np.testing.assert_allclose(kin.pose_error(T[:5], T0[0]), kin.pose_error(T[:5], np.broadcast_to(T0[0], (5, 4, 4))))
    # small rotations (the series branch) against the arctan2 formula, across the switch at 1e-3 rad
    w = rng.normal(size=(4000, 3)) * np.logspace(-11, -1, 4000)[:, None]
    R = Rotation.from_rotvec(w).as_matrix() @ T0[0, :3, :3]
    E = R @ T0[0, :3, :3].T
    # (E itself carries ~1e-16 of round-off: the two differ by that much in absolute terms)
    np.testing.assert_allclose(kin.rotation_error(R, T0[0, :3, :3]), _rotation_error_numpy(E), rtol=2e-15, atol=3e-16)
    np.testing.assert_allclose(kin.rotation_error(R, T0[0, :3, :3]), w, rtol=1e-9, atol=1e-15)
    # about z alone E is exact, so the small-angle series must give arctan2's value to the last bits
    th = np.logspace(-9, -2.5, 500)
    Rz = np.zeros((th.size, 3, 3))
    Rz[:, 0, 0] = Rz[:, 1, 1] = np.cos(th)
    Rz[:, 1, 0], Rz[:, 0, 1], Rz[:, 2, 2] = np.sin(th), -np.sin(th), 1.0
    c = 0.5 * (Rz[:, 0, 0] + Rz[:, 1, 1] + Rz[:, 2, 2] - 1.0)
    np.testing.assert_allclose(kin.rotation_error(Rz, np.eye(3))[:, 2], np.arctan2(np.sin(th), c), rtol=4e-16, atol=0)


def test_empty_batch(puma):
    assert kin.fkine(puma, np.zeros((0, 6))).shape == (0, 4, 4)
    assert kin.param_jacobian(puma, np.zeros((0, 6))).shape == (0, 6, 6, 4)


def test_rotation_error_is_the_rotation_vector():
    rng = np.random.default_rng(7)
    R0 = Rotation.random(50, random_state=rng)
    w = rng.normal(0, 0.5, (50, 3))
    R = Rotation.from_rotvec(w) * R0
    np.testing.assert_allclose(kin.rotation_error(R.as_matrix(), R0.as_matrix()), w, atol=1e-10)
    w_pi = np.array([[0, 0, np.pi - 1e-9], [np.pi - 1e-7, 0, 0]])
    R = Rotation.from_rotvec(w_pi)
    np.testing.assert_allclose(np.abs(kin.rotation_error(R.as_matrix(), np.eye(3))), np.abs(w_pi), atol=1e-6)


@pytest.mark.parametrize(
    "q, match",
    [
        (np.zeros(5), r"shape \(\.\.\., 6\)"),
        (np.array([0, 0, np.nan, 0, 0, 0]), "finite"),
        ("abc", "expected numbers"),
    ],
)
def test_bad_q_is_a_clear_error(puma, q, match):
    with pytest.raises(ValueError, match=match):
        kin.fkine(puma, q)


def test_bad_delta_is_a_clear_error(puma):
    with pytest.raises(ValueError, match=r"delta: expected shape \(\.\.\., 6, 4\)"):
        kin.fkine(puma, np.zeros(6), np.zeros((6, 3)))
    with pytest.raises(ValueError, match="delta: must be finite"):
        kin.fkine(puma, np.zeros(6), np.full((6, 4), np.inf))
    with pytest.raises(ValueError, match="do not broadcast"):
        kin.fkine(puma, np.zeros((3, 6)), np.zeros((4, 6, 4)))


def test_import_kin_and_doe_load_no_viewer():
    code = "import sys, kin, doe; bad = [m for m in sys.modules if m.split('.')[0] in ('viser', 'viz')]; print(bad)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
