"""The browser viewer of trajectory files (``h5gym view FILE.npz``), an optional extra.

Built on viser (with yourdfpy for the URDF): one Python process serves the page and drives it
through a websocket, with the robot replaying the trajectory, a time slider and a play button,
the desired and multibody ZMP and the support polygons. :mod:`h5gym.viewer.scene` prepares what is
drawn (numpy and the core's kinematics, no viser); :mod:`h5gym.viewer.app` puts it in the page.
Install the extra with ``make setup-viewer`` (``pip install -e '.[viewer]'``).

Why viser rather than Pinocchio's ``MeshcatVisualizer`` (both were tried on H5 and both render in
headless Chromium): viser serves the page from this process and gives the page widgets whose
changes call back into Python (the time slider, play, speed), besides line segments and spheres
for the ZMPs and polygons, and yourdfpy carries the URDF's material colours to it; meshcat runs a
separate ZMQ server process, has no Python-side widgets (a time slider only by uploading a recorded
animation to its own player) and its Python package had its last release in 2021.
"""

from __future__ import annotations

import importlib.util

from h5gym.errors import H5GymError

#: The packages of the ``viewer`` extra.
VIEWER_PACKAGES = ("viser", "yourdfpy")


class ViewerUnavailableError(H5GymError):
    """The viewer extra is not installed; the message names the make target that installs it."""


def require_viewer() -> None:
    """Check that the viewer's packages can be imported.

    Raises:
        ViewerUnavailableError: one is missing (one line naming ``make setup-viewer``).
    """
    missing = [name for name in VIEWER_PACKAGES if importlib.util.find_spec(name) is None]
    if missing:
        raise ViewerUnavailableError(
            f"h5gym view needs the optional extra h5gym[viewer] ({', '.join(missing)} not installed): "
            "run `make setup-viewer`"
        )
