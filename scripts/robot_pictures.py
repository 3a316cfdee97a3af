"""Pictures of robots standing in PyBullet, with the support polygon of their loaded soles.

Each robot stands in the first posture of its walk (the walk plugin's standing start: soles flat
under the hips, torso at the robot file's standing height), held by its servos for 0.5 s; the
support polygon is the convex hull of the patches that then carry load, measured by the simulated
force sensors (green outline), and the ZMP they measure is the red disc.

    python scripts/robot_pictures.py [--robots h5 g1 romeo] [--out docs/img]

Writes docs/img/robot_NAME_standing.png. G1 and Romeo need ``make setup-robots``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from h5gym.errors import H5GymError
from h5gym.motion import build_motion, load_motion
from h5gym.motion.builtin_files import motion_file_path
from h5gym.robots import BUILTIN
from h5gym.sim.camera import Overlay, floor_polygon
from h5gym.sim.world import H5World

ROOT = Path(__file__).resolve().parents[1]
#: The walk motion file of each robot: H5's built-in one, the others' in motions/robots/.
WALKS = {"h5": motion_file_path("walk"), "g1": ROOT / "motions/robots/g1_walk.yaml"}
WALKS["romeo"] = ROOT / "motions/robots/romeo_walk.yaml"
HOLD_S = 0.5


def standing_picture(motion: Path, width: int, height: int) -> np.ndarray:
    """RGB image (height, width, 3) of the robot of ``motion`` standing in the motion's first posture."""
    wbt = build_motion(load_motion(motion))
    q = wbt.configurations()[0]
    robot = wbt.robot
    with H5World(robot, physics_hz=robot.servo_hz) as world:
        world.reset(q)
        targets = q[7:]
        for _ in range(round(HOLD_S * world.physics_hz)):
            world.step(targets)
        sensing = world.sensing()
        overlay = Overlay(
            zmp_measured=np.array([*sensing.zmp[:2], 0.001]),
            support_polygon=floor_polygon(sensing.support_corners, 0.001),
            label=f"{robot.name}: {robot.mass:.1f} kg, support polygon of the loaded soles",
            legend=False,
        )
        top = float(world.configuration()[2])
        return world.render(
            width,
            height,
            distance_m=3.0 * top,
            yaw_deg=60.0,
            pitch_deg=-25.0,
            target_m=(q[0], q[1], 0.8 * top),
            overlay=overlay,
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=list(WALKS), choices=sorted(WALKS))
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "img", help="output folder")
    parser.add_argument("--size", type=int, nargs=2, default=(480, 480), metavar=("W", "H"))
    args = parser.parse_args(argv)
    from PIL import Image

    args.out.mkdir(parents=True, exist_ok=True)
    for name in args.robots:
        assert name in BUILTIN
        try:
            image = standing_picture(WALKS[name], *args.size)
        except H5GymError as exc:
            print(f"robot_pictures: {name}: {exc}", file=sys.stderr)
            return 2
        path = args.out / f"robot_{name}_standing.png"
        Image.fromarray(image).save(path)
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
