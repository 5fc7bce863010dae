"""armtol.kin: DH kinematics and tolerance-error propagation for serial arms (numpy/scipy/numba).

SI units throughout (metres, radians); every function broadcasts over leading batch dimensions.
Importing this package never imports the viewer.
"""

from .allocation import Allocation, allocate, pareto
from .kinematics import fkine, jacobian, link_frames, param_jacobian, pose_error, rotation_error
from .propagation import (
    Ellipsoid,
    ExactWorstCase,
    MonteCarloResult,
    WorstCase,
    covariance,
    ellipsoid,
    exact_worst_case,
    monte_carlo,
    parameter_covariance,
    sample_deviations,
    worst_case,
)
from .robot import PARAM_NAMES, DHRobot, RobotDefinitionError
from .robotfile import load_robot, preset_names, puma560, robot_from_dict, robot_to_toml
from .tolerances import Tolerances, parameter_std

__all__ = [
    "Allocation",
    "PARAM_NAMES",
    "DHRobot",
    "Ellipsoid",
    "ExactWorstCase",
    "MonteCarloResult",
    "RobotDefinitionError",
    "Tolerances",
    "WorstCase",
    "allocate",
    "covariance",
    "ellipsoid",
    "exact_worst_case",
    "fkine",
    "jacobian",
    "link_frames",
    "load_robot",
    "monte_carlo",
    "param_jacobian",
    "parameter_covariance",
    "pareto",
    "parameter_std",
    "pose_error",
    "preset_names",
    "puma560",
    "robot_from_dict",
    "robot_to_toml",
    "rotation_error",
    "sample_deviations",
    "worst_case",
]

from .calibration import (  # noqa: E402
    CalibrationResult,
    Identifiability,
    Measurements,
    calibrate,
    compensate,
    identifiability,
    load_measurements,
    mirror_compensate,
    select_poses,
    simulate_measurements,
)

__all__ += [
    "CalibrationResult",
    "Identifiability",
    "Measurements",
    "calibrate",
    "compensate",
    "identifiability",
    "load_measurements",
    "mirror_compensate",
    "select_poses",
    "simulate_measurements",
]
