"""The bounds of every value a browser can send, checked on the server before anything is stored.

A GUI element's own ``min``/``max`` only shape the widget: a client can send any value over the
websocket. Each field here has the range the GUI shows; :meth:`NumberField.check` returns the value
in range or raises :class:`FieldError`, whose message names the field and the allowed range. The
session then leaves its state unchanged, puts the widget back and shows that message once.

Memory: work whose arrays would pass :data:`SESSION_MEMORY_BUDGET` bytes (256 MB per session) is
refused up front (:func:`check_budget`), before anything is allocated.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

SESSION_MEMORY_BUDGET = 256 * 2**20
"""Bytes one session's path and Monte Carlo arrays may take (estimated before they are made)."""


class FieldError(ValueError):
    """A refused GUI value; the message names the field and what is allowed."""


@dataclasses.dataclass(frozen=True)
class NumberField:
    """A numeric GUI value: ``label`` (as shown, with its unit), ``[lo, hi]`` and whether it is whole."""

    label: str
    lo: float
    hi: float
    integer: bool = False

    @property
    def allowed(self) -> str:
        kind = "a whole number" if self.integer else "a number"
        return f"{kind} from {self.lo:g} to {self.hi:g}"

    def check(self, value) -> float | int:
        """``value`` as float (or int), or :class:`FieldError`; bools, strings, NaN and inf are refused."""
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise FieldError(f"{self.label}: expected {self.allowed}, got {_short(value)}")
        v = float(value)
        if not math.isfinite(v) or v < self.lo or v > self.hi:
            raise FieldError(f"{self.label}: expected {self.allowed}, got {_short(value)}")
        if self.integer:
            if v != round(v):
                raise FieldError(f"{self.label}: expected {self.allowed}, got {_short(value)}")
            return int(round(v))
        return v


def check_choice(label: str, value, options: Sequence[str]) -> str:
    """``value`` if it is one of ``options`` (a dropdown's), else :class:`FieldError`."""
    if not isinstance(value, str) or value not in options:
        shown = ", ".join(f"'{o}'" for o in list(options)[:8]) + (", …" if len(options) > 8 else "")
        raise FieldError(f"{label}: expected one of {shown}; got {_short(value)}")
    return value


def check_bool(label: str):
    """A check for a checkbox: true or false only."""

    def check(value) -> bool:
        if not isinstance(value, bool):
            raise FieldError(f"{label}: expected true or false, got {_short(value)}")
        return value

    return check


def check_budget(what: str, nbytes: float, budget: int = SESSION_MEMORY_BUDGET) -> None:
    """Refuse work whose estimated memory ``nbytes`` passes the per-session budget."""
    if nbytes > budget:
        raise FieldError(f"{what} would need about {nbytes / 2**20:,.0f} MB, more than the "
                         f"{budget / 2**20:.0f} MB a viewer session may use: choose fewer samples")


def _short(value, limit: int = 40) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 1] + "…"


# -- the fields (labels as the GUI shows them) ----------------------------------------------------
TOL_A = NumberField("Δa [mm]", 0.0, 10.0)
TOL_D = NumberField("Δd [mm]", 0.0, 10.0)
TOL_ALPHA = NumberField("Δα [deg]", 0.0, 5.0)
TOL_THETA = NumberField("Δθ [deg]", 0.0, 5.0)
K_SIGMA = NumberField("k (Δ = kσ)", 0.5, 10.0)
CONFIDENCE = NumberField("confidence [%]", 50.0, 99.9)
EXAGGERATION = NumberField("exaggeration ×", 1.0, 100_000.0)
MC_SAMPLES = NumberField("Monte Carlo samples (0 = off)", 0, 20_000, integer=True)
PATH_SAMPLES = NumberField("samples per segment", 2, 500, integer=True)
PATH_SPEED = NumberField("speed [segments/s]", 0.05, 10.0)
PATH_POSITION = NumberField("position on path [segments]", 0.0, 1e6)
MAX_WAYPOINTS = 20
CAL_POSES = NumberField("measured poses", 10, 500, integer=True)
CAL_NOISE = NumberField("tracker noise [mm]", 0.0001, 1.0)
SPEC_MM = NumberField("spec [mm]", 0.001, 100.0)
WORKSPACE_SAMPLES = NumberField("workspace poses", 16, 20_000, integer=True)
UPLOAD_BYTES = 256 * 1024
"""Largest robot file the viewer accepts (a real one is a few kB)."""


def joint_field(label: str, lo: float, hi: float) -> NumberField:
    """A joint slider's field: its label and limits in display units (deg or mm)."""
    return NumberField(label, float(lo), float(hi))


def path_bytes(n_poses: int, dof: int) -> float:
    """Estimated bytes of a path's error analysis: parameter Jacobians, covariances, ellipsoids."""
    return float(n_poses) * (6 * dof * 4 * 8 * 3 + 2000)


def monte_carlo_bytes(n_samples: int, dof: int) -> float:
    """Estimated bytes of one pose's Monte Carlo: deviations, frames and errors of every sample."""
    return float(n_samples) * (dof * 4 * 8 * 3 + 16 * 8 * 3 + 6 * 8)
