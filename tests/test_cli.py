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


# -- robustness: every bad input or unusable path is one line on stderr and status 2 ----------------


def run_main(capsys, *args):
    """The CLI in-process (fast): status, stdout, stderr."""
    from armtol.cli import main

    status = main(list(args))
    out = capsys.readouterr()
    return status, out.out, out.err


def billion_laughs(levels: int = 10) -> str:
    """The classic YAML bomb, ~400 bytes: 9 aliases a level, ``levels`` deep, expanding to 9^levels
    strings under ``format:``."""
    names = "abcdefghijklmnopqrstuvwxyz"
    lines = [f'{names[0]}: &{names[0]} [' + ",".join(['"lol"'] * 9) + "]"]
    for i in range(1, levels):
        lines.append(f"{names[i]}: &{names[i]} [" + ",".join([f"*{names[i - 1]}"] * 9) + "]")
    return "\n".join(lines) + f"\nformat: *{names[levels - 1]}\n"


def test_yaml_billion_laughs_is_refused_quickly_without_a_traceback(tmp_path):
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text(billion_laughs())
    assert len(bomb.read_bytes()) < 600
    out = armtol("analyze", "--robot", str(bomb), check=False)
    assert out.returncode == 2, out.stderr
    assert "anchors or aliases" in out.stderr and "Traceback" not in out.stderr and "MemoryError" not in out.stderr
    assert len(out.stderr) < 600  # a short message, not the expanded value


@pytest.mark.parametrize(
    "args, message",
    [
        (["--method", "monte-carlo", "--samples", "100000000000"], "--samples: expected an integer in [2, 1,000,000,000]"),
        (["--method", "monte-carlo", "--samples", "1"], "--samples"),
        (["--k-sigma", "0"], "--k-sigma: expected a finite number > 0"),
        (["--k-sigma", "nan"], "--k-sigma"),
        (["--seed", "-1"], "--seed: expected an integer >= 0"),
        (["--dtheta-deg", "inf"], "--dtheta-deg: must be finite"),
        (["--dd-mm", "-0.1"], "--dd-mm: a ± bound must be >= 0"),
        (["--confidence", "0"], "--confidence"),
        (["--tool-mm", "0", "nan", "100"], "--tool-mm: values must be finite"),
    ],
)
def test_analyze_messages_name_the_option(capsys, args, message):
    status, out, err = run_main(capsys, "analyze", *args)
    assert status == 2 and out == ""
    assert err.startswith("armtol analyze: error: ") and message in err, err


def test_json_echoes_the_inputs_as_typed(capsys):
    status, out, _ = run_main(capsys, "analyze", "--q-deg", "10", "-40", "120", "15", "30", "-20", "--dalpha-deg",
                              "0.01", "--json")
    assert status == 0
    assert "119.99999" not in out and "0.010000000000000002" not in out
    report = json.loads(out)
    assert report["q"] == [10, -40, 120, 15, 30, -20] and report["tolerances"]["alpha_deg"] == 0.01


def test_table_numbers_never_run_together_at_large_tolerances(capsys):
    status, out, _ = run_main(capsys, "analyze", "--q-deg", "10", "-40", "120", "15", "30", "-20", "--da-mm", "5000",
                              "--method", "all", "--samples", "500", "--mode", "accuracy")
    assert status == 0
    for line in out.splitlines():
        if line.startswith(("first-order bound", "std dev", "exact worst", "MC max", "MC |e|")):
            numbers = line[32:].split()
            assert len(numbers) == 3 and all(float(x) >= 0 for x in numbers), line
    ell = next(line for line in out.splitlines() if "ellipsoid semi-axes" in line)
    assert "largest first (not x/y/z)" in ell and len(ell.split(": ")[1].split(", ")) == 3


def test_monte_carlo_progress_every_10_percent_when_stderr_is_not_a_terminal(capsys):
    status, out, err = run_main(capsys, "analyze", "--method", "monte-carlo", "--samples", "300000", "--mode",
                                "repeatability", "--dtheta-deg", "0.01", "--json")
    assert status == 0 and json.loads(out)["results"]["repeatability"]["monte_carlo"]["samples"] == 300_000
    lines = [x for x in err.splitlines() if x.startswith("Monte Carlo (repeatability): ")]
    assert lines and lines[-1].startswith("Monte Carlo (repeatability): 100% (300,000 of 300,000")
    percents = [int(x.split(": ")[1].split("%")[0]) for x in lines]
    assert percents == sorted(set(percents)) and len(percents) >= 9 and percents[0] <= 15


def test_broken_pipe_ends_quietly():
    import os

    for args in (["robots"], ["robots", "ur5", "--toml"], ["--help"]):
        r, w = os.pipe()
        os.close(r)  # the reader is gone before the first byte: `armtol robots | head -0`
        proc = subprocess.run([sys.executable, "-m", "armtol", *args], stdout=w, stderr=subprocess.PIPE, text=True)
        os.close(w)
        assert proc.returncode == 0, proc.stderr
        assert proc.stderr == ""


def snapshot(folder):
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_doe_refuses_to_overwrite_a_report_without_force(capsys, tmp_path):
    out = tmp_path / "study"
    assert run_main(capsys, "doe", "seed-table5", "--out", str(out))[0] == 0
    (out / "notes.txt").write_text("mine")
    before = snapshot(out)
    status, _, err = run_main(capsys, "doe", "seed-table5", "--out", str(out))
    assert status == 2 and "--force" in err and "already holds armtol output" in err and f"--out {out}" in err
    assert snapshot(out) == before
    (out / "fit.txt").write_text("stale")
    assert run_main(capsys, "doe", "seed-table5", "--out", str(out), "--force")[0] == 0
    after = snapshot(out)
    assert after["notes.txt"] == b"mine" and after["fit.txt"] == before["fit.txt"]


def test_doe_default_folder_is_not_overwritten_either(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert run_main(capsys, "doe", "seed-table5")[0] == 0
    status, _, err = run_main(capsys, "doe", "seed-table5")
    assert status == 2 and "reports/seed-table5" in err and "--force" in err


@pytest.mark.parametrize("where", ["file", "/proc/armtol-test", "/sys/armtol-test", "/dev/null/x"])
def test_unusable_out_paths_are_one_line_errors(capsys, tmp_path, where):
    target = tmp_path / "a-file" if where == "file" else where
    if where == "file":
        target.write_text("keep me")
    status, _, err = run_main(capsys, "doe", "seed-table5", "--out", str(target))
    assert status == 2, err
    assert err.startswith("armtol doe: error: --out ") and err.count("\n") == 1, err
    if where == "file":
        assert target.read_text() == "keep me"


def test_an_own_file_name_that_is_a_link_is_not_written_through(capsys, tmp_path):
    out = tmp_path / "study"
    out.mkdir()
    victim = tmp_path / "elsewhere.txt"
    victim.write_text("keep me")
    (out / "report.md").symlink_to(victim)
    status, _, err = run_main(capsys, "doe", "seed-table5", "--out", str(out), "--force")
    assert status == 2 and "symbolic link" in err and victim.read_text() == "keep me"


def test_prepare_out_dir_is_the_one_rule(tmp_path):
    from armtol.common import CLIError, prepare_out_dir

    out = prepare_out_dir(tmp_path / "new" / "deep", False, ["report.md", "figures/a.png"])
    assert out.is_dir() and (out / "figures").is_dir()
    (out / "unrelated.csv").write_text("x")
    assert prepare_out_dir(out, False, ["report.md"]) == out  # other people's files are no reason to refuse
    (out / "report.md").write_text("old")
    with pytest.raises(CLIError, match="--force"):
        prepare_out_dir(out, False, ["report.md"])
    assert prepare_out_dir(out, True, ["report.md"]) == out
    assert (out / "report.md").read_text() == "old" and (out / "unrelated.csv").read_text() == "x"  # nothing deleted


def test_doe_options_name_themselves_and_have_help(capsys):
    status, _, err = run_main(capsys, "doe", "custom", "--factor", "a:a:0.05:0.1", "--frame", "9", "--out", "/nonexistent-x")
    assert status == 2 and "--frame: expected an integer in [1, 6], got 9" in err
    status, _, err = run_main(capsys, "doe", "seed-table5", "--center-points", "-1", "--out", "/nonexistent-x")
    assert status == 2 and "--center-points" in err
    from armtol.cli import build_parser

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    for action in sub.choices["doe"]._actions:
        assert action.help, f"doe {action.option_strings or action.dest} has no help text"
