"""What the robustness sweep of motion authoring (scripts/sweep_motions.py) found, kept fixed.

Motion files with parameters inside the built-in plugins' declared ranges, generated as
``h5gym generate`` does: the ranges' edges build where the sweep found they did not, and the
errors that remain say where and why in one line naming the file (the field, or the limb and the
time, with the miss itself when it is smaller than the printed precision). The sweep's own
bound reading is checked against the schema.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from h5gym.dynamics.kinematics import check_joint_limits
from h5gym.dynamics.robot import Robot
from h5gym.errors import InfeasibleMotionError, MotionSpecError, NotConvergedError
from h5gym.motion.registry import get_plugin
from h5gym.pipeline import generate

ROOT = Path(__file__).resolve().parents[1]
MOTIONS_DIR = ROOT / "motions"


def motion_file(folder: Path, name: str, **params: Any) -> Path:
    """The built-in motion file ``name`` with ``params`` changed, written to ``folder``."""
    data = yaml.safe_load((MOTIONS_DIR / f"{name}.yaml").read_text())
    data["params"] = {**(data.get("params") or {}), **params}
    path = folder / f"{name}_authored.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


#: Bounds the sweep found the plugins could not build with the other parameters at the built-in
#: motion's values, tightened to a little inside the limit found: each edge now builds.
TIGHTENED_EDGES = [
    ("stand_up_seated", "step_width", 0.13),
    ("stand_up_seated", "step_width", 0.25),
    ("stand_up_seated", "palm_forward", 0.05),
    ("stand_up_seated", "palm_forward", 0.13),
    ("stand_up_seated", "palm_width", 0.23),
    ("stand_up_seated", "push_pitch", 0.35),
    ("stand_up_seated", "push_pitch", 0.92),
    ("stand_up_seated", "lean_pitch", 0.7),
    ("stand_up_seated", "push_rise", 0.07),
    ("step_down", "double_support_ratio", 0.08),
    ("step_down", "double_support_ratio", 0.97),
    ("squat", "shift_time", 4.5),
]


@pytest.mark.parametrize(("name", "field", "value"), TIGHTENED_EDGES)
def test_range_edges_build_and_converge(tmp_path: Path, name: str, field: str, value: float) -> None:
    """Each tightened edge is the schema's edge, and a motion file there equilibrates to its tolerance
    (the old edges, e.g. palm_forward 0.3 or lean_pitch 1.0, failed in the IK or the scene)."""
    info = get_plugin(name).Params.model_fields[field]
    edges = {getattr(m, a) for m in info.metadata for a in ("ge", "le") if hasattr(m, a)}
    assert value in edges
    gen = generate(motion_file(tmp_path, name, **{field: value}))
    assert gen.result.stop_reason == "tolerance"
    assert gen.result.final_error_mm <= gen.motion.generator.tol_mm


def test_out_of_reach_says_by_how_much(tmp_path: Path) -> None:
    """A pose a fraction of a millimetre out of reach: the message gives the miss, which the old
    one rounded away ("0.600 m from the proximal joint, the limb reaches 0.000 to 0.600 m")."""
    path = motion_file(tmp_path, "walk", step_length=0.32)  # inside the range, out of reach by < 1 mm
    with pytest.raises(InfeasibleMotionError) as info:
        generate(path)
    message = str(info.value)
    assert message.startswith(f"{path}: walk step_length=0.32: limb left_leg, t = ")
    found = re.search(
        r"(\d\.\d{4}) m from the proximal joint, (\S+) mm beyond the limb's reach of "
        r"0\.000 to (\d\.\d{3}) m",
        message,
    )
    assert found is not None, message
    distance, miss, far = (float(g) for g in found.groups())
    assert 0.0 < miss < 1.0
    assert distance * 1e3 == pytest.approx(far * 1e3 + miss, abs=0.1)


def test_joint_limit_says_by_how_much(h5: Robot) -> None:
    """An angle 0.1 mrad past a limit reads as past it (was "needs -1.300 rad, outside its limits
    [-1.300, 1.000]")."""
    limb = h5.limbs["left_leg"]
    q = np.clip(np.zeros((3, 6)), limb.lower, limb.upper)
    q[1, 4] = limb.lower[4] - 1e-4
    with pytest.raises(InfeasibleMotionError) as info:
        check_joint_limits(limb, q, np.array([0.0, 0.5, 1.0]))
    assert info.value.time_s == 0.5 and info.value.limb == "left_leg"
    assert f"needs {limb.lower[4] - 1e-4:.3f} rad, 0.0001 rad past its lower limit" in info.value.reason


def test_short_step_down_names_the_field(tmp_path: Path) -> None:
    """A step down shorter than the soles: a spec error on ``params.down_step_length`` (was an
    infeasible motion with neither limb nor time, listing every pose parameter)."""
    path = motion_file(tmp_path, "step_down", down_step_length=0.2)
    with pytest.raises(MotionSpecError) as info:
        generate(path)
    assert info.value.field == "params.down_step_length"
    assert str(info.value) == (
        f"{path}: params.down_step_length: 0.200 m is too short: both soles (0.220 m long) must clear "
        "the platform edge by 0.01 m; use at least 0.240 m"
    )


def test_divergence_names_the_file_and_what_to_try(tmp_path: Path) -> None:
    """An equilibration that diverges (a 0.2 s push at the file's K = 0.5, and at K = 0.3) names
    the motion file and the automatic gain, which converges (was "K = 0.3 too high?" without the
    file: a lower K diverges sooner here)."""
    path = motion_file(tmp_path, "stand_up_arms", push_time=0.2)
    for gain in (0.5, 0.3):
        with pytest.raises(NotConvergedError) as info:
            generate(path, gain=gain)
        message = str(info.value)
        assert message.startswith(f"{path}: stand_up_arms: the ZMP error grows at iteration ")
        assert f"(fixed gain K = {gain}; try gain auto or another K)" in message
        assert "\n" not in message and len(info.value.error_history_mm) >= 2
    assert generate(path, gain="auto").result.stop_reason == "tolerance"


def _sweep() -> Any:
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        import sweep_motions
    finally:
        sys.path.remove(str(ROOT / "scripts"))
    return sweep_motions


def test_sweep_reads_the_bounds_from_the_schema() -> None:
    """The sweep's bounds are the schema's: closed and open ones, an optional field, a count."""
    sweep = _sweep()
    fields = get_plugin("walk").Params.model_fields
    ratio = sweep.field_bounds(fields["double_support_ratio"])
    assert (ratio.kind, ratio.lo, ratio.hi, ratio.lo_open, ratio.hi_open) == ("float", 0.0, 1.0, True, True)
    assert sweep.edges(ratio) == [pytest.approx(1e-6), pytest.approx(1.0 - 1e-6)]
    steps = sweep.field_bounds(fields["steps"])
    assert sweep.edges(steps) == [1, 100] and steps.kind == "int"
    torso = sweep.field_bounds(fields["torso_height"])
    assert torso.optional and torso.hi is None
    rng = np.random.default_rng(0)
    draws = [sweep.draw(ratio, 0.2, rng) for _ in range(200)]
    assert all(0.0 < d < 1.0 for d in draws) and max(draws) - min(draws) > 0.9


def test_sweep_classifies_errors(tmp_path: Path) -> None:
    """A one-line error naming the file and the field is a user error; a ValueError, a message
    without the file, an infeasible motion without limb or time are defects."""
    sweep = _sweep()
    path = tmp_path / "m.yaml"
    assert (
        sweep.classify_error(MotionSpecError("bad", file=str(path), field="params.x"), path)[0]
        == "user_error"
    )
    assert sweep.classify_error(ValueError("bad"), path)[0] == "defect"
    assert sweep.classify_error(MotionSpecError("bad", field="params.x"), path)[0] == "defect"
    assert sweep.classify_error(InfeasibleMotionError(f"{path}: no where"), path)[0] == "defect"


def test_sweep_writes_its_table_and_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Two draws of the squat: one row of counts per plugin, every outcome in the JSON, classified."""
    import json

    sweep = _sweep()
    out = tmp_path / "sweep.json"
    code = sweep.main(["--plugins", "squat", "--draws", "2", "--no-edges", "--json", str(out)])
    data = json.loads(out.read_text())
    assert code == 0 and len(data["outcomes"]) == 2
    assert sum(data["summary"]["squat"].values()) == 2
    assert {o["cls"] for o in data["outcomes"]} <= set(sweep.CLASSES)
    row = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("squat"))
    assert [int(n) for n in row.split()[1:]] == [
        data["summary"]["squat"].get(c, 0) for c in sweep.CLASSES
    ] + [0, 0]


@pytest.mark.parametrize("name", ["walk", "step_down", "squat", "stand_up_arms"])
def test_soles_into_each_other_name_the_width(tmp_path: Path, name: str) -> None:
    """Soles closer than their width (H5's are 0.13 m wide) would overlap: a spec error on
    ``params.step_width`` (the schema allows any width > 0; these built and the sweep played a squat
    with its feet 2 mm apart)."""
    path = motion_file(tmp_path, name, step_width=0.1)
    with pytest.raises(MotionSpecError) as info:
        generate(path)
    assert info.value.field == "params.step_width"
    assert str(info.value) == (
        f"{path}: params.step_width: 0.100 m puts the soles (0.130 m wide) into each other; "
        "use at least 0.130 m"
    )
    generate(motion_file(tmp_path, name, step_width=0.13), max_iter=0)  # side by side: builds
