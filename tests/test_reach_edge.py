"""Motions authored at the edge of a limb's reach: what the generator's probes and corrections do there.

The k_cog probe (10 mm of torso) is a finite-difference step, not part of the motion: a motion
authored within 10 mm of a leg's reach must still equilibrate when its corrections stay in reach
(the probe goes the other way, then smaller). A correction that does take a limb out of reach is
the generator's doing, and the error says so; ``h5gym validate`` runs the generator to find it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
import pytest

from h5gym.cli import main
from h5gym.dynamics.k_cog import k_cog_from_probes
from h5gym.errors import InfeasibleMotionError

#: Standing still with the legs 20 µm short of straight (the torso as high as the IK allows, less
#: ``margin``) and the desired ZMP ``lean`` ahead of the COG's projection: the generator must move
#: the torso about ``lean`` forward. H5's standing legs lean forward a little (the ankles behind
#: the hips): a torso move forward lengthens them (0.4 mm for 10 mm), one backward shortens them;
#: sideways, 10 mm either way lengthens one by 63 µm, 1 mm by under 1 µm.
REACH_EDGE = '''
"""Standing still on nearly straight legs, the desired ZMP ahead of the COG."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from pydantic import Field

from h5gym.dynamics.robot import Robot
from h5gym.dynamics.wbt import EndEffectorTrajectory, WholeBodyTrajectory
from h5gym.dynamics.zmp import cog_positions
from h5gym.errors import InfeasibleMotionError
from h5gym.motion.plugin import MotionParams, MotionPlugin
from h5gym.scene import Scene


class ReachEdgeParams(MotionParams):
    lean: float = Field(0.0, ge=-0.08, le=0.08, description="desired ZMP ahead of the COG, m")
    margin: float = Field(2e-5, gt=0, le=0.05, description="torso below its highest reachable height, m")


class ReachEdge(MotionPlugin):
    name = "reach_edge"
    Params = ReachEdgeParams

    def build(self, params: MotionParams, robot: Robot, scene: Scene, dt: float) -> WholeBodyTrajectory:
        assert isinstance(params, ReachEdgeParams)
        n = round(1.0 / dt) + 1
        upright = np.tile(np.eye(3), (n, 1, 1))
        legs = [limb for limb in robot.limbs.values() if limb.name.endswith("leg")]
        feet = {
            leg.name: EndEffectorTrajectory(
                np.tile([leg.root_offset[0], leg.root_offset[1], 0.0], (n, 1)), upright.copy()
            )
            for leg in legs
        }
        joints = np.zeros((n, len(robot.joint_names)))
        for joint, angle in robot.standing_joints.items():
            joints[:, robot.joint_names.index(joint)] = angle
        wbt = WholeBodyTrajectory(
            robot=robot, t=np.arange(n) * dt, torso_pos=np.zeros((n, 3)), torso_rot=upright,
            joints=joints, end_effectors=feet,
            contacts={name: np.full(n, c.limb in feet) for name, c in robot.contacts.items()},
            zmp_ref=np.zeros((n, 3)), support_normal=np.tile([0.0, 0.0, 1.0], (n, 1)), name="reach_edge",
        )

        def at(height: float) -> WholeBodyTrajectory:
            return replace(wbt, torso_pos=np.tile([0.0, 0.0, height], (n, 1)))

        low, high = robot.standing_torso_height, robot.standing_torso_height + 0.3
        for _ in range(40):  # the highest torso the legs reach, to 0.3 m / 2**40
            mid = 0.5 * (low + high)
            try:
                at(mid).configurations()
                low = mid
            except InfeasibleMotionError:
                high = mid
        wbt = at(low - params.margin)
        zmp = np.zeros((n, 3))
        zmp[:, :2] = cog_positions(robot, wbt.configurations())[:, :2] + [params.lean, 0.0]
        return replace(wbt, zmp_ref=zmp)
'''


@pytest.fixture
def reach_edge(install_plugins: Callable[[Mapping[str, str]], Path]) -> Path:
    """A plugin directory holding only the reach-edge plugin."""
    return install_plugins({"reach_edge.py": REACH_EDGE})


def _motion(tmp_path: Path, lean: float) -> Path:
    path = tmp_path / f"lean_{lean}.yaml"
    path.write_text(f"plugin: reach_edge\nparams: {{lean: {lean}}}\ngenerator: {{gain: 0.5, tol_mm: 1.0}}\n")
    return path


def test_a_motion_within_a_probe_of_reach_equilibrates(
    reach_edge: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Legs 20 µm short of straight: the 10 mm k_cog probe cannot be followed forward (before, this
    raised) nor sideways either way, the backward one and the 1 mm sideways ones can; a desired ZMP
    10 mm behind the COG is reached by moving the torso back, within reach."""
    path = _motion(tmp_path, -0.01)
    assert main(["validate", str(path)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(
        f"{path}: ok (plugin reach_edge, 201 samples, 1.000 s; equilibrated: mean ZMP error "
    )
    error, final = (float(x) for x in out.split("mean ZMP error ")[1].split(" mm")[0].split(" -> "))
    assert error == pytest.approx(10.0, rel=0.1)  # the lean, before
    assert final <= 1.0  # the file's tolerance, after


def test_validate_finds_a_correction_out_of_reach(
    reach_edge: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A 50 mm lean: the plugin's poses are in reach (``--no-equilibrate`` passes), the first
    correction is not, and the one-line error says it was the generator's, by how much it moved."""
    path = _motion(tmp_path, 0.05)
    assert main(["validate", str(path), "--no-equilibrate"]) == 0
    assert capsys.readouterr().out == f"{path}: ok (plugin reach_edge, 201 samples, 1.000 s)\n"
    assert main(["validate", str(path)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    err = captured.err
    assert err.count("\n") == 1 and err.startswith(
        f"h5gym validate: error: {path}: reach_edge lean=0.05: limb "
    )
    assert "out of reach" in err and "after the equilibration's correction 1, which moved the torso " in err
    moved_mm = float(err.split("which moved the torso ")[1].split(" mm")[0])
    assert 25.0 <= moved_mm <= 75.0  # about the lean: k_cog > 1 times the gain 0.5 times 50 mm


def test_k_cog_probes_the_other_way_then_smaller() -> None:
    """A linear COG response (Δcog = probe / k) behind a limb that follows only some probes: k is
    recovered exactly with the first probe followed; none followed names the limb, time and probes."""
    k_true = np.array([1.4, 1.7])
    idx = np.array([0, 10, 20])
    base = np.zeros((3, 3))
    calls: list[float] = []

    def response(follows: Callable[[float], bool]) -> Callable[[int, float], np.ndarray]:
        def moved(axis: int, probe: float) -> np.ndarray:
            calls.append(probe)
            if not follows(probe):
                raise InfeasibleMotionError("end effector out of reach", time_s=0.5, limb="left_leg")
            cog = base.copy()
            cog[:, axis] += probe / k_true[axis]
            return cog

        return moved

    for follows, used in (
        (lambda p: True, 0.01),
        (lambda p: p < 0.0, -0.01),  # only backwards
        (lambda p: abs(p) < 0.005, 0.001),  # neither 10 mm probe
    ):
        calls.clear()
        k = k_cog_from_probes(base, response(follows), idx, 21, 0.01)
        np.testing.assert_allclose(k, np.tile(k_true, (21, 1)), rtol=1e-9)
        assert calls[-1] == pytest.approx(used)
    with pytest.raises(InfeasibleMotionError) as info:
        k_cog_from_probes(base, response(lambda p: False), idx, 21, 0.01)
    assert (info.value.limb, info.value.time_s) == ("left_leg", 0.5)
    assert "measuring k_cog: the torso moved +10, -10, +1, -1 mm along x" in str(info.value)
