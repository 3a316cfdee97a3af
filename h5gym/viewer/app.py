"""The viewer's page: a viser server showing a :class:`~h5gym.viewer.scene.ViewerScene`.

The robot (its URDF through yourdfpy, in the video's colours) replays the trajectory; the GUI
panel has a time slider, a play checkbox and a speed; the floor carries a grid of
:data:`~h5gym.palette.FLOOR_TILE_M` cells, the motion's footprints (faint, by side), the desired
ZMP path (black) and the multibody ZMP path (red), and at the slider's time the two ZMPs (spheres)
and the support polygon (green).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from h5gym.palette import FLOOR_TILE_M, SUPPORT_RGB, ZMP_DESIRED_RGB, ZMP_MEASURED_RGB, part_rgb
from h5gym.viewer.scene import ViewerScene

#: Lift of the floor marks above the floor, m (drawn over the grid, under the soles' tops).
LIFT_M = np.array([0.0, 0.0, 0.002])


def _segments(polygon: np.ndarray) -> np.ndarray:
    """The closed outline of a polygon (K, 3) as K segments (K, 2, 3)."""
    return np.stack([polygon, np.roll(polygon, -1, axis=0)], axis=1)


def _path_segments(path: np.ndarray) -> np.ndarray:
    """A polyline (T, 3) as T - 1 segments (T - 1, 2, 3), NaN samples left out."""
    pairs = np.stack([path[:-1], path[1:]], axis=1)
    return pairs[np.isfinite(pairs).all(axis=(1, 2))]


class ViewerApp:
    """A viser server showing ``scene``; :meth:`run` serves until interrupted.

    Args:
        scene: what to show.
        host: interface to listen on (default 127.0.0.1: this machine only).
        port: TCP port (viser moves to the next free one if it is taken).
        title: the page's title line (e.g. the file name).
    """

    def __init__(
        self, scene: ViewerScene, host: str = "127.0.0.1", port: int = 8080, title: str = ""
    ) -> None:
        import viser
        import yourdfpy
        from viser.extras import ViserUrdf

        self.scene = scene
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.server.gui.configure_theme(
            control_layout="collapsible", show_logo=False, show_share_button=False
        )
        s = self.server.scene
        extent = np.ptp(scene.root_position[:, :2], axis=0).max() + 3.0
        middle = 0.5 * (scene.root_position[:, :2].min(axis=0) + scene.root_position[:, :2].max(axis=0))
        s.add_grid(
            "/floor",
            width=float(extent),
            height=float(extent),
            cell_size=FLOOR_TILE_M,
            section_size=1.0,
            position=(float(middle[0]), float(middle[1]), 0.0),
        )
        for k, (corners, limb) in enumerate(scene.footprints):
            s.add_line_segments(
                f"/footprints/{k}",
                _segments(corners + LIFT_M),
                part_rgb(limb),
                thickness=0.004,
            )
        s.add_line_segments(
            "/zmp_desired_path", _path_segments(scene.zmp_desired), ZMP_DESIRED_RGB, thickness=0.004
        )
        s.add_line_segments("/zmp_path", _path_segments(scene.zmp), ZMP_MEASURED_RGB, thickness=0.003)
        self._zmp_desired = s.add_icosphere("/zmp_desired", radius=0.02, color=ZMP_DESIRED_RGB)
        self._zmp = s.add_icosphere("/zmp", radius=0.015, color=ZMP_MEASURED_RGB)
        self._support: Any = None
        self._root = s.add_frame("/robot", show_axes=False)
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "robot.urdf"
            path.write_text(scene.urdf)
            urdf = yourdfpy.URDF.load(str(path), build_scene_graph=True, load_meshes=True)
        self._urdf = ViserUrdf(self.server, urdf, root_node_name="/robot")
        names = self._urdf.get_actuated_joint_names()
        self._joints = np.stack([scene.joints[n] for n in names], axis=1)  # (T, n), viser's order
        # looking at the robot's first posture from the front right, as the video's camera
        start = scene.root_position[0]
        self.server.initial_camera.position = (float(start[0]) + 1.8, float(start[1]) - 1.6, 1.3)
        self.server.initial_camera.look_at = (float(start[0]), float(start[1]), 0.55)

        gui = self.server.gui
        gui.add_markdown(f"**{title or scene.name}**  \n{scene.t[-1]:.2f} s, {len(scene.t)} samples")
        gui.add_markdown("black: desired ZMP · red: multibody ZMP · green: support polygon")
        self.slider = gui.add_slider(
            "time (s)",
            min=float(scene.t[0]),
            max=float(scene.t[-1]),
            step=float(scene.t[1] - scene.t[0]),
            initial_value=float(scene.t[0]),
        )
        self.playing = gui.add_checkbox("play", initial_value=False)
        self.speed = gui.add_slider("speed (× real time)", min=0.1, max=2.0, step=0.1, initial_value=1.0)
        self.slider.on_update(lambda _: self.show(self.scene.index_at(self.slider.value)))
        self.show(0)

    @property
    def url(self) -> str:
        """The page's address."""
        host = self.server.get_host()
        return f"http://{host}:{self.server.get_port()}"

    def show(self, i: int) -> None:
        """Put the robot, the ZMPs and the support polygon at sample ``i``."""
        scene = self.scene
        with self.server.atomic():
            self._root.position = scene.root_position[i]
            self._root.wxyz = scene.root_wxyz[i]
            self._urdf.update_cfg(self._joints[i])
            for handle, point in ((self._zmp_desired, scene.zmp_desired[i]), (self._zmp, scene.zmp[i])):
                handle.visible = bool(np.isfinite(point).all())
                if handle.visible:
                    handle.position = point + LIFT_M
            polygon = scene.support[i]
            if self._support is not None:
                self._support.remove()
                self._support = None
            if len(polygon) >= 2:
                self._support = self.server.scene.add_line_segments(
                    "/support", _segments(polygon + LIFT_M), SUPPORT_RGB, thickness=0.008
                )

    def run(self) -> None:
        """Serve until interrupted (Ctrl-C raises KeyboardInterrupt here); while ``play`` is ticked,
        advance the slider at the chosen speed."""
        period = 1.0 / 30.0
        try:
            while True:
                time.sleep(period)
                if self.playing.value:
                    t = self.slider.value + period * self.speed.value
                    self.slider.value = float(self.scene.t[0] if t > self.scene.t[-1] else t)  # type: ignore[misc]
        finally:
            self.server.stop()
