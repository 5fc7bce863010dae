"""The command line: analyze and robots, as a user runs them (a subprocess, like a shell)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import kin


def armtol(*args, check=True):
    proc = subprocess.run([sys.executable, "-m", "armtol", *args], capture_output=True, text=True)
    if check and proc.returncode != 0:
        raise AssertionError(f"armtol {' '.join(args)} failed ({proc.returncode}):\n{proc.stderr}")
    return proc


TOL_ARGS = ["--da-mm", "0.05", "--dd-mm", "0.05", "--dalpha-deg", "0.01", "--dtheta-deg", "0.01"]


def test_analyze_json_matches_the_library():
    out = armtol("analyze", "--q-deg", "10", "-40", "120", "15", "30", "-20", *TOL_ARGS,
                 "--method", "all", "--samples", "2000", "--json")
    report = json.loads(out.stdout)
    robot = kin.puma560()
    q = np.radians([10, -40, 120, 15, 30, -20])
    tol = kin.Tolerances.from_mm_deg(a=0.05, d=0.05, alpha=0.01, theta=0.01)
    acc = report["results"]["accuracy"]
    wc = kin.worst_case(robot, q, tol)
    np.testing.assert_allclose(acc["first_order"]["e_axis_mm"], wc.axis * 1e3, rtol=1e-12)
    assert acc["first_order"]["e_g_mm"] == pytest.approx(wc.global_error * 1e3)
    rep = kin.worst_case(robot, q, tol.repeatability())
    assert report["results"]["repeatability"]["first_order"]["e_g_mm"] == pytest.approx(rep.global_error * 1e3)
    assert acc["monte_carlo"]["samples"] == 2000
    assert acc["exact"]["e_g_mm"] == pytest.approx(wc.global_error * 1e3, rel=5e-3)
    np.testing.assert_allclose(report["tool_position_mm"], kin.fkine(robot, q)[:3, 3] * 1e3)


def test_analyze_table_names_units():
    out = armtol("analyze", "--pose", "qz", "--mode", "repeatability", "--dtheta-deg", "0.01")
    assert "== repeatability ==" in out.stdout and "[mm]" in out.stdout and "accuracy" not in out.stdout


def test_per_link_tolerances_and_tool():
    out = armtol("analyze", "--robot", "puma560", "--convention", "standard", "--pose", "qn", "--tool-mm",
                 "0", "0", "100", "--dtheta-deg", "0.01", "0", "0", "0", "0", "0", "--mode", "accuracy", "--json")
    e = json.loads(out.stdout)["results"]["accuracy"]["first_order"]
    # only joint 1 at 0.01 deg: the golden sensitivity 0.124 mm is the norm of the per-axis bounds
    assert np.linalg.norm(e["e_axis_mm"]) == pytest.approx(0.1243, abs=5e-4)


@pytest.mark.parametrize(
    "args, message",
    [
        (["--q-deg", "1", "2", "3"], "--q-deg: expected 6 values"),
        (["--robot", "nosuchrobot"], "neither a preset"),
        (["--pose", "home"], "not a named pose"),
        (["--da-mm", "-1"], "a ± bound must be >= 0"),
        (["--da-mm", "1", "2"], "--da-mm: expected 1 value or 6"),
        (["--confidence", "1.5"], "--confidence"),
        (["--q-deg", "0", "0", "0", "0", "0", "nan"], "must be finite"),
        (["--robot", "ur5", "--convention", "modified"], "exists in"),
    ],
)
def test_bad_arguments_exit_2_with_a_message(args, message):
    out = armtol("analyze", *args, check=False)
    assert out.returncode == 2
    assert message in out.stderr
    assert "Traceback" not in out.stderr


def test_bad_robot_file_is_reported(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('name = "x"\n')
    out = armtol("analyze", "--robot", str(p), check=False)
    assert out.returncode == 2 and "missing" in out.stderr


def test_robots_lists_presets_and_prints_a_robot_file():
    out = armtol("robots")
    for name in kin.preset_names():
        assert name in out.stdout
    toml = armtol("robots", "stanford", "--toml").stdout
    import tomllib

    assert kin.robot_from_dict(tomllib.loads(toml)) == kin.load_robot("stanford")
