"""``h5gym generate``: motion file -> dynamically equilibrated trajectory file (.npz)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from h5gym.cli._output import check_output_path
from h5gym.errors import SettingError
from h5gym.motion.loader import parse_overrides
from h5gym.pipeline import Generated, generate
from h5gym.trajfile import save_trajectory

#: The flag of each generator setting.
_FLAGS = {"gain": "--gain", "tol_mm": "--tol-mm", "max_iter": "--max-iter", "method": "--method"}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("generate", help="equilibrate a motion file into a trajectory file")
    p.add_argument("motion", help="motion file (YAML)")
    p.add_argument("-o", "--output", required=True, help="trajectory file to write (.npz)")
    p.add_argument("--gain", type=float, help="gain K, 0 < K < 1 (default: the file's, else 0.5)")
    p.add_argument("--tol-mm", type=float, help="stop when the mean ZMP error is below this, mm")
    p.add_argument("--max-iter", type=int, help="at most this many iterations; 0 writes the input")
    p.add_argument("--method", choices=["kagami", "preview_control"], help="generator (default kagami)")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a motion parameter, e.g. --set steps=10 (repeatable)",
    )
    p.add_argument("--plots", metavar="DIR", help="write ZMP/torso and convergence plots to DIR")
    p.add_argument("--json", action="store_true", help="print one JSON line with the figures")
    p.set_defaults(func=run)


def summary(gen: Generated) -> dict[str, object]:
    """The figures ``--json`` prints."""
    r = gen.result
    return {
        "motion": gen.input.name,
        "method": r.method,
        "iterations": r.iterations,
        "stop_reason": r.stop_reason,
        "error_history_mm": [round(e, 4) for e in r.error_history_mm],
        "input_error_mm": round(r.error_history_mm[0], 4),
        "final_error_mm": round(r.final_error_mm, 4),
        "elapsed_s": round(r.elapsed_s, 4),
        "duration_s": round(gen.input.duration, 4),
        "samples": len(gen.input),
        "realtime_factor": round(gen.input.duration / r.elapsed_s, 1) if r.elapsed_s > 0 else None,
    }


def write_plots(gen: Generated, folder: Path) -> list[Path]:
    """ZMP/torso against time, convergence curve and the top view, as PNG files in ``folder``."""
    from h5gym.plots import plot_convergence, plot_footprints, plot_zmp_torso

    r, name = gen.result, gen.input.name
    return [
        plot_zmp_torso(
            gen.input.t,
            gen.input.zmp_ref,
            {"input": (r.input_zmp, r.input_torso), "output": (r.zmp, r.wbt.torso_pos)},
            folder / f"{name}_zmp_torso.png",
            title=f"{name}: input and output ZMP and torso",
        ),
        plot_convergence(
            {f"K = {gen.trajectory.meta['generator']['gain']}": r.error_history_mm},
            folder / f"{name}_convergence.png",
            title=f"{name}: convergence ({r.method})",
        ),
        plot_footprints(r.wbt, r.q, r.zmp, folder / f"{name}_footprints.png"),
    ]


def run(args: argparse.Namespace) -> int:
    """Check the output path, generate, write the file atomically; print the figures."""
    output = check_output_path(args.output, (".npz",), "-o/--output")
    try:
        gen = generate(
            args.motion,
            parse_overrides(args.set),
            gain=args.gain,
            tol_mm=args.tol_mm,
            max_iter=args.max_iter,
            method=args.method,
        )
    except SettingError as exc:  # name the flag the setting came from
        raise SettingError(_FLAGS.get(exc.setting, exc.setting), exc.reason) from None
    out = save_trajectory(output, gen.trajectory)
    plots = write_plots(gen, Path(args.plots)) if args.plots else []
    if args.json:
        print(json.dumps({**summary(gen), "output": str(out), "plots": [str(p) for p in plots]}))
    else:
        s = summary(gen)
        print(
            f"{out}: {s['motion']} ({s['duration_s']} s, {s['samples']} samples), {s['method']}: "
            f"E {s['input_error_mm']} -> {s['final_error_mm']} mm in {s['iterations']} iterations "
            f"({s['stop_reason']}), {s['elapsed_s']} s"
        )
        for p in plots:
            print(f"wrote {p}")
    return 0
