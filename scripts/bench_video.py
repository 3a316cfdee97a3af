"""Cost of a video frame: PyBullet's TinyRenderer at the old and the new size, the floor marks.

python scripts/bench_video.py [--frames 30] [--json out/bench_video.json] [--doc docs/benchmarks.md]

The floor is the bare 320 × 240 frame of before (no overlay), measured in the same run; each row
gives the median wall time per frame over ``--frames`` frames of the walk at t = 3 s, and its ratio
to the floor. The overlay row adds the sensing, the ZMP interpolation and the drawing (Pillow).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
from _report import git_commit, machine, table, update_section

from h5gym.envs.h5_motion import H5MotionEnv

#: (label, render kwargs of the env)
SETUPS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("320×240, no overlay (before)", {"render_width": 320, "render_height": 240, "render_overlay": False}),
    ("640×480, no overlay", {"render_overlay": False}),
    ("640×480, overlay (default)", {}),
    ("640×480, overlay, fixed camera", {"camera": "fixed"}),
)


def frame_s(kwargs: dict[str, Any], frames: int) -> float:
    """Median wall time of ``env.render()``, s, on the walk 3 s in."""
    env = H5MotionEnv("walk", render_mode="rgb_array", **kwargs)
    try:
        env.reset(seed=0)
        for _ in range(round(3.0 * env.control_hz)):
            env.step(np.zeros_like(env.action_space.sample()))
        env.render()  # the first one loads the floor's texture
        times = []
        for _ in range(frames):
            start = time.perf_counter()
            env.render()
            times.append(time.perf_counter() - start)
    finally:
        env.close()
    return float(np.median(times))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=30, help="frames timed per setup (default 30)")
    ap.add_argument("--json", default="out/bench_video.json", help="JSON file of the figures")
    ap.add_argument("--doc", help="update this Markdown file's bench_video section (default: none)")
    args = ap.parse_args()
    times = {label: frame_s(kwargs, args.frames) for label, kwargs in SETUPS}
    floor = times[SETUPS[0][0]]
    rows = [
        [label, f"{1000 * t:.1f}", f"{t / floor:.2f}", f"{9.2 * 25 * t:.0f}"] for label, t in times.items()
    ]
    text = table(["frame", "ms per frame", "× floor", "s for the walk's 230 frames"], rows)
    print(text)
    out = Path(args.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(
        json.dumps({"seconds_per_frame": times, "machine": machine(), "commit": git_commit()}, indent=2)
    )
    if args.doc:
        command = f"python scripts/bench_video.py --frames {args.frames} --doc {args.doc}"
        update_section(Path(args.doc), "bench_video", f"`{command}` on {machine()}.\n\n{text}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
