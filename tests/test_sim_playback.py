"""End to end: a walk the generator equilibrated stays up when played open loop; its input falls."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from h5gym.pipeline import generate
from h5gym.sim import H5World, PlaybackLog, play, scene_of
from h5gym.trajfile import TrajectoryFile

WALK = """\
plugin: walk
robot: h5
params: {steps: 3, step_length: 0.15, step_width: 0.18, step_time: 1.0, step_height: 0.04}
generator: {gain: 0.5, tol_mm: 1.0}
"""


@pytest.fixture(scope="module")
def walk_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("motions") / "walk.yaml"
    path.write_text(WALK)
    return path


def played(traj: TrajectoryFile) -> PlaybackLog:
    with H5World(traj.robot(), scene=scene_of(traj)) as world:
        return play(world, traj)


@pytest.mark.slow
def test_equilibrated_walk_stays_up_and_tracks_its_zmp(walk_file: Path) -> None:
    traj = generate(walk_file).trajectory
    log = played(traj)
    assert log.fall_time_s is None
    assert len(log.t) == len(traj.t)
    np.testing.assert_allclose(log.torso_position[-1], traj.q[-1, :3], atol=0.02)
    # Open loop, rigid contacts: touchdown impacts make spikes, the mean stays a few cm.
    assert np.nanmean(log.zmp_error) < 0.04


def test_unequilibrated_walk_falls(walk_file: Path) -> None:
    traj = generate(walk_file, max_iter=0).trajectory
    log = played(traj)
    assert log.fall_time_s is not None
    assert log.fell[-1]
