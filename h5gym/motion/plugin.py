"""The motion plugin interface: parameters in, whole-body trajectory plus desired ZMP out.

A plugin is one file (see ``plugins/walk.py``): a subclass of :class:`MotionPlugin` with a
``name``, a pydantic ``Params`` model (types, ranges, defaults, units in each field's description,
unknown keys forbidden) and a ``build`` method. It returns a statically stable
:class:`~h5gym.dynamics.wbt.WholeBodyTrajectory` (COG over the support polygon at every sample)
whose ``zmp_ref`` is the desired ZMP; the generator then equilibrates it.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

from pydantic import BaseModel, ConfigDict

from h5gym.dynamics.robot import Robot
from h5gym.dynamics.wbt import WholeBodyTrajectory
from h5gym.scene import Scene


class MotionParams(BaseModel):
    """Base of every plugin's parameter model: unknown keys are errors."""

    model_config = ConfigDict(extra="forbid")


class MotionPlugin(ABC):
    """A motion type. Subclasses set ``name``, ``Params`` and implement :meth:`build`."""

    #: Name used in motion files (``plugin: walk``).
    name: ClassVar[str]
    #: The parameter model; its field descriptions carry the units.
    Params: ClassVar[type[MotionParams]]
    #: The parameters that set the limbs' poses (lengths, heights, angles): those to change when
    #: a limb cannot reach its pose. Error messages list them; None: every parameter.
    pose_params: ClassVar[tuple[str, ...] | None] = None

    def default_scene(self, params: MotionParams) -> Scene:
        """Scene objects the motion needs (a platform, a seat) when the motion file names none."""
        return []

    @abstractmethod
    def build(self, params: MotionParams, robot: Robot, scene: Scene, dt: float) -> WholeBodyTrajectory:
        """The statically stable whole-body trajectory and its desired ZMP, sampled every ``dt`` s."""
