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

from . import geometry

KINDS = ("alpha", "a", "theta", "d")


@dataclasses.dataclass
class ViewState:
    """One session's settings (SI inside; the GUI converts from mm and degrees).

    ``bounds`` is the ``(n, 4)`` table of ± tolerances (alpha, a, theta, d). ``draw_u`` and
    ``draw_z`` are one fixed random draw (uniform on [−1, 1] and standard normal) that, scaled by the
    bounds, gives the perturbed arm: changing a tolerance rescales the same arm instead of
    drawing a new one; "draw another" replaces them.
    """

    robot: kin.DHRobot
    q: np.ndarray
    bounds: np.ndarray
    distribution: str = "uniform"
    k_sigma: float = 3.0
    mode: str = "accuracy"
    confidence: float = 0.95
    mc_samples: int = 0
    exaggeration: float = 300.0
    seed: int = 0
    draw_u: np.ndarray | None = None
    draw_z: np.ndarray | None = None

    @classmethod
    def default(cls, robot: kin.DHRobot, seed: int = 0) -> ViewState:
        """The robot at its first named pose with the seed's tolerances (a, d 0.05 mm; α, θ 0.01°)."""
        q = next(iter(robot.named_poses.values())).copy() if robot.named_poses else np.zeros(robot.n)
        tol = kin.Tolerances.from_mm_deg(a=0.05, d=0.05, alpha=0.01, theta=0.01)
        st = cls(robot=robot, q=q, bounds=tol.as_array(robot.n), seed=seed)
        st.redraw()
        return st

    def redraw(self) -> None:
        """A new perturbed arm: a fresh draw of the deviations."""
        rng = np.random.default_rng(self.seed)
        self.seed += 1
        self.draw_u = rng.uniform(-1.0, 1.0, (self.robot.n, 4))
        self.draw_z = rng.standard_normal((self.robot.n, 4))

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
        self.q = next(iter(robot.named_poses.values())).copy() if robot.named_poses else np.zeros(robot.n)
        self.bounds = np.tile(per_kind, (robot.n, 1))
        self.redraw()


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
class View:
    """Everything a frame of the viewer shows (SI units, world frame)."""

    nominal: geometry.Skeleton
    ghost: geometry.Skeleton
    tool: np.ndarray
    accuracy: ModeFigures
    repeatability: ModeFigures
    current: ModeFigures
    ghost_error: np.ndarray
    cloud: np.ndarray | None
    mc: kin.MonteCarloResult | None
    exaggeration: float
    confidence: float
    mode: str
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
        }
        if self.mc is not None:
            out["monte_carlo"] = {
                "samples": self.mc.n_samples,
                "mode": self.mode,
                "e_g_mm": float(self.mc.global_error * 1e3),
                "max_axis_mm": [float(v) for v in self.mc.axis_max * 1e3],
                "norm_95_mm": float(self.mc.quantile(0.95) * 1e3),
            }
        return out


def _mode_figures(robot, q, tol, state: ViewState) -> ModeFigures:
    wc = kin.worst_case(robot, q, tol)
    cov = kin.covariance(robot, q, tol, state.distribution, state.k_sigma)
    ell = kin.ellipsoid(cov[:3, :3], state.confidence)
    ell_o = kin.ellipsoid(cov[3:, 3:], state.confidence)
    return ModeFigures(wc.axis, float(wc.global_error), wc.orientation, ell.radii, ell.axes, ell_o.radii)


def compute(state: ViewState) -> View:
    """The view of a state: first-order figures of both modes, the ghost, and an optional MC cloud."""
    t0 = time.perf_counter()
    robot, q = state.robot, state.q
    tol_all = kin.Tolerances.from_array(state.bounds)
    acc = _mode_figures(robot, q, tol_all, state)
    rep = _mode_figures(robot, q, tol_all.repeatability(robot.joint_types), state)
    nominal = geometry.skeleton(robot, q)
    delta = state.delta
    ghost_raw = geometry.skeleton(robot, q, delta)
    ghost = geometry.exaggerate(ghost_raw, nominal, state.exaggeration)
    mc = cloud = None
    if state.mc_samples >= 2:
        mc = kin.monte_carlo(robot, q, state.tolerances, n_samples=int(state.mc_samples),
                             distribution=state.distribution, k_sigma=state.k_sigma, seed=state.seed)
        cloud = (mc.errors[:, :3] * state.exaggeration).astype(np.float32)
    return View(
        nominal=nominal, ghost=ghost, tool=nominal.tool, accuracy=acc, repeatability=rep,
        current=acc if state.mode == "accuracy" else rep, ghost_error=ghost_raw.tool - nominal.tool,
        cloud=cloud, mc=mc, exaggeration=state.exaggeration, confidence=state.confidence, mode=state.mode,
        seconds=time.perf_counter() - t0,
    )


def readout_markdown(view: View) -> str:
    """The readout panel: a table a person can select and copy."""
    r = view.readouts()
    a, p = r["accuracy"], r["repeatability"]

    def row(label, key, digits=4):
        return f"| {label} | {a[key]:.{digits}f} | {p[key]:.{digits}f} |"

    lines = [
        "| first order | accuracy | repeat. |",
        "|---|---:|---:|",
        row("e_x [mm]", "e_x_mm"), row("e_y [mm]", "e_y_mm"), row("e_z [mm]", "e_z_mm"),
        row("**e_g [mm]**", "e_g_mm"),
        "| ellipsoid [mm] | " + " / ".join(f"{v:.4f}" for v in a["ellipsoid_semi_axes_mm"]) + " | "
        + " / ".join(f"{v:.4f}" for v in p["ellipsoid_semi_axes_mm"]) + " |",
        "| orientation [deg] | " + " / ".join(f"{v:.4f}" for v in a["orientation_deg"]) + " | "
        + " / ".join(f"{v:.4f}" for v in p["orientation_deg"]) + " |",
    ]
    if "monte_carlo" in r:
        m = r["monte_carlo"]
        lines += ["", f"Monte Carlo ({m['samples']} samples, {m['mode']}): e_g {m['e_g_mm']:.4f} mm, "
                      f"95 % of |e| below {m['norm_95_mm']:.4f} mm"]
    e = np.linalg.norm(r["perturbed_arm_error_mm"])
    lines += ["", f"tool at ({', '.join(f'{v:.1f}' for v in r['tool_position_mm'])}) mm; this perturbed arm "
                  f"is {e:.4f} mm off; ellipsoid at {view.confidence:.0%}; drawn ×{view.exaggeration:g}"]
    return "\n".join(lines)


def joint_display(robot: kin.DHRobot, q: np.ndarray) -> np.ndarray:
    """Joint values in display units: degrees (revolute), mm (prismatic)."""
    return np.where(robot.is_revolute, np.degrees(q), np.asarray(q) * 1e3)


def joint_from_display(robot: kin.DHRobot, values) -> np.ndarray:
    v = np.asarray(values, dtype=float)
    return np.where(robot.is_revolute, np.radians(v), v * 1e-3)


def joint_limits_display(robot: kin.DHRobot) -> np.ndarray:
    """``(n, 2)`` slider limits in display units (±180° or ±1000 mm where the robot has none)."""
    if robot.qlim is not None:
        lim = robot.qlim.copy()
    else:
        lim = np.tile([-math.pi, math.pi], (robot.n, 1))
        lim[~robot.is_revolute] = [-1.0, 1.0]
    return np.where(robot.is_revolute[:, None], np.degrees(lim), lim * 1e3)
