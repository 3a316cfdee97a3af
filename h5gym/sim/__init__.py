"""Simulation layer: the robot in PyBullet (:mod:`.world`) or MuJoCo (:mod:`.mujoco_world`, the
extra ``h5gym[mujoco]``) behind one interface (:mod:`.base`, chosen by name: :mod:`.engine`) and
trajectory playback (:mod:`.playback`)."""

from h5gym.sim.base import World
from h5gym.sim.engine import ENGINES, EngineUnavailableError, engine_available, world_class
from h5gym.sim.exceptions import DisplayUnavailableError, SimulationError
from h5gym.sim.playback import FallCriterion, JointTargets, Measurement, PlaybackLog, measure, play, scene_of
from h5gym.sim.world import ContactSensing, H5World

__all__ = [
    "ENGINES",
    "ContactSensing",
    "DisplayUnavailableError",
    "EngineUnavailableError",
    "FallCriterion",
    "H5World",
    "JointTargets",
    "Measurement",
    "PlaybackLog",
    "SimulationError",
    "World",
    "engine_available",
    "measure",
    "play",
    "scene_of",
    "world_class",
]
