"""ISO 9283-style pose characteristics from repeated visits of a commanded pose.

For ``n`` visits with attained positions ``p_j`` (ISO 9283:1998 §7.2–7.3, as implemented in public
code): barycentre ``p̄``; pose accuracy ``AP = p̄ - p_c`` and ``AP_P = |AP|``; pose repeatability
``RP_l = l̄ + 3 S_l`` with ``l_j = |p_j - p̄|`` and ``S_l`` the sample standard deviation of the
``l_j``. Orientation: the attained rotation relative to the commanded one as a rotation vector
(a, b, c, small angles about the world x, y, z), ``AP_a = mean(a_j)`` and ``RP_a = ±3 S_a``.

:func:`simulate_visits` produces such visits from tolerances the way the seed separates them: the
machining/assembly deviations are drawn once (one real robot), the joint-variable errors anew at
every visit.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ._checks import count
from ._checks import rng as make_rng
from .kinematics import fkine, pose_error
from .propagation import sample_deviations
from .robot import DHRobot
from .tolerances import Tolerances


@dataclasses.dataclass(frozen=True)
class PoseCharacteristics:
    """ISO 9283 pose accuracy and repeatability (metres, radians), batched over poses.

    Attributes:
        barycentre: ``(..., 3)`` mean attained position.
        ap: ``(..., 3)`` APx, APy, APz.
        ap_p: ``(...)`` AP_P = |AP|.
        rp: ``(...)`` RP_l = l̄ + 3 S_l.
        ap_abc: ``(..., 3)`` orientation accuracy APa, APb, APc (``None`` for position-only data).
        rp_abc: ``(..., 3)`` orientation repeatability ±RPa, ±RPb, ±RPc = 3 S_a (or ``None``).
        n_cycles: number of visits.
    """

    barycentre: np.ndarray
    ap: np.ndarray
    ap_p: np.ndarray
    rp: np.ndarray
    ap_abc: np.ndarray | None
    rp_abc: np.ndarray | None
    n_cycles: int

    def summary(self) -> str:
        ap = self.ap.reshape(-1, 3)[0] * 1e3
        lines = [
            f"ISO 9283 pose characteristics over {self.n_cycles} cycles (first pose)",
            f"  AP x, y, z [mm]  {ap[0]:+.6f} {ap[1]:+.6f} {ap[2]:+.6f}",
            f"  AP_P [mm]        {float(np.ravel(self.ap_p)[0]) * 1e3:.6f}",
            f"  RP_l [mm]        {float(np.ravel(self.rp)[0]) * 1e3:.6f}",
        ]
        if self.ap_abc is not None:
            a = np.degrees(self.ap_abc.reshape(-1, 3)[0])
            r = np.degrees(self.rp_abc.reshape(-1, 3)[0])
            lines.append(f"  AP a, b, c [deg] {a[0]:+.6f} {a[1]:+.6f} {a[2]:+.6f}")
            lines.append(f"  RP a, b, c [deg] ±{r[0]:.6f} ±{r[1]:.6f} ±{r[2]:.6f}")
        return "\n".join(lines)


def pose_characteristics(attained, commanded) -> PoseCharacteristics:
    """AP and RP from ``attained (n_cycles, ..., 4, 4)`` poses or ``(n_cycles, ..., 3)`` positions.

    ``commanded`` is ``(..., 4, 4)`` or ``(..., 3)`` to match. At least 2 cycles (ISO uses 30).
    """
    A = np.asarray(attained, dtype=float)
    C = np.asarray(commanded, dtype=float)
    full = A.ndim >= 3 and A.shape[-2:] == (4, 4)
    if not full and (A.ndim < 2 or A.shape[-1] != 3):
        raise ValueError(f"attained: expected (n_cycles, ..., 3) positions or (n_cycles, ..., 4, 4) poses, got {A.shape}")
    if C.shape != A.shape[1:]:
        raise ValueError(f"commanded: expected shape {A.shape[1:]} to match attained {A.shape}, got {C.shape}")
    if A.shape[0] < 2:
        raise ValueError(f"attained: need at least 2 cycles for a repeatability, got {A.shape[0]}")
    if not (np.isfinite(A).all() and np.isfinite(C).all()):
        raise ValueError("attained/commanded: must be finite")
    n = A.shape[0]
    P = A[..., :3, 3] if full else A
    pc = C[..., :3, 3] if full else C
    bary = P.mean(axis=0)
    ap = bary - pc
    lj = np.linalg.norm(P - bary, axis=-1)
    rp = lj.mean(axis=0) + 3.0 * lj.std(axis=0, ddof=1)
    ap_abc = rp_abc = None
    if full:
        w = pose_error(A, np.broadcast_to(C, A.shape))[..., 3:]
        ap_abc = w.mean(axis=0)
        rp_abc = 3.0 * w.std(axis=0, ddof=1)
    return PoseCharacteristics(bary, ap, np.linalg.norm(ap, axis=-1), rp, ap_abc, rp_abc, n)


def simulate_visits(
    robot: DHRobot,
    q,
    tol: Tolerances,
    n_cycles: int = 30,
    distribution: str = "uniform",
    seed: int | np.random.Generator | None = 0,
) -> np.ndarray:
    """Attained tool poses ``(n_cycles, ..., 4, 4)`` of one simulated real robot visiting ``q`` repeatedly.

    The static deviations (``tol.static``) are drawn once; the joint-variable errors
    (``tol.repeatability``) at every visit.
    """
    n_cycles = count("n_cycles", n_cycles, 2)
    q = robot.check_q(q)
    rng = make_rng(seed)
    jt = robot.joint_types
    static = sample_deviations(robot, tol.static(jt), 1, distribution, rng)[0]
    visits = sample_deviations(robot, tol.repeatability(jt), n_cycles, distribution, rng)
    delta = (static + visits).reshape((n_cycles,) + (1,) * (q.ndim - 1) + (robot.n, 4))
    return fkine(robot, q, delta)
