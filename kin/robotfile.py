"""Robot definition files (TOML) and the bundled presets.

The format, with units stated in the file (a complete example is ``assets/robots/puma560.toml``)::

    format = "armtol-robot/1"
    name = "puma560"
    convention = "modified"          # "standard" or "modified" DH
    description = "..."              # optional: where the numbers come from

    [units]
    length = "mm"                    # "m" or "mm": a, d, base/tool xyz, prismatic q
    angle = "deg"                    # "rad" or "deg": alpha, theta, base/tool rpy, revolute q

    [[links]]                        # one table per link, in order; row i of the DH table
    alpha = 0.0                      # standard: alpha_i;  modified: alpha_{i-1}
    a = 0.0                          # standard: a_i;      modified: a_{i-1}
    theta = 0.0                      # theta_i (the joint offset for a revolute joint)
    d = 0.0                          # d_i (the joint offset for a prismatic joint)
    type = "R"                       # optional, "R" (default) or "P"
    qlim = [-160.0, 160.0]           # optional joint limits

    [base]                           # optional world-from-frame-0 transform
    xyz = [0.0, 0.0, 0.0]
    rpy = [0.0, 0.0, 0.0]            # roll, pitch, yaw about fixed x, y, z: R = Rz(yaw) Ry(pitch) Rx(roll)

    [tool]                           # optional frame-n-from-tool transform, same keys as [base]

    [named_poses]                    # optional named joint vectors, in the file's units
    qz = [0, 0, 0, 0, 0, 0]

The same schema can be written in YAML (``.yaml``/``.yml``, read with ``yaml.safe_load``):
``assets/robots/puma560.yaml`` is the YAML twin of ``puma560.toml``. Files are parsed as plain data
(no code is ever evaluated, no pickle). Unknown keys, missing fields,
wrong lengths and non-finite numbers raise :class:`~kin.robot.RobotDefinitionError` naming the field.
"""

from __future__ import annotations

import functools
import importlib.resources
import json
import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from ._checks import excerpt
from .robot import DHRobot, RobotDefinitionError

FORMAT = "armtol-robot/1"
MAX_FILE_BYTES = 1 << 20
"""The largest robot file read (1 MiB; the bundled ones are about 2 kB)."""


def asset_dir() -> Path:
    """The bundled data folder: the package data ``kin/_assets`` of an installed armtol (found with
    :mod:`importlib.resources`), or the repository's top-level ``assets/`` in a source checkout or an
    editable install. It holds ``robots/*.toml|yaml`` and ``measurements/*.csv``."""
    installed = importlib.resources.files("kin") / "_assets"
    if installed.is_dir():
        return Path(str(installed))
    return Path(__file__).resolve().parent.parent / "assets"


ROBOT_DIR = asset_dir() / "robots"
"""Where the bundled robot files live."""

_PRESETS = {
    ("puma560", "modified"): "puma560.toml",
    ("puma560", "standard"): "puma560_standard.toml",
    ("stanford", "standard"): "stanford.toml",
    ("ur5", "standard"): "ur5.toml",
    ("planar2", "standard"): "planar2.toml",
}
_LENGTH = {"m": 1.0, "mm": 1e-3}
_ANGLE = {"rad": 1.0, "deg": math.pi / 180.0}
_TOP_KEYS = {"format", "name", "convention", "description", "units", "links", "base", "tool", "named_poses"}
_LINK_KEYS = {"alpha", "a", "theta", "d", "type", "qlim"}
_FRAME_KEYS = {"xyz", "rpy"}


def preset_names() -> list[str]:
    """Names accepted by :func:`load_robot` besides file paths."""
    return sorted({name for name, _ in _PRESETS})


def _reject_unknown(where: str, table: dict, allowed: set[str]) -> None:
    unknown = [k for k in table if k not in allowed]
    if unknown:
        shown = "[" + ", ".join(excerpt(k, 30) for k in unknown[:5]) + (f", +{len(unknown) - 5} more" if len(unknown) > 5 else "") + "]"
        raise RobotDefinitionError(f"{where}: unknown key(s) {shown}; allowed: {sorted(allowed)}")


def _number(where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise RobotDefinitionError(f"{where}: expected a number, got {excerpt(value)}")
    try:
        x = float(value)
    except OverflowError:  # an integer beyond the float range (YAML integers are unbounded)
        x = math.inf
    if not math.isfinite(x):
        raise RobotDefinitionError(f"{where}: must be finite, got {excerpt(value)}")
    return x


def _numbers(where: str, value: Any, length: int) -> list[float]:
    if not isinstance(value, list) or len(value) != length:
        raise RobotDefinitionError(f"{where}: expected a list of {length} numbers, got {excerpt(value)}")
    return [_number(f"{where}[{i}]", v) for i, v in enumerate(value)]


def _frame(where: str, table: Any, lu: float, au: float) -> np.ndarray:
    if not isinstance(table, dict):
        raise RobotDefinitionError(f"{where}: expected a table with xyz and/or rpy")
    _reject_unknown(where, table, _FRAME_KEYS)
    T = np.eye(4)
    T[:3, 3] = np.array(_numbers(f"{where}.xyz", table.get("xyz", [0, 0, 0]), 3)) * lu
    rpy = np.array(_numbers(f"{where}.rpy", table.get("rpy", [0, 0, 0]), 3)) * au
    from scipy.spatial.transform import Rotation

    T[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()
    return T


def robot_from_dict(data: dict, origin: str = "<dict>") -> DHRobot:
    """Build a robot from the parsed contents of a robot file (see the module docstring)."""
    if not isinstance(data, dict):
        raise RobotDefinitionError(f"{origin}: expected a table at top level")
    _reject_unknown(origin, data, _TOP_KEYS)
    fmt = data.get("format", FORMAT)
    if fmt != FORMAT:
        raise RobotDefinitionError(f"format: expected {excerpt(FORMAT)}, got {excerpt(fmt)}")
    for key in ("name", "convention", "units", "links"):
        if key not in data:
            raise RobotDefinitionError(f"{key}: missing (required in every robot file)")
    units = data["units"]
    if not isinstance(units, dict):
        raise RobotDefinitionError("units: expected a table with length and angle")
    _reject_unknown("units", units, {"length", "angle"})
    for key, table in (("length", _LENGTH), ("angle", _ANGLE)):
        if key not in units:
            raise RobotDefinitionError(f"units.{key}: missing; one of {sorted(table)}")
        if units[key] not in table:
            raise RobotDefinitionError(f"units.{key}: expected one of {sorted(table)}, got {excerpt(units[key])}")
    lu, au = _LENGTH[units["length"]], _ANGLE[units["angle"]]

    links = data["links"]
    if not isinstance(links, list) or not links:
        raise RobotDefinitionError("links: expected one [[links]] table per link (at least one)")
    cols: dict[str, list[float]] = {k: [] for k in ("alpha", "a", "theta", "d")}
    types, qlims = [], []
    for i, link in enumerate(links):
        where = f"links[{i}]"
        if not isinstance(link, dict):
            raise RobotDefinitionError(f"{where}: expected a table")
        _reject_unknown(where, link, _LINK_KEYS)
        for key, unit in (("alpha", au), ("a", lu), ("theta", au), ("d", lu)):
            if key not in link:
                raise RobotDefinitionError(f"{where}.{key}: missing")
            cols[key].append(_number(f"{where}.{key}", link[key]) * unit)
        jt = link.get("type", "R")
        if jt not in ("R", "P"):
            raise RobotDefinitionError(f"{where}.type: expected 'R' or 'P', got {excerpt(jt)}")
        types.append(jt)
        if "qlim" in link:
            unit = au if jt == "R" else lu
            qlims.append([v * unit for v in _numbers(f"{where}.qlim", link["qlim"], 2)])
        else:
            qlims.append(None)
    if all(q is None for q in qlims):
        qlim = None
    elif any(q is None for q in qlims):
        missing = [i for i, q in enumerate(qlims) if q is None]
        raise RobotDefinitionError(f"links[{missing[0]}].qlim: missing (give limits for every link or none)")
    else:
        qlim = np.array(qlims)

    q_unit = np.array([au if t == "R" else lu for t in types])
    poses = data.get("named_poses", {})
    if not isinstance(poses, dict):
        raise RobotDefinitionError("named_poses: expected a table of name = [values]")
    named = {k: np.array(_numbers(f"named_poses.{k}", v, len(links))) * q_unit for k, v in poses.items()}
    description = data.get("description", "")
    if not isinstance(description, str):
        raise RobotDefinitionError(f"description: expected a string, got {excerpt(description)}")
    return DHRobot(
        name=data["name"],
        convention=data["convention"],
        joint_types="".join(types),
        qlim=qlim,
        base=_frame("base", data["base"], lu, au) if "base" in data else None,
        tool=_frame("tool", data["tool"], lu, au) if "tool" in data else None,
        named_poses=named,
        description=description,
        **cols,
    )


def load_robot(path_or_name: str | Path, convention: str | None = None) -> DHRobot:
    """Load a robot file, or a bundled preset by name (see :func:`preset_names`).

    For a preset, ``convention`` picks the table (``puma560`` exists in ``"modified"``, the
    default, and ``"standard"``). For a file, a given ``convention`` must match the file's.
    Files are read as :func:`robot_from_bytes` reads them (at most :data:`MAX_FILE_BYTES`).
    """
    key = str(path_or_name)
    lower = key.lower()
    if lower in preset_names():
        conventions = [c for (n, c) in _PRESETS if n == lower]
        conv = convention or ("modified" if "modified" in conventions else conventions[0])
        if (lower, conv) not in _PRESETS:
            raise RobotDefinitionError(f"convention: preset {excerpt(lower)} exists in {conventions}, not {excerpt(conv)}")
        path = ROBOT_DIR / _PRESETS[(lower, conv)]
    else:
        path = Path(path_or_name)
        if not path.is_file() and not path.is_absolute() and path.parts[:1] == ("assets",):
            bundled = asset_dir().joinpath(*path.parts[1:])  # "assets/robots/x.toml" from any working folder
            path = bundled if bundled.is_file() else path
        if not path.is_file():
            raise RobotDefinitionError(
                f"robot: {excerpt(key)} is neither a preset ({', '.join(preset_names())}) nor a readable file"
            )
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise RobotDefinitionError(f"{path.name}: {size:,} bytes; a robot file has at most {MAX_FILE_BYTES:,}")
        with path.open("rb") as fh:
            data = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise RobotDefinitionError(f"robot: cannot read {path}: {exc.strerror or exc}") from exc
    robot = robot_from_bytes(data, path.name)
    if convention is not None and robot.convention != convention:
        raise RobotDefinitionError(f"convention: {path.name} is {excerpt(robot.convention)}, not {excerpt(convention)}")
    return robot


def robot_from_bytes(data: bytes, filename: str) -> DHRobot:
    """A robot from the bytes of a robot file, e.g. an upload: YAML if ``filename`` ends in ``.yaml`` or
    ``.yml``, TOML otherwise — exactly what :func:`load_robot` accepts from disk.

    Bounded whatever the input: at most :data:`MAX_FILE_BYTES`; YAML is read as plain data without
    anchors and aliases (``&x`` / ``*x``), so a small file cannot expand into a huge one (the
    "billion laughs"); error messages quote at most a short excerpt of a bad value. Every problem
    raises :class:`~kin.robot.RobotDefinitionError` (a ``ValueError``) naming the file and the field.
    """
    name = Path(str(filename)).name or "robot file"
    if not isinstance(data, bytes | bytearray | memoryview):
        raise RobotDefinitionError(f"{name}: expected the file's bytes, got {type(data).__name__}")
    if len(data) > MAX_FILE_BYTES:
        raise RobotDefinitionError(f"{name}: {len(data):,} bytes; a robot file has at most {MAX_FILE_BYTES:,}")
    try:
        text = bytes(data).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise RobotDefinitionError(f"{name}: not a UTF-8 text file") from exc
    if name.lower().endswith((".yaml", ".yml")):
        import yaml

        try:
            parsed = yaml.load(text, Loader=_plain_yaml_loader())  # noqa: S506 - a SafeLoader without aliases
        except yaml.YAMLError as exc:
            raise RobotDefinitionError(f"{name}: not valid YAML: {_short(exc)}") from None
        except (ValueError, RecursionError) as exc:  # e.g. an integer of 10^5 digits, nesting 10^5 deep
            raise RobotDefinitionError(f"{name}: not a robot file: {_short(exc)}") from None
    else:
        try:
            parsed = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            hint = "" if name.lower().endswith(".toml") else " (a YAML robot file must end in .yaml or .yml)"
            raise RobotDefinitionError(f"{name}: not valid TOML: {_short(exc)}{hint}") from None
        except RecursionError:
            raise RobotDefinitionError(f"{name}: not a robot file: nested too deeply") from None
    return robot_from_dict(parsed, origin=name)


@functools.cache
def _plain_yaml_loader():
    """``yaml.SafeLoader`` that refuses anchors and aliases: plain data, no tags, and no node shared
    (so nothing can expand beyond the size of the text)."""
    import yaml
    from yaml.composer import ComposerError

    class PlainLoader(yaml.SafeLoader):
        def compose_node(self, parent, index):
            event = self.peek_event()
            if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None) is not None:
                what = f"an alias (*{event.anchor})" if isinstance(event, yaml.AliasEvent) else f"an anchor (&{event.anchor})"
                raise ComposerError(None, None, f"found {what}: robot files may not use YAML anchors or aliases",
                                    event.start_mark)
            return super().compose_node(parent, index)

    return PlainLoader


def _short(exc: BaseException, limit: int = 300) -> str:
    text = str(exc)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def puma560(convention: str = "modified") -> DHRobot:
    """The PUMA 560: Craig's modified DH table (default) or Corke's standard DH table."""
    return load_robot("puma560", convention=convention)


def _clean(x: float) -> float:
    return float(round(float(x), 12)) + 0.0  # + 0.0 turns -0.0 into 0.0


def robot_to_dict(robot: DHRobot) -> dict:
    """The robot in the robot-file schema (mm and degrees): what :func:`robot_from_dict` reads."""
    lu, au = 1e3, 180.0 / math.pi
    data: dict = {"format": FORMAT, "name": robot.name, "convention": robot.convention}
    if robot.description:
        data["description"] = robot.description
    data["units"] = {"length": "mm", "angle": "deg"}
    links = []
    for i in range(robot.n):
        jt = robot.joint_types[i]
        link = {"alpha": _clean(robot.alpha[i] * au), "a": _clean(robot.a[i] * lu),
                "theta": _clean(robot.theta[i] * au), "d": _clean(robot.d[i] * lu), "type": jt}
        if robot.qlim is not None:
            u = au if jt == "R" else lu
            link["qlim"] = [_clean(robot.qlim[i, 0] * u), _clean(robot.qlim[i, 1] * u)]
        links.append(link)
    data["links"] = links
    from scipy.spatial.transform import Rotation

    for key in ("base", "tool"):
        T = getattr(robot, key)
        if not np.allclose(T, np.eye(4)):
            data[key] = {"xyz": [_clean(v) for v in T[:3, 3] * lu],
                         "rpy": [_clean(v) for v in Rotation.from_matrix(T[:3, :3]).as_euler("xyz") * au]}
    if robot.named_poses:
        q_unit = np.where(robot.is_revolute, au, lu)
        data["named_poses"] = {k: [_clean(x) for x in v * q_unit] for k, v in robot.named_poses.items()}
    return data


def _toml_value(v) -> str:
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(v)


def robot_to_toml(robot: DHRobot) -> str:
    """The robot as a TOML robot file (mm and degrees)."""
    data = robot_to_dict(robot)
    out = [f"{k} = {_toml_value(v)}" for k, v in data.items() if not isinstance(v, dict | list)]
    tables = {k: v for k, v in data.items() if isinstance(v, dict)}
    out += ["", "[units]"] + [f"{k} = {_toml_value(v)}" for k, v in tables.pop("units").items()]
    for link in data["links"]:
        out += ["", "[[links]]"] + [f"{k} = {_toml_value(v)}" for k, v in link.items()]
    for key, table in tables.items():
        out += ["", f"[{key}]"] + [f"{json.dumps(k)} = {_toml_value(v)}" for k, v in table.items()]
    return "\n".join(out) + "\n"


def robot_to_yaml(robot: DHRobot) -> str:
    """The robot as a YAML robot file (the same schema as the TOML one)."""
    import yaml

    return yaml.safe_dump(robot_to_dict(robot), sort_keys=False, allow_unicode=True)
