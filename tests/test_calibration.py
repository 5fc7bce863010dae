"""Calibration and compensation: simulated round trips, identifiability, bad data."""

from __future__ import annotations

import numpy as np
import pytest

import kin
from kin import calibration as C

TOL = kin.Tolerances.from_mm_deg(a=0.5, d=0.5, alpha=0.05, theta=0.05)


@pytest.fixture
def puma_tool():
    T = np.eye(4)
    T[2, 3] = 0.1
    return kin.puma560("standard").replace(tool=T)


def random_poses(robot, m, seed):
    rng = np.random.default_rng(seed)
    lo, hi = robot.qlim[:, 0], robot.qlim[:, 1]
    return rng.uniform(lo, hi, (m, robot.n))


@pytest.mark.parametrize("convention", ["standard", "modified"])
def test_identifiable_rank_position_vs_full_pose(convention):
    """Sanity figure: about 20 of 24 with positions, 23 with full poses (PUMA, 100 mm tool)."""
    T = np.eye(4)
    T[2, 3] = 0.1
    robot = kin.puma560(convention).replace(tool=T)
    q = random_poses(robot, 60, 0)
    pos = kin.identifiability(robot, q, full_pose=False)
    full = kin.identifiability(robot, q, full_pose=True)
    assert pos.rank == 20 and full.rank == 23
    # the consecutive parallel axes 2-3: one of their d offsets is held fixed, confounded with the other
    held = {**pos.confounded}
    pair = [k for k in held if k in ("d2", "d3")]
    assert len(pair) == 1
    partner = held[pair[0]][0]
    assert partner[0] in ("d2", "d3") and partner[1] == pytest.approx(1.0, abs=1e-6)
    assert "theta6" in pos.confounded and pos.confounded["theta6"] == []


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("full_pose", [False, True])
def test_round_trip_recovers_identifiable_parameters_within_their_errors(puma_tool, seed, full_pose):
    robot = puma_tool
    noise = 1e-5
    train = C.simulate_measurements(robot, random_poses(robot, 100, seed), TOL, position_noise=noise,
                                    orientation_noise=noise, full_pose=full_pose, seed=seed)
    res = kin.calibrate(robot, train.q, train.measured, position_noise=noise, orientation_noise=noise)
    assert res.success
    expected = C.expected_estimate(res.identifiability, robot, train.q, train.true_delta, full_pose, noise, noise)
    free = res.identifiable
    z = np.abs(res.delta[free] - expected[free]) / res.std_errors[free]
    assert np.max(z) < 4.5, z
    assert np.all(res.delta[~free] == 0) and np.all(np.isnan(res.std_errors[~free]))
    assert 0.8 < res.sigma < 1.2  # the residual matches the noise that was put in
    # held-out poses: before vs after, approaching the measurement noise
    test = C.simulate_measurements(robot, random_poses(robot, 50, seed + 100), TOL, position_noise=noise,
                                   full_pose=False, seed=seed + 1, true_delta=train.true_delta)
    nominal_err = np.linalg.norm(test.measured - kin.fkine(robot, test.q)[:, :3, 3], axis=1)
    calib_err = np.linalg.norm(test.measured - kin.fkine(robot, test.q, res.delta)[:, :3, 3], axis=1)
    rms_noise = noise * np.sqrt(3)
    assert np.sqrt(np.mean(calib_err**2)) < 3 * rms_noise
    assert np.sqrt(np.mean(nominal_err**2)) > 20 * np.sqrt(np.mean(calib_err**2))


def test_unidentifiable_parameters_are_not_fitted_to_noise(puma_tool):
    robot = puma_tool
    q = random_poses(robot, 80, 5)
    delta = np.zeros((6, 4))
    delta[5, 2] = np.radians(0.1)  # theta6: invisible to position data with the tool on z6
    data = C.simulate_measurements(robot, q, kin.Tolerances(), position_noise=1e-5, true_delta=delta, seed=5)
    res = kin.calibrate(robot, data.q, data.measured)
    assert not res.identifiable[5, 2] and res.delta[5, 2] == 0.0
    full = C.simulate_measurements(robot, q, kin.Tolerances(), position_noise=1e-5, orientation_noise=1e-5,
                                   full_pose=True, true_delta=delta, seed=5)
    res_full = kin.calibrate(robot, full.q, full.measured)
    assert res_full.identifiable[5, 2]
    assert res_full.delta[5, 2] == pytest.approx(np.radians(0.1), abs=4 * res_full.std_errors[5, 2])


def test_pose_selection_beats_random_poses(puma_tool):
    robot = puma_tool
    cand = random_poses(robot, 400, 7)
    chosen = kin.select_poses(robot, cand, 15)
    assert len(set(chosen.tolist())) == 15
    o_sel = kin.identifiability(robot, cand[chosen]).observability
    rng = np.random.default_rng(8)
    o_rand = [kin.identifiability(robot, cand[rng.choice(400, 15, replace=False)]).observability for _ in range(20)]
    assert o_sel > np.max(o_rand)


def test_compensation_reaches_targets(puma_tool):
    robot = puma_tool
    rng = np.random.default_rng(9)
    delta = kin.sample_deviations(robot, TOL, 1, seed=rng)[0]
    q_target = random_poses(robot, 30, 10) * 0.8
    q_cmd = kin.compensate(robot, delta, q_target)
    T_goal = kin.fkine(robot, q_target)
    reached = kin.fkine(robot, q_cmd, delta)
    assert np.abs(reached[:, :3, 3] - T_goal[:, :3, 3]).max() < 1e-6  # 1 µm
    np.testing.assert_allclose(kin.pose_error(reached, T_goal)[:, 3:], 0, atol=1e-9)
    before = np.linalg.norm(kin.fkine(robot, q_target, delta)[:, :3, 3] - T_goal[:, :3, 3], axis=1)
    assert before.max() > 1e-4


def test_calibrate_then_compensate_on_the_true_robot(puma_tool):
    robot = puma_tool
    noise = 1e-5
    data = C.simulate_measurements(robot, random_poses(robot, 100, 11), TOL, position_noise=noise, seed=11)
    res = kin.calibrate(robot, data.q, data.measured, position_noise=noise)
    q_target = random_poses(robot, 40, 12) * 0.8
    q_cmd = kin.compensate(robot, res.delta, q_target, position_only=True)
    goal = kin.fkine(robot, q_target)[:, :3, 3]
    true_after = np.linalg.norm(kin.fkine(robot, q_cmd, data.true_delta)[:, :3, 3] - goal, axis=1)
    true_before = np.linalg.norm(kin.fkine(robot, q_target, data.true_delta)[:, :3, 3] - goal, axis=1)
    assert np.sqrt(np.mean(true_after**2)) < 3 * noise * np.sqrt(3)
    assert np.sqrt(np.mean(true_before**2)) > 30 * np.sqrt(np.mean(true_after**2))


def test_mirror_method_converges(puma_tool):
    robot = puma_tool
    delta = kin.sample_deviations(robot, TOL, 1, seed=13)[0]
    q_target = random_poses(robot, 20, 14) * 0.8
    rng = np.random.default_rng(15)

    def measure(q):
        return kin.fkine(robot, q, delta)[:, :3, 3] + rng.normal(0, 1e-6, (q.shape[0], 3))

    res = kin.mirror_compensate(robot, q_target, measure, iterations=3)
    first, last = res.errors[0], res.errors[-1]
    assert np.median(last) < 0.01 * np.median(first) and np.max(last) < 2e-5


def test_measurement_files_round_trip(tmp_path, puma_tool):
    robot = puma_tool
    for full in (False, True):
        data = C.simulate_measurements(robot, random_poses(robot, 10, 16), TOL, full_pose=full, seed=16)
        path = C.save_measurements(tmp_path / f"m{full}.csv", robot, data)
        back = kin.load_measurements(path, robot)
        np.testing.assert_allclose(back.q, data.q, atol=1e-9)
        np.testing.assert_allclose(back.measured, data.measured, atol=1e-9)


@pytest.mark.parametrize(
    "mangle, match",
    [
        (lambda q, m: (q, m * 1000), "were millimetres given as metres"),
        (lambda q, m: (q, np.where(np.arange(len(m))[:, None] == 3, np.nan, m)), r"rows \[3\] contain NaN"),
        (lambda q, m: (q[:5], m), "to match q"),
        (lambda q, m: (q[:, :5], m), r"shape \(\.\.\., 6\)"),
        (lambda q, m: (q[:4], m[:4]), "measure more poses"),
        (lambda q, m: (q, m[:, :2]), "expected"),
        (lambda q, m: (q, m + 0.5), "not a small deviation"),
    ],
)
def test_bad_measurements_are_clear_errors(puma_tool, mangle, match):
    data = C.simulate_measurements(puma_tool, random_poses(puma_tool, 30, 17), TOL, seed=17)
    q, m = mangle(data.q, data.measured)
    with pytest.raises(ValueError, match=match):
        kin.calibrate(puma_tool, q, m)


def test_bad_measurement_files(tmp_path, puma_tool):
    p = tmp_path / "m.csv"
    p.write_text("q1,q2,q3,q4,q5,q6,x_mm,y_mm\n1,2,3,4,5,6,7,8\n")
    with pytest.raises(ValueError, match=r"missing column\(s\) \['z_mm'\]"):
        kin.load_measurements(p, puma_tool)
    p.write_text("q1,q2,q3,q4,q5,q6,x_mm,y_mm,z_mm\n1,2,3,4,5,6,7,8,abc\n")
    with pytest.raises(ValueError, match="row 2, column z_mm: not a number"):
        kin.load_measurements(p, puma_tool)
    p.write_text("")
    with pytest.raises(ValueError, match="no measurement rows"):
        kin.load_measurements(p, puma_tool)


def test_calibrate_cli_writes_a_report(tmp_path):
    import json
    import subprocess
    import sys

    out = tmp_path / "cal"
    proc = subprocess.run([sys.executable, "-m", "armtol", "calibrate", "--poses", "60", "--holdout", "30",
                           "--out", str(out), "--json"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    # no tool: the tool point is the wrist centre, which the wrist joints cannot move
    assert s["identified"] == 16 and s["holdout_after"]["rms_mm"] < 3 * s["noise_rms_mm"]
    assert s["holdout_before"]["rms_mm"] > 10 * s["holdout_after"]["rms_mm"]
    assert s["compensated_model_true_robot"]["rms_mm"] < s["holdout_before"]["rms_mm"] / 10
    for name in ("report.md", "identified.csv", "before_after.png", "summary.json"):
        assert (out / name).stat().st_size > 0
    # the same data through a measurement file
    robot = kin.puma560()
    data = C.simulate_measurements(robot, random_poses(robot, 60, 3), TOL, seed=3)
    f = C.save_measurements(tmp_path / "m.csv", robot, data)
    proc = subprocess.run([sys.executable, "-m", "armtol", "calibrate", "--measurements", str(f), "--out",
                           str(tmp_path / "cal2")], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "held-out 20 poses" in proc.stdout
    bad = tmp_path / "bad.csv"
    bad.write_text("q1,x_mm\n1,2\n")
    proc = subprocess.run([sys.executable, "-m", "armtol", "calibrate", "--measurements", str(bad)],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "missing column" in proc.stderr


def test_calibrated_pose_covariance_matches_repeated_calibrations(puma_tool):
    """The reported covariance predicts the scatter of the calibrated tool position over noise draws."""
    robot = puma_tool
    q = random_poses(robot, 60, 21)
    delta = kin.sample_deviations(robot, TOL, 1, seed=22)[0]
    q_eval = np.radians([10, -40, 120, 15, 30, -20])
    tips, covs = [], []
    for s in range(40):
        data = C.simulate_measurements(robot, q, TOL, position_noise=1e-5, true_delta=delta, seed=100 + s)
        res = kin.calibrate(robot, data.q, data.measured)
        tips.append(kin.fkine(robot, q_eval, res.delta)[:3, 3])
        covs.append(res.pose_covariance(robot, q_eval)[:3, :3])
    emp = np.cov(np.array(tips).T)
    pred = np.mean(covs, axis=0)
    np.testing.assert_allclose(np.sqrt(np.diag(emp)), np.sqrt(np.diag(pred)), rtol=0.35)


def test_frame_twist_derivatives_match_finite_differences(puma_tool):
    robot = puma_tool
    q = random_poses(robot, 3, 30)
    G = C._pose_derivatives(robot, q, None, ("base", "tool"))[..., 24:]
    T0 = kin.fkine(robot, q)
    h = 1e-7
    for j in range(12):
        tw = np.zeros(12)
        tw[j] = h
        plus = kin.pose_error(kin.fkine(C._with_frames(robot, ("base", "tool"), tw), q), T0)
        minus = kin.pose_error(kin.fkine(C._with_frames(robot, ("base", "tool"), -tw), q), T0)
        np.testing.assert_allclose(G[..., j], (plus - minus) / (2 * h), atol=1e-6)


@pytest.mark.parametrize("full_pose", [False, True])
def test_calibration_with_unknown_base_and_tool(puma_tool, full_pose):
    """The tracker frame and the tool are off too: estimating them brings the residual to the noise."""
    robot = puma_tool
    noise = 1e-5
    truth_tw = np.array([2e-3, -1e-3, 1.5e-3, 2e-3, -1e-3, 1e-3, 1e-3, 5e-4, -2e-3, 1e-3, 2e-3, -1e-3])
    real = C._with_frames(robot, ("base", "tool"), truth_tw)
    delta = kin.sample_deviations(robot, TOL, 1, seed=31)[0]
    q = random_poses(robot, 120, 32)
    data = C.simulate_measurements(real, q, TOL, noise, noise, full_pose, seed=33, true_delta=delta)
    plain = kin.calibrate(robot, data.q, data.measured, noise, noise)
    res = kin.calibrate(robot, data.q, data.measured, noise, noise, frames=("base", "tool"))
    rms = np.sqrt(np.mean(res.residual_after**2))
    assert rms < 2 * noise * np.sqrt(3)
    assert np.sqrt(np.mean(plain.residual_after**2)) > 3 * rms or full_pose is False
    assert 0.8 < res.sigma < 1.25
    assert res.identifiability.rank > plain.identifiability.rank
    # the identified model predicts held-out poses of the real robot
    q_test = random_poses(robot, 40, 34)
    want = kin.fkine(real, q_test, delta)[:, :3, 3]
    got = kin.fkine(res.robot(robot), q_test)[:, :3, 3]
    assert np.sqrt(np.mean(np.sum((want - got) ** 2, axis=1))) < 3 * noise * np.sqrt(3)
    assert "base: shift" in res.summary()
    with pytest.raises(ValueError, match="frames: expected a subset"):
        kin.calibrate(robot, data.q, data.measured, frames=("world",))


# -- compensation with identified frames, readable confounding, the example measurement file ------


def test_compensate_takes_a_calibration_result_with_its_frames(puma_tool):
    robot = puma_tool
    real = C._with_frames(robot, ("base",), np.array([2e-3, -1e-3, 1e-3, 1e-3, -5e-4, 8e-4]))
    data = C.simulate_measurements(real, random_poses(robot, 80, 41), TOL, 1e-5, seed=42)
    res = kin.calibrate(robot, data.q, data.measured, 1e-5, frames=("base",))
    q_target = random_poses(robot, 20, 43) * 0.8
    q_cmd = kin.compensate(robot, res, q_target, position_only=True)
    goal = kin.fkine(robot, q_target)[:, :3, 3]
    # the identified robot (table, base) reaches the targets, and so does the real one, to the noise
    assert np.abs(kin.fkine(res.robot(robot), q_cmd)[:, :3, 3] - goal).max() < 1e-9
    real_after = np.linalg.norm(kin.fkine(real, q_cmd, data.true_delta)[:, :3, 3] - goal, axis=1)
    real_plain = np.linalg.norm(kin.fkine(real, kin.compensate(robot, res.delta, q_target, position_only=True),
                                          data.true_delta)[:, :3, 3] - goal, axis=1)
    assert real_after.max() < 1e-4 < real_plain.max()


def test_confounding_is_reported_with_units_and_single_signs():
    robot = kin.puma560()
    data = C.simulate_measurements(robot, random_poses(robot, 60, 5), TOL, 1e-5, seed=6)
    report = kin.calibrate(robot, data.q, data.measured, 1e-5).identifiability.report()
    held = [line for line in report.splitlines() if "held fixed" in line and "acts like" in line]
    assert held
    for line in held:
        assert "+ +" not in line and "+ -" not in line and "- -" not in line
        assert " mm of " in line or " deg of " in line
    # d2 and d3 shift the parallel axes 2-3 alike: exactly one for one
    assert "held fixed: d2  (1 mm of d2 acts like 1 mm of d3)" in report or \
        "held fixed: d3  (1 mm of d3 acts like 1 mm of d2)" in report
    assert C.parameter_unit("theta3") == ("deg", pytest.approx(180 / np.pi))
    assert C.parameter_unit("base_x") == ("mm", 1e3) and C.parameter_unit("tool_rz")[0] == "deg"


def test_the_example_measurement_file_is_what_its_script_makes(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    shipped = root / "assets" / "measurements" / "puma560_tracker.csv"
    subprocess.run([sys.executable, str(root / "scripts" / "make_example_data.py"), str(tmp_path)], check=True,
                   capture_output=True)
    robot = kin.puma560()
    a, b = kin.load_measurements(shipped, robot), kin.load_measurements(tmp_path / shipped.name, robot)
    np.testing.assert_allclose(a.q, b.q, rtol=1e-10)
    np.testing.assert_allclose(a.measured, b.measured, rtol=1e-10)
    assert kin.load_measurements("assets/measurements/puma560_tracker.csv", robot).q.shape == (60, 6)
    # a tracker 3 mm off the robot file's base: estimating the base brings the residual to the noise
    plain = kin.calibrate(robot, a.q, a.measured, 1e-5)
    framed = kin.calibrate(robot, a.q, a.measured, 1e-5, frames=("base",))
    assert np.sqrt(np.mean(framed.residual_after**2)) < 2e-5 < np.sqrt(np.mean(plain.residual_after**2))


def test_a_far_tracker_frame_is_refused_with_a_reason(puma_tool):
    robot = puma_tool
    real = C._with_frames(robot, ("base",), np.array([0.5, 0, 0, 0, 0, 0]))
    data = C.simulate_measurements(real, random_poses(robot, 40, 7), TOL, 1e-5, seed=8)
    with pytest.raises(ValueError, match=r"50\d\.\d mm from the model on median.*not a registration from scratch"):
        kin.calibrate(robot, data.q, data.measured, 1e-5, frames=("base",))


def run_cli(capsys, *args):
    from armtol.cli import main

    status = main(["calibrate", *args])
    out = capsys.readouterr()
    return status, out.out, out.err


@pytest.mark.parametrize(
    "args, message",
    [
        (["--poses", "1"], "--poses: expected an integer in [2, 100,000], got 1"),
        (["--poses", "3"], "--poses 3: 3 poses give 9 equations, not more than the parameters to identify "
                           "(up to 16 for puma560); give at least 6 poses"),
        (["--noise-mm", "0"], "--noise-mm: expected a finite number > 0"),
        (["--noise-deg", "-1"], "--noise-deg"),
        (["--seed", "-1"], "--seed: expected an integer >= 0"),
        (["--holdout", "0"], "--holdout"),
        (["--poses", "10", "--select-from", "5"], "--select-from: expected an integer in [10, 100,000], got 5"),
        (["--dd-mm", "nan"], "--dd-mm: must be finite"),
    ],
)
def test_calibrate_messages_name_the_option(capsys, tmp_path, args, message):
    status, out, err = run_cli(capsys, *args, "--out", str(tmp_path / "r"))
    assert status == 2 and message in err, err
    assert not (tmp_path / "r").exists()


def test_calibrate_writes_and_reads_a_measurement_file_and_never_overwrites(capsys, tmp_path):
    csv_path, out = tmp_path / "sim.csv", tmp_path / "r"
    status, _, err = run_cli(capsys, "--poses", "30", "--holdout", "10", "--simulate-to", str(csv_path), "--out", str(out))
    assert status == 0, err
    assert kin.load_measurements(csv_path, kin.puma560()).q.shape == (30, 6)
    before = {p.name: p.read_bytes() for p in out.iterdir()} | {"csv": csv_path.read_bytes()}
    status, _, err = run_cli(capsys, "--poses", "30", "--holdout", "10", "--out", str(out))
    assert status == 2 and "--force" in err
    status, _, err = run_cli(capsys, "--poses", "30", "--simulate-to", str(csv_path), "--out", str(tmp_path / "r2"))
    assert status == 2 and f"--simulate-to {csv_path}: exists; pass --force" in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} | {"csv": csv_path.read_bytes()} == before
    status, stdout, err = run_cli(capsys, "--measurements", str(csv_path), "--out", str(out), "--force")
    assert status == 0 and "held-out 10 poses" in stdout, err
    status, _, err = run_cli(capsys, "--measurements", str(csv_path), "--simulate-to", str(tmp_path / "x.csv"),
                             "--out", str(tmp_path / "r3"))
    assert status == 2 and "--simulate-to" in err and not (tmp_path / "x.csv").exists()


@pytest.mark.parametrize("source", ["/dev/zero", "missing.csv", "nul.csv", "quote.csv"])
def test_unreadable_measurement_files_are_one_line_errors(capsys, tmp_path, source):
    if source == "nul.csv":
        (tmp_path / source).write_bytes(b"q1,q2\x00\n1,2\n")
    if source == "quote.csv":
        (tmp_path / source).write_text('q1,q2,q3,q4,q5,q6,x_mm,y_mm,z_mm\n"1,2\n')
    path = source if source.startswith("/") else str(tmp_path / source)
    status, _, err = run_cli(capsys, "--measurements", path, "--out", str(tmp_path / "r"))
    assert status == 2 and err.startswith("armtol calibrate: error: ") and err.count("\n") == 1, err
    assert not (tmp_path / "r").exists()


def test_calibrate_out_onto_a_file_is_refused_before_the_work(capsys, tmp_path):
    target = tmp_path / "report"
    target.write_text("keep me")
    status, _, err = run_cli(capsys, "--out", str(target))
    assert status == 2 and f"--out {target}: exists and is not a folder" in err and target.read_text() == "keep me"
