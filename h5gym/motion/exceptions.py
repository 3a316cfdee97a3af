"""Errors of motion plugins (a malformed motion file is :class:`~h5gym.errors.MotionSpecError`)."""

from __future__ import annotations

from h5gym.errors import H5GymError


class PluginError(H5GymError):
    """A motion plugin failed to load, raised while building, or built a malformed trajectory.

    Attributes:
        plugin: name of the plugin (for a plugin file that did not import: the file's stem).
        reason: what went wrong, in words, with the file and line where known.
    """

    def __init__(self, plugin: str, reason: str) -> None:
        self.plugin = plugin
        self.reason = reason
        super().__init__(f"plugin {plugin!r} {reason}")
