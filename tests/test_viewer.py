"""The browser viewer (``h5gym view``): its scene from a trajectory file, the missing-extra message,
and the page in a real headless Chromium showing the robot in its colours."""

from __future__ import annotations

import importlib.util
import os
import signal
import socket
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from h5gym.cli import main
from h5gym.palette import BODY_RGB, LEFT_SOLE_RGB, RIGHT_SOLE_RGB
from h5gym.pipeline import generate
from h5gym.trajfile import load_trajectory, save_trajectory
from h5gym.viewer.scene import viewer_scene
from h5gym.viewer.screenshot import chromium_path, screenshot


@pytest.fixture(scope="module")
def walk_file(short_walk: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The short walk, equilibrated, as a trajectory file."""
    path = tmp_path_factory.mktemp("viewer") / "short_walk.npz"
    return save_trajectory(path, generate(short_walk).trajectory)


def _inside(point: np.ndarray, polygon: np.ndarray) -> bool:
    """Point (2,) in the counter-clockwise convex polygon (K, 2), boundary included (1 mm)."""
    edges = np.roll(polygon, -1, axis=0) - polygon
    to_point = point - polygon
    return bool(
        np.all(edges[:, 0] * to_point[:, 1] - edges[:, 1] * to_point[:, 0] >= -1e-3 * np.hypot(*edges.T))
    )


def test_scene_support_polygons_hold_the_desired_zmp_and_footprints_match_the_schedule(
    walk_file: Path,
) -> None:
    traj = load_trajectory(walk_file)
    scene = viewer_scene(traj)
    assert len(scene.support) == len(traj.t)
    # The desired ZMP of an authored walk lies in the support polygon of the soles in contact.
    inside = [_inside(scene.zmp_desired[i, :2], scene.support[i][:, :2]) for i in range(len(traj.t))]
    assert np.mean(inside) > 0.98
    # One footprint per contact interval of the schedule; left soles on the left (y > 0).
    intervals = sum(int(np.sum(np.diff(np.r_[0, c.astype(int)]) == 1)) for c in traj.contacts.T)
    assert len(scene.footprints) == intervals
    for corners, limb in scene.footprints:
        if limb.endswith("leg"):
            assert (corners[:, 1].mean() > 0) == limb.startswith("left")
    # The root pose is the file's, the quaternion reordered to (w, x, y, z).
    np.testing.assert_allclose(scene.root_wxyz[:, 0], traj.q[:, 6])
    assert scene.index_at(traj.t[-1] + 5.0) == len(traj.t) - 1 and scene.index_at(-1.0) == 0


def test_coloured_urdf_paints_the_soles_apart_from_the_body(walk_file: Path) -> None:
    scene = viewer_scene(load_trajectory(walk_file))
    root = ET.fromstring(scene.urdf)
    colours: dict[str, tuple[int, ...]] = {}
    for link in root.iter("link"):
        for visual in link.iter("visual"):
            rgba = visual.find("material/color").get("rgba")  # type: ignore[union-attr]
            colours[str(link.get("name"))] = tuple(round(255 * float(v)) for v in rgba.split()[:3])  # type: ignore[union-attr]
    # H5's soles are the visuals of the ankle links the contact frames hang from.
    assert colours["l_leg6_link"] == LEFT_SOLE_RGB
    assert colours["r_leg6_link"] == RIGHT_SOLE_RGB
    assert colours["torso"] == BODY_RGB


def test_view_without_the_extra_is_one_line_naming_make_setup_viewer(
    walk_file: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "viser" else real(name, *a)
    )
    assert main(["view", str(walk_file)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "make setup-viewer" in err and "viser" in err


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.slow
@pytest.mark.skipif(
    importlib.util.find_spec("viser") is None or importlib.util.find_spec("yourdfpy") is None,
    reason="the viewer extra is not installed (make setup-viewer)",
)
@pytest.mark.skipif(
    chromium_path() is None,
    reason="Chromium is not installed (Debian: apt-get install chromium; .ci/run does)",
)
def test_page_in_headless_chromium_shows_the_robot(walk_file: Path, tmp_path: Path) -> None:
    from PIL import Image

    port = _free_port()
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    command = ["import sys; from h5gym.cli import main; sys.exit(main())", "view", str(walk_file)]
    server = subprocess.Popen(
        [sys.executable, "-c", *command, "--port", str(port)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
    )
    try:
        url = None
        deadline = time.monotonic() + 120
        assert server.stdout is not None
        while url is None and time.monotonic() < deadline:
            line = server.stdout.readline()
            if not line:
                break
            if line.startswith("h5gym view:"):
                url = line.split(" at ")[1].split()[0]
        assert url == f"http://127.0.0.1:{port}", url
        # On a loaded machine the scene (the floor first, the robot's meshes after it) can arrive over
        # the websocket after Chromium's virtual time budget: a page without the robot's blue body is
        # shot again with a longer budget (at most three times).
        for attempt in range(3):
            shot = screenshot(url, tmp_path / "page.png", size=(1200, 800), budget_ms=15000 * (attempt + 1))
            image = np.asarray(Image.open(shot).convert("RGB")).astype(int)
            h, w, _ = image.shape
            middle = image[int(0.25 * h) : int(0.75 * h), int(0.25 * w) : int(0.7 * w)]
            r, g, b = middle[..., 0], middle[..., 1], middle[..., 2]
            body = (b - r > 40) & (b > 100)
            if middle.std() > 10 and body.sum() > 500:
                break
        # The page is not blank, and the robot's blue body (shaded) is there: the floor grid and the
        # background are grey and white, the panel sits at the right edge.
        assert middle.std() > 10
        assert body.sum() > 500, f"{body.sum()} body-coloured pixels in the middle"
        # Its soles too: orange (red well above blue) or purple.
        soles = ((r - b > 80) & (g > 60)) | ((b - g > 60) & (r - g > 40))
        assert soles.sum() > 20
    finally:
        server.send_signal(signal.SIGTERM)
        try:
            code = server.wait(timeout=20)
        except subprocess.TimeoutExpired:
            server.kill()
            raise
    assert code == 0
