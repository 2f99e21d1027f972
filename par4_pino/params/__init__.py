"""Robot parameters: the one source of truth, loaded from TOML into frozen dataclasses."""

from .robot import (
    DEFAULT_ROBOT_FILE,
    HOME_POSE,
    N_LIMBS,
    POSE_DOF,
    ActuatorParameters,
    ArmParameters,
    BaseParameters,
    PayloadParameters,
    PlatformParameters,
    RobotParameters,
    load_robot,
)

__all__ = [
    "DEFAULT_ROBOT_FILE",
    "HOME_POSE",
    "N_LIMBS",
    "POSE_DOF",
    "ActuatorParameters",
    "ArmParameters",
    "BaseParameters",
    "PayloadParameters",
    "PlatformParameters",
    "RobotParameters",
    "load_robot",
]
