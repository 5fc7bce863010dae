"""The robot model: a serial arm described by its Denavit–Hartenberg table.

A :class:`DHRobot` is an immutable value. Its arrays are read-only; a changed parameter makes a new
robot (:meth:`DHRobot.replace`, :meth:`DHRobot.perturbed`), and nothing derived from the parameters
is cached on it, so nothing can go stale.

Units are SI: lengths in metres, angles in radians.

Conventions (row ``i`` of the table is the i-th link transform in the robot's own convention):

- ``"standard"`` (Denavit–Hartenberg 1955, as in Corke's toolbox):
  ``A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``.
- ``"modified"`` (Craig 1986; the seed's eq. 1): row i holds ``(alpha_{i-1}, a_{i-1}, theta_i, d_i)``
  and ``A_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)``.

For a revolute joint the joint variable ``q_i`` adds to ``theta_i`` (which is then the joint
offset); for a prismatic joint it adds to ``d_i``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from ._checks import excerpt

CONVENTIONS = ("standard", "modified")
PARAM_NAMES = ("alpha", "a", "theta", "d")
"""Column order of :attr:`DHRobot.params` and of every ``delta`` array (the seed's eq. 8)."""


class RobotDefinitionError(ValueError):
    """A robot definition (arguments or file) is invalid; the message names the field."""


def _frozen(x: np.ndarray) -> np.ndarray:
    x.setflags(write=False)
    return x


def _vector(name: str, value: Any, n: int | None) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise RobotDefinitionError(f"{name}: expected a list of numbers, got {excerpt(value)}") from exc
    if arr.ndim != 1:
        raise RobotDefinitionError(f"{name}: expected a 1-D list, got shape {arr.shape}")
    if n is not None and arr.shape[0] != n:
        raise RobotDefinitionError(f"{name}: expected {n} values (one per joint), got {arr.shape[0]}")
    bad = ~np.isfinite(arr)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise RobotDefinitionError(f"{name}[{i}]: must be finite, got {excerpt(arr[i])}")
    return arr


def _transform(name: str, value: Any) -> np.ndarray:
    if value is None:
        return np.eye(4)
    try:
        T = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise RobotDefinitionError(f"{name}: expected a 4x4 homogeneous transform, got {excerpt(value)}") from exc
    if T.shape != (4, 4):
        raise RobotDefinitionError(f"{name}: expected a 4x4 homogeneous transform, got shape {T.shape}")
    if not np.isfinite(T).all():
        raise RobotDefinitionError(f"{name}: must be finite")
    R = T[:3, :3]
    if not np.allclose(T[3], [0, 0, 0, 1], atol=1e-9):
        raise RobotDefinitionError(f"{name}: last row must be [0, 0, 0, 1], got {T[3].tolist()}")
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise RobotDefinitionError(f"{name}: rotation block is not a proper rotation matrix")
    return T


@dataclasses.dataclass(frozen=True, eq=False)
class DHRobot:
    """A serial arm given by its DH table (SI units).

    Args:
        name: a label.
        convention: ``"standard"`` or ``"modified"`` (see the module docstring).
        alpha, a, theta, d: the table's columns, one value per link; ``theta`` of a revolute joint
            and ``d`` of a prismatic joint are the joint offsets. Radians and metres.
        joint_types: one letter a joint, ``"R"`` (revolute) or ``"P"`` (prismatic).
        qlim: joint limits, shape ``(n, 2)`` (rad or m), or ``None`` for none.
        base: 4x4 world-from-frame-0 transform (identity when ``None``).
        tool: 4x4 frame-n-from-tool transform (identity when ``None``).
        named_poses: named joint configurations (rad or m), e.g. ``{"qz": [0]*6}``.
        description: free text, e.g. the source of the numbers.
    """

    name: str
    convention: str
    alpha: np.ndarray
    a: np.ndarray
    theta: np.ndarray
    d: np.ndarray
    joint_types: str = ""
    qlim: np.ndarray | None = None
    base: np.ndarray | None = None
    tool: np.ndarray | None = None
    named_poses: Mapping[str, np.ndarray] = dataclasses.field(default_factory=dict)
    description: str = ""

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if not isinstance(self.name, str) or not self.name:
            raise RobotDefinitionError(f"name: expected a non-empty string, got {excerpt(self.name)}")
        if self.convention not in CONVENTIONS:
            raise RobotDefinitionError(
                f"convention: expected one of {CONVENTIONS}, got {excerpt(self.convention)}"
            )
        alpha = _vector("alpha", self.alpha, None)
        n = alpha.shape[0]
        if n == 0:
            raise RobotDefinitionError("alpha: a robot needs at least one link")
        for field in ("a", "theta", "d"):
            set_(self, field, _frozen(_vector(field, getattr(self, field), n)))
        set_(self, "alpha", _frozen(alpha))
        jt = self.joint_types or "R" * n
        if not isinstance(jt, str) or len(jt) != n or set(jt.upper()) - {"R", "P"}:
            raise RobotDefinitionError(
                f"joint_types: expected {n} letters of 'R' (revolute) or 'P' (prismatic), got {excerpt(jt)}"
            )
        set_(self, "joint_types", jt.upper())
        if self.qlim is not None:
            try:
                qlim = np.array(self.qlim, dtype=float)
            except (TypeError, ValueError) as exc:
                raise RobotDefinitionError(f"qlim: expected ({n}, 2) numbers, got {excerpt(self.qlim)}") from exc
            if qlim.shape != (n, 2):
                raise RobotDefinitionError(f"qlim: expected shape ({n}, 2), got {qlim.shape}")
            if np.isnan(qlim).any():
                raise RobotDefinitionError("qlim: must not contain NaN")
            bad = np.flatnonzero(qlim[:, 0] > qlim[:, 1])
            if bad.size:
                i = int(bad[0])
                raise RobotDefinitionError(f"qlim[{i}]: lower limit {qlim[i, 0]} exceeds upper {qlim[i, 1]}")
            set_(self, "qlim", _frozen(qlim))
        set_(self, "base", _frozen(_transform("base", self.base)))
        set_(self, "tool", _frozen(_transform("tool", self.tool)))
        poses = {}
        for key, value in dict(self.named_poses).items():
            poses[str(key)] = _frozen(_vector(f"named_poses.{key}", value, n))
        set_(self, "named_poses", poses)

    # -- derived views (computed on access, never cached) ------------------------------------------
    @property
    def n(self) -> int:
        """Number of joints (= links)."""
        return self.alpha.shape[0]

    @property
    def params(self) -> np.ndarray:
        """``(n, 4)`` copy of the table, columns ``(alpha, a, theta, d)`` (rad, m)."""
        return np.stack([self.alpha, self.a, self.theta, self.d], axis=-1)

    @property
    def is_revolute(self) -> np.ndarray:
        """``(n,)`` bool: True where the joint is revolute."""
        return np.array([c == "R" for c in self.joint_types])

    @property
    def modified(self) -> bool:
        return self.convention == "modified"

    # -- new robots from this one --------------------------------------------------------------------
    def replace(self, **changes: Any) -> DHRobot:
        """A new robot with some fields changed (validated like the constructor)."""
        return dataclasses.replace(self, **changes)

    def with_params(self, params: Any) -> DHRobot:
        """A new robot whose table is ``params`` of shape ``(n, 4)`` (alpha, a, theta, d)."""
        P = np.asarray(params, dtype=float)
        if P.shape != (self.n, 4):
            raise RobotDefinitionError(f"params: expected shape ({self.n}, 4), got {P.shape}")
        return self.replace(alpha=P[:, 0], a=P[:, 1], theta=P[:, 2], d=P[:, 3])

    def perturbed(self, delta: Any) -> DHRobot:
        """A new robot with the deviations ``delta`` ``(n, 4)`` added to its table."""
        D = np.asarray(delta, dtype=float)
        if D.shape != (self.n, 4):
            raise RobotDefinitionError(f"delta: expected shape ({self.n}, 4), got {D.shape}")
        return self.with_params(self.params + D)

    # -- value semantics -------------------------------------------------------------------------------
    def __eq__(self, other: object) -> bool:
        if not isinstance(other, DHRobot):
            return NotImplemented
        same_arrays = all(
            np.array_equal(getattr(self, f), getattr(other, f))
            for f in ("alpha", "a", "theta", "d", "base", "tool")
        )
        same_qlim = (self.qlim is None and other.qlim is None) or (
            self.qlim is not None and other.qlim is not None and np.array_equal(self.qlim, other.qlim)
        )
        return (
            same_arrays
            and same_qlim
            and (self.name, self.convention, self.joint_types) == (other.name, other.convention, other.joint_types)
        )

    __hash__ = None  # type: ignore[assignment]  # mutable-looking arrays: equal robots, no hashing

    def check_q(self, q: Any, name: str = "q") -> np.ndarray:
        """``q`` as a float array of shape ``(..., n)``; raises ``ValueError`` on a wrong shape or NaN."""
        try:
            arr = np.asarray(q, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{name}: expected numbers of shape (..., {self.n}), got {excerpt(q)}") from exc
        if arr.ndim == 0 or arr.shape[-1] != self.n:
            raise ValueError(f"{name}: expected shape (..., {self.n}) for a {self.n}-joint robot, got {arr.shape}")
        if not np.isfinite(arr).all():
            raise ValueError(f"{name}: must be finite (found NaN or inf)")
        return arr

    # -- joint values in the units people type --------------------------------------------------------
    def home_pose(self) -> np.ndarray:
        """``(n,)`` the robot's first named pose, or zeros if it has none (rad / m): where the CLI and
        the viewer start when no pose is given."""
        return next(iter(self.named_poses.values())).copy() if self.named_poses else np.zeros(self.n)

    def to_display(self, q: Any) -> np.ndarray:
        """Joint values ``(..., n)`` from SI to display units: degrees (revolute), mm (prismatic)."""
        arr = np.asarray(q, dtype=float)
        return np.where(self.is_revolute, np.degrees(arr), arr * 1e3)

    def from_display(self, values: Any, name: str = "q") -> np.ndarray:
        """Joint values ``(..., n)`` from display units (deg / mm) to SI; checked like :meth:`check_q`."""
        arr = self.check_q(values, name)
        return np.where(self.is_revolute, np.radians(arr), arr * 1e-3)

    @property
    def display_units(self) -> tuple[str, ...]:
        """``"deg"`` or ``"mm"`` per joint: the unit of :meth:`to_display`."""
        return tuple("deg" if c == "R" else "mm" for c in self.joint_types)

    def within_limits(self, q: Any) -> np.ndarray:
        """``(...)`` bool: True where every joint of ``q`` lies within :attr:`qlim` (True if no limits)."""
        arr = self.check_q(q)
        if self.qlim is None:
            return np.ones(arr.shape[:-1], dtype=bool)
        return np.all((arr >= self.qlim[:, 0]) & (arr <= self.qlim[:, 1]), axis=-1)

    def summary(self) -> str:
        """A readable DH table in mm and degrees."""
        head = "row alpha_i-1" if self.modified else "row alpha_j"
        lines = [
            f"{self.name} ({self.convention} DH, {self.n} joints {self.joint_types})",
            f"{head:>13} [deg]   a [mm]   theta [deg]   d [mm]   type",
        ]
        for i in range(self.n):
            lines.append(
                f"{i + 1:>3} {np.degrees(self.alpha[i]):>14.3f} {self.a[i] * 1e3:>8.3f} "
                f"{np.degrees(self.theta[i]):>13.3f} {self.d[i] * 1e3:>8.3f}   {self.joint_types[i]}"
            )
        return "\n".join(lines)

    def __repr__(self) -> str:
        return f"DHRobot(name={self.name!r}, convention={self.convention!r}, n={self.n}, joint_types={self.joint_types!r})"

