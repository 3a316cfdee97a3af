"""Plugin discovery, building motions safely, and the ``validate`` and ``plugins`` commands.

"Authoring a new motion type is one file": :data:`STAND_STILL` is a complete plugin, written into
a temporary ``H5GYM_PLUGIN_PATH`` directory and used through the motion file like a built-in one.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from collections.abc import Callable, Iterator, Mapping
from importlib.metadata import EntryPoint, entry_points
from pathlib import Path

import numpy as np
import pytest

from h5gym.cli import main
from h5gym.dynamics.zmp import cog_positions
from h5gym.errors import H5GymError, InfeasibleMotionError, MotionSpecError
from h5gym.motion import registry
from h5gym.motion.exceptions import PluginError
from h5gym.motion.loader import load_motion
from h5gym.motion.registry import available_plugins, build_motion, get_plugin, plugin_sources

STAND_STILL = '''
"""Standing still: the standing posture, soles flat on the floor under the hips."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from pydantic import Field

from h5gym.dynamics.robot import Robot
from h5gym.dynamics.wbt import EndEffectorTrajectory, WholeBodyTrajectory
from h5gym.dynamics.zmp import cog_positions
from h5gym.motion.plugin import MotionParams, MotionPlugin
from h5gym.scene import Scene


class StandStillParams(MotionParams):
    """Parameters of standing still."""

    duration: float = Field(1.0, gt=0, le=60, description="how long to stand, s")


class StandStill(MotionPlugin):
    """Standing still on flat ground."""

    name = "stand_still"
    Params = StandStillParams

    def build(self, params: MotionParams, robot: Robot, scene: Scene, dt: float) -> WholeBodyTrajectory:
        assert isinstance(params, StandStillParams)
        t = np.arange(round(params.duration / dt) + 1) * dt
        n = len(t)
        upright = np.tile(np.eye(3), (n, 1, 1))
        legs = [limb for limb in robot.limbs.values() if limb.name.endswith("leg")]
        feet = {
            leg.name: EndEffectorTrajectory(np.tile([leg.root_offset[0], leg.root_offset[1], 0.0], (n, 1)),
                                            upright.copy())
            for leg in legs
        }
        joints = np.zeros((n, len(robot.joint_names)))
        for joint, angle in robot.standing_joints.items():
            joints[:, robot.joint_names.index(joint)] = angle
        wbt = WholeBodyTrajectory(
            robot=robot, t=t, torso_pos=np.tile([0.0, 0.0, robot.standing_torso_height], (n, 1)),
            torso_rot=upright, joints=joints, end_effectors=feet,
            contacts={name: np.full(n, c.limb in feet) for name, c in robot.contacts.items()},
            zmp_ref=np.zeros((n, 3)), support_normal=np.tile([0.0, 0.0, 1.0], (n, 1)), name="stand_still",
        )
        zmp = np.zeros((n, 3))
        zmp[:, :2] = cog_positions(robot, wbt.configurations())[:, :2]
        return replace(wbt, zmp_ref=zmp)
'''

#: Plugins that build wrongly, each derived from StandStill (the file imports it by path).
FAULTY = """
from dataclasses import replace

import numpy as np

from h5gym.errors import InfeasibleMotionError
from stand_still_base import StandStill


class Raises(StandStill):
    name = "raises"

    def build(self, params, robot, scene, dt):
        return 1 / 0


class WrongType(StandStill):
    name = "wrong_type"

    def build(self, params, robot, scene, dt):
        return {"t": []}


class Malformed(StandStill):
    name = "malformed"

    def build(self, params, robot, scene, dt):
        wbt = super().build(params, robot, scene, dt)
        return replace(wbt, zmp_ref=wbt.zmp_ref[:-1])


class WrongDt(StandStill):
    name = "wrong_dt"

    def build(self, params, robot, scene, dt):
        return super().build(params, robot, scene, 2 * dt)


class Infeasible(StandStill):
    name = "infeasible"

    def build(self, params, robot, scene, dt):
        raise InfeasibleMotionError("foot out of reach", time_s=0.5, limb="left_leg")


class BadScene(StandStill):
    name = "bad_scene"

    def default_scene(self, params):
        raise KeyError("platform")
"""


@pytest.fixture
def plugin_dir(install_plugins: Callable[[Mapping[str, str]], Path]) -> Path:
    """A plugin directory holding the stand-still plugin; the installed entry points are hidden."""
    return install_plugins({"stand_still.py": STAND_STILL})


@pytest.fixture
def faulty(plugin_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """The faulty plugins, next to the stand-still one."""
    library = tmp_path / "library"
    library.mkdir()
    (library / "stand_still_base.py").write_text(STAND_STILL)
    monkeypatch.syspath_prepend(str(library))
    (plugin_dir / "faulty.py").write_text(FAULTY)
    return plugin_dir / "faulty.py"


def write(tmp_path: Path, text: str, name: str = "motion.yaml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def test_a_new_motion_type_is_one_file(plugin_dir: Path, tmp_path: Path) -> None:
    assert list(available_plugins()) == ["stand_still"]
    path = write(tmp_path, "plugin: stand_still\nrobot: h5\nparams: {duration: 1.0}\n")
    loaded = load_motion(path)
    wbt = build_motion(loaded)
    wbt.validate()
    assert wbt.dt == pytest.approx(0.005)
    assert len(wbt) == 201
    assert wbt.duration == pytest.approx(1.0)
    q = wbt.configurations()
    cog = cog_positions(loaded.robot, q)
    np.testing.assert_allclose(wbt.zmp_ref[:, :2], cog[:, :2], atol=1e-12)
    np.testing.assert_allclose(q, q[0:1].repeat(len(q), axis=0), atol=1e-12)  # it stands still
    knees = [q[0, limb.q_index[3]] for name, limb in loaded.robot.limbs.items() if name.endswith("leg")]
    assert knees[0] == pytest.approx(knees[1]) and knees[0] > 0  # both knees bend alike


def test_build_motion_takes_the_sample_period(plugin_dir: Path, tmp_path: Path) -> None:
    loaded = load_motion(write(tmp_path, "plugin: stand_still\ngenerator: {dt: 0.01}\n"))
    assert len(build_motion(loaded)) == 101
    assert len(build_motion(loaded, 0.02)) == 51


def test_path_plugin_source(plugin_dir: Path) -> None:
    source = plugin_sources()["stand_still"]
    assert source.origin == str((plugin_dir / "stand_still.py").resolve())
    assert source.error is None
    assert get_plugin("stand_still") is source.plugin


def test_files_starting_with_underscore_are_skipped(plugin_dir: Path) -> None:
    (plugin_dir / "_helpers.py").write_text("raise RuntimeError('never imported')\n")
    (plugin_dir / "__init__.py").write_text("")
    assert list(plugin_sources()) == ["stand_still"]


def test_unknown_plugin(plugin_dir: Path) -> None:
    with pytest.raises(MotionSpecError) as info:
        get_plugin("stand_stil")
    assert (
        str(info.value)
        == "plugin: unknown plugin 'stand_stil'; did you mean 'stand_still'? installed: stand_still"
    )


def test_earlier_directory_shadows_later(
    plugin_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    first = tmp_path / "first"
    first.mkdir()
    (first / "mine.py").write_text(STAND_STILL.replace('"""Standing still on flat ground."""', '"""Mine."""'))
    monkeypatch.setenv(registry.PLUGIN_PATH_ENV, os.pathsep.join([str(first), str(plugin_dir), ""]))
    assert get_plugin("stand_still").__doc__ == "Mine."


def test_missing_plugin_directory(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(registry.PLUGIN_PATH_ENV, str(tmp_path / "nowhere"))
    with pytest.raises(H5GymError) as info:
        available_plugins()
    assert str(info.value) == f"H5GYM_PLUGIN_PATH: {str(tmp_path / 'nowhere')!r} is not a directory"


BROKEN_FILES = {
    "syntax": ("x = (\n", "failed to import: SyntaxError: '(' was never closed at {file}:1"),
    "missing_module": (
        "import no_such_module_h5gym\n",
        "failed to import: ModuleNotFoundError: No module named 'no_such_module_h5gym' at {file}:1",
    ),
    "raising": (
        "\n\nraise RuntimeError('no robot here')\n",
        "failed to import: RuntimeError: no robot here at {file}:3",
    ),
    "empty": ("X = 1\n", "is not usable: the file defines no MotionPlugin subclass"),
}


@pytest.mark.parametrize(
    ("stem", "source", "reason"), [(k, *v) for k, v in BROKEN_FILES.items()], ids=list(BROKEN_FILES)
)
def test_plugin_file_that_does_not_load(plugin_dir: Path, stem: str, source: str, reason: str) -> None:
    file = (plugin_dir / f"{stem}.py").resolve()
    file.write_text(source)
    assert "stand_still" in available_plugins()  # one broken plugin hides no other
    assert stem not in available_plugins()
    with pytest.raises(PluginError) as info:
        get_plugin(stem)
    assert str(info.value) == f"plugin {stem!r} ({file}) {reason.format(file=file)}"
    assert info.value.plugin == stem


PLUGIN_HEAD = "from h5gym.motion.plugin import MotionParams, MotionPlugin\n\n"
BAD_CLASSES = {
    "nameless": (
        "class Nameless(MotionPlugin):\n    Params = MotionParams\n\n"
        "    def build(self, *a):\n        pass\n",
        "Nameless",
        "is not usable: class Nameless has no name (set the class attribute name = '...')",
    ),
    "no_build": (
        "class NoBuild(MotionPlugin):\n    name = 'no_build'\n    Params = MotionParams\n",
        "no_build",
        "is not usable: class NoBuild does not implement build",
    ),
    "bad_params": (
        "class BadParams(MotionPlugin):\n    name = 'bad_params'\n    Params = dict\n\n"
        "    def build(self, *a):\n        pass\n",
        "bad_params",
        "is not usable: class BadParams: Params must be a MotionParams subclass, got <class 'dict'>",
    ),
}


@pytest.mark.parametrize(("source", "name", "reason"), list(BAD_CLASSES.values()), ids=list(BAD_CLASSES))
def test_plugin_class_that_is_not_usable(plugin_dir: Path, source: str, name: str, reason: str) -> None:
    file = plugin_dir / "bad.py"
    file.write_text(PLUGIN_HEAD + source)
    with pytest.raises(PluginError) as info:
        get_plugin(name)
    assert str(info.value) == f"plugin {name!r} ({file.resolve()}) {reason}"


def test_abstract_base_in_a_plugin_file_is_not_a_plugin(plugin_dir: Path) -> None:
    (plugin_dir / "family.py").write_text(
        PLUGIN_HEAD
        + textwrap.dedent("""\
        class Base(MotionPlugin):
            Params = MotionParams


        class Child(Base):
            name = "child"

            def build(self, params, robot, scene, dt):
                raise NotImplementedError
        """)
    )
    assert list(available_plugins()) == ["child", "stand_still"]


def _line_of(file: Path, text: str) -> int:
    return next(k for k, line in enumerate(file.read_text().splitlines(), 1) if text in line)


BUILD_FAILURES = {
    "raises": "failed in build: ZeroDivisionError: division by zero at {file}:{line}",
    "wrong_type": "returned dict, not a WholeBodyTrajectory",
    "malformed": "returned a malformed trajectory: zmp_ref must have shape (201, 3), got (200, 3)",
    "wrong_dt": "returned a malformed trajectory: sampled every 0.01 s, asked for 0.005 s",
}


@pytest.mark.parametrize(("plugin", "reason"), list(BUILD_FAILURES.items()), ids=list(BUILD_FAILURES))
def test_build_failure_names_the_plugin(faulty: Path, tmp_path: Path, plugin: str, reason: str) -> None:
    loaded = load_motion(write(tmp_path, f"plugin: {plugin}\n"))
    with pytest.raises(PluginError) as info:
        build_motion(loaded)
    expected = reason.format(file=faulty.resolve(), line=_line_of(faulty, "1 / 0"))
    assert str(info.value) == f"plugin {plugin!r} {expected}"


def test_deliberate_errors_of_a_plugin_pass_through(faulty: Path, tmp_path: Path) -> None:
    path = write(tmp_path, "plugin: infeasible\n")
    with pytest.raises(InfeasibleMotionError) as info:
        build_motion(load_motion(path))
    # located in the motion file, with the parameters (the plugin declares no pose_params: all)
    assert str(info.value) == (
        f"{path}: infeasible: limb left_leg, t = 0.500 s: foot out of reach "
        "(parameters that set this pose: duration)"
    )
    assert (info.value.limb, info.value.time_s, info.value.reason) == ("left_leg", 0.5, "foot out of reach")


def test_default_scene_failure_names_the_plugin(faulty: Path, tmp_path: Path) -> None:
    path = write(tmp_path, "plugin: bad_scene\n")
    with pytest.raises(PluginError) as info:
        load_motion(path)
    line = _line_of(faulty, "raise KeyError")
    assert (
        str(info.value)
        == f"plugin 'bad_scene' failed in default_scene: KeyError: 'platform' at {faulty.resolve()}:{line}"
    )
    assert load_motion(write(tmp_path, "plugin: bad_scene\nscene: []\n", name="given.yaml")).scene == []


@pytest.fixture
def fake_entry_points(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[list[EntryPoint]]:
    """Entry points of the group to be found instead of the installed ones (filled by the test)."""
    library = tmp_path / "ep_library"
    library.mkdir()
    (library / "ep_stand.py").write_text(STAND_STILL)
    monkeypatch.syspath_prepend(str(library))
    monkeypatch.setenv(registry.PLUGIN_PATH_ENV, "")
    found: list[EntryPoint] = []
    monkeypatch.setattr(registry, "entry_points", lambda group: [ep for ep in found if ep.group == group])
    registry._entry_point_plugins.cache_clear()
    yield found
    registry._entry_point_plugins.cache_clear()


def _ep(name: str, value: str) -> EntryPoint:
    return EntryPoint(name=name, value=value, group=registry.ENTRY_POINT_GROUP)


def test_entry_point_plugins(fake_entry_points: list[EntryPoint]) -> None:
    fake_entry_points += [
        _ep("stand_still", "ep_stand:StandStill"),
        _ep("gone", "ep_no_such_module:Gone"),
        _ep("renamed", "ep_stand:StandStill"),
        _ep("not_a_class", "ep_stand:np"),
        EntryPoint(name="other_group", value="ep_stand:StandStill", group="elsewhere"),
    ]
    sources = plugin_sources()
    assert list(sources) == ["gone", "not_a_class", "renamed", "stand_still"]
    assert list(available_plugins()) == ["stand_still"]
    assert sources["stand_still"].origin == "ep_stand:StandStill"
    assert str(sources["gone"].failure()) == (
        "plugin 'gone' (ep_no_such_module:Gone) failed to import: ModuleNotFoundError: "
        "No module named 'ep_no_such_module'"
    )
    assert sources["renamed"].error == (
        "is not usable: the entry point names class StandStill, whose name is 'stand_still'"
    )
    assert str(sources["not_a_class"].error).startswith("is not usable: <module 'numpy'")


def test_builtin_plugins_are_registered() -> None:
    names = {ep.name: ep.value for ep in entry_points(group=registry.ENTRY_POINT_GROUP)}
    assert names == {
        "walk": "h5gym_plugins.walk:Walk",
        "step_down": "h5gym_plugins.step_down:StepDown",
        "squat": "h5gym_plugins.squat:Squat",
        "stand_up_arms": "h5gym_plugins.stand_up_arms:StandUpArms",
        "stand_up_seated": "h5gym_plugins.stand_up_seated:StandUpSeated",
    }


def test_walk_from_the_issue(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(registry.PLUGIN_PATH_ENV, raising=False)
    path = write(
        tmp_path,
        """\
        plugin: walk            # which plugin builds it
        robot: h5
        params: {steps: 6, step_length: 0.15, step_width: 0.18, step_time: 1.0, step_height: 0.04}
        generator: {gain: 0.5, tol_mm: 1.0}
        """,
        name="walk.yaml",
    )
    loaded = load_motion(path)
    assert type(loaded.plugin).__module__ == "h5gym_plugins.walk"
    wbt = build_motion(loaded)
    wbt.validate()
    assert wbt.dt == pytest.approx(0.005)
    with pytest.raises(MotionSpecError) as info:
        load_motion(path, {"steps": -3})
    assert str(info.value) == f"{path}: params.steps: must be >= 1, got -3 (from an override)"


# The commands, in process.


def test_validate_ok(plugin_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write(tmp_path, "plugin: stand_still\n")
    equilibrated = "equilibrated: mean ZMP error 0.0 -> 0.00 mm in 0 iterations"  # the ZMP is the COG's
    assert main(["validate", str(path)]) == 0
    assert (
        capsys.readouterr().out == f"{path}: ok (plugin stand_still, 201 samples, 1.000 s; {equilibrated})\n"
    )
    assert main(["validate", str(path), "--set", "duration=2", "--set", "duration=0.5"]) == 0
    assert (
        capsys.readouterr().out == f"{path}: ok (plugin stand_still, 101 samples, 0.500 s; {equilibrated})\n"
    )
    assert main(["validate", str(path), "--no-equilibrate"]) == 0
    assert capsys.readouterr().out == f"{path}: ok (plugin stand_still, 201 samples, 1.000 s)\n"


@pytest.mark.parametrize(
    ("text", "args", "message"),
    [
        (
            "plugin: stand_still\nparams:\n  duration: -1\n",
            [],
            "{path}:3: params.duration: must be > 0, got -1",
        ),
        (
            "plugin: stand_still\n",
            ["--set", "duraton=2"],
            "{path}: params.duraton: unknown field; did you mean 'duration'? (from an override)",
        ),
        (
            "plugin: stand_still\n",
            ["--set", "duration"],
            "--set 'duration': expected KEY=VALUE, e.g. steps=10",
        ),
    ],
)
def test_validate_error_is_one_line(
    plugin_dir: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    text: str,
    args: list[str],
    message: str,
) -> None:
    path = write(tmp_path, text)
    assert main(["validate", str(path), *args]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == f"h5gym validate: error: {message.format(path=path)}\n"


def test_validate_reports_a_faulty_plugin(
    faulty: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["validate", str(write(tmp_path, "plugin: malformed\n"))]) == 2
    assert capsys.readouterr().err == (
        "h5gym validate: error: plugin 'malformed' returned a malformed trajectory: "
        "zmp_ref must have shape (201, 3), got (200, 3)\n"
    )


def test_plugins_lists_parameters(plugin_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plugins"]) == 0
    lines = capsys.readouterr().out.splitlines()
    origin = (plugin_dir / "stand_still.py").resolve()
    assert lines[0] == f"stand_still: Standing still on flat ground. ({origin})"
    assert lines[1].split() == ["parameter", "type", "default", "description"]
    assert lines[2] == "  duration   float > 0, <= 60  1.0      how long to stand, s"


def test_plugins_reports_broken_ones(plugin_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    broken = plugin_dir / "broken.py"
    broken.write_text("import no_such_module_h5gym\n")
    assert main(["plugins"]) == 2
    captured = capsys.readouterr()
    assert captured.out.startswith("stand_still: ")
    assert captured.err == (
        f"h5gym plugins: error: plugin 'broken' ({broken.resolve()}) failed to import: ModuleNotFoundError: "
        f"No module named 'no_such_module_h5gym' at {broken.resolve()}:1\n"
    )


def test_plugins_schema(plugin_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plugins", "--schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert schema["title"] == "h5gym motion file"
    assert schema["properties"]["plugin"]["const"] == "stand_still"
    params = schema["$defs"][schema["properties"]["params"]["$ref"].split("/")[-1]]
    assert params["properties"]["duration"]["exclusiveMinimum"] == 0


def test_command_exit_code_and_no_traceback(faulty: Path, tmp_path: Path) -> None:
    """The installed ``h5gym`` command: a plugin raising in build is exit code 2 and one line."""
    path = write(tmp_path, "plugin: raises\n")
    env = {
        **os.environ,
        registry.PLUGIN_PATH_ENV: str(faulty.parent),
        "PYTHONPATH": os.pathsep.join([str(tmp_path / "library"), os.environ.get("PYTHONPATH", "")]),
    }
    command = Path(sys.executable).with_name("h5gym")
    done = subprocess.run(
        [str(command), "validate", str(path)],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        check=False,
    )
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    assert done.stderr.startswith("h5gym validate: error: plugin 'raises' failed in build: ZeroDivisionError")
    assert done.stderr.count("\n") == 1


def test_plugin_file_named_like_an_installed_plugin_is_an_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """A plugin file defining ``walk`` does not silently replace the built-in walk: both files named."""
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "my_walk.py").write_text(STAND_STILL.replace('name = "stand_still"', 'name = "walk"'))
    monkeypatch.setenv(registry.PLUGIN_PATH_ENV, str(folder))
    mine = str((folder / "my_walk.py").resolve())
    builtin = str(Path(sys.modules[get_plugin("squat").__module__].__file__ or "").parent / "walk.py")
    with pytest.raises(PluginError) as info:
        get_plugin("walk")
    message = str(info.value)
    assert mine in message and builtin in message and "h5gym_plugins.walk:Walk" in message
    assert "walk" not in available_plugins() and "squat" in available_plugins()
    assert main(["plugins"]) == 2
    out, err = capsys.readouterr()
    assert "walk:" not in out and "squat:" in out
    assert err.count("\n") == 1 and mine in err and builtin in err and "Traceback" not in err
