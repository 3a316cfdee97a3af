"""Motion files: validation, the one-line error of every malformed file, overrides, the schema.

The plugins here are fixture plugins written into a temporary ``H5GYM_PLUGIN_PATH`` directory, and
the installed entry points are hidden, so the messages (which list the installed plugins) are exact.
"""

from __future__ import annotations

import hashlib
import shutil
import textwrap
from collections.abc import Callable, Mapping
from pathlib import Path

import pytest

from h5gym.errors import MotionSpecError
from h5gym.motion.loader import load_motion, parse_overrides
from h5gym.motion.registry import available_plugins
from h5gym.motion.spec import JSON_SCHEMA_DIALECT, GeneratorSettings, motion_file_schema
from h5gym.robots import BUILTIN, urdf_path
from h5gym.scene import Box

FIXTURE_PLUGINS = '''
"""Fixture plugins: only their parameters and default scenes matter here."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from h5gym.motion.plugin import MotionParams, MotionPlugin
from h5gym.scene import Box


class PaceParams(MotionParams):
    """Parameters of pacing."""

    steps: int = Field(6, ge=1, description="number of steps")
    step_length: float = Field(0.15, gt=0, le=0.5, description="step length, m")
    gait: Literal["walk", "run"] = Field("walk", description="gait")
    weights: float | list[float] = Field(1.0, description="one weight or one per step")


class Pace(MotionPlugin):
    """Pacing on a platform (a fixture)."""

    name = "pace"
    Params = PaceParams

    def default_scene(self, params):
        return [Box(name="platform", size=(0.5, 0.5, 0.1), position=(0.0, 0.0, 0.05))]

    def build(self, params, robot, scene, dt):
        raise NotImplementedError


class HopParams(MotionParams):
    """Parameters of a hop: one is required."""

    height: float = Field(gt=0, description="hop height, m")


class Hop(MotionPlugin):
    """Hopping (a fixture with a required parameter)."""

    name = "hop"
    Params = HopParams

    def build(self, params, robot, scene, dt):
        raise NotImplementedError
'''


@pytest.fixture(autouse=True)
def fixture_plugins(install_plugins: Callable[[Mapping[str, str]], Path]) -> None:
    """Only the fixture plugins are installed."""
    install_plugins({"fixtures.py": FIXTURE_PLUGINS})


def write(tmp_path: Path, text: str, name: str = "walk.yaml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def spec_error(path: Path, overrides: dict[str, object] | None = None) -> str:
    with pytest.raises(MotionSpecError) as info:
        load_motion(path, overrides)
    return str(info.value)


# Each bad file and the message after "FILE": ":LINE: FIELD: what was expected, what was given".
BAD_FILES = {
    "flow mapping": (
        "plugin: pace\nrobot: h5\nparams: {steps: -3}\n",
        ":3: params.steps: must be >= 1, got -3",
    ),
    "block mapping": (
        "plugin: pace\nparams:\n  gait: run\n  steps: 0\n",
        ":4: params.steps: must be >= 1, got 0",
    ),
    "flow mapping over lines": (
        "plugin: pace\nparams: {steps: 2,\n         step_length: 0}\n",
        ":3: params.step_length: must be > 0, got 0",
    ),
    "upper bound": (
        "plugin: pace\nparams: {step_length: 0.8}\n",
        ":2: params.step_length: must be <= 0.5, got 0.8",
    ),
    "not an integer": (
        "plugin: pace\nparams: {steps: abc}\n",
        ":2: params.steps: must be an integer, got 'abc'",
    ),
    "fractional integer": (
        "plugin: pace\nparams: {steps: 1.5}\n",
        ":2: params.steps: must be an integer, got 1.5",
    ),
    "not a number": (
        "plugin: pace\nparams: {step_length: abc}\n",
        ":2: params.step_length: must be a number, got 'abc'",
    ),
    "not a choice": (
        "plugin: pace\nparams: {gait: hop}\n",
        ":2: params.gait: must be 'walk' or 'run', got 'hop'",
    ),
    "union": (
        "plugin: pace\nparams: {weights: abc}\n",
        ":2: params.weights: must be float | list[float], got 'abc'",
    ),
    "unknown parameter": (
        "plugin: pace\nparams:\n  steps: 3\n  stpes: 3\n",
        ":4: params.stpes: unknown field; did you mean 'steps'?",
    ),
    "unknown parameter, nothing close": (
        "plugin: pace\nparams: {zzz: 3}\n",
        ":2: params.zzz: unknown field; known fields: steps, step_length, gait, weights",
    ),
    "params not a mapping": ("plugin: pace\nparams: 3\n", ":2: params: must be a mapping, got 3"),
    "required parameter, no params": ("plugin: hop\n", ":1: params.height: required field missing"),
    "required parameter": (
        "plugin: hop\nrobot: h5\nparams: {}\n",
        ":3: params.height: required field missing",
    ),
    "unknown top-level key": ("plugin: pace\nsceen: []\n", ":2: sceen: unknown field; did you mean 'scene'?"),
    "gain": ("plugin: pace\ngenerator: {gain: 1.5}\n", ":2: generator.gain: must be < 1, got 1.5"),
    "tolerance": ("plugin: pace\ngenerator:\n  tol_mm: 0\n", ":3: generator.tol_mm: must be > 0, got 0"),
    "max_iter": ("plugin: pace\ngenerator: {max_iter: -1}\n", ":2: generator.max_iter: must be >= 0, got -1"),
    "method": (
        "plugin: pace\ngenerator: {method: fast}\n",
        ":2: generator.method: must be 'kagami', 'preview_control' or 'preview_control2', got 'fast'",
    ),
    "dt": ("plugin: pace\ngenerator: {dt: 0}\n", ":2: generator.dt: must be > 0, got 0"),
    "unknown generator key": (
        "plugin: pace\ngenerator: {gian: 0.3}\n",
        ":2: generator.gian: unknown field; did you mean 'gain'?",
    ),
    "scene not a list": ("plugin: pace\nscene: {a: 1}\n", ':2: scene: must be a list, got {"a": 1}'),
    "scene item not a mapping": ("plugin: pace\nscene: [3]\n", ":2: scene[0]: must be a mapping, got 3"),
    "scene box size": (
        "plugin: pace\nscene:\n  - name: step\n    size: [0.5, 0.5]\n    position: [0, 0, 0]\n",
        ":4: scene[0].size: must have 3 items, got 2",
    ),
    "scene box field": (
        "plugin: pace\nscene:\n  - name: step\n    size: [1, 1, 1]\n    position: [0, 0, 0]\n"
        "    frction: 2\n",
        ":6: scene[0].frction: unknown field; did you mean 'friction'?",
    ),
    "scene box name missing": (
        "plugin: pace\nscene:\n  - size: [1, 1, 1]\n    position: [0, 0, 0]\n",
        ":3: scene[0].name: required field missing",
    ),
    "duplicate key": (
        "plugin: pace\nparams:\n  steps: 3\n  steps: 4\n",
        ":4: params.steps: duplicate key (first given on line 3)",
    ),
    "plugin missing": (
        "# a walk\nrobot: h5\n",
        ":2: plugin: required field missing; which plugin builds the motion (see `h5gym plugins`)",
    ),
    "plugin unknown": (
        "robot: h5\nplugin: paec\n",
        ":2: plugin: unknown plugin 'paec'; did you mean 'pace'? installed: hop, pace",
    ),
    "plugin unknown, nothing close": (
        "plugin: zzz\n",
        ":1: plugin: unknown plugin 'zzz'; installed: hop, pace",
    ),
    "plugin not a name": ("plugin: [pace]\n", ':1: plugin: must be a plugin name, got ["pace"]'),
    "not a mapping": (
        "- plugin: pace\n",
        ":1: a motion file is a mapping (plugin: ..., params: ...), got a list",
    ),
    "empty": ("# nothing yet\n", ": empty motion file; it needs at least 'plugin: NAME'"),
}


@pytest.mark.parametrize(("text", "expected"), list(BAD_FILES.values()), ids=list(BAD_FILES))
def test_bad_file_is_one_located_line(tmp_path: Path, text: str, expected: str) -> None:
    path = write(tmp_path, text)
    message = spec_error(path)
    assert message == f"{path}{expected}"
    assert "\n" not in message


def test_error_carries_file_line_and_field(tmp_path: Path) -> None:
    path = write(tmp_path, "plugin: pace\nrobot: h5\nparams: {steps: -3}\n")
    with pytest.raises(MotionSpecError) as info:
        load_motion(path)
    assert (info.value.file, info.value.line, info.value.field) == (str(path), 3, "params.steps")
    assert info.value.reason == "must be >= 1, got -3"


def test_first_error_in_the_file_is_reported(tmp_path: Path) -> None:
    path = write(tmp_path, "plugin: pace\nparams:\n  gait: hop\n  steps: 0\n")
    assert spec_error(path) == f"{path}:3: params.gait: must be 'walk' or 'run', got 'hop'"


def test_yaml_syntax_error_gives_the_line(tmp_path: Path) -> None:
    path = write(tmp_path, "plugin: pace\nparams: {steps: [1}\n")
    assert spec_error(path).startswith(f"{path}:2: invalid YAML: ")


def test_unknown_robot(tmp_path: Path) -> None:
    path = write(tmp_path, "plugin: pace\nrobot: h6\n")
    assert spec_error(path) == (
        f"{path}:2: robot: unknown robot 'h6': not a built-in robot ({', '.join(BUILTIN)}) nor a robot file "
        f"(looked for {tmp_path / 'h6'})"
    )


def test_broken_robot_file(tmp_path: Path) -> None:
    (tmp_path / "robot.yaml").write_text("name: x\n")
    path = write(tmp_path, "plugin: pace\nrobot: robot.yaml\n")
    assert spec_error(path).startswith(f"{path}:2: robot: ")


def test_robot_file_relative_to_the_motion_file(tmp_path: Path) -> None:
    robots = tmp_path / "robots"
    robots.mkdir()
    shutil.copy(BUILTIN["h5"], robots / "h5.yaml")
    shutil.copy(urdf_path("h5"), robots / urdf_path("h5").name)
    path = write(tmp_path, "plugin: pace\nrobot: robots/h5.yaml\n", name="motions.yaml")
    loaded = load_motion(path)
    assert loaded.robot.name == "h5"
    assert loaded.file.robot == "robots/h5.yaml"


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nowhere.yaml"
    assert spec_error(path) == f"{path}: cannot read the motion file: No such file or directory"


def test_not_utf8(tmp_path: Path) -> None:
    path = tmp_path / "walk.yaml"
    path.write_bytes(b"plugin: pace\nname: \xff\xfe\n")
    assert spec_error(path) == f"{path}: not a UTF-8 text file"


def test_loaded_motion(tmp_path: Path) -> None:
    text = """\
        plugin: pace
        robot: h5
        params: {steps: 4, gait: run}
        generator: {gain: 0.3, method: preview_control}
        """
    path = write(tmp_path, text)
    loaded = load_motion(path)
    assert loaded.path == path
    assert loaded.plugin.name == "pace"
    assert type(loaded.params).__name__ == "PaceParams"
    assert loaded.params.model_dump() == {"steps": 4, "step_length": 0.15, "gait": "run", "weights": 1.0}
    assert loaded.file.plugin == "pace"
    assert loaded.file.params == {"steps": 4, "step_length": 0.15, "gait": "run", "weights": 1.0}
    assert loaded.file.scene is None
    assert loaded.generator == GeneratorSettings(gain=0.3, method="preview_control")
    assert loaded.robot.name == "h5"
    assert loaded.sha256 == hashlib.sha256(path.read_bytes()).hexdigest()
    assert loaded.overrides == {}
    assert loaded.scene == [Box(name="platform", size=(0.5, 0.5, 0.1), position=(0.0, 0.0, 0.05))]


def test_defaults() -> None:
    assert GeneratorSettings().model_dump() == {
        "gain": "auto",
        "tol_mm": 1.0,
        "max_iter": 50,
        "method": "kagami",
        "dt": 0.005,
    }


def test_empty_sections_mean_defaults(tmp_path: Path) -> None:
    loaded = load_motion(write(tmp_path, "plugin: pace\nparams:\ngenerator:\n"))
    assert loaded.params.model_dump()["steps"] == 6
    assert loaded.generator == GeneratorSettings()
    assert loaded.file.robot == "h5"


def test_given_scene_replaces_the_default(tmp_path: Path) -> None:
    empty = load_motion(write(tmp_path, "plugin: pace\nscene: []\n", name="a.yaml"))
    assert empty.scene == []
    text = "plugin: pace\nscene:\n  - {name: seat, size: [0.4, 0.4, 0.45], position: [-0.3, 0, 0.225]}\n"
    seat = load_motion(write(tmp_path, text, name="b.yaml"))
    assert seat.scene == [Box(name="seat", size=(0.4, 0.4, 0.45), position=(-0.3, 0.0, 0.225))]


def test_parse_overrides() -> None:
    items = ["steps=10", "step_length=0.2", "gait=run", "mirror=true", "note=", "weights=[1, 2]", "steps=11"]
    assert parse_overrides(items) == {
        "steps": 11,
        "step_length": 0.2,
        "gait": "run",
        "mirror": True,
        "note": None,
        "weights": [1, 2],
    }


@pytest.mark.parametrize("item", ["steps", "=3", " =3"])
def test_override_without_key_or_value(item: str) -> None:
    with pytest.raises(MotionSpecError) as info:
        parse_overrides([item])
    assert str(info.value) == f"--set {item!r}: expected KEY=VALUE, e.g. steps=10"


def test_override_not_yaml() -> None:
    with pytest.raises(MotionSpecError) as info:
        parse_overrides(["weights=[1,"])
    assert str(info.value).startswith("--set 'weights=[1,': the value is not valid YAML: ")


def test_overrides_apply_to_params(tmp_path: Path) -> None:
    path = write(tmp_path, "plugin: pace\nparams: {steps: 3, gait: run}\n")
    loaded = load_motion(path, parse_overrides(["steps=10", "step_length=0.3"]))
    assert loaded.params.model_dump() == {"steps": 10, "step_length": 0.3, "gait": "run", "weights": 1.0}
    assert loaded.overrides == {"steps": 10, "step_length": 0.3}
    assert loaded.file.params["steps"] == 10


def test_override_errors_name_no_line(tmp_path: Path) -> None:
    path = write(tmp_path, "plugin: pace\nrobot: h5\nparams: {steps: 3}\n")
    bad = spec_error(path, parse_overrides(["steps=-3"]))
    assert bad == f"{path}: params.steps: must be >= 1, got -3 (from an override)"
    unknown = spec_error(path, parse_overrides(["stpes=4"]))
    assert unknown == f"{path}: params.stpes: unknown field; did you mean 'steps'? (from an override)"


def test_override_needs_params_mapping(tmp_path: Path) -> None:
    path = write(tmp_path, "plugin: pace\nparams: [1]\n")
    assert spec_error(path, {"steps": 2}) == f"{path}:2: params: must be a mapping, got [1]"


def test_schema_of_every_plugin() -> None:
    schema = motion_file_schema(available_plugins().values())
    assert schema["$schema"] == JSON_SCHEMA_DIALECT
    assert schema["title"] == "h5gym motion file"
    assert schema["discriminator"]["propertyName"] == "plugin"
    refs = schema["discriminator"]["mapping"]
    assert set(refs) == {"hop", "pace"}
    defs = schema["$defs"]
    pace = defs[refs["pace"].split("/")[-1]]
    assert pace["properties"]["plugin"]["const"] == "pace"
    assert pace["additionalProperties"] is False
    assert set(pace["properties"]) == {"plugin", "robot", "params", "generator", "scene", "controller"}
    pace_params = defs[pace["properties"]["params"]["$ref"].split("/")[-1]]
    assert pace_params["properties"]["steps"] == {
        "default": 6,
        "description": "number of steps",
        "minimum": 1,
        "title": "Steps",
        "type": "integer",
    }
    assert pace_params["additionalProperties"] is False
    hop = defs[refs["hop"].split("/")[-1]]
    assert set(hop["required"]) == {"plugin", "params"}
    assert "params" not in pace["required"]


def test_schema_of_one_plugin() -> None:
    schema = motion_file_schema([available_plugins()["pace"]])
    assert schema["title"] == "h5gym motion file"
    assert schema["properties"]["plugin"]["const"] == "pace"
