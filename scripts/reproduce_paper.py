"""Reproduce the paper's Table 1 and figs. 13-14 on H5.

Table 1: iterations until the mean ZMP error E < 5 mm for K = 0.1, 0.3, 0.5, 0.7 on the walk, the
squat and the stand-up with arms (built-in motions, default parameters). Fig. 13: E against
iteration for the walk. Fig. 14: computation time against trajectory length (walks of 1 to 38
steps), which the paper shows growing linearly.

    python scripts/reproduce_paper.py [--out docs]

Writes docs/paper.md (tables) and docs/img/table1_convergence.png, docs/img/fig14_time_vs_length.png.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import machine, table, update_section

from h5gym.equilibrium.generator import equilibrate
from h5gym.errors import H5GymError
from h5gym.motion.registry import get_plugin
from h5gym.plots import plot_convergence
from h5gym.robots import load_robot

GAINS = (0.1, 0.3, 0.5, 0.7)
PAPER = {"walk": (27, 9, 5, 26), "squat": (18, 6, 4, None), "stand_up_arms": (29, 9, 5, None)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs")
    ap.add_argument("--max-length-steps", type=int, default=38)
    args = ap.parse_args()
    out = Path(args.out)
    robot = load_robot("h5")
    data: dict[str, object] = {"machine": machine()}
    table1 = {}
    curves = {}
    for motion in PAPER:
        plugin = get_plugin(motion)()
        params = plugin.Params()
        wbt = plugin.build(params, robot, plugin.default_scene(params), 0.005)
        counts = []
        for gain in GAINS:
            try:
                r = equilibrate(wbt, gain=gain, tol_mm=5.0, max_iter=200, progress=False)
                counts.append(r.iterations if r.stop_reason == "tolerance" else f"— ({r.stop_reason})")
                if motion == "walk":
                    full = equilibrate(wbt, gain=gain, tol_mm=0.1, max_iter=60, progress=False)
                    curves[f"K = {gain}"] = full.error_history_mm
            except H5GymError as exc:
                counts.append(f"— ({type(exc).__name__})")
            print(motion, gain, counts[-1], flush=True)
        table1[motion] = {"E0_mm": round(float(r.error_history_mm[0]), 1), "iterations": counts}
    data["table1"] = table1
    rows = [
        [
            m,
            table1[m]["E0_mm"],
            *[
                f"{c} ({p if p is not None else '—'})"
                for c, p in zip(table1[m]["iterations"], PAPER[m], strict=True)
            ],
        ]
        for m in PAPER
    ]
    t1 = table(["motion", "E_0 (mm)", *[f"K = {g}" for g in GAINS]], rows)
    plot_convergence(
        curves,
        out / "img" / "fig13_convergence_walk.png",
        title="Walk: mean ZMP error against iteration (fig. 13)",
    )
    # Fig. 14: time against length.
    plugin = get_plugin("walk")()
    lengths = []
    iterations: list[int] = []
    for steps in np.unique(np.geomspace(1, args.max_length_steps, 8).astype(int)):
        wbt = plugin.build(plugin.Params(steps=int(steps), settle_time=0.5), robot, [], 0.005)
        runs = [equilibrate(wbt, progress=False) for _ in range(5)]
        lengths.append((wbt.duration, float(np.median([r.elapsed_s for r in runs]))))
        iterations.append(runs[0].iterations)
        print("length", wbt.duration, lengths[-1][1], flush=True)
    dur, sec = np.array(lengths).T
    slope, intercept = np.polyfit(dur, sec, 1)
    resid = float(np.max(np.abs(sec - (slope * dur + intercept)) / sec))
    data["fig14"] = {
        "duration_s": dur.tolist(),
        "elapsed_s": sec.tolist(),
        "slope_s_per_s": slope,
        "intercept_s": intercept,
        "max_relative_residual": resid,
    }
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4))
    ax.plot(dur, sec * 1e3, "o", label="measured (median of 5)")
    ax.plot(dur, (slope * dur + intercept) * 1e3, "-", label=f"linear fit: {slope * 1e3:.2f} ms per s")
    ax.set_xlabel("trajectory length (s)")
    ax.set_ylabel("equilibration time (ms)")
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title("Computation time against walk length (fig. 14)")
    fig.tight_layout()
    (out / "img").mkdir(parents=True, exist_ok=True)
    fig.savefig(out / "img" / "fig14_time_vs_length.png", dpi=110)
    (out / "paper.json").write_text(json.dumps(data, indent=1))
    update_section(
        out / "paper.md",
        "table1",
        "\n".join(
            [
                "## Table 1: iterations until E < 5 mm (ours, paper in parentheses)",
                "",
                f"`python scripts/reproduce_paper.py` on {machine()}; Δt = 5 ms, built-in motions "
                "with default parameters, stall rule C = 0.95.",
                "",
                t1,
                "",
                "![convergence](img/fig13_convergence_walk.png)",
            ]
        ),
    )
    update_section(
        out / "paper.md",
        "fig14",
        "\n".join(
            [
                "## Fig. 14: computation time against trajectory length",
                "",
                table(
                    ["walk (s)", "equilibration (ms)", "x real time", "iterations", "ms per evaluation"],
                    [
                        [round(d, 1), round(s * 1e3, 1), round(d / s), it, round(s * 1e3 / (it + 1), 2)]
                        for (d, s), it in zip(lengths, iterations, strict=True)
                    ],
                ),
                "",
                "Time per ZMP evaluation (the input's and one per iteration) is what grows linearly; "
                "the total also steps with the iteration count.",
                "",
                f"Linear fit: {slope * 1e3:.2f} ms per second of motion + {intercept * 1e3:.1f} ms; largest "
                f"relative residual {resid:.1%}.",
                "",
                "![time vs length](img/fig14_time_vs_length.png)",
            ]
        ),
    )
    print(t1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
