"""Tolerances on DH parameters: symmetric absolute bounds ``±Δ`` per parameter kind.

The seed separates two uses (§3.3):

- **accuracy**: every parameter is uncertain — Δα, Δa, Δd from machining and assembly (static, the
  same at every visit of a pose) and Δθ from the encoder resolution (different at every visit);
- **repeatability**: the robot returns to a pose it has already reached, so only the joint-variable
  errors count (Δθ for revolute joints; for a prismatic joint its Δd).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from ._checks import excerpt

DISTRIBUTIONS = ("uniform", "normal")


def _bound(name: str, value: Any) -> float | np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"tolerance {name}: expected a number or a list of numbers, got {excerpt(value)}") from exc
    if arr.ndim > 1:
        raise ValueError(f"tolerance {name}: expected a scalar or one value per link, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"tolerance {name}: must be finite, got {excerpt(value)}")
    if (arr < 0).any():
        raise ValueError(f"tolerance {name}: a ± bound must be >= 0, got {excerpt(value)}")
    if arr.ndim == 0:
        return float(arr)
    arr.setflags(write=False)
    return arr


@dataclasses.dataclass(frozen=True, eq=False)
class Tolerances:
    """Absolute ``±`` bounds on (alpha, a, theta, d), in SI units (rad, m).

    Each field is a scalar (the same bound on every link) or one value per link.
    """

    alpha: float | np.ndarray = 0.0
    a: float | np.ndarray = 0.0
    theta: float | np.ndarray = 0.0
    d: float | np.ndarray = 0.0

    def __post_init__(self) -> None:
        for name in ("alpha", "a", "theta", "d"):
            object.__setattr__(self, name, _bound(name, getattr(self, name)))

    @classmethod
    def from_mm_deg(cls, a: Any = 0.0, d: Any = 0.0, alpha: Any = 0.0, theta: Any = 0.0) -> Tolerances:
        """Bounds given in millimetres (a, d) and degrees (alpha, theta)."""
        for name, value in (("a", a), ("d", d), ("alpha", alpha), ("theta", theta)):
            _bound(name, value)  # validate before unit conversion so the message shows the user's value
        return cls(
            alpha=np.radians(alpha),
            a=np.asarray(a, dtype=float) * 1e-3,
            theta=np.radians(theta),
            d=np.asarray(d, dtype=float) * 1e-3,
        )

    @classmethod
    def from_array(cls, bounds: Any) -> Tolerances:
        """From an ``(n, 4)`` array of bounds, columns (alpha, a, theta, d), SI."""
        B = np.asarray(bounds, dtype=float)
        if B.ndim != 2 or B.shape[1] != 4:
            raise ValueError(f"tolerance bounds: expected shape (n, 4), got {B.shape}")
        return cls(alpha=B[:, 0], a=B[:, 1], theta=B[:, 2], d=B[:, 3])

    def as_array(self, n: int) -> np.ndarray:
        """``(n, 4)`` bounds, columns (alpha, a, theta, d), SI."""
        cols = []
        for name in ("alpha", "a", "theta", "d"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.ndim == 1 and v.shape[0] != n:
                raise ValueError(f"tolerance {name}: has {v.shape[0]} values but the robot has {n} links")
            cols.append(np.broadcast_to(v, (n,)))
        return np.stack(cols, axis=-1)

    def repeatability(self, joint_types: str | None = None) -> Tolerances:
        """Only the joint-variable errors (seed §3.3): Δθ of revolute joints, Δd of prismatic joints.

        ``joint_types`` (e.g. ``robot.joint_types``) defaults to all revolute, which zeroes alpha, a, d.
        """
        if joint_types is None or set(joint_types) == {"R"}:
            return Tolerances(theta=self.theta)
        return Tolerances.from_array(self.as_array(len(joint_types)) * repeatability_mask(joint_types))

    def static(self, joint_types: str | None = None) -> Tolerances:
        """The complement of :meth:`repeatability`: the machining/assembly bounds only."""
        n = len(joint_types) if joint_types is not None else None
        B = self.as_array(n) if n is not None else None
        if B is None:
            return Tolerances(alpha=self.alpha, a=self.a, d=self.d)
        return Tolerances.from_array(B - self.repeatability(joint_types).as_array(n))

    def scaled(self, factor: float) -> Tolerances:
        """All bounds multiplied by ``factor`` (>= 0)."""
        return Tolerances(*(np.asarray(getattr(self, f)) * factor for f in ("alpha", "a", "theta", "d")))

    def is_zero(self) -> bool:
        return all(not np.any(getattr(self, f)) for f in ("alpha", "a", "theta", "d"))

    def to_mm_deg(self) -> dict[str, float | list[float]]:
        """The bounds in mm and degrees, keyed ``a_mm, d_mm, alpha_deg, theta_deg``."""

        def conv(v, k):
            x = np.asarray(v) * k
            return float(x) if x.ndim == 0 else x.tolist()

        return {
            "a_mm": conv(self.a, 1e3),
            "d_mm": conv(self.d, 1e3),
            "alpha_deg": conv(self.alpha, 180 / math.pi),
            "theta_deg": conv(self.theta, 180 / math.pi),
        }

    def __repr__(self) -> str:
        t = self.to_mm_deg()
        return f"Tolerances(a={t['a_mm']} mm, d={t['d_mm']} mm, alpha={t['alpha_deg']} deg, theta={t['theta_deg']} deg)"


def repeatability_mask(joint_types: str) -> np.ndarray:
    """``(n, 4)`` bool, columns (alpha, a, theta, d): True for the joint variables (seed §3.3) — θ of a
    revolute joint, d of a prismatic one. What :meth:`Tolerances.repeatability` keeps."""
    prismatic = np.array([c == "P" for c in joint_types], dtype=bool)
    mask = np.zeros((len(joint_types), 4), dtype=bool)
    mask[~prismatic, 2] = True
    mask[prismatic, 3] = True
    return mask


def check_distribution(distribution: str) -> str:
    if distribution not in DISTRIBUTIONS:
        raise ValueError(f"distribution: expected one of {DISTRIBUTIONS}, got {excerpt(distribution)}")
    return distribution


def parameter_std(bounds: np.ndarray, distribution: str = "uniform", k_sigma: float = 3.0) -> np.ndarray:
    """Standard deviation of each parameter error from its ``±Δ`` bound.

    ``"uniform"`` on ``[-Δ, Δ]``: σ = Δ/√3. ``"normal"`` with ``±Δ`` read as ``±k_sigma·σ``: σ = Δ/k.
    """
    check_distribution(distribution)
    if distribution == "uniform":
        return np.asarray(bounds) / math.sqrt(3.0)
    if not (k_sigma > 0 and math.isfinite(k_sigma)):
        raise ValueError(f"k_sigma: expected a positive number, got {excerpt(k_sigma)}")
    return np.asarray(bounds) / k_sigma
