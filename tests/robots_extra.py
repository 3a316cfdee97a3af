"""Whether the optional robots extra (the example-robot-data package) is installed, for skipping."""

from __future__ import annotations

from importlib import metadata

import pytest

try:
    metadata.distribution("example-robot-data")
    HAS_ROBOTS = True
except metadata.PackageNotFoundError:
    HAS_ROBOTS = False
#: Skips a test that needs G1's or Romeo's URDF and meshes when the extra is not installed.
needs_robots = pytest.mark.skipif(
    not HAS_ROBOTS, reason="needs the example-robot-data package (make setup-robots installs it)"
)
