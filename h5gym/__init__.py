"""h5gym: dynamically equilibrated humanoid motions (Kagami et al.) played on a simulated H5."""

from h5gym.dynamics.wbt import WholeBodyTrajectory
from h5gym.equilibrium.generator import EquilibrationResult, equilibrate, equilibrate_preview_control
from h5gym.robots import load_robot

__all__ = [
    "EquilibrationResult",
    "WholeBodyTrajectory",
    "equilibrate",
    "equilibrate_preview_control",
    "load_robot",
]
__version__ = "0.1.0"

from h5gym.envs import register_envs  # Gymnasium ids: H5Walk-v0 ...

register_envs()
