"""h5gym: dynamically equilibrated humanoid motions (Kagami et al.) played on a simulated H5."""

from h5gym.robots import load_robot

__all__ = ["load_robot"]
__version__ = "0.1.0"
