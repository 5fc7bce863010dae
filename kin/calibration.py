"""Geometric calibration and compensation: identify DH deviations from measurements and undo them.

The seed's title promises compensation; its survey names the two ways, both built here:

1. **Model-based**: identify the "true" table from measured tool positions (a laser tracker) or
   full poses at known joint angles (:func:`calibrate`, Levenberg–Marquardt with the analytic
   :func:`kin.param_jacobian`), then command the joints that make the *identified* robot reach the
   nominal targets (:func:`compensate`, numerical inverse kinematics).
2. **Mirror (trajectory) correction**: re-aim each target by the error measured between commanded
   and reached positions, and iterate (:func:`mirror_compensate`); it needs no model of the errors.

Identifiability is decided, not assumed: the weighted identification Jacobian stacked over the
poses is column-scaled and factorised with column-pivoted QR; parameters beyond its numerical rank
(redundant pairs such as the d offsets along the PUMA's parallel axes 2–3, or parameters that
position-only data cannot see) are reported with the parameters they are confounded with and are
held fixed at zero, not fitted to noise.

Units: SI (m, rad). Residuals are whitened by the measurement noise (``position_noise`` in m,
``orientation_noise`` in rad), so the fit is maximum likelihood for Gaussian noise and the reported
standard errors come from the residual covariance.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from pathlib import Path

import numpy as np

from ._checks import count
from ._checks import rng as make_rng
from .kinematics import fkine, jacobian, param_jacobian, pose_error
from .robot import PARAM_NAMES, DHRobot
from .tolerances import Tolerances

# -- measurements ------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Measurements:
    """Measured tool positions ``(m, 3)`` or poses ``(m, 4, 4)`` (world frame, m) at joint values ``q (m, n)``.

    ``true_delta`` is set for simulated data (the deviations that produced it).
    """

    q: np.ndarray
    measured: np.ndarray
    true_delta: np.ndarray | None = None

    @property
    def full_pose(self) -> bool:
        return self.measured.ndim == 3


MAX_START_OFFSET = 0.1
"""Identification starts from the nominal model (and its base and tool): measured positions may lie at
most this fraction of the arm's size (Σ|a| + Σ|d| + |tool|) from it on median, or they are refused."""


def _check_measurements(robot: DHRobot, q, measured, frames: tuple[str, ...] = ()) -> tuple[np.ndarray, np.ndarray]:
    q = robot.check_q(q)
    if q.ndim != 2:
        raise ValueError(f"q: expected shape (m, {robot.n}) (one row per measured pose), got {q.shape}")
    try:
        M = np.asarray(measured, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"measured: expected numbers, got {measured!r}") from exc
    if M.shape not in ((q.shape[0], 3), (q.shape[0], 4, 4)):
        raise ValueError(f"measured: expected ({q.shape[0]}, 3) positions or ({q.shape[0]}, 4, 4) poses "
                         f"to match q {q.shape}, got {M.shape}")
    bad = ~np.isfinite(M.reshape(M.shape[0], -1)).all(axis=1)
    if bad.any():
        raise ValueError(f"measured: rows {np.flatnonzero(bad)[:10].tolist()} contain NaN or inf; drop them first")
    P = M if M.ndim == 2 else M[:, :3, 3]
    nominal = fkine(robot, q)[:, :3, 3]
    scale = max(float(np.abs(robot.a).sum() + np.abs(robot.d).sum() + np.linalg.norm(robot.tool[:3, 3])), 0.05)
    typical = float(np.median(np.linalg.norm(P - nominal, axis=-1)))
    if typical > 100 * scale:
        raise ValueError(f"measured: positions are {typical:.3g} m from the model on median, about 1000x the "
                         "robot's size: were millimetres given as metres? (measured must be in metres)")
    if typical > MAX_START_OFFSET * scale:
        base = ("Estimating the base corrects the robot's base transform by a small amount, starting from the "
                "one given; it is not a registration from scratch. " if "base" in frames else "")
        raise ValueError(
            f"measured: positions are {typical * 1e3:.1f} mm from the model on median, more than "
            f"{MAX_START_OFFSET:.0%} of the arm's size ({MAX_START_OFFSET * scale * 1e3:.0f} mm): that is not a small "
            f"deviation. {base}Give the robot the base transform of the measuring frame (the robot file's [base] "
            "xyz/rpy, to within a few centimetres and degrees), and check the joint values and their units")
    return q, M


def simulate_measurements(
    robot: DHRobot,
    q,
    tol: Tolerances,
    position_noise: float = 1e-5,
    orientation_noise: float = 1e-5,
    full_pose: bool = False,
    seed: int | np.random.Generator | None = 0,
    true_delta=None,
) -> Measurements:
    """Measurements of a simulated real robot: nominal + unknown deviations drawn within ``tol``
    (uniform), plus Gaussian measurement noise (m, rad). Give ``true_delta`` to choose the robot."""
    from .propagation import sample_deviations

    q = robot.check_q(q)
    rng = make_rng(seed)
    delta = sample_deviations(robot, tol, 1, "uniform", rng)[0] if true_delta is None else np.asarray(true_delta)
    T = fkine(robot, q, delta)
    if full_pose:
        from scipy.spatial.transform import Rotation

        noisy = T.copy()
        noisy[..., :3, 3] += rng.normal(0.0, position_noise, T.shape[:-2] + (3,))
        w = rng.normal(0.0, orientation_noise, T.shape[:-2] + (3,))
        noisy[..., :3, :3] = Rotation.from_rotvec(w.reshape(-1, 3)).as_matrix().reshape(w.shape + (3,)) @ T[..., :3, :3]
        return Measurements(q, noisy, delta)
    return Measurements(q, T[..., :3, 3] + rng.normal(0.0, position_noise, T.shape[:-2] + (3,)), delta)


MAX_MEASUREMENT_BYTES = 64 << 20
"""The largest measurement CSV read (64 MiB, some 500 000 rows)."""


def load_measurements(path: str | Path, robot: DHRobot) -> Measurements:
    """Read a measurement CSV.

    Columns (header required, any order): ``q1 .. qn`` joint values in degrees (revolute) or mm
    (prismatic); ``x_mm, y_mm, z_mm`` the measured tool position in the world frame; optionally
    ``rx_deg, ry_deg, rz_deg``, the measured tool orientation as a rotation vector in degrees
    (world frame), which makes it full-pose data. :func:`save_measurements` writes such a file;
    ``assets/measurements/puma560_tracker.csv`` is an example (a relative ``assets/...`` path is
    also found among the installed package data, see :func:`kin.robotfile.asset_dir`).
    """
    path = Path(path)
    if not path.exists() and not path.is_absolute() and path.parts[:1] == ("assets",):
        from .robotfile import asset_dir

        bundled = asset_dir().joinpath(*path.parts[1:])
        path = bundled if bundled.is_file() else path
    if not path.is_file():
        raise ValueError(f"{path}: not a readable measurement file")
    if path.stat().st_size > MAX_MEASUREMENT_BYTES:
        raise ValueError(f"{path}: {path.stat().st_size:,} bytes; a measurement file has at most {MAX_MEASUREMENT_BYTES:,}")
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise ValueError(f"{path}: cannot read measurements ({exc})") from None
    if not rows:
        raise ValueError(f"{path}: no measurement rows")
    need = [f"q{i + 1}" for i in range(robot.n)] + ["x_mm", "y_mm", "z_mm"]
    missing = [c for c in need if c not in rows[0]]
    if missing:
        raise ValueError(f"{path}: missing column(s) {missing}; expected {need} (+ rx_deg, ry_deg, rz_deg)")
    has_rot = all(c in rows[0] for c in ("rx_deg", "ry_deg", "rz_deg"))

    def num(row, c, i):
        try:
            return float(row[c])
        except (TypeError, ValueError):
            raise ValueError(f"{path}: row {i + 2}, column {c}: not a number: {row[c]!r}") from None

    raw_q = np.array([[num(r, f"q{j + 1}", i) for j in range(robot.n)] for i, r in enumerate(rows)])
    q = robot.from_display(raw_q, f"{path}: columns q1..q{robot.n}")
    P = np.array([[num(r, c, i) for c in ("x_mm", "y_mm", "z_mm")] for i, r in enumerate(rows)]) * 1e-3
    if not has_rot:
        return Measurements(q, P)
    from scipy.spatial.transform import Rotation

    W = np.radians([[num(r, c, i) for c in ("rx_deg", "ry_deg", "rz_deg")] for i, r in enumerate(rows)])
    T = np.tile(np.eye(4), (len(rows), 1, 1))
    T[:, :3, :3] = Rotation.from_rotvec(W).as_matrix()
    T[:, :3, 3] = P
    return Measurements(q, T)


def random_poses(robot: DHRobot, m: int, seed: int | np.random.Generator | None = 0, margin: float = 0.1) -> np.ndarray:
    """``(m, n)`` joint vectors drawn uniformly inside the joint limits (±π where there are none, and at
    most ±π), leaving ``margin`` of each range free at both ends."""
    m = count("m", m)
    rng = make_rng(seed)
    lim = robot.qlim if robot.qlim is not None else np.tile([-np.pi, np.pi], (robot.n, 1))
    lo, hi = np.maximum(lim[:, 0], -np.pi), np.minimum(lim[:, 1], np.pi)
    return rng.uniform(lo + margin * (hi - lo), hi - margin * (hi - lo), (m, robot.n))


def save_measurements(path: str | Path, robot: DHRobot, data: Measurements) -> Path:
    """Write measurements in the CSV format of :func:`load_measurements`."""
    path = Path(path)
    qd = robot.to_display(data.q)
    P = (data.measured[:, :3, 3] if data.full_pose else data.measured) * 1e3
    head = [f"q{i + 1}" for i in range(robot.n)] + ["x_mm", "y_mm", "z_mm"]
    if data.full_pose:
        from scipy.spatial.transform import Rotation

        W = np.degrees(Rotation.from_matrix(data.measured[:, :3, :3]).as_rotvec())
        head += ["rx_deg", "ry_deg", "rz_deg"]
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(head)
        for i in range(data.q.shape[0]):
            row = list(qd[i]) + list(P[i]) + (list(W[i]) if data.full_pose else [])
            w.writerow([f"{v:.12g}" for v in row])
    return path


# -- identification ----------------------------------------------------------------------------------


FRAMES = ("base", "tool")
_TWIST = ("x", "y", "z", "rx", "ry", "rz")


def parameter_names(robot: DHRobot, frames: tuple[str, ...] = ()) -> list[str]:
    """``alpha1, a1, theta1, d1, alpha2, ...`` in the order of ``delta.ravel()``, then
    ``base_x .. base_rz`` and ``tool_x .. tool_rz`` for the frames estimated.

    For modified DH, ``alpha{i}`` and ``a{i}`` are row i's alpha_{i-1} and a_{i-1}.
    """
    return [f"{k}{i + 1}" for i in range(robot.n) for k in PARAM_NAMES] + [f"{f}_{c}" for f in frames for c in _TWIST]


def parameter_unit(name: str) -> tuple[str, float]:
    """Display unit of a parameter named by :func:`parameter_names` and its factor from SI:
    ``("deg", 180/π)`` for alpha, theta and frame rotations, ``("mm", 1000)`` for a, d and frame shifts."""
    angle = name.startswith(("alpha", "theta")) or name.endswith(("_rx", "_ry", "_rz"))
    return ("deg", 180.0 / math.pi) if angle else ("mm", 1e3)


def _check_frames(frames) -> tuple[str, ...]:
    frames = tuple(frames)
    bad = [f for f in frames if f not in FRAMES] + (["duplicate"] if len(set(frames)) != len(frames) else [])
    if bad:
        raise ValueError(f"frames: expected a subset of {FRAMES}, got {frames!r}")
    return tuple(f for f in FRAMES if f in frames)


def twist_transform(tw) -> np.ndarray:
    """``[R(ω), v; 0, 1]`` of a 6-vector ``(v, ω)`` (m, rotation vector in rad)."""
    from scipy.spatial.transform import Rotation

    tw = np.asarray(tw, dtype=float)
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(tw[3:]).as_matrix()
    T[:3, 3] = tw[:3]
    return T


def _with_frames(robot: DHRobot, frames: tuple[str, ...], tw: np.ndarray) -> DHRobot:
    """The robot with its base moved by ``E(b)`` (world frame) and its tool by ``E(t)`` (tool frame)."""
    if not frames:
        return robot
    changes = {}
    for i, f in enumerate(frames):
        E = twist_transform(tw[6 * i : 6 * i + 6])
        changes[f] = E @ robot.base if f == "base" else robot.tool @ E
    return robot.replace(**changes)


def _pose_derivatives(robot: DHRobot, q, delta, frames: tuple[str, ...]) -> np.ndarray:
    """``(m, 6, 4n + 6·len(frames))``: d(tool position, rotation)/d(DH deviations, frame twists)."""
    G = param_jacobian(robot, q, delta)
    G = G.reshape(G.shape[:-2] + (-1,))
    if not frames:
        return G
    T = fkine(robot, q, delta)
    p, R = T[..., :3, 3], T[..., :3, :3]
    m = G.shape[0]
    cols = [G]
    for f in frames:
        F = np.zeros((m, 6, 6))
        if f == "base":  # world-frame twist: p -> R(w) p + v
            F[:, :3, :3] = np.eye(3)
            F[:, 0, 4], F[:, 0, 5] = p[:, 2], -p[:, 1]
            F[:, 1, 3], F[:, 1, 5] = -p[:, 2], p[:, 0]
            F[:, 2, 3], F[:, 2, 4] = p[:, 1], -p[:, 0]
            F[:, 3:, 3:] = np.eye(3)
        else:  # tool-frame twist: the tool point moves along the tool axes, turns about them
            F[:, :3, :3] = R
            F[:, 3:, 3:] = R
        cols.append(F)
    return np.concatenate(cols, axis=-1)


def identification_jacobian(robot: DHRobot, q, full_pose: bool, delta=None,
                            position_noise: float = 1e-5, orientation_noise: float = 1e-5,
                            frames: tuple[str, ...] = ()) -> np.ndarray:
    """Whitened ``(m·k, P)`` derivative of the measured quantities w.r.t. the parameters.

    P = 4n DH deviations (+ 6 per estimated base/tool frame); k = 3 rows per pose for positions,
    6 for full poses (position / ``position_noise``, rotation / ``orientation_noise``).
    """
    G = _pose_derivatives(robot, np.atleast_2d(q), delta, _check_frames(frames))
    if not full_pose:
        return (G[:, :3] / position_noise).reshape(-1, G.shape[-1])
    w = np.array([1 / position_noise] * 3 + [1 / orientation_noise] * 3)
    return (G * w[:, None]).reshape(-1, G.shape[-1])


@dataclasses.dataclass(frozen=True)
class Identifiability:
    """Which parameters a pose set can identify.

    Attributes:
        identifiable: ``(n, 4)`` bool (the DH parameters; see :attr:`parameters` for frame ones).
        parameters: name -> identifiable, for every parameter including base/tool twists.
        rank: numerical rank of the column-scaled identification Jacobian.
        singular_values: of the column-scaled Jacobian restricted to the identifiable columns.
        condition_number: σ_max / σ_min of that matrix.
        observability: ``O1 = (σ_1···σ_L)^{1/L} / √m`` (Borm & Menq 1991), with ``O2 = σ_L/σ_1``,
            ``O3 = σ_L``, ``O4 = σ_L²/σ_1`` (Nahvi & Hollerbach 1996) in :attr:`indices`.
        confounded: for each parameter held fixed, the identifiable parameters it is confounded
            with and the coefficients: its effect equals ``Σ c_j · (effect of j)``.
    """

    identifiable: np.ndarray
    parameters: dict
    rank: int
    singular_values: np.ndarray
    condition_number: float
    observability: float
    indices: dict
    confounded: dict
    names: list

    def report(self) -> str:
        n_par = len(self.parameters)
        what = "DH parameters" if n_par == self.identifiable.size else "parameters (DH and frame twists)"
        lines = [f"identifiable: {self.rank} of {n_par} {what}; condition number "
                 f"{self.condition_number:.3g}; observability O1 = {self.observability:.4g}"]
        for name, partners in self.confounded.items():
            if partners:
                u, k = parameter_unit(name)
                terms = []
                for p, c in partners:
                    up, kp = parameter_unit(p)
                    v = c * kp / k  # display units of p per display unit of the fixed parameter
                    sign = ("-" if v < 0 else "") if not terms else (" - " if v < 0 else " + ")
                    terms.append(f"{sign}{abs(v):.3g} {up} of {p}")
                lines.append(f"  held fixed: {name}  (1 {u} of {name} acts like {''.join(terms)})")
            else:
                lines.append(f"  held fixed: {name}  (no effect on these measurements)")
        return "\n".join(lines)


def identifiability(robot: DHRobot, q, full_pose: bool = False, delta=None, rtol: float = 1e-6,
                    position_noise: float = 1e-5, orientation_noise: float = 1e-5,
                    frames: tuple[str, ...] = ()) -> Identifiability:
    """Rank analysis of the identification Jacobian of a pose set (see the module docstring).

    ``frames`` adds the base and/or tool transform (6 twist parameters each) to the DH deviations.
    """
    q = robot.check_q(q)
    frames = _check_frames(frames)
    J = identification_jacobian(robot, np.atleast_2d(q), full_pose, delta, position_noise, orientation_noise,
                                frames)
    m = np.atleast_2d(q).shape[0]
    norms = np.linalg.norm(J, axis=0)
    alive = norms > rtol * norms.max()
    Js = np.zeros_like(J)
    Js[:, alive] = J[:, alive] / norms[alive]
    from scipy import linalg

    _, R, piv = linalg.qr(Js, mode="economic", pivoting=True)
    diag = np.abs(np.diag(R))
    rank = int((diag > rtol * max(diag[0], 1e-300)).sum())
    keep = np.sort(piv[:rank])
    drop = np.sort(piv[rank:])
    ident = np.zeros(J.shape[1], dtype=bool)
    ident[keep] = True
    names = parameter_names(robot, frames)
    confounded = {}
    for j in drop:
        if not alive[j]:
            confounded[names[j]] = []
            continue
        c, *_ = np.linalg.lstsq(J[:, keep], J[:, j], rcond=None)
        big = np.flatnonzero(np.abs(c) * norms[keep] > 1e-3 * norms[j])
        order = big[np.argsort(-np.abs(c[big] * norms[keep][big]))]
        confounded[names[j]] = [(names[keep[i]], float(c[i])) for i in order[:6]]
    s = np.linalg.svd(Js[:, keep], compute_uv=False)
    L = s.size
    o1 = float(np.exp(np.mean(np.log(s))) / math.sqrt(m)) if L else 0.0
    indices = {"O1": o1, "O2": float(s[-1] / s[0]) if L else 0.0, "O3": float(s[-1]) if L else 0.0,
               "O4": float(s[-1] ** 2 / s[0]) if L else 0.0}
    return Identifiability(
        identifiable=ident[: 4 * robot.n].reshape(robot.n, 4), parameters=dict(zip(names, ident.tolist(), strict=True)),
        rank=rank, singular_values=s,
        condition_number=float(s[0] / s[-1]) if L else math.inf, observability=o1, indices=indices,
        confounded=confounded, names=names,
    )


@dataclasses.dataclass(frozen=True)
class CalibrationResult:
    """The outcome of :func:`calibrate`.

    Attributes:
        delta: ``(n, 4)`` identified deviations (alpha, a, theta, d), SI; zero where held fixed.
        identifiable: ``(n, 4)`` bool: which were estimated.
        std_errors: ``(n, 4)`` standard errors from the residual covariance (NaN where fixed).
        frames: the base/tool frames estimated; ``frame_twists`` their ``(6,)`` twists
            ``(v, ω)`` (m, rad), ``frame_std_errors`` their standard errors (NaN where fixed).
        covariance: covariance of the parameter vector ``[delta.ravel(), twists...]`` (zero
            rows/columns where fixed).
        identifiability: the :class:`Identifiability` of the pose set.
        residual_before, residual_after: ``(m,)`` position residual norms at the nominal and the
            identified model (m).
        rotation_before, rotation_after: ``(m,)`` rotation residual norms (rad), full-pose data only.
        sigma: √(RSS/ν) of the whitened residuals: ≈ 1 when the noise levels given were right.
        success, message, nfev: from scipy.optimize.least_squares.
    """

    delta: np.ndarray
    identifiable: np.ndarray
    std_errors: np.ndarray
    frames: tuple
    frame_twists: dict
    frame_std_errors: dict
    covariance: np.ndarray
    identifiability: Identifiability
    residual_before: np.ndarray
    residual_after: np.ndarray
    rotation_before: np.ndarray | None
    rotation_after: np.ndarray | None
    sigma: float
    success: bool
    message: str
    nfev: int

    def _twist_vector(self) -> np.ndarray:
        return np.concatenate([self.frame_twists[f] for f in self.frames]) if self.frames else np.zeros(0)

    def robot(self, nominal: DHRobot) -> DHRobot:
        """The identified robot: the nominal table plus :attr:`delta`, with the identified base/tool."""
        return _with_frames(nominal, self.frames, self._twist_vector()).perturbed(self.delta)

    def pose_covariance(self, robot: DHRobot, q) -> np.ndarray:
        """``(..., 6, 6)`` covariance of the calibrated model's tool pose at ``q`` (first order)."""
        framed = _with_frames(robot, self.frames, self._twist_vector())
        G = _pose_derivatives(framed, np.atleast_2d(q), self.delta, self.frames)
        C = G @ self.covariance @ np.swapaxes(G, -1, -2)
        return C.reshape(np.shape(q)[:-1] + (6, 6))

    def summary(self) -> str:
        rb, ra = self.residual_before * 1e3, self.residual_after * 1e3
        n_id = sum(self.identifiability.parameters.values())
        lines = [
            f"calibration: {rb.size} poses, {n_id} parameters identified "
            f"({'converged' if self.success else 'NOT converged'}: {self.message}); sigma = {self.sigma:.3g}",
            f"position residual [mm]  before: rms {np.sqrt(np.mean(rb**2)):.4f}, max {rb.max():.4f}   "
            f"after: rms {np.sqrt(np.mean(ra**2)):.4f}, max {ra.max():.4f}",
            self.identifiability.report(),
        ]
        for f in self.frames:
            tw = self.frame_twists[f]
            lines.append(f"{f}: shift ({', '.join(f'{v * 1e3:+.4f}' for v in tw[:3])}) mm, turn "
                         f"({', '.join(f'{np.degrees(v):+.5f}' for v in tw[3:])}) deg")
        return "\n".join(lines)


def _residuals(robot, q, M, full_pose, delta, wp, wo):
    T = fkine(robot, q, delta)
    if not full_pose:
        return ((M - T[:, :3, 3]) * wp).ravel()
    e = pose_error(M, T)
    return np.concatenate([e[:, :3] * wp, e[:, 3:] * wo], axis=1).ravel()


def calibrate(
    robot: DHRobot,
    q,
    measured,
    position_noise: float = 1e-5,
    orientation_noise: float = 1e-5,
    fixed=None,
    frames: tuple[str, ...] = (),
    rtol: float = 1e-6,
    method: str = "lm",
) -> CalibrationResult:
    """Identify the DH deviations that best explain ``measured`` at joint values ``q``.

    Args:
        robot: the nominal robot.
        q: ``(m, n)`` joint values of the measured poses (rad / m).
        measured: ``(m, 3)`` tool positions (m) or ``(m, 4, 4)`` tool poses, world frame.
        position_noise, orientation_noise: measurement standard deviations (m, rad); they weight
            position against orientation and scale the standard errors.
        fixed: optional ``(n, 4)`` bool of DH parameters to hold at zero in addition to those the
            rank analysis finds unidentifiable.
        frames: also estimate the ``"base"`` (where the tracker sees the robot) and/or ``"tool"``
            transform, 6 twist parameters each; redundancies with the DH parameters are found by
            the same rank analysis.
        rtol: relative singular-value threshold of the rank analysis.
        method: ``"lm"`` (Levenberg–Marquardt) or ``"trf"`` (trust region), scipy's least_squares.
    """
    if not (position_noise > 0 and orientation_noise > 0):
        raise ValueError("position_noise and orientation_noise: expected positive standard deviations (m, rad)")
    if method not in ("lm", "trf"):
        raise ValueError(f"method: expected 'lm' or 'trf', got {method!r}")
    frames = _check_frames(frames)
    q, M = _check_measurements(robot, q, measured, frames)
    full = M.ndim == 3
    k = 6 if full else 3
    n_dh = 4 * robot.n
    n_par = n_dh + 6 * len(frames)
    ident = identifiability(robot, q, full, None, rtol, position_noise, orientation_noise, frames)
    free = np.array(list(ident.parameters.values()), dtype=bool)
    if fixed is not None:
        fx = np.asarray(fixed, dtype=bool)
        if fx.shape != (robot.n, 4):
            raise ValueError(f"fixed: expected an ({robot.n}, 4) bool array, got {fx.shape}")
        free[:n_dh] &= ~fx.ravel()
    p = int(free.sum())
    if q.shape[0] * k <= p:
        raise ValueError(f"q: {q.shape[0]} poses give {q.shape[0] * k} equations for {p} identifiable "
                         "parameters; measure more poses")
    wp, wo = 1.0 / position_noise, 1.0 / orientation_noise

    def unpack(x):
        v = np.zeros(n_par)
        v[free] = x
        return v[:n_dh].reshape(robot.n, 4), _with_frames(robot, frames, v[n_dh:])

    def fun(x):
        delta, framed = unpack(x)
        return _residuals(framed, q, M, full, delta, wp, wo)

    def jac(x):
        delta, framed = unpack(x)
        return -identification_jacobian(framed, q, full, delta, position_noise, orientation_noise, frames)[:, free]

    from scipy import optimize

    r0 = fun(np.zeros(p))
    res = optimize.least_squares(fun, np.zeros(p), jac=jac, method=method, x_scale="jac", xtol=1e-15,
                                 ftol=1e-15, gtol=1e-15, max_nfev=200)
    v = np.zeros(n_par)
    v[free] = res.x
    sigma = math.sqrt(float(res.fun @ res.fun) / (r0.size - p))
    J = jac(res.x)
    cov_full = np.zeros((n_par, n_par))
    se = np.full(n_par, np.nan)
    try:
        cov = sigma**2 * np.linalg.inv(J.T @ J)
        se[free] = np.sqrt(np.clip(np.diag(cov), 0, None))
        cov_full[np.ix_(free, free)] = cov
    except np.linalg.LinAlgError:
        pass

    def norms(r):
        r = r.reshape(q.shape[0], k)
        pos = np.linalg.norm(r[:, :3], axis=1) / wp
        rot = np.linalg.norm(r[:, 3:], axis=1) / wo if full else None
        return pos, rot

    pb, ob = norms(r0)
    pa, oa = norms(res.fun)
    twists = {f: v[n_dh + 6 * i : n_dh + 6 * i + 6] for i, f in enumerate(frames)}
    twist_se = {f: se[n_dh + 6 * i : n_dh + 6 * i + 6] for i, f in enumerate(frames)}
    return CalibrationResult(
        delta=v[:n_dh].reshape(robot.n, 4), identifiable=free[:n_dh].reshape(robot.n, 4),
        std_errors=se[:n_dh].reshape(robot.n, 4), frames=frames, frame_twists=twists, frame_std_errors=twist_se,
        covariance=cov_full, identifiability=ident, residual_before=pb, residual_after=pa, rotation_before=ob,
        rotation_after=oa, sigma=sigma, success=bool(res.success), message=str(res.message), nfev=int(res.nfev),
    )


def expected_estimate(ident: Identifiability, robot: DHRobot, q, true_delta, full_pose: bool,
                      position_noise: float = 1e-5, orientation_noise: float = 1e-5) -> np.ndarray:
    """What a (noise-free, first-order) calibration should return for ``true_delta``: the
    identifiable parameters absorb the effect of the fixed ones they are confounded with."""
    J = identification_jacobian(robot, q, full_pose, None, position_noise, orientation_noise)
    keep = ident.identifiable.ravel()
    t = np.asarray(true_delta).ravel()
    c, *_ = np.linalg.lstsq(J[:, keep], J @ t, rcond=None)
    out = np.zeros_like(t)
    out[keep] = c
    return out.reshape(robot.n, 4)


# -- pose selection ----------------------------------------------------------------------------------


def select_poses(robot: DHRobot, candidates, k: int, full_pose: bool = False, exchange_passes: int = 2,
                 position_noise: float = 1e-5, orientation_noise: float = 1e-5) -> np.ndarray:
    """Indices of ``k`` candidate poses that maximise the observability of the identifiable parameters.

    D-optimal greedy selection (maximising log det JᵀJ, which maximises O1) followed by exchange
    passes that swap a chosen pose for a better candidate while that improves the criterion.
    """
    k = count("k", k)
    C = robot.check_q(candidates)
    if C.ndim != 2 or C.shape[0] < k:
        raise ValueError(f"candidates: need at least k = {k} poses, got {C.shape}")
    ident = identifiability(robot, C, full_pose, None, 1e-6, position_noise, orientation_noise)
    keep = ident.identifiable.ravel()
    rows = 6 if full_pose else 3
    J = identification_jacobian(robot, C, full_pose, None, position_noise, orientation_noise)[:, keep]
    J = J / np.linalg.norm(J, axis=0)
    J = J.reshape(C.shape[0], rows, -1)
    p = J.shape[-1]
    eps = 1e-9 * np.trace(np.einsum("mri,mrj->ij", J, J)) / p

    def logdet(idx):
        A = np.einsum("mri,mrj->ij", J[idx], J[idx]) + eps * np.eye(p)
        return np.linalg.slogdet(A)[1]

    chosen: list[int] = []
    A = eps * np.eye(p)
    for _ in range(k):
        Ainv = np.linalg.inv(A)
        S = np.einsum("mri,ij,msj->mrs", J, Ainv, J)
        gain = np.linalg.slogdet(np.eye(rows) + S)[1]
        gain[chosen] = -np.inf
        best = int(np.argmax(gain))
        chosen.append(best)
        A = A + J[best].T @ J[best]
    current = logdet(chosen)
    for _ in range(exchange_passes):
        improved = False
        for pos in range(k):
            for cand in np.argsort(-np.linalg.norm(J.reshape(C.shape[0], -1), axis=1))[: 4 * k]:
                if cand in chosen:
                    continue
                trial = chosen.copy()
                trial[pos] = int(cand)
                v = logdet(trial)
                if v > current + 1e-12:
                    chosen, current, improved = trial, v, True
        if not improved:
            break
    return np.array(chosen)


# -- compensation ------------------------------------------------------------------------------------


def inverse_kinematics(robot: DHRobot, T_target, q0, delta=None, position_only: bool = False,
                       tol: float = 1e-12, max_iter: int = 100, damping: float = 1e-9,
                       max_step: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """Damped Newton iterations on the joints, batched over targets: ``fkine(robot, q, delta) → T_target``.

    Returns ``(q, error)`` with the final pose error norm per target (m for position-only, else
    the 6-vector norm with rotation in rad). Steps are bounded by ``max_step`` (rad or m per
    joint), so a start near the solution (``q0``) stays on its configuration branch.
    """
    q = np.array(robot.check_q(q0), dtype=float)
    T_target = np.asarray(T_target, dtype=float)
    rows = 3 if position_only else 6
    err = np.full(q.shape[:-1], np.inf)
    for _ in range(max_iter):
        T = fkine(robot, q, delta)
        if position_only:
            P = T_target if T_target.shape[-1] == 3 and T_target.ndim == q.ndim else T_target[..., :3, 3]
            e = P - T[..., :3, 3]
        else:
            e = pose_error(T_target, T)
        err = np.linalg.norm(e, axis=-1)
        if np.all(err < tol):
            break
        J = jacobian(robot, q, delta)[..., :rows, :]
        JJt = J @ np.swapaxes(J, -1, -2) + damping * np.eye(rows)
        dq = (np.swapaxes(J, -1, -2) @ np.linalg.solve(JJt, e[..., None]))[..., 0]
        # a bounded step keeps near-singular targets on the starting configuration branch
        big = np.abs(dq).max(axis=-1, keepdims=True)
        q = q + dq * np.minimum(1.0, max_step / np.maximum(big, 1e-300))
    return q, err


def compensate(robot: DHRobot, delta, q_target, position_only: bool = False, tol: float = 1e-12,
               max_iter: int = 100, unreached: str = "raise") -> np.ndarray:
    """Joint commands that make the identified robot (``robot`` + ``delta``) reach the nominal targets.

    ``fkine(robot, q_cmd, delta=delta) ≈ fkine(robot, q_target)`` (full pose, or the tool position
    only with ``position_only``); batched over ``q_target (..., n)``. ``delta`` is an ``(n, 4)``
    array of DH deviations or a :class:`CalibrationResult`, whose identified base and tool
    transforms (``frames``) are then part of the identified robot too.

    A target the identified robot cannot reach (at a singularity, or out of its reach) raises
    ``ValueError`` (``unreached="raise"``), or keeps its nominal command ``q_target`` with
    ``unreached="keep"`` (see :func:`compensation_unreached` to find them).
    """
    if unreached not in ("raise", "keep"):
        raise ValueError(f"unreached: expected 'raise' or 'keep', got {unreached!r}")
    q_target = robot.check_q(q_target)
    targets = fkine(robot, q_target)
    if isinstance(delta, CalibrationResult):
        model, delta = delta.robot(robot), None
    else:
        model = robot
    q_cmd, err = inverse_kinematics(model, targets, q_target, delta, position_only, tol, max_iter)
    bad = err > max(1e3 * tol, 1e-9)
    if np.any(bad):
        if unreached == "raise":
            raise ValueError(f"compensate: {int(bad.sum())} target(s) not reached (largest error {err.max():.3g}); "
                             "they may lie at a singularity or outside the identified robot's reach")
        q_cmd[bad] = q_target[bad]
    return q_cmd


def compensation_unreached(robot: DHRobot, delta, q_target, q_cmd, position_only: bool = False,
                           tol: float = 1e-9) -> np.ndarray:
    """``(...)`` bool: where the commands ``q_cmd`` of :func:`compensate` miss the nominal targets of
    ``q_target`` on the identified robot by more than ``tol`` (m; with the rotation in rad for full poses)."""
    model, d = (delta.robot(robot), None) if isinstance(delta, CalibrationResult) else (robot, delta)
    goal, got = fkine(robot, robot.check_q(q_target)), fkine(model, robot.check_q(q_cmd), d)
    e = got[..., :3, 3] - goal[..., :3, 3] if position_only else pose_error(got, goal)
    return np.linalg.norm(e, axis=-1) > tol


@dataclasses.dataclass(frozen=True)
class MirrorResult:
    """Mirror (trajectory) correction: the commands, the measured error after each iteration (m),
    and which targets the nominal model could not re-aim (near a singularity: kept at their last command)."""

    q_cmd: np.ndarray
    errors: list
    unreached: np.ndarray


def mirror_compensate(robot: DHRobot, q_target, measure, iterations: int = 3) -> MirrorResult:
    """Re-aim each target by the measured error and repeat: ``p_aim ← p_aim + (p_target − p_measured)``.

    ``measure(q) -> (m, 3)`` returns the positions the real robot reaches (a tracker, or a
    simulation); the nominal model is only used to turn aim points into joint commands. A target
    whose aim point the nominal inverse kinematics cannot reach keeps its previous command.
    """
    q_target = robot.check_q(q_target)
    if q_target.ndim != 2:
        raise ValueError(f"q_target: expected shape (m, {robot.n})")
    T_target = fkine(robot, q_target)
    P_target = T_target[:, :3, 3]
    aim = T_target.copy()
    q_cmd = q_target.copy()
    unreached = np.zeros(q_target.shape[0], dtype=bool)
    errors = []
    for it in range(iterations + 1):
        P = np.asarray(measure(q_cmd), dtype=float)
        e = P_target - P
        errors.append(np.linalg.norm(e, axis=-1))
        if it == iterations:
            break
        aim[:, :3, 3] += e
        q_new, err = inverse_kinematics(robot, aim, q_cmd, None, position_only=True)
        ok = err < 1e-9
        q_cmd[ok] = q_new[ok]
        aim[~ok, :3, 3] -= e[~ok]  # this re-aim was not reachable: undo it
        unreached |= ~ok
    return MirrorResult(q_cmd, errors, unreached)
