"""Cartesian mode switching: the baseline, as on Kinova's joystick ("mixed" frame).

Translation mode moves the pinch along the base axes; rotation mode turns
the tool about its own axes x1, y1, z1, so the same input turns the tool
differently in different poses (the paper's Fig. 2). The mode button
toggles between them.
"""

from __future__ import annotations

import numpy as np

from controllers.joystick import JoystickSample
from controllers.system import ControlSystem, Motion


class CartesianSystem(ControlSystem):
    name = "cartesian"

    def _control(self, joystick: JoystickSample, dt: float) -> Motion:
        if self.mode == "translation":
            # y: forward (+x of the base); x: toward the user's right (-y); twist: up (+z).
            velocity = self.settings.linear_speed_m_s * np.array([joystick.y, -joystick.x, joystick.twist])
            return Motion(velocity, np.zeros(3))
        x1, y1, z1 = self.tool.rot.T
        omega = self.settings.angular_speed_rad_s * (joystick.y * x1 + joystick.x * y1 + joystick.twist * z1)
        return Motion(np.zeros(3), omega)
