"""Scripted expert policies of the user study's tasks, and demonstrations made with them.

A policy (:class:`PhasedPolicy`) observes the scene and commands the tool in
task space: pinch velocity, angular velocity, gripper. The demonstrator
(:func:`demonstrate`) carries those commands out on the simulated arm by
differential IK. See docs/demonstrations.md.
"""

from controllers.policies.demonstrator import TASK_POLICIES, TIME_LIMIT_S, Demonstration, demonstrate
from controllers.policies.errors import UnknownTaskError
from controllers.policies.orientations import POINT_DOWN, POINT_FORWARD
from controllers.policies.placement import randomise_placement
from controllers.policies.policy import Observation, PhasedPolicy, Pose, Step, TaskCommand
from controllers.policies.scripted_arm import ScriptedArm

__all__ = [
    "POINT_DOWN",
    "POINT_FORWARD",
    "TASK_POLICIES",
    "TIME_LIMIT_S",
    "Demonstration",
    "Observation",
    "PhasedPolicy",
    "Pose",
    "ScriptedArm",
    "Step",
    "TaskCommand",
    "UnknownTaskError",
    "demonstrate",
    "randomise_placement",
]
