"""Designed experiments on a robot's DH tolerances, evaluated exactly with :mod:`kin`.

A factor is a group of DH parameters of one kind (Δa, Δd, Δα or Δθ) on all links or on chosen
links, with a low and a high level in mm or degrees. Levels are read one of two ways:

- ``levels="tolerance"``: ± bounds. Each run's response is the first-order worst-case global error
  e_g of the seed's eq. (11) (or e_g²) for those bounds — the question "which tolerance matters".
- ``levels="deviation"``: signed deviations applied to the table. Each run's response is the exact
  error of the perturbed robot — what the seed's Table 5 does (its α levels are −0.005° and
  +0.0025°, which cannot be tolerance bounds).

The response is taken at the tool or at the origin of link frame ``k``, at one pose or aggregated
along a path: ``"max"`` applies eq. (11) to the per-axis maxima over the path, ``"mean"`` averages
the per-pose e_g. All runs are evaluated in one batched call.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from pathlib import Path

import numpy as np

import kin
from kin._checks import count
from kin.tolerances import repeatability_mask

from .analysis import FactorialFit, fit
from .designs import add_center_points, check_design, decode, full_factorial

KINDS = kin.PARAM_NAMES
"""The DH parameter kinds a factor can vary, in the column order of every ``delta`` array."""
_COL = {k: i for i, k in enumerate(KINDS)}
RESPONSES = ("e_g", "e_g2")


@dataclasses.dataclass(frozen=True)
class Factor:
    """A tolerance group: DH parameters of one ``kind`` on ``links`` (1-based; ``None`` = all links).

    ``low``/``high`` are in mm for ``a``/``d`` and degrees for ``alpha``/``theta``.
    """

    name: str
    kind: str
    low: float
    high: float
    links: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name or ":" in self.name or self.name == "mean":
            raise ValueError(f"factor name: expected a non-empty name without ':', got {self.name!r}")
        if self.kind not in KINDS:
            raise ValueError(f"factor {self.name}: kind must be one of {KINDS}, got {self.kind!r}")
        for which in ("low", "high"):
            v = getattr(self, which)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ValueError(f"factor {self.name}: {which} must be a finite number, got {v!r}")
        if self.low == self.high:
            raise ValueError(f"factor {self.name}: low and high levels are equal ({self.low})")
        if self.links is not None:
            links = tuple(int(i) for i in self.links)
            if not links or len(set(links)) != len(links):
                raise ValueError(f"factor {self.name}: links must be distinct link numbers, got {self.links!r}")
            object.__setattr__(self, "links", links)

    @property
    def unit(self) -> str:
        return "mm" if self.kind in ("a", "d") else "deg"

    @property
    def to_si(self) -> float:
        return 1e-3 if self.unit == "mm" else math.pi / 180

    def label(self) -> str:
        where = "all links" if self.links is None else "link " + ",".join(map(str, self.links))
        return f"Δ{self.kind} [{self.unit}], {where}"


@dataclasses.dataclass(frozen=True, eq=False)
class ToleranceExperiment:
    """A run experiment: design, physical levels, responses and how they were obtained.

    Attributes:
        factors: the :class:`Factor` list (the design's columns, in order).
        design: ``(runs, k)`` coded levels.
        levels: ``(runs, k)`` physical levels (mm or degrees, per factor).
        y: ``(runs,)`` responses (mm, or mm² for ``"e_g2"``).
        response, levels_kind, mode, frame, aggregate: the choices made.
        q: the pose(s) evaluated, ``(n,)`` or ``(T, n)`` rad / m.
        robot: the robot.
    """

    factors: list[Factor]
    design: np.ndarray
    levels: np.ndarray
    y: np.ndarray
    response: str
    levels_kind: str
    mode: str
    frame: int | None
    aggregate: str
    q: np.ndarray
    robot: kin.DHRobot

    @property
    def names(self) -> list[str]:
        return [f.name for f in self.factors]

    @property
    def response_label(self) -> str:
        where = "the tool" if self.frame is None else f"link frame {self.frame}"
        unit = "mm²" if self.response == "e_g2" else "mm"
        how = "first-order worst case" if self.levels_kind == "tolerance" else "exact error"
        return f"{self.response} at {where} [{unit}] ({how}, {self.mode})"

    def fit(self, model: str = "interactions") -> FactorialFit:
        """The factorial fit; flagged deterministic (``kin`` evaluations carry no random error)."""
        return fit(self.design, self.y, self.names, model, deterministic=True)

    def rows(self) -> list[dict]:
        out = []
        for r in range(self.y.size):
            row = {"run": r + 1}
            for j, f in enumerate(self.factors):
                row[f"{f.name}_coded"] = float(self.design[r, j])
                row[f"{f.name}_{f.unit}"] = float(self.levels[r, j])
            row[self.response] = float(self.y[r])
            out.append(row)
        return out

    def to_csv(self, path: str | Path) -> Path:
        path = Path(path)
        rows = self.rows()
        with path.open("w", newline="", encoding="utf-8") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        return path


def _frame_robot(robot: kin.DHRobot, frame: int | None) -> kin.DHRobot:
    if frame is None:
        return robot
    k = count("frame", frame, 1, robot.n, what="a link frame number")  # None: the tool
    return kin.DHRobot(
        name=f"{robot.name}[1..{k}]", convention=robot.convention,
        alpha=robot.alpha[:k], a=robot.a[:k], theta=robot.theta[:k], d=robot.d[:k],
        joint_types=robot.joint_types[:k], base=robot.base,
    )


def _run_tables(robot: kin.DHRobot, factors: list[Factor], levels: np.ndarray) -> np.ndarray:
    """``(runs, n, 4)`` SI values of every run, from the physical factor levels."""
    V = np.zeros((levels.shape[0], robot.n, 4))
    owner: dict[tuple[int, int], str] = {}
    for j, f in enumerate(factors):
        links = range(1, robot.n + 1) if f.links is None else f.links
        for link in links:
            if not 1 <= link <= robot.n:
                raise ValueError(f"factor {f.name}: link {link} does not exist (the robot has {robot.n} links)")
            key = (link - 1, _COL[f.kind])
            if key in owner:
                raise ValueError(f"factors {owner[key]} and {f.name} both set Δ{f.kind} of link {link}")
            owner[key] = f.name
            V[:, link - 1, _COL[f.kind]] = levels[:, j] * f.to_si
    return V


def _global_error(e_axis: np.ndarray, aggregate: str) -> np.ndarray:
    """Eq. (11) from per-axis errors ``(runs, T, 3)`` (m), aggregated over the T poses."""
    if aggregate == "max":
        return np.sqrt((np.abs(e_axis).max(axis=1) ** 2).sum(-1))
    return np.sqrt((e_axis**2).sum(-1)).mean(axis=1)


def tolerance_experiment(
    robot: kin.DHRobot,
    q,
    factors: list[Factor],
    design=None,
    response: str = "e_g",
    frame: int | None = None,
    aggregate: str = "max",
    mode: str = "accuracy",
    levels: str = "tolerance",
    center_points: int = 0,
) -> ToleranceExperiment:
    """Run a designed experiment on the robot's tolerances (see the module docstring).

    ``design`` defaults to the 2^k full factorial (Yates order) with ``center_points`` centre runs.
    ``mode="repeatability"`` keeps only the joint-variable part of each run's tolerances.
    """
    factors = list(factors)
    if not factors:
        raise ValueError("factors: give at least one Factor")
    names = [f.name for f in factors]
    if len(set(names)) != len(names):
        raise ValueError(f"factors: duplicate names in {names}")
    if response not in RESPONSES:
        raise ValueError(f"response: expected one of {RESPONSES}, got {response!r}")
    if aggregate not in ("max", "mean"):
        raise ValueError(f"aggregate: expected 'max' or 'mean', got {aggregate!r}")
    if mode not in ("accuracy", "repeatability"):
        raise ValueError(f"mode: expected 'accuracy' or 'repeatability', got {mode!r}")
    if levels not in ("tolerance", "deviation"):
        raise ValueError(f"levels: expected 'tolerance' or 'deviation', got {levels!r}")
    if levels == "deviation" and mode != "accuracy":
        raise ValueError("mode='repeatability' applies to tolerance levels; deviations are applied as given")
    if levels == "tolerance":
        negative = [f.name for f in factors if min(f.low, f.high) < 0]
        if negative:
            raise ValueError(f"factors {negative}: tolerance levels are ± bounds and must be >= 0 "
                             "(use levels='deviation' for signed deviations)")
    D = full_factorial(len(factors)) if design is None else check_design(design)
    if D.shape[1] != len(factors):
        raise ValueError(f"design: has {D.shape[1]} columns for {len(factors)} factors")
    if center_points:
        D = add_center_points(D, center_points)
    phys = decode(D, [f.low for f in factors], [f.high for f in factors])
    q_arr = robot.check_q(q)
    rob = _frame_robot(robot, frame)
    qk = np.atleast_2d(q_arr)[:, : rob.n]
    V = _run_tables(rob, factors, phys)
    if levels == "deviation":
        nominal = kin.fkine(rob, qk)[:, :3, 3]
        e_axis = kin.fkine(rob, qk, V[:, None])[..., :3, 3] - nominal
    else:
        if mode == "repeatability":
            V = V * repeatability_mask(rob.joint_types)
        absG = np.abs(kin.param_jacobian(rob, qk)[:, :3])  # (T, 3, n, 4)
        e_axis = np.einsum("tinm,rnm->rti", absG, V)
    eg = _global_error(e_axis, aggregate) * 1e3  # mm
    y = eg**2 if response == "e_g2" else eg
    return ToleranceExperiment(
        factors=factors, design=D, levels=phys, y=y, response=response, levels_kind=levels, mode=mode,
        frame=frame, aggregate=aggregate, q=q_arr, robot=robot,
    )


# -- the seed's studies ------------------------------------------------------------------------------

SEED_TABLE5_Y = np.array([0.007938, 0.007938, 0.0020098, 0.0020098, 0.0020098, 0.0020098, 0.032258, 0.032258])
"""The seed's Table 5 responses as printed, in its row order (α alternates fastest, then a, then d)."""

SEED_NAMES = ["alpha", "a", "d"]
"""Factor order that puts the seed's Table 5 rows in Yates order (its eq. 13 labels X1 = α, X2 = a, X3 = d)."""


def seed_factors(links: tuple[int, ...] | None = (1,)) -> list[Factor]:
    """The seed's levels: α ∈ {−0.005°, +0.0025°}, a, d ∈ {0.063, 0.127} mm (signed deviations)."""
    return [
        Factor("alpha", "alpha", -0.005, 0.0025, links),
        Factor("a", "a", 0.063, 0.127, links),
        Factor("d", "d", 0.063, 0.127, links),
    ]


def seed_link1_study(robot: kin.DHRobot | None = None) -> ToleranceExperiment:
    """The seed's 2³ (§7): deviations on link 1's (α, a, d) of the PUMA 560 at the zero pose,
    response e_g² at link frame 1 (mm²). This reproduces Table 5 — with its one misprint corrected."""
    robot = robot or kin.puma560()
    return tolerance_experiment(robot, np.zeros(robot.n), seed_factors((1,)), response="e_g2",
                                frame=1, levels="deviation")


def seed_arm_study(robot: kin.DHRobot | None = None, q=None) -> ToleranceExperiment:
    """The same deviations on every link, response e_g² at the tool: what a user cares about."""
    robot = robot or kin.puma560()
    q = np.zeros(robot.n) if q is None else q
    return tolerance_experiment(robot, q, seed_factors(None), response="e_g2", levels="deviation")


def whole_arm_tolerance_study(robot: kin.DHRobot | None = None, q=None, mode: str = "accuracy") -> ToleranceExperiment:
    """2⁴ on the tolerance bounds of all links: Δa, Δd ∈ {0.063, 0.127} mm, Δα, Δθ ∈ {0.0025, 0.005}°;
    response the first-order e_g at the tool (mm), worst over ``q`` (default: the robot's named poses)."""
    robot = robot or kin.puma560()
    if q is None:
        q = np.array(list(robot.named_poses.values())) if robot.named_poses else robot.home_pose()[None]
    factors = [
        Factor("a", "a", 0.063, 0.127),
        Factor("d", "d", 0.063, 0.127),
        Factor("alpha", "alpha", 0.0025, 0.005),
        Factor("theta", "theta", 0.0025, 0.005),
    ]
    return tolerance_experiment(robot, q, factors, response="e_g", mode=mode, levels="tolerance")
