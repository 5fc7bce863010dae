"""The robot model and robot files: validation, immutability, round trips."""

from __future__ import annotations

import numpy as np
import pytest

import kin
from kin.robot import RobotDefinitionError


def make(**kw):
    args = dict(name="r", convention="standard", alpha=[0, 0], a=[0.5, 0.4], theta=[0, 0], d=[0, 0])
    args.update(kw)
    return kin.DHRobot(**args)


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(convention="craig"), "convention: expected one of"),
        (dict(a=[0.5]), "a: expected 2 values"),
        (dict(d=[0, np.nan]), r"d\[1\]: must be finite"),
        (dict(theta=[0, np.inf]), r"theta\[1\]: must be finite"),
        (dict(joint_types="RX"), "joint_types: expected 2 letters"),
        (dict(joint_types="R"), "joint_types: expected 2 letters"),
        (dict(qlim=[[0, 1]]), r"qlim: expected shape \(2, 2\)"),
        (dict(qlim=[[1, 0], [0, 1]]), r"qlim\[0\]: lower limit"),
        (dict(base=np.ones((3, 3))), "base: expected a 4x4"),
        (dict(tool=np.diag([1, 1, -1, 1])), "tool: rotation block is not a proper rotation"),
        (dict(name=""), "name: expected a non-empty string"),
        (dict(alpha=[]), "at least one link"),
        (dict(alpha=[[0, 0]]), "alpha: expected a 1-D list"),
        (dict(named_poses={"home": [0]}), "named_poses.home: expected 2 values"),
    ],
)
def test_invalid_robot_is_a_clear_error(kw, match):
    with pytest.raises(RobotDefinitionError, match=match):
        make(**kw)


def test_robot_error_is_a_value_error():
    assert issubclass(RobotDefinitionError, ValueError)


def test_robot_is_immutable_and_changes_make_new_robots(puma):
    with pytest.raises(AttributeError):
        puma.a = np.zeros(6)
    with pytest.raises(ValueError):
        puma.a[2] = 1.0  # read-only array
    q = np.radians([10, -30, 60, 5, 20, 0])
    before = kin.fkine(puma, q)
    longer = puma.replace(a=puma.a + np.array([0, 0, 0.01, 0, 0, 0]))
    assert longer is not puma and longer != puma
    np.testing.assert_array_equal(kin.fkine(puma, q), before)
    # nothing cached: the new robot's pose moves by exactly the 10 mm along x2 of the new table
    G = kin.param_jacobian(puma, q)
    np.testing.assert_allclose(kin.fkine(longer, q)[:3, 3] - before[:3, 3], 0.01 * G[:3, 2, 1], atol=1e-12)


def test_params_is_a_copy(puma):
    P = puma.params
    P[:] = 0
    assert np.any(puma.params != 0)


def test_equality_and_perturbed(puma):
    assert puma == kin.puma560()
    delta = np.zeros((6, 4))
    delta[1, 3] = 1e-3
    assert puma.perturbed(delta) != puma
    np.testing.assert_allclose(puma.perturbed(delta).params - puma.params, delta)
    with pytest.raises(RobotDefinitionError, match=r"delta: expected shape \(6, 4\)"):
        puma.perturbed(np.zeros(6))


def test_within_limits(puma):
    assert puma.within_limits(np.zeros(6))
    assert not puma.within_limits(np.radians([170, 0, 0, 0, 0, 0]))


def test_summary_mentions_units(puma):
    text = puma.summary()
    assert "[mm]" in text and "[deg]" in text and "431.800" in text


@pytest.mark.parametrize("name", kin.preset_names())
def test_presets_load_and_round_trip_through_toml(name, tmp_path):
    import tomllib

    robot = kin.load_robot(name)
    text = kin.robot_to_toml(robot)
    again = kin.robot_from_dict(tomllib.loads(text))
    assert again == robot
    np.testing.assert_allclose(again.qlim, robot.qlim)
    for k, v in robot.named_poses.items():
        np.testing.assert_allclose(again.named_poses[k], v)
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    assert kin.load_robot(path) == robot


def test_round_trip_keeps_base_and_tool(tmp_path, puma):
    import tomllib

    from tests.conftest import random_transform

    rng = np.random.default_rng(0)
    robot = puma.replace(base=random_transform(rng), tool=random_transform(rng))
    again = kin.robot_from_dict(tomllib.loads(kin.robot_to_toml(robot)))
    np.testing.assert_allclose(again.base, robot.base, atol=1e-12)
    np.testing.assert_allclose(again.tool, robot.tool, atol=1e-12)


def test_stanford_has_a_prismatic_joint():
    robot = kin.load_robot("stanford")
    assert robot.joint_types == "RRPRRR"
    q = robot.named_poses["qz"].copy()
    p0 = kin.fkine(robot, q)[:3, 3]
    q[2] += 0.1
    assert np.linalg.norm(kin.fkine(robot, q)[:3, 3] - p0) == pytest.approx(0.1, abs=1e-12)


def test_puma_preset_conventions():
    assert kin.puma560().convention == "modified"
    assert kin.load_robot("puma560", convention="standard").d[0] == pytest.approx(0.67183)
    with pytest.raises(RobotDefinitionError, match="preset 'ur5' exists in"):
        kin.load_robot("ur5", convention="modified")


GOOD = """
format = "armtol-robot/1"
name = "two"
convention = "standard"
[units]
length = "mm"
angle = "deg"
[[links]]
alpha = 0
a = 500
theta = 0
d = 0
[[links]]
alpha = 0
a = 400
theta = 0
d = 0
"""


def write(tmp_path, text):
    p = tmp_path / "robot.toml"
    p.write_text(text)
    return p


def test_minimal_file_loads_with_units(tmp_path):
    robot = kin.load_robot(write(tmp_path, GOOD))
    np.testing.assert_allclose(robot.a, [0.5, 0.4])
    assert robot.qlim is None


@pytest.mark.parametrize(
    "edit, match",
    [
        (lambda s: s.replace('name = "two"', 'name = "two"\ncolour = "red"'), r"unknown key\(s\) \['colour'\]"),
        (lambda s: s.replace("a = 400\n", "a = 400\nlength = 3\n"), r"links\[1\]: unknown key"),
        (lambda s: s.replace("a = 400\n", ""), r"links\[1\]\.a: missing"),
        (lambda s: s.replace('convention = "standard"\n', ""), "convention: missing"),
        (lambda s: s.replace('length = "mm"', 'length = "inch"'), "units.length: expected one of"),
        (lambda s: s.replace('angle = "deg"\n', ""), "units.angle: missing"),
        (lambda s: s.replace("a = 400", "a = nan"), r"links\[1\]\.a: must be finite"),
        (lambda s: s.replace("a = 400", "a = inf"), r"links\[1\]\.a: must be finite"),
        (lambda s: s.replace("a = 400", 'a = "400"'), r"links\[1\]\.a: expected a number"),
        (lambda s: s.replace("d = 0\n[[links]]", "d = 0\nqlim = [-90, 90]\n[[links]]"), r"links\[1\]\.qlim: missing"),
        (lambda s: s.replace("d = 0\n[[links]]", "d = 0\nqlim = [-90]\n[[links]]"), r"links\[0\]\.qlim: expected a list of 2"),
        (lambda s: s + "[named_poses]\nhome = [0]\n", r"named_poses\.home: expected a list of 2"),
        (lambda s: s + "[tool]\nxyz = [0, 0]\n", r"tool\.xyz: expected a list of 3"),
        (lambda s: s + "[base]\nquat = [1, 0, 0, 0]\n", r"base: unknown key"),
        (lambda s: s.replace('type = "R"', "") + "", None),
        (lambda s: s.replace("d = 0\n[[links]]", 'd = 0\ntype = "H"\n[[links]]'), r"links\[0\]\.type"),
        (lambda s: s.replace("armtol-robot/1", "armtol-robot/9"), "format: expected"),
        (lambda s: s + "this is not toml", "not valid TOML"),
        (lambda s: s.replace("[[links]]", "links = 3", 1).split("[[links]]")[0], "not valid TOML|links"),
    ],
)
def test_malformed_robot_file_is_a_clear_error(tmp_path, edit, match):
    path = write(tmp_path, edit(GOOD))
    if match is None:
        kin.load_robot(path)
        return
    with pytest.raises(RobotDefinitionError, match=match):
        kin.load_robot(path)


def test_missing_file_and_binary_file(tmp_path):
    with pytest.raises(RobotDefinitionError, match="neither a preset"):
        kin.load_robot(tmp_path / "nope.toml")
    p = tmp_path / "bin.toml"
    p.write_bytes(b"\xff\xfe\x00\x01")
    with pytest.raises(RobotDefinitionError):
        kin.load_robot(p)


def test_yaml_twin_of_the_puma_file_is_the_same_robot():
    from kin.robotfile import ROBOT_DIR

    assert kin.load_robot(ROBOT_DIR / "puma560.yaml") == kin.load_robot("puma560")
    assert kin.load_robot("assets/robots/puma560.yaml") == kin.puma560()


def test_yaml_files_are_plain_data(tmp_path):
    p = tmp_path / "r.yaml"
    p.write_text(kin.robotfile.robot_to_yaml(kin.load_robot("ur5")))
    assert kin.load_robot(p) == kin.load_robot("ur5")
    p.write_text("!!python/object/apply:os.system ['echo hacked']\n")
    with pytest.raises(RobotDefinitionError, match="not valid YAML"):
        kin.load_robot(p)
    p.write_text("name: [unclosed\n")
    with pytest.raises(RobotDefinitionError, match="not valid YAML"):
        kin.load_robot(p)
    p.write_text("- just\n- a list\n")
    with pytest.raises(RobotDefinitionError, match="expected a table at top level"):
        kin.load_robot(p)


# -- robot files from bytes (what the viewer's upload calls), bounded whatever the input ----------


def test_robot_from_bytes_reads_what_load_robot_reads():
    from kin.robotfile import ROBOT_DIR, robot_from_bytes

    for name in ("puma560.toml", "puma560.yaml", "stanford.toml"):
        path = ROBOT_DIR / name
        assert robot_from_bytes(path.read_bytes(), name) == kin.load_robot(path)
    assert robot_from_bytes((ROBOT_DIR / "puma560.yaml").read_bytes(), "x.YML") == kin.puma560()
    with pytest.raises(RobotDefinitionError, match="must end in .yaml or .yml"):
        robot_from_bytes((ROBOT_DIR / "puma560.yaml").read_bytes(), "robot.txt")


@pytest.mark.parametrize(
    "text, match",
    [
        ("a: &x [1, 2]\nname: *x\n", r"anchor \(&x\)"),
        ("name: *x\n", r"alias \(\*x\)"),
        ("base: &b {xyz: [0, 0, 0]}\ntool:\n  <<: *b\n", "anchors or aliases"),
        ("format: " + "9" * 10_000 + "\n", "not a robot file"),
        ("name: " + "[" * 5000 + "\n", "not"),
    ],
)
def test_yaml_without_anchors_aliases_or_unbounded_values(text, match):
    from kin.robotfile import robot_from_bytes

    with pytest.raises(RobotDefinitionError, match=match) as info:
        robot_from_bytes(text.encode(), "r.yaml")
    assert len(str(info.value)) < 400


def test_error_messages_quote_only_a_short_excerpt(tmp_path):
    from kin.robotfile import MAX_FILE_BYTES, robot_from_bytes

    huge = "x" * 200_000
    good = (kin.robotfile.ROBOT_DIR / "planar2.toml").read_text()
    for text, where in [(good.replace('convention = "standard"', f'convention = "{huge}"'), "convention"),
                        (good.replace("[[links]]", f"[[links]]\nzz{huge} = 1", 1), "unknown key"),
                        (good.replace("[named_poses]", f'[named_poses]\nhuge = ["{huge}", 0]'), "named_poses.huge")]:
        with pytest.raises(RobotDefinitionError, match=where) as info:
            robot_from_bytes(text.encode(), "r.toml")
        assert len(str(info.value)) < 400, str(info.value)[:500]
    with pytest.raises(RobotDefinitionError, match="at most 1,048,576"):
        robot_from_bytes(b"#" * (MAX_FILE_BYTES + 1), "big.toml")
    big = tmp_path / "big.yaml"
    big.write_bytes(b"#" * (MAX_FILE_BYTES + 1))
    with pytest.raises(RobotDefinitionError, match="at most"):
        kin.load_robot(big)
    with pytest.raises(RobotDefinitionError, match="not a UTF-8"):
        robot_from_bytes(b"\xff\xfe", "r.yaml")
    data = kin.robotfile.robot_to_dict(kin.load_robot("planar2"))
    data["links"][0]["a"] = 10**400  # a YAML integer beyond the float range
    with pytest.raises(RobotDefinitionError, match=r"links\[0\]\.a: must be finite"):
        kin.robot_from_dict(data)


# -- one place for the joint units and the home pose ------------------------------------------------


def test_home_pose_and_display_units():
    puma, stanford = kin.puma560(), kin.load_robot("stanford")
    np.testing.assert_array_equal(puma.home_pose(), next(iter(puma.named_poses.values())))
    assert np.all(make().home_pose() == 0) and make().home_pose().shape == (2,)
    q = np.array([0.1, -0.2, 0.3, 0.4, 0.5, 0.6])
    shown = stanford.to_display(q)
    assert stanford.display_units == tuple("deg" if c == "R" else "mm" for c in stanford.joint_types)
    for i, c in enumerate(stanford.joint_types):
        assert shown[i] == pytest.approx(np.degrees(q[i]) if c == "R" else q[i] * 1e3)
    np.testing.assert_allclose(stanford.from_display(shown), q, rtol=1e-15)
    np.testing.assert_allclose(stanford.from_display(np.tile(shown, (3, 1))), np.tile(q, (3, 1)), rtol=1e-15)
    with pytest.raises(ValueError, match="--q-deg: must be finite"):
        stanford.from_display([np.nan] * 6, "--q-deg")


def test_repeatability_mask_is_the_joint_variables():
    from kin.tolerances import repeatability_mask

    m = repeatability_mask("RRPR")
    assert m.shape == (4, 4) and m.sum() == 4
    assert m[:, 2].tolist() == [True, True, False, True] and m[:, 3].tolist() == [False, False, True, False]
    tol = kin.Tolerances(alpha=1e-4, a=1e-4, theta=2e-4, d=3e-4)
    np.testing.assert_array_equal(tol.repeatability("RRPR").as_array(4), tol.as_array(4) * m)


def test_shared_checks():
    from kin._checks import count, excerpt, rng

    assert count("n", 3) == 3 and count("n", np.int64(5), 2, 9) == 5
    for bad in (True, 2.0, "3", None):
        with pytest.raises(ValueError, match="n: expected an integer >= 1"):
            count("n", bad)
    with pytest.raises(ValueError, match=r"frame: expected a link frame number in \[1, 6\], got 9"):
        count("frame", 9, 1, 6, what="a link frame number")
    g = np.random.default_rng(1)
    assert rng(g) is g
    assert rng(7).random() == np.random.default_rng(7).random()
    with pytest.raises(ValueError, match="seed: expected an integer >= 0"):
        rng(-1)
    assert len(excerpt(list(range(10**6)))) <= 80 and len(excerpt("x" * 10**6)) <= 80
