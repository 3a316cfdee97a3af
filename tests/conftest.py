"""Shared fixtures: H5, and a second humanoid with other proportions and other names.

The second humanoid checks that nothing in the core depends on H5's numbers or on its link and
joint names: it is built from H5's parameter file with every length and mass changed and every
link and joint renamed (``l_hip_yaw`` -> ``LeftHipYaw``, ``torso`` -> ``Pelvis``, ``l_sole`` ->
``LeftFoot``...).
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import pytest
import yaml

from h5gym.dynamics.robot import Robot, build_robot
from h5gym.envs.cache import CACHE_ENV
from h5gym.motion import registry
from h5gym.robots import load_robot
from h5gym.robots.builder import HumanoidParams, build_robot_file, build_urdf

H5_DIR = Path(__file__).resolve().parents[1] / "h5gym" / "robots" / "h5"
H5_PARAMS = H5_DIR / "h5_params.yaml"

#: Whole-word renamings of the canonical names; the rest is CamelCased (l_knee_pitch -> LeftKneePitch).
_WORDS = {"l": "Left", "r": "Right", "torso": "Pelvis", "sole": "Foot", "palm": "Hand", "fixed": "Mount"}


def urdf_names(urdf: str) -> set[str]:
    """Every link and joint name of a URDF text."""
    root = ET.fromstring(urdf)
    return {e.get("name", "") for e in root if e.tag in ("link", "joint")}


def _rename(name: str) -> str:
    return "".join(_WORDS.get(w, w.capitalize()) for w in name.split("_"))


def second_humanoid_params() -> HumanoidParams:
    """H5's parameters with other lengths, masses, contact sizes and every link and joint renamed."""
    data = yaml.safe_load(H5_PARAMS.read_text())
    data["name"] = "second"
    data["torso"].update(mass=21.0, size=[0.24, 0.36, 0.52], center=[0.0, 0.0, 0.18])
    leg, arm = data["leg"], data["arm"]
    leg.update(
        root_offset=[0.01, 0.12, -0.12],
        upper_length=0.41,
        lower_length=0.37,
        end_offset=[0.03, 0.0, -0.06],
        contact_size=[0.26, 0.15],
    )
    arm.update(
        root_offset=[0.02, 0.24, 0.38],
        upper_length=0.27,
        lower_length=0.23,
        end_offset=[0.0, 0.0, -0.06],
        contact_size=[0.10, 0.07],
    )
    for link, scale in zip(leg["links"], (1.5, 1.2, 1.8, 1.6, 2.0, 1.3), strict=True):
        link["mass"] = round(link["mass"] * scale, 6)
    for link, scale in zip(arm["links"], (0.8, 1.4, 1.9, 1.7, 0.9, 1.6), strict=True):
        link["mass"] = round(link["mass"] * scale, 6)
    data["head"]["mass"] = 3.1
    data["neck_offset"] = [0.0, 0.0, 0.45]
    data["standing_knee_rad"] = 0.45
    canonical = urdf_names(build_urdf(HumanoidParams.model_validate(data)))
    data["names"] = {name: _rename(name) for name in canonical}
    return HumanoidParams.model_validate(data)


@pytest.fixture(scope="session")
def h5() -> Robot:
    """The built-in H5."""
    return load_robot("h5")


@pytest.fixture(scope="session")
def second_humanoid(h5: Robot) -> Robot:
    """A differently proportioned humanoid sharing none of H5's link or joint names."""
    params = second_humanoid_params()
    urdf = build_urdf(params)
    robot = build_robot(urdf, build_robot_file(params, "second.urdf"))
    shared = urdf_names(urdf) & urdf_names(h5.urdf)
    assert not shared, f"second humanoid still uses H5 names: {sorted(shared)}"
    return robot


@pytest.fixture(params=["h5", "second_humanoid"])
def robot(request: pytest.FixtureRequest) -> Robot:
    """Each robot in turn: H5, then the second humanoid."""
    value: Robot = request.getfixturevalue(request.param)
    return value


@pytest.fixture(scope="session")
def short_walk(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The one-step walk of :data:`short_motions.SHORT_WALK` as a motion file."""
    from short_motions import SHORT_WALK

    path = tmp_path_factory.mktemp("motions") / "short_walk.yaml"
    path.write_text(yaml.safe_dump(SHORT_WALK))
    return path


@pytest.fixture(scope="session", autouse=True)
def _motion_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """Keep the on-disk cache of equilibrated motions out of the user's home during the tests."""
    old = os.environ.get(CACHE_ENV)
    os.environ[CACHE_ENV] = str(tmp_path_factory.mktemp("h5gym_cache"))
    yield
    if old is None:
        del os.environ[CACHE_ENV]
    else:
        os.environ[CACHE_ENV] = old


#: Where libraries the tests use write on their own unless told otherwise, and the variable that
#: tells them: matplotlib's font cache and config (``~/.cache/matplotlib``, ``~/.config/matplotlib``),
#: stable-baselines3's logger (an empty ``SB3-<time>`` folder in the system temp folder every
#: ``learn``) and PyTorch's compile cache (``torchinductor_<user>`` in the system temp folder).
SCRATCH_ENV = ("MPLCONFIGDIR", "SB3_LOGDIR", "TORCHINDUCTOR_CACHE_DIR")


@pytest.fixture(scope="session", autouse=True)
def _library_scratch(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """Point the libraries' own caches and logs into the session's temporary folder (also for the
    scripts and commands the tests run as subprocesses, which inherit the environment)."""
    with pytest.MonkeyPatch.context() as mp:
        for name in SCRATCH_ENV:
            mp.setenv(name, str(tmp_path_factory.mktemp(name.lower())))
        yield


@pytest.fixture(scope="session")
def walk_info() -> tuple[dict[str, Any], float]:
    """The bare built-in walk's ``info`` after ``reset(seed=0)`` and its control period, s (for
    tests that drive a controller's ``command`` with hand-made steps)."""
    env = gym.make("H5Walk-v0", controller=None)
    try:
        _, info = env.reset(seed=0)
        dt = 1.0 / env.unwrapped.control_hz
    finally:
        env.close()
    return dict(info), dt


@pytest.fixture
def install_plugins(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Callable[[Mapping[str, str]], Path]:
    """``install(files)``: write the plugin files (file name -> source) into one plugin directory
    named by ``H5GYM_PLUGIN_PATH`` and hide the installed entry points, so that only those plugins
    (and any written there later) are installed; returns the directory."""

    def install(files: Mapping[str, str]) -> Path:
        folder = tmp_path / "plugin_dir"
        folder.mkdir(exist_ok=True)
        for name, text in files.items():
            (folder / name).write_text(text)
        monkeypatch.setenv(registry.PLUGIN_PATH_ENV, str(folder))
        monkeypatch.setattr(registry, "_entry_point_plugins", lambda: {})
        return folder

    return install
