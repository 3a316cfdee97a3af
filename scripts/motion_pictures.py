"""Pictures of every built-in motion for docs/motions.md: key postures and the ZMP over the soles.

python scripts/motion_pictures.py [--out docs/img]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from h5gym.motion.builtin_files import builtin_motion_files
from h5gym.pipeline import generate
from h5gym.plots import plot_footprints, plot_key_postures


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/img")
    args = ap.parse_args()
    out = Path(args.out)
    for name, path in builtin_motion_files().items():
        gen = generate(path)
        r = gen.result
        plot_key_postures(r.wbt, r.q, r.zmp, out / f"motion_{name}_postures.png")
        plot_footprints(r.wbt, r.q, r.zmp, out / f"motion_{name}_zmp.png")
        print(
            f"{name}: E {r.error_history_mm[0]:.1f} -> {r.final_error_mm:.2f} mm, {r.iterations} iterations"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
