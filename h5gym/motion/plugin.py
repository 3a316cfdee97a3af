"""The motion plugin interface: parameters in, whole-body trajectory plus desired ZMP out.

A plugin is one file (see ``plugins/walk.py``): a subclass of :class:`MotionPlugin` with a
``name``, a pydantic ``Params`` model (types, ranges, defaults, units in each field's description,
unknown keys forbidden) and a ``build`` method. It returns a statically stable
:class:`~h5gym.dynamics.wbt.WholeBodyTrajectory` (COG over the support polygon at every sample)
whose ``zmp_ref`` is the desired ZMP; the generator then equilibrates it.

A plugin whose motion steps (a walk) also says where its feet land (:meth:`MotionPlugin.footholds`)
and rebuilds its motion from moved footholds (:meth:`MotionPlugin.with_footholds`): the online
controller (``controller="online"``) moves the next foothold when a push needs a step elsewhere,
and re-equilibrates what the plugin rebuilds.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

from pydantic import BaseModel, ConfigDict

from h5gym.dynamics.robot import Robot
from h5gym.dynamics.wbt import WholeBodyTrajectory
from h5gym.errors import H5GymError
from h5gym.scene import Scene


@dataclass(frozen=True)
class Foothold:
    """One step of a stepping motion: which limb lifts, when, and where its end effector lands.

    Attributes:
        limb: the stepping limb (a robot-file limb name, e.g. ``left_leg``).
        lift_s: motion time the end effector leaves the floor, s.
        land_s: motion time it lands, s.
        position: its contact frame's origin on landing, world x, y, m.
    """

    limb: str
    lift_s: float
    land_s: float
    position: tuple[float, float]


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

    def footholds(self, params: MotionParams, robot: Robot, scene: Scene) -> tuple[Foothold, ...]:
        """The steps of the motion in time order; () for a motion that does not step (the default)."""
        return ()

    def with_footholds(
        self,
        params: MotionParams,
        robot: Robot,
        scene: Scene,
        dt: float,
        footholds: Sequence[Foothold],
        *,
        balance: bool = True,
    ) -> WholeBodyTrajectory:
        """The motion of :meth:`build` with its steps landing at ``footholds`` instead (the limbs
        of :meth:`footholds` in their order, other positions; other lift-off and touchdown times
        where the plugin can re-time its steps, e.g. a step landing sooner after a push): the
        swing paths, the contact schedule and the desired ZMP of every step follow them, and the
        motion keeps its duration. With ``balance`` False the torso path is left statically
        unbalanced (the caller equilibrates it itself, e.g. over a horizon).

        Raises:
            H5GymError: the motion does not step, or ``footholds`` does not match its steps (other
                limbs, or times it cannot play; one line saying which).
        """
        raise H5GymError(f"motion plugin {self.name!r} does not step: it has no footholds to move")
