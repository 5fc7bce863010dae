"""armtol.doe: designs of experiments on DH tolerances and their statistical analysis.

Depends on :mod:`kin`, never on the viewer.
"""

from .analysis import MODELS, AnovaTable, Curvature, FactorialFit, Lenth, fit, lenth
from .designs import (
    FractionalFactorial,
    add_center_points,
    decode,
    encode,
    fractional_factorial,
    full_factorial,
    plackett_burman,
    replicate,
)

__all__ = [
    "MODELS",
    "AnovaTable",
    "Curvature",
    "FactorialFit",
    "FractionalFactorial",
    "Lenth",
    "add_center_points",
    "decode",
    "encode",
    "fit",
    "fractional_factorial",
    "full_factorial",
    "lenth",
    "plackett_burman",
    "replicate",
]
