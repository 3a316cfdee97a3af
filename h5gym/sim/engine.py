"""The physics engines behind the world interface, chosen by name.

``"pybullet"`` (:class:`~h5gym.sim.H5World`, the default) and ``"mujoco"``
(:class:`~h5gym.sim.mujoco_world.MujocoWorld`, the optional extra ``h5gym[mujoco]``) take the same
constructor arguments (each its own contact knobs aside) and offer the same methods and
:class:`~h5gym.sim.ContactSensing`, so an environment or a controller does not know which one runs.
"""

from __future__ import annotations

import importlib.util
from typing import Literal

from h5gym.sim.base import World
from h5gym.sim.exceptions import SimulationError

#: The engine names.
Engine = Literal["pybullet", "mujoco"]
ENGINES: tuple[str, ...] = ("pybullet", "mujoco")
__all__ = ["ENGINES", "Engine", "EngineUnavailableError", "World", "engine_available", "world_class"]


class EngineUnavailableError(SimulationError):
    """The engine asked for is an optional extra that is not installed."""


def engine_available(engine: str) -> bool:
    """Whether ``engine``'s package is importable (PyBullet always is: a core dependency)."""
    return engine == "pybullet" or (engine == "mujoco" and importlib.util.find_spec("mujoco") is not None)


def world_class(engine: str) -> type[World]:
    """The world class of ``engine`` (``"pybullet"`` or ``"mujoco"``).

    Raises:
        EngineUnavailableError: ``"mujoco"`` without the extra, in one line naming its make target.
        SimulationError: an unknown engine name.
    """
    if engine == "pybullet":
        from h5gym.sim.world import H5World

        return H5World
    if engine == "mujoco":
        if not engine_available("mujoco"):
            raise EngineUnavailableError(
                "engine='mujoco' needs the optional extra h5gym[mujoco] (the mujoco package): "
                "run `make setup-mujoco`"
            )
        from h5gym.sim.mujoco_world import MujocoWorld

        return MujocoWorld
    raise SimulationError(f"unknown engine {engine!r}: expected one of {', '.join(ENGINES)}")
