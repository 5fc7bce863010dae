"""What a viewer session shows, computed from its state with :mod:`kin` only (no viser here).

:class:`ViewState` is one session's settings (robot, joint values, tolerances, modes); :func:`compute`
turns it into a :class:`View`: the numbers of the readouts and the world-frame geometry of the
nominal arm, the exaggerated ghost, the ellipsoid, the Monte Carlo cloud and the worst-case box.
The viewer draws a ``View``; tests compare it with direct ``kin`` calls.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

import kin
from kin import propagation

from . import geometry

LAYERS = {  # key: (legend name, what it is)
    "nominal": "nominal arm",
    "ghost": "perturbed arm",
    "ellipsoid": "confidence ellipsoid",
    "box": "worst-case box",
    "cloud": "Monte Carlo cloud",
    "path": "path",
    "calibrated": "calibrated arm",
    "frames": "link frames",
    "workspace": "workspace map",
    "cube": "ISO 9283 cube",
}
AUTO_SMALLEST = 0.20
AUTO_LARGEST = 0.40
"""Auto exaggeration: the smallest visible overlay spans at least about ``AUTO_SMALLEST`` of the arm's
size (so it shows outside the housings it is centred in), unless that would make the largest
span more than ``AUTO_LARGEST``."""


NICE = (7.0, 5.0, 3.0, 2.0, 1.5, 1.0)


def nice_factor(x: float) -> float:
    """The largest 1, 1.5, 2, 3, 5 or 7 × 10^k not above ``x`` (at least 1): a factor that reads as a
    plain number and is never more than 1.5 times too small."""
    if not (x > 1.0) or not math.isfinite(x):
        return 1.0
    e = math.floor(math.log10(x))
    for m in NICE:
        if m * 10**e <= x * (1 + 1e-12):
            return m * 10**e
    return 10.0**e  # pragma: no cover


@dataclasses.dataclass
class ViewState:
    """One session's settings (SI inside; the GUI converts from mm and degrees).

    ``bounds`` is the ``(n, 4)`` table of ± tolerances (alpha, a, theta, d). ``draw_u`` and
    ``draw_z`` are one random draw (uniform on [−1, 1] and standard normal) made from ``draw_seed``:
    scaled by the bounds it gives the perturbed arm, so the same settings always show the same arm
    and changing a tolerance rescales it; "draw another" moves to the next seed.
    ``exaggeration`` is a fixed factor, or ``None`` for auto (see :func:`auto_exaggeration`).
    ``layers`` says which scene layers are visible (keys of :data:`LAYERS`).
    """

    robot: kin.DHRobot
    q: np.ndarray
    bounds: np.ndarray
    distribution: str = "uniform"
    k_sigma: float = 3.0
    mode: str = "accuracy"
    confidence: float = 0.95
    mc_samples: int = 0
    exaggeration: float | None = None
    draw_seed: int = 0
    layers: dict = dataclasses.field(default_factory=lambda: {k: k not in ("cloud", "frames", "workspace", "cube")
                                                              for k in LAYERS})
    draw_u: np.ndarray | None = None
    draw_z: np.ndarray | None = None

    @classmethod
    def default(cls, robot: kin.DHRobot, draw_seed: int = 0) -> ViewState:
        """The robot at its first named pose with the seed's tolerances (a, d 0.05 mm; α, θ 0.01°)."""
        tol = kin.Tolerances.from_mm_deg(a=0.05, d=0.05, alpha=0.01, theta=0.01)
        st = cls(robot=robot, q=robot.home_pose(), bounds=tol.as_array(robot.n), draw_seed=draw_seed)
        st.make_draw()
        return st

    def make_draw(self) -> None:
        """The perturbed arm of ``draw_seed``: the same seed, the same arm."""
        rng = np.random.default_rng(self.draw_seed)
        self.draw_u = rng.uniform(-1.0, 1.0, (self.robot.n, 4))
        self.draw_z = rng.standard_normal((self.robot.n, 4))

    def redraw(self) -> None:
        """Another perturbed arm: the next draw seed."""
        self.draw_seed += 1
        self.make_draw()

    def copy(self) -> ViewState:
        """A snapshot the worker can compute from while the GUI goes on changing the original."""
        return dataclasses.replace(self, q=self.q.copy(), bounds=self.bounds.copy(), layers=dict(self.layers))

    @property
    def tolerances(self) -> kin.Tolerances:
        """The tolerances in force for the current mode."""
        tol = kin.Tolerances.from_array(self.bounds)
        return tol if self.mode == "accuracy" else tol.repeatability(self.robot.joint_types)

    @property
    def delta(self) -> np.ndarray:
        """``(n, 4)`` deviations of the perturbed arm (within the current mode's tolerances)."""
        B = self.tolerances.as_array(self.robot.n)
        if self.distribution == "uniform":
            return self.draw_u * B
        return self.draw_z * kin.parameter_std(B, "normal", self.k_sigma)

    def set_robot(self, robot: kin.DHRobot) -> None:
        """Switch robot, keeping the per-kind tolerances of link 1 as the new all-links values."""
        per_kind = self.bounds[0] if self.bounds.size else np.zeros(4)
        self.robot = robot
        self.q = robot.home_pose()
        self.bounds = np.tile(per_kind, (robot.n, 1))
        self.make_draw()


@dataclasses.dataclass(frozen=True)
class ModeFigures:
    """First-order figures of one mode (SI)."""

    axis: np.ndarray
    global_error: float
    orientation: np.ndarray
    radii: np.ndarray
    axes: np.ndarray
    orientation_radii: np.ndarray


@dataclasses.dataclass(frozen=True)
class Calibrated:
    """The real (perturbed) arm driven with compensated commands, and its remaining uncertainty.

    ``radii``/``axes``: the position ellipsoid after calibration at the view's confidence: the
    identification uncertainty of the calibrated model plus the repeatability (joint-variable)
    errors that no calibration removes. ``None`` fields: the pose is out of the identified robot's reach.
    """

    q_cmd: np.ndarray | None
    skeleton: geometry.Skeleton | None
    error: np.ndarray | None
    radii: np.ndarray | None
    axes: np.ndarray | None
    stale: bool


@dataclasses.dataclass(frozen=True)
class View:
    """Everything a frame of the viewer shows (SI units, world frame)."""

    nominal: geometry.Skeleton
    ghost: geometry.Skeleton
    ghost_raw: geometry.Skeleton
    tool: np.ndarray
    accuracy: ModeFigures
    repeatability: ModeFigures
    current: ModeFigures
    ghost_error: np.ndarray
    cloud: np.ndarray | None
    mc: kin.MonteCarloResult | None
    exaggeration: float
    auto: bool
    confidence: float
    mode: str
    draw_seed: int
    calibrated: Calibrated | None
    seconds: float

    def readouts(self) -> dict:
        """The numbers a user copies: mm and degrees, both modes."""

        def mode(m: ModeFigures) -> dict:
            return {
                "e_x_mm": float(m.axis[0] * 1e3), "e_y_mm": float(m.axis[1] * 1e3), "e_z_mm": float(m.axis[2] * 1e3),
                "e_g_mm": float(m.global_error * 1e3),
                "orientation_deg": [float(v) for v in np.degrees(m.orientation)],
                "ellipsoid_semi_axes_mm": [float(v) for v in m.radii * 1e3],
                "orientation_ellipsoid_deg": [float(v) for v in np.degrees(m.orientation_radii)],
            }

        out = {
            "tool_position_mm": [float(v) for v in self.tool * 1e3],
            "confidence": self.confidence,
            "accuracy": mode(self.accuracy),
            "repeatability": mode(self.repeatability),
            "perturbed_arm_error_mm": [float(v) for v in self.ghost_error * 1e3],
            "perturbed_arm_draw": self.draw_seed,
            "exaggeration": self.exaggeration,
            "exaggeration_auto": self.auto,
        }
        if self.mc is not None:
            out["monte_carlo"] = {
                "samples": self.mc.n_samples,
                "mode": self.mode,
                "e_g_mm": float(self.mc.global_error * 1e3),
                "max_axis_mm": [float(v) for v in self.mc.axis_max * 1e3],
                "norm_95_mm": float(self.mc.quantile(0.95) * 1e3),
            }
        c = self.calibrated
        if c is not None and c.error is not None:
            out["calibrated"] = {"compensated_arm_error_mm": [float(v) for v in c.error * 1e3],
                                 "ellipsoid_semi_axes_mm": [float(v) for v in c.radii * 1e3]}
        return out


def _mode_figures(G: np.ndarray, robot, tol, state: ViewState) -> ModeFigures:
    """The figures of one mode from the pose's parameter Jacobian ``G`` (computed once per view)."""
    wc = propagation.worst_case_from_jacobian(G, tol.as_array(robot.n))
    cov = _covariance(G, robot, tol, state)
    ell = kin.ellipsoid(cov[:3, :3], state.confidence)
    ell_o = kin.ellipsoid(cov[3:, 3:], state.confidence)
    return ModeFigures(wc.axis, float(wc.global_error), wc.orientation, ell.radii, ell.axes, ell_o.radii)


def _covariance(G: np.ndarray, robot, tol, state: ViewState) -> np.ndarray:
    var = propagation.parameter_covariance(robot, tol, state.distribution, state.k_sigma)
    return propagation.covariance_from_jacobian(G, var)


def auto_exaggeration(reach: float, sizes) -> float:
    """The factor for overlays of extents ``sizes`` (m) on an arm of size ``reach`` (m): the smallest
    spans :data:`AUTO_SMALLEST` × ``reach`` unless the largest would pass :data:`AUTO_LARGEST` ×
    ``reach``; rounded down by :func:`nice_factor` (×1 when there is nothing to show)."""
    sizes = [float(s) for s in sizes if s is not None and s > 0 and math.isfinite(s)]
    if not sizes:
        return 1.0
    k = min(AUTO_SMALLEST * reach / min(sizes), AUTO_LARGEST * reach / max(sizes))
    return min(nice_factor(k), 1e6)


def _calibrated(state: ViewState, calib, repeat_cov) -> Calibrated:
    res, true = calib["result"], calib["true_delta"]
    stale = not np.array_equal(true, state.delta)
    try:
        q_cmd = kin.compensate(state.robot, res.delta, state.q, position_only=not calib.get("full_pose", False))
    except ValueError:
        return Calibrated(None, None, None, None, None, stale)
    raw = geometry.skeleton(state.robot, q_cmd, true)
    cov = res.pose_covariance(state.robot, q_cmd)[:3, :3] + repeat_cov
    ell = kin.ellipsoid(cov, state.confidence)
    return Calibrated(q_cmd, raw, raw.tool - geometry.skeleton(state.robot, state.q).tool, ell.radii, ell.axes, stale)


def compute(state: ViewState, calib: dict | None = None) -> View:
    """The view of a state: first-order figures of both modes, the ghost, an optional MC cloud and,
    with a calibration (``{"result", "true_delta", "full_pose"}``), the compensated arm."""
    t0 = time.perf_counter()
    robot, q = state.robot, state.q
    tol_all = kin.Tolerances.from_array(state.bounds)
    tol_rep = tol_all.repeatability(robot.joint_types)
    G = kin.param_jacobian(robot, q)
    acc = _mode_figures(G, robot, tol_all, state)
    rep = _mode_figures(G, robot, tol_rep, state)
    cur = acc if state.mode == "accuracy" else rep
    nominal = geometry.skeleton(robot, q)
    ghost_raw = geometry.skeleton(robot, q, state.delta)
    mc = None
    if state.mc_samples >= 2:
        mc = kin.monte_carlo(robot, q, state.tolerances, n_samples=int(state.mc_samples),
                             distribution=state.distribution, k_sigma=state.k_sigma, seed=state.draw_seed)
    cal = None
    if calib is not None:
        cal = _calibrated(state, calib, _covariance(G, robot, tol_rep, state)[:3, :3])
    lay = state.layers
    if state.exaggeration is None:
        sizes = []
        if lay.get("ellipsoid"):
            sizes.append(2 * cur.radii.max())
        if lay.get("box"):
            sizes.append(2 * cur.axis.max())
        if lay.get("cloud") and mc is not None:
            sizes.append(2 * np.abs(mc.errors[:, :3]).max())
        if lay.get("calibrated") and cal is not None and cal.radii is not None:
            sizes.append(2 * cal.radii.max())
        if not sizes:  # only arms shown: scale as if the box were
            sizes.append(2 * cur.axis.max())
        k = auto_exaggeration(geometry.robot_scale(robot), sizes)
    else:
        k = float(state.exaggeration)
    cloud = None if mc is None else (mc.errors[:, :3] * k).astype(np.float32)
    return View(
        nominal=nominal, ghost=geometry.exaggerate(ghost_raw, nominal, k), ghost_raw=ghost_raw, tool=nominal.tool,
        accuracy=acc, repeatability=rep, current=cur, ghost_error=ghost_raw.tool - nominal.tool,
        cloud=cloud, mc=mc, exaggeration=k, auto=state.exaggeration is None, confidence=state.confidence,
        mode=state.mode, draw_seed=state.draw_seed, calibrated=cal, seconds=time.perf_counter() - t0,
    )


def readout_markdown(view: View) -> str:
    """The readout panel: the three numbers of the picture, each with one line saying what it is,
    then the table of both modes (a person can select and copy it)."""
    r = view.readouts()
    a, p = r["accuracy"], r["repeatability"]
    cur = a if view.mode == "accuracy" else p
    conf = f"{view.confidence * 100:g} %"
    ghost = float(np.linalg.norm(r["perturbed_arm_error_mm"]))
    acc = view.mode == "accuracy"
    what = "the ± tolerances" if acc else "the joint-variable (encoder) tolerances alone"
    lines = [
        f"**{view.mode.capitalize()}**, drawn ×{view.exaggeration:g}{' (auto)' if view.auto else ''}:",
        "",
        f"- **Worst case e_g = {cur['e_g_mm']:.3f} mm** (eq. 11): the first-order upper bound, the box's "
        f"corner: the most any combination of {what} moves the tool, to first order; the box shows the "
        "per-axis bounds (eq. 10).",
        f"- **{conf} ellipsoid: {' / '.join(f'{v:.3f}' for v in cur['ellipsoid_semi_axes_mm'])} mm** "
        "semi-axes: " + (f"{conf} of arms built within the tolerances put the tool inside it." if acc else
                         f"{conf} of returns to this pose land inside it (encoder errors only)."),
        f"- **This draw (#{view.draw_seed}): {ghost:.3f} mm off**: the orange arm is one such "
        + ("arm." if acc else "set of joint errors."),
    ]
    c = view.current
    reach = np.sqrt(((c.axes * c.radii[None, :]) ** 2).sum(axis=1))  # the ellipsoid's half-width along x, y, z
    if np.any(reach > c.axis * (1 + 1e-9)):
        lines.append("- The ellipsoid reaches past the box: it treats the error as normal, and with few "
                     "parameters contributing its tails overstate what bounded (± Δ) errors can do; the box "
                     "is the hard first-order bound.")
    if "monte_carlo" in r:
        m = r["monte_carlo"]
        lines.append(f"- **Monte Carlo**, {m['samples']} arms ({m['mode']}): largest error {m['e_g_mm']:.3f} mm; "
                     f"95 % of arms within {m['norm_95_mm']:.3f} mm.")
    lines += [
        "",
        "| first order | accuracy | repeat. |",
        "|---|---:|---:|",
    ]

    def row(label, key, digits=4):
        return f"| {label} | {a[key]:.{digits}f} | {p[key]:.{digits}f} |"

    lines += [row("e_x [mm]", "e_x_mm"), row("e_y [mm]", "e_y_mm"), row("e_z [mm]", "e_z_mm"),
              row("**e_g [mm]**", "e_g_mm")]
    for label, key in (("ellipsoid semi-axis {} [mm]", "ellipsoid_semi_axes_mm"),):
        for i in range(3):
            lines.append(f"| {label.format(i + 1)} | {a[key][i]:.4f} | {p[key][i]:.4f} |")
    lines.append(f"| orientation x / y / z [deg] | {' / '.join(f'{v:.4f}' for v in a['orientation_deg'])} | "
                 f"{' / '.join(f'{v:.4f}' for v in p['orientation_deg'])} |")
    lines += ["", f"tool at ({', '.join(f'{v:.1f}' for v in r['tool_position_mm'])}) mm"]
    return "\n".join(lines)


def joint_limits_display(robot: kin.DHRobot) -> np.ndarray:
    """``(n, 2)`` slider limits in display units (±180° or ±1000 mm where the robot has none)."""
    if robot.qlim is not None:
        lim = robot.qlim.copy()
    else:
        lim = np.tile([-math.pi, math.pi], (robot.n, 1))
        lim[~robot.is_revolute] = [-1.0, 1.0]
    return np.where(robot.is_revolute[:, None], np.degrees(lim), lim * 1e3)
