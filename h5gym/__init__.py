"""h5gym: dynamically equilibrated humanoid motions (Kagami et al.) played on a simulated H5.

Importing h5gym registers the Gymnasium environments (``H5Walk-v0`` ...) and does nothing else:
the generator, the robot loader and the simulator are imported when first used
(``h5gym.equilibrate`` imports Pinocchio then), and nothing is written to disk.
``h5gym.save(result, path)`` and ``h5gym.load(path)`` write and read the trajectory file.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from h5gym.envs import register_envs  # Gymnasium ids: H5Walk-v0 ...

if TYPE_CHECKING:
    from h5gym.dynamics.wbt import WholeBodyTrajectory
    from h5gym.equilibrium.generator import EquilibrationResult, equilibrate, equilibrate_preview_control
    from h5gym.robots import load_robot
    from h5gym.trajfile import TrajectoryFile, load, save

__all__ = [
    "EquilibrationResult",
    "TrajectoryFile",
    "WholeBodyTrajectory",
    "equilibrate",
    "equilibrate_preview_control",
    "load",
    "load_robot",
    "save",
]
__version__ = "0.1.0"

#: Where each lazily imported public name lives.
_LAZY = {
    "EquilibrationResult": "h5gym.equilibrium.generator",
    "equilibrate": "h5gym.equilibrium.generator",
    "equilibrate_preview_control": "h5gym.equilibrium.generator",
    "WholeBodyTrajectory": "h5gym.dynamics.wbt",
    "load_robot": "h5gym.robots",
    "save": "h5gym.trajfile",
    "load": "h5gym.trajfile",
    "TrajectoryFile": "h5gym.trajfile",
}


def __getattr__(name: str) -> Any:
    """The public names of the core, imported on first use."""
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'h5gym' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])


register_envs()
