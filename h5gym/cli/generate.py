"""``h5gym generate``: motion file -> dynamically equilibrated trajectory file (.npz)."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import TYPE_CHECKING

from h5gym.cli._help import examples
from h5gym.cli._output import check_output_path
from h5gym.errors import SettingError

if TYPE_CHECKING:  # the pipeline (Pinocchio, SciPy) is imported by run, not by --help
    from h5gym.pipeline import Generated

#: The flag of each generator setting.
_FLAGS = {
    "gain": "--gain",
    "tol_mm": "--tol-mm",
    "max_iter": "--max-iter",
    "method": "--method",
    "threads": "--threads",
}


def _gain(text: str) -> float | str:
    """``--gain``: ``auto`` or a number (its range is checked with the file's settings)."""
    if text == "auto":
        return text
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be auto or a number, got {text!r}") from None


#: The OpenMP wait policy the ``h5gym`` command sets, unless the environment sets one, before
#: any subcommand loads Pinocchio, hence libgomp (:func:`h5gym.cli.main`): threads between
#: parallel regions sleep instead of spinning, so the batched inverse dynamics on several threads
#: does not hold a core another job needs (on a busy 2-core machine spinning threads made 2
#: threads several times slower than 1).
OMP_WAIT_POLICY = "PASSIVE"


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "generate",
        help="equilibrate a motion file into a trajectory file",
        description="Build the motion of a motion file, equilibrate it (its multibody ZMP brought onto "
        "the desired ZMP) and write the trajectory file (.npz); optionally its plots.",
        epilog=examples(
            "h5gym generate motions/walk.yaml -o out/walk.npz --plots out/plots",
            "h5gym generate motions/walk.yaml -o out/walk10.npz --set steps=10 --gain auto --json",
        ),
    )
    p.add_argument("motion", help="motion file (YAML)")
    p.add_argument("-o", "--output", required=True, help="trajectory file to write (.npz)")
    p.add_argument(
        "--gain",
        type=_gain,
        help="gain K, 0 < K < 1, or auto (default: the file's, else auto)",
    )
    p.add_argument(
        "--tol-mm",
        type=float,
        help="stop when the mean ZMP error is below this, mm (default: the file's, else 1)",
    )
    p.add_argument(
        "--max-iter",
        type=int,
        help="at most this many iterations; 0 writes the input (default: the file's, else 50)",
    )
    p.add_argument(
        "--method",
        choices=["kagami", "preview_control", "preview_control2"],
        help="generator (default: the file's, else kagami)",
    )
    p.add_argument(
        "--threads",
        type=int,
        help="threads of the batched inverse dynamics (default: the cores available); "
        "the result does not depend on it",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a motion parameter, e.g. --set steps=10 (repeatable)",
    )
    p.add_argument(
        "--plots",
        metavar="DIR",
        help="write the ZMP/torso, convergence and footprint plots to DIR, named after the motion file "
        "(default: no plots)",
    )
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
        "evaluations": r.evaluations,
        "gain_mode": r.gain_mode,
        "gains": [[round(k, 4) for k in g] for g in r.gains],
        "fallback_reason": r.fallback_reason,
        "threads": gen.threads,
    }


def plot_stem(motion_file: str | os.PathLike[str]) -> str:
    """The first part of the plot file names of a motion file: its name without the suffix, so that
    two motion files of one plugin never write the same plots."""
    return Path(motion_file).stem


def iterations_text(n: int) -> str:
    """``1 iteration``, ``6 iterations``."""
    return f"{n} iteration{'' if n == 1 else 's'}"


def run_title(gen: Generated) -> str:
    """What a plot of a generated motion is of: the motion file, the generator and its gain mode,
    the mean ZMP error before and after."""
    r = gen.result
    return (
        f"{gen.motion.path.name}: {r.method}, {_curve_label(gen)}; mean ZMP error "
        f"{r.error_history_mm[0]:.1f} → {r.final_error_mm:.2f} mm in {iterations_text(r.iterations)}"
    )


def summary_line(gen: Generated, output: Path) -> str:
    """The line ``h5gym generate`` and ``h5gym demo`` print for a written trajectory file."""
    s = summary(gen)
    return (
        f"{output}: {s['motion']} ({s['duration_s']} s, {s['samples']} samples), {s['method']}: "
        f"mean ZMP error {gen.result.error_history_mm[0]:.1f} -> {gen.result.final_error_mm:.2f} mm in "
        f"{iterations_text(gen.result.iterations)} ({s['stop_reason']}), {s['elapsed_s']} s "
        f"({s['realtime_factor']}x real time)"
    )


def write_plots(gen: Generated, folder: Path) -> list[Path]:
    """ZMP/torso against time, convergence curve and the top view, as PNG files in ``folder``,
    named after the motion file (``walk.yaml`` → ``walk_zmp_torso.png``...)."""
    from h5gym.plots import plot_convergence, plot_footprints, plot_zmp_torso

    r, stem, title = gen.result, plot_stem(gen.motion.path), run_title(gen)
    return [
        plot_zmp_torso(
            gen.input.t,
            gen.input.zmp_ref,
            {"input": (r.input_zmp, r.input_torso), "output": (r.zmp, r.wbt.torso_pos)},
            folder / f"{stem}_zmp_torso.png",
            title=f"{title}\ndesired, input and output ZMP and torso",
        ),
        plot_convergence(
            {_curve_label(gen): r.error_history_mm},
            folder / f"{stem}_convergence.png",
            title=f"{title}\nconvergence",
        ),
        plot_footprints(
            r.wbt,
            r.q,
            r.zmp,
            folder / f"{stem}_footprints.png",
            title=f"{title}\nsupport polygons and ZMP, top view",
        ),
    ]


def _curve_label(gen: Generated) -> str:
    gain = gen.trajectory.meta["generator"]["gain"]
    return f"{gain} gain ({gen.result.gain_mode})" if gain == "auto" else f"fixed gain K = {gain}"


def run(args: argparse.Namespace) -> int:
    """Check the output path, generate, write the file atomically; print the figures."""
    from h5gym.motion.loader import parse_overrides
    from h5gym.pipeline import generate
    from h5gym.trajfile import save_trajectory

    output = check_output_path(args.output, (".npz",), "-o/--output")
    threads = available_cores() if args.threads is None else args.threads
    if threads < 1:
        raise SettingError("--threads", f"must be >= 1, got {threads}")
    try:
        gen = generate(
            args.motion,
            parse_overrides(args.set),
            gain=args.gain,
            tol_mm=args.tol_mm,
            max_iter=args.max_iter,
            method=args.method,
            threads=threads,
        )
    except SettingError as exc:  # name the flag the setting came from
        raise SettingError(_FLAGS.get(exc.setting, exc.setting), exc.reason) from None
    out = save_trajectory(output, gen.trajectory)
    plots = write_plots(gen, Path(args.plots)) if args.plots else []
    if args.json:
        print(json.dumps({**summary(gen), "output": str(out), "plots": [str(p) for p in plots]}))
    else:
        print(summary_line(gen, out))
        for p in plots:
            print(f"wrote {p}")
    return 0
