"""Scene objects a motion needs (a platform to step from, a seat to stand up from).

They are part of the motion file (``scene:``), so the plugin that builds the motion and the
simulator that plays it see the same world. World frame, z up, m.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field


class Box(BaseModel):
    """A static box resting in the world: ``size`` (x, y, z extents, m) centred at ``position`` (m)."""

    model_config = ConfigDict(extra="forbid")
    type: Literal["box"] = "box"
    name: str = Field(description="what the box is, e.g. 'platform' or 'seat'")
    size: tuple[float, float, float] = Field(description="x, y, z extents, m")
    position: tuple[float, float, float] = Field(description="centre, world frame, m")
    friction: float = Field(default=1.0, gt=0, description="Coulomb friction coefficient")

    @property
    def top(self) -> float:
        """Height of the top face, m."""
        return self.position[2] + 0.5 * self.size[2]


SceneObject = Box
Scene = list[SceneObject]
