"""Simulation layer: the robot in PyBullet (:mod:`.world`) and trajectory playback (:mod:`.playback`)."""

from h5gym.sim.exceptions import DisplayUnavailableError, SimulationError
from h5gym.sim.playback import FallCriterion, JointTargets, Measurement, PlaybackLog, measure, play, scene_of
from h5gym.sim.world import ContactSensing, H5World

__all__ = [
    "ContactSensing",
    "DisplayUnavailableError",
    "FallCriterion",
    "H5World",
    "JointTargets",
    "Measurement",
    "PlaybackLog",
    "SimulationError",
    "measure",
    "play",
    "scene_of",
]
