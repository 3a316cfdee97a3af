"""What a controller can command an H5 environment to change, besides the agent's action.

Plain data, no simulator: controllers import it without importing the environment.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class FootAdjustment:
    """A change of one contact limb's end effector from its planned pose, in the patch's frame.

    Attributes:
        height_m: offset along the world z axis, m (positive: up).
        pitch_rad: tilt about the patch's y axis, rad (positive: toe down), added to the limb's
            distal pitch joint.
        roll_rad: tilt about the patch's x axis, rad (positive: the +y edge up), added to the
            limb's distal roll joint.
        x_m: offset along the world x axis, m (a moved foothold, a rebuilt swing path).
        y_m: offset along the world y axis, m.

    The tilts assume what the closed-form limb IK assumes: the two distal joints' axes are the
    patch frame's y and x axes (unrotated joint frames), so that a joint change is that tilt.
    """

    height_m: float = 0.0
    pitch_rad: float = 0.0
    roll_rad: float = 0.0
    x_m: float = 0.0
    y_m: float = 0.0
