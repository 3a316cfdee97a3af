"""Benchmark: the paper's generator against LIPM preview control on walks of several lengths.

Both methods run side by side in one process on the same statically stable input walks (same IK),
on one thread. For each walk: real-time factor (trajectory duration / equilibration time), iterations,
and the mean multibody ZMP error of the result — checked by a second, independent Pinocchio path
(centroidal momentum with finite differences) beside the generator's own batched RNEA.

    python scripts/bench_generator.py [--steps 1 3 7 15 31] [--gains 0.3 0.5 0.7 0.8] [--repeat 3]
        [--out out/bench_generator.json]

A second table runs the paper's method with several gains K on the walk of ``--gain-steps`` steps
(10.2 s by default): fewer iterations at a higher gain are the main lever on its speed. Prints the
tables, writes JSON, and updates the generator section of docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import machine, table, update_section
from h5gym_plugins.walk import Walk

from h5gym.dynamics.zmp import multibody_zmp
from h5gym.equilibrium.generator import equilibrate, equilibrate_preview_control
from h5gym.robots import load_robot

DOC = Path(__file__).resolve().parents[1] / "docs" / "benchmarks.md"


def independent_error_mm(result) -> float:  # type: ignore[no-untyped-def]
    """Mean |p* - p| of a result by the centroidal-momentum path, mm (interior samples)."""
    wbt = result.wbt
    zmp, _ = multibody_zmp(wbt.robot, result.q, wbt.dt, wbt.zmp_ref, wbt.support_normal)
    return float(np.linalg.norm(wbt.zmp_ref - zmp, axis=1)[1:-1].mean() * 1e3)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, nargs="+", default=[1, 3, 7, 15, 31])
    ap.add_argument("--gains", type=float, nargs="+", default=[0.3, 0.5, 0.7, 0.8])
    ap.add_argument("--gain-steps", type=int, default=7, help="steps of the walk of the gain table")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--dt", type=float, default=0.005)
    ap.add_argument("--out", default="out/bench_generator.json")
    ap.add_argument("--no-doc", action="store_true", help="do not update docs/benchmarks.md")
    args = ap.parse_args()
    robot = load_robot("h5")
    plugin = Walk()
    rows = []
    for steps in args.steps:
        wbt = plugin.build(plugin.Params(steps=steps), robot, [], args.dt)
        for method, run in (
            ("kagami", lambda w=wbt: equilibrate(w, progress=False)),
            ("preview_control", lambda w=wbt: equilibrate_preview_control(w)),
        ):
            results = [run() for _ in range(args.repeat)]
            elapsed = statistics.median(r.elapsed_s for r in results)
            r = results[0]
            rows.append(
                {
                    "method": method,
                    "steps": steps,
                    "duration_s": round(wbt.duration, 3),
                    "samples": len(wbt),
                    "elapsed_s": round(elapsed, 5),
                    "realtime_factor": round(wbt.duration / elapsed, 1),
                    "iterations": r.iterations,
                    "stop_reason": r.stop_reason,
                    "input_error_mm": round(r.error_history_mm[0], 3),
                    "final_error_mm": round(r.final_error_mm, 4),
                    "independent_error_mm": round(independent_error_mm(r), 4),
                }
            )
            print(
                f"{method:16s} {steps:3d} steps {wbt.duration:6.1f} s: {elapsed * 1e3:8.1f} ms "
                f"({wbt.duration / elapsed:7.1f}x real time), E {r.final_error_mm:.3f} mm",
                flush=True,
            )
    by = {(row["method"], row["steps"]): row for row in rows}
    header = [
        "walk (s)",
        "samples",
        "kagami ms",
        "kagami x real time",
        "iterations",
        "kagami E (mm)",
        "independent E (mm)",
        "preview ms",
        "preview E (mm)",
        "E ratio preview/kagami",
    ]
    body = []
    for steps in args.steps:
        k, p = by[("kagami", steps)], by[("preview_control", steps)]
        body.append(
            [
                k["duration_s"],
                k["samples"],
                round(k["elapsed_s"] * 1e3, 1),
                k["realtime_factor"],
                k["iterations"],
                k["final_error_mm"],
                k["independent_error_mm"],
                round(p["elapsed_s"] * 1e3, 1),
                p["final_error_mm"],
                round(p["final_error_mm"] / k["final_error_mm"], 1),
            ]
        )
    text = table(header, body)
    print(text)
    wbt = plugin.build(plugin.Params(steps=args.gain_steps), robot, [], args.dt)
    gain_rows = []
    for gain in args.gains:
        results = [equilibrate(wbt, gain=gain, progress=False) for _ in range(args.repeat)]
        elapsed = statistics.median(r.elapsed_s for r in results)
        gain_rows.append(
            {
                "gain": gain,
                "duration_s": round(wbt.duration, 3),
                "iterations": results[0].iterations,
                "stop_reason": results[0].stop_reason,
                "elapsed_s": round(elapsed, 5),
                "realtime_factor": round(wbt.duration / elapsed, 1),
                "final_error_mm": round(results[0].final_error_mm, 4),
                "independent_error_mm": round(independent_error_mm(results[0]), 4),
            }
        )
    gain_text = table(
        ["gain K", "iterations", "ms", "x real time", "E (mm)", "independent E (mm)"],
        [
            [
                r["gain"],
                r["iterations"],
                round(r["elapsed_s"] * 1e3, 1),
                r["realtime_factor"],
                r["final_error_mm"],
                r["independent_error_mm"],
            ]
            for r in gain_rows
        ],
    )
    print(gain_text)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(
        json.dumps({"machine": machine(), "dt_s": args.dt, "rows": rows, "gains": gain_rows}, indent=1)
    )
    if not args.no_doc:
        update_section(
            DOC,
            "bench_generator",
            "\n".join(
                [
                    "## Generator: Kagami et al. against LIPM preview control",
                    "",
                    f"`python scripts/bench_generator.py --steps {' '.join(map(str, args.steps))}` "
                    f"on {machine()}, one thread, Δt = {args.dt * 1e3:g} ms, gain K = 0.5, "
                    f"tolerance 1 mm, median of {args.repeat}.",
                    "E is the mean multibody ZMP error of the result; 'independent' recomputes it "
                    "through Pinocchio's centroidal momentum with finite differences instead of the "
                    "generator's RNEA.",
                    "",
                    text,
                    "",
                    f"The gain K on the {wbt.duration:.1f} s walk ({len(wbt)} samples), same tolerance:",
                    "",
                    gain_text,
                ]
            ),
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
