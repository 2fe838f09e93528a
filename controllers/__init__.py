"""Control systems of the Point and Go study, in pure Python (numpy + pinocchio).

No web, no viser and no MuJoCo data structures in the public interface.
"""

from controllers.errors import ControllerError, IKError, UnknownFrameError
from controllers.kinematics import FRAMES, Kinematics

__all__ = ["FRAMES", "ControllerError", "IKError", "Kinematics", "UnknownFrameError"]
