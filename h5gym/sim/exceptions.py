"""Named errors of the simulation layer."""

from __future__ import annotations

from h5gym.errors import H5GymError


class SimulationError(H5GymError):
    """The simulated world cannot be built or driven as asked (bad gains, unknown link, shapes)."""


class DisplayUnavailableError(SimulationError):
    """A GUI window was asked for but no display is available (``DISPLAY`` is unset)."""
