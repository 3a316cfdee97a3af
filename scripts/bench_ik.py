"""The limb IK over a whole walk: closed form against the numeric IK, cold and warm-started.

For each robot's walk (the input motion, before equilibration), both legs are solved over every
sample: by the closed form where the robot has it, by the numeric IK from the standing angles
(cold) and again from that solution with the torso moved 1 mm (warm, as the generator re-solves
them). Times are medians of repeated runs; the floor, measured in the same run, is one pass of the
full model's RNEA over the same samples (``scripts/_rnea_floor.py``), so the ratios move little from
machine to machine.

    python scripts/bench_ik.py [--robots h5 g1 romeo] [--json out/bench_ik.json] [--doc docs/benchmarks.md]

G1 and Romeo need ``make setup-robots``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import machine, table, update_section
from _rnea_floor import rnea_pass_s

from h5gym.dynamics.kinematics import LimbTargets
from h5gym.dynamics.numeric_ik import NumericLimbTargets
from h5gym.motion import build_motion, load_motion
from h5gym.motion.builtin_files import motion_file_path

ROOT = Path(__file__).resolve().parents[1]
WALKS = {
    "h5": motion_file_path("walk"),
    "g1": ROOT / "motions/robots/g1_walk.yaml",
    "romeo": ROOT / "motions/robots/romeo_walk.yaml",
}
REPEAT = 5


def _median_s(run, repeat: int = REPEAT) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def measure(name: str) -> dict[str, Any]:
    """Times (s) of both legs' IK over the walk of robot ``name`` and the RNEA floor."""
    wbt = build_motion(load_motion(WALKS[name]))
    q = wbt.configurations()
    legs = [wbt.robot.limb_for(role) for role in ("left_leg", "right_leg")]
    moved = wbt.torso_pos + np.array([0.001, 0.001, 0.0])
    row: dict[str, object] = {"robot": name, "samples": len(wbt), "ik": legs[0].ik}
    targets = {
        leg.name: (wbt.end_effectors[leg.name].position, wbt.end_effectors[leg.name].rotation) for leg in legs
    }

    def numeric_targets() -> list[NumericLimbTargets]:
        return [NumericLimbTargets.from_poses(leg, wbt.torso_rot, *targets[leg.name]) for leg in legs]

    if legs[0].ik == "closed_form":
        closed = [LimbTargets.closed_form_targets(leg, wbt.torso_rot, *targets[leg.name]) for leg in legs]
        row["closed_form_s"] = _median_s(lambda: [c.solve(moved, check_limits=False) for c in closed])
    row["numeric_cold_s"] = _median_s(
        lambda: [n.solve(wbt.torso_pos, check_limits=False) for n in numeric_targets()]
    )
    warm = numeric_targets()
    for n in warm:
        n.solve(wbt.torso_pos, check_limits=False)

    def warm_solve() -> None:
        for n in warm:
            n.solve(moved, check_limits=False)
            n.solve(wbt.torso_pos, check_limits=False)  # back, so every run starts 1 mm away

    row["numeric_warm_s"] = _median_s(warm_solve) / 2.0
    row["rnea_pass_s"] = rnea_pass_s(wbt.robot, q, wbt.dt)
    return row


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=list(WALKS), choices=sorted(WALKS))
    parser.add_argument("--json", type=Path, help="write the rows as JSON")
    parser.add_argument("--doc", type=Path, help="update the section 'bench_ik' of this Markdown file")
    args = parser.parse_args(argv)
    rows = [measure(name) for name in args.robots]
    header = ["robot", "samples", "leg IK", "closed form, ms", "numeric cold, ms", "numeric warm, ms"]
    header += ["RNEA pass, ms", "cold / RNEA", "warm / RNEA"]
    body = []
    for r in rows:
        floor = float(r["rnea_pass_s"])
        closed = r.get("closed_form_s")
        body.append(
            [
                r["robot"],
                r["samples"],
                r["ik"],
                "—" if closed is None else f"{1e3 * float(closed):.2f}",
                f"{1e3 * float(r['numeric_cold_s']):.1f}",
                f"{1e3 * float(r['numeric_warm_s']):.1f}",
                f"{1e3 * floor:.2f}",
                f"{float(r['numeric_cold_s']) / floor:.1f}",
                f"{float(r['numeric_warm_s']) / floor:.1f}",
            ]
        )
    text = table(header, body)
    print(text)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"machine": machine(), "rows": rows}, indent=1))
    if args.doc:
        update_section(args.doc, "bench_ik", f"{machine()}\n\n{text}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
