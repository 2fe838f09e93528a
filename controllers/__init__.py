"""Control systems of the Point and Go study, in pure Python (numpy + pinocchio).

No web, no viser and no MuJoCo data structures in the public interface.
"""

from controllers.errors import (
    ControllerError,
    IKError,
    InvalidInputError,
    UnknownFrameError,
    UnknownSystemError,
)
from controllers.joystick import BUTTONS, NEUTRAL, JoystickSample
from controllers.kinematics import FRAMES, Kinematics
from controllers.registry import SYSTEM_NAMES, SYSTEMS, make_system, system_identity, system_modes
from controllers.settings import ControlSettings
from controllers.system import MODES, Command, ControlSystem, Overlay, Status

__all__ = [
    "BUTTONS",
    "FRAMES",
    "MODES",
    "NEUTRAL",
    "SYSTEMS",
    "SYSTEM_NAMES",
    "Command",
    "ControlSettings",
    "ControlSystem",
    "ControllerError",
    "IKError",
    "InvalidInputError",
    "JoystickSample",
    "Kinematics",
    "Overlay",
    "Status",
    "UnknownFrameError",
    "UnknownSystemError",
    "make_system",
    "system_identity",
    "system_modes",
]
