"""The DCM stabilizer's foot damping (CoP admittance), issue 13's test: standing with a 10 mm box
under one heel, the sole's measured CoP converges to its command with damping and does not without.
It holds on a compliant sole (PyBullet's contact stiffness and damping); on the rigid contact no
damping gain makes it converge (docs/benchmarks.md), which is why foot damping is off by default."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from h5gym.envs import make_env, motion_controller_gains

#: A compliant sole: stiffness and damping of each contact point (N/m, N·s/m).
COMPLIANT_SOLE = {"contact_stiffness": 3e5, "contact_damping": 2200.0}


@pytest.fixture(scope="module")
def heel_box_stand(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The built-in squat with 6 s of standing first, a 10 mm box under the rear half of the left
    sole (sole 0.22 × 0.13 m centred at y = 0.09 m; the plan does not know of the box)."""
    spec = yaml.safe_load((Path(__file__).parents[1] / "motions" / "squat.yaml").read_text())
    spec["params"]["settle_time"] = 6.0
    spec["scene"] = [
        {"type": "box", "name": "heel_box", "size": [0.12, 0.15, 0.01], "position": [-0.06, 0.09, 0.005]}
    ]
    path = tmp_path_factory.mktemp("foot_damping") / "stand_heel_box.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


def _left_sole_cop_error(motion: Path, cop_gain: float, until_s: float = 5.5) -> tuple[float, float]:
    """Mean distance (mm) of the left sole's measured CoP from its command over the last second
    before ``until_s``, and the range (mm) of the measured CoP over that second (largest axis)."""
    gains = {**motion_controller_gains(motion, "dcm"), "cop_gain": cop_gain}
    env = make_env(motion, controller="dcm", controller_gains=gains, world_options=COMPLIANT_SOLE)
    try:
        _, info = env.reset(seed=0)
        assert info["contact_limbs"][0] == "left_leg"
        action = np.zeros(env.action_space.shape)
        rows = []
        while info["time_s"] < until_s:
            _, _, terminated, truncated, info = env.step(action)
            assert not (terminated or truncated), f"ended at {info['time_s']:.2f} s"
            rows.append([info["time_s"], *info["contact_cop"][0, :2], *info["contact_cop_command"][0, :2]])
    finally:
        env.close()
    r = np.asarray(rows)
    last = r[:, 0] >= r[-1, 0] - 1.0
    error = np.linalg.norm(r[last, 1:3] - r[last, 3:5], axis=1)
    return 1e3 * float(error.mean()), 1e3 * float(np.ptp(r[last, 1:3], axis=0).max())


@pytest.mark.slow
def test_foot_damping_brings_the_heel_on_a_box_to_its_commanded_cop(heel_box_stand: Path) -> None:
    damped_error, damped_range = _left_sole_cop_error(heel_box_stand, cop_gain=1.0)
    bare_error, bare_range = _left_sole_cop_error(heel_box_stand, cop_gain=0.0)
    # With damping the CoP has settled (under 1 mm of motion in the last second), near its
    # command (the tilts' leak leaves about 11 mm sideways); without it the sole rocks heel to toe
    # far from the command (about 77 mm, its CoP sweeping tens of mm).
    assert damped_range < 1.0
    assert damped_error < 15.0
    assert bare_error > 40.0
    assert bare_range > 10.0
