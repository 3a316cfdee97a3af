"""Tune a balance controller's gains for one motion, and write them into the motion file.

Ray Tune with an Optuna (TPE) search over the controller's gain ranges
(:data:`h5gym.controllers.TUNABLE_GAINS`, defined next to each controller's gains), one trial a
set of gains played on the tuning episodes; or, with ``--backend process``, Optuna alone, each
trial's episodes on local processes. The first trial is the controller's defaults (those of the
motion file's ``controller:`` block, if it has one), so the best is never worse than them on the
tuning episodes.

Tuning episodes (``--episodes N``): the nominal motion, then the benchmark's perturbations in turn
(a 10 N·s sagittal and lateral push, a 10 mm early touchdown, ±10 % link masses, sensor noise) on
the **tuning seeds** ``--seed``, ``--seed`` + 1, ... (default 10000: the benchmark's evaluation
seeds start at its ``--seed 0`` and never reach it). Objective, lower is better: falls first, then
the ZMP RMS error, as ``1000 × falls + mean ZMP RMS error (mm, capped at 999)`` over the episodes.

    python scripts/tune_controller.py --controller dcm --motion walk --trials 16 --episodes 4
    python scripts/tune_controller.py --controller torso_compliance --motion squat --backend process

Writes ``OUT/<controller>_<motion>.json`` (every trial) and, when the best gains beat the defaults on
the tuning episodes and ``--no-write`` is not given, those gains into the motion file's
``controller:`` block with this command in a comment (the file is checked before it is replaced;
nothing is written half). Ray is the optional extra ``h5gym[ray]`` (``make setup-ray``);
docs/scaling.md runs it on a cluster.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
import yaml

from h5gym.controllers import TUNABLE_GAINS
from h5gym.errors import H5GymError
from h5gym.eval import NOMINAL, push_scenario
from h5gym.eval.backends import (
    BACKENDS,
    BackendUnavailableError,
    attempt,
    import_ray,
    is_failure,
    make_backend,
    play_task,
    run_tasks,
)
from h5gym.eval.scenarios import SENSOR_NOISE, Scenario
from h5gym.eval.setups import SETUP_KWARGS
from h5gym.motion.builtin_files import motion_file_path
from h5gym.motion.loader import load_motion

#: First tuning seed: far above the benchmark's evaluation seeds (0, 1, ... from its --seed 0).
TUNING_SEED = 10_000
#: The perturbations of the tuning episodes after the nominal one, in turn.
TUNING_SCENARIOS = (
    push_scenario("sagittal", 10.0),
    push_scenario("lateral", 10.0),
    Scenario("floor_10mm", {"floor_height_error_m": 0.01}),
    Scenario("mass_10pct", {"link_mass_error": 0.1}),
    Scenario("sensor_noise", {"sensor_noise": SENSOR_NOISE}),
)
#: Weight of a fall in the objective, in mm of ZMP RMS error (larger than any error it is added to).
FALL_WEIGHT_MM = 1000.0
#: Cap of the mean ZMP RMS error in the objective, mm.
ZMP_CAP_MM = 999.0
#: Significant digits of the gains written into a motion file.
DIGITS = 4


def tuning_episodes(n: int, first_seed: int = TUNING_SEED) -> list[tuple[Scenario, int]]:
    """The ``n`` tuning episodes: the nominal one, then :data:`TUNING_SCENARIOS` in turn, each on
    the next tuning seed from ``first_seed``."""
    episodes = [(NOMINAL, first_seed)]
    for i in range(1, n):
        episodes.append((TUNING_SCENARIOS[(i - 1) % len(TUNING_SCENARIOS)], first_seed + i))
    return episodes[:n]


def setup_of(controller: str) -> str:
    """The benchmark setup (:mod:`h5gym.eval.setups`) that plays ``controller``."""
    for setup, kwargs in SETUP_KWARGS.items():
        if kwargs.get("controller") == controller:
            return setup
    raise H5GymError(f"no benchmark setup plays controller {controller!r}")


def episode_tasks(
    controller: str, motion: Path, gains: dict[str, float], episodes: list[tuple[Scenario, int]]
) -> list[tuple[str, str, dict[str, Any], int, str]]:
    """The tasks (:func:`h5gym.eval.backends.play_task`) of one trial."""
    setup = setup_of(controller)
    return [
        (setup, "H5Motion-v0", {"motion": str(motion), "controller_gains": gains, **sc.kwargs}, seed, "")
        for sc, seed in episodes
    ]


def score(results: list[dict[str, Any]]) -> dict[str, float]:
    """The objective of one trial's episode metrics: falls, mean ZMP RMS error (mm), score."""
    ok = [r for r in results if not is_failure(r)]
    failed = len(results) - len(ok)
    falls = sum(bool(r["fell"]) for r in ok) + failed  # an episode that cannot run counts as a fall
    zmp = [r["zmp_rms_mm"] for r in ok if math.isfinite(r["zmp_rms_mm"])]
    zmp_mm = min(float(np.mean(zmp)), ZMP_CAP_MM) if zmp else ZMP_CAP_MM
    return {"falls": float(falls), "zmp_rms_mm": zmp_mm, "score": FALL_WEIGHT_MM * falls + zmp_mm}


def rounded(gains: dict[str, float], ranges: dict[str, tuple[float, float]]) -> dict[str, float]:
    """``gains`` to :data:`DIGITS` significant digits, kept inside their ``ranges``."""
    out = {}
    for k, v in gains.items():
        lo, hi = ranges[k]
        out[k] = min(max(float(f"{v:.{DIGITS}g}"), lo), hi)
    return out


# --------------------------------------------------------------------------------------------------
# the motion file's controller: block


def _number(x: float) -> str:
    """A float as YAML reads it back as a float (positional: PyYAML reads ``1e-05`` as a string)."""
    return str(np.format_float_positional(x, trim="0"))


def write_gains(path: Path, controller: str, gains: dict[str, float], comment: str) -> None:
    """Set ``controller``'s entry of the motion file's ``controller:`` block to ``gains``, with
    ``comment`` on the line above it; the rest of the file (comments included) is kept.

    The new text is validated as a motion file next to ``path`` before it replaces it.

    Raises:
        MotionSpecError: the result does not validate (the file is left as it was).
    """
    lines = path.read_text().splitlines()
    data = yaml.safe_load("\n".join(lines)) or {}
    entries: dict[str, dict[str, float]] = dict(data.get("controller") or {})
    comments: dict[str, str] = {}
    start = next((i for i, line in enumerate(lines) if line.startswith("controller:")), None)
    if start is not None:
        end = start + 1
        while end < len(lines) and (lines[end].startswith((" ", "\t")) or not lines[end].strip()):
            end += 1
        pending = None
        for line in lines[start + 1 : end]:
            text = line.strip()
            if text.startswith("#"):
                pending = text
            elif text and pending is not None:
                comments[text.split(":", 1)[0]] = pending
                pending = None
        lines = lines[:start] + lines[end:]
        while lines and not lines[-1].strip():
            lines.pop()
    entries[controller] = gains
    comments[controller] = "# " + comment
    block = ["controller:"]
    for name, values in entries.items():
        if name in comments:
            block.append(f"  {comments[name]}")
        block.append(f"  {name}: {{" + ", ".join(f"{k}: {_number(v)}" for k, v in values.items()) + "}")
    text = "\n".join([*lines, *block]) + "\n"
    fd, tmp = tempfile.mkstemp(suffix=".yaml", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        load_motion(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


# --------------------------------------------------------------------------------------------------
# the searches


def tune_ray(
    controller: str,
    motion: Path,
    episodes: list[tuple[Scenario, int]],
    defaults: dict[str, float],
    args: argparse.Namespace,
) -> list[dict[str, Any]]:
    """Ray Tune with OptunaSearch: one trial per CPU at a time, its episodes played in the trial."""
    import optuna
    from ray import tune
    from ray.tune.search import ConcurrencyLimiter
    from ray.tune.search.optuna import OptunaSearch

    ranges = TUNABLE_GAINS[controller]
    backend = make_backend("ray", args.jobs, args.address)  # starts or joins the cluster
    try:

        def trial(config: dict[str, float]) -> None:
            gains = {**defaults, **config}
            results = [attempt(play_task, t) for t in episode_tasks(controller, motion, gains, episodes)]
            tune.report(score(results))

        sampler = optuna.samplers.TPESampler(seed=args.search_seed, n_startup_trials=max(3, args.trials // 3))
        search = OptunaSearch(
            metric="score",
            mode="min",
            sampler=sampler,
            points_to_evaluate=[{k: defaults[k] for k in ranges}],
        )
        tuner = tune.Tuner(
            tune.with_resources(trial, {"cpu": 1}),
            param_space={k: tune.uniform(lo, hi) for k, (lo, hi) in ranges.items()},
            tune_config=tune.TuneConfig(
                search_alg=ConcurrencyLimiter(search, max_concurrent=backend.workers),
                num_samples=args.trials,
            ),
            run_config=tune.RunConfig(
                name=f"{controller}_{motion.stem}",
                storage_path=str((args.out / "ray_tune").resolve()),
                verbose=1,
            ),
        )
        grid = tuner.fit()
        trials: list[dict[str, Any]] = []
        for result in (grid[i] for i in range(len(grid))):
            metrics, chosen = result.metrics, result.config
            if result.error is not None or not metrics or "score" not in metrics or chosen is None:
                trials.append({"gains": None, "error": str(result.error)})
                continue
            config = {k: float(chosen[k]) for k in ranges}
            trials.append({"gains": config, **{k: metrics[k] for k in ("falls", "zmp_rms_mm", "score")}})
        return trials
    finally:
        backend.close()


def tune_process(
    controller: str,
    motion: Path,
    episodes: list[tuple[Scenario, int]],
    defaults: dict[str, float],
    args: argparse.Namespace,
) -> list[dict[str, Any]]:
    """Optuna alone: one trial at a time, its episodes on ``--jobs`` local processes."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    ranges = TUNABLE_GAINS[controller]
    sampler = optuna.samplers.TPESampler(seed=args.search_seed, n_startup_trials=max(3, args.trials // 3))
    study = optuna.create_study(direction="minimize", sampler=sampler)
    study.enqueue_trial({k: defaults[k] for k in ranges})
    backend = make_backend("process", args.jobs)
    trials = []
    try:
        for i in range(args.trials):
            t = study.ask(
                {k: optuna.distributions.FloatDistribution(lo, hi) for k, (lo, hi) in ranges.items()}
            )
            config = {k: float(t.params[k]) for k in ranges}
            tasks = episode_tasks(controller, motion, {**defaults, **config}, episodes)
            metrics = score(run_tasks(backend, play_task, tasks, desc=f"trial {i + 1}/{args.trials}"))
            study.tell(t, metrics["score"])
            trials.append({"gains": config, **metrics})
    finally:
        backend.close()
    return trials


# --------------------------------------------------------------------------------------------------
# main


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line."""
    p = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter
    )
    p.add_argument("--controller", required=True, choices=sorted(TUNABLE_GAINS), help="the controller tuned")
    p.add_argument("--motion", required=True, help="built-in motion name or motion file (YAML)")
    p.add_argument("--trials", type=int, default=16, help="trials (sets of gains), the defaults first")
    p.add_argument(
        "--episodes", type=int, default=4, help="tuning episodes per trial (the nominal one first)"
    )
    p.add_argument("--seed", type=int, default=TUNING_SEED, help="first tuning seed")
    p.add_argument("--search-seed", type=int, default=0, help="seed of the Optuna sampler")
    p.add_argument(
        "--backend", choices=BACKENDS, default="ray", help="Ray Tune, or Optuna on local processes"
    )
    p.add_argument("--address", default=None, help="ray: an existing cluster (default: one on 127.0.0.1)")
    p.add_argument(
        "--jobs", type=int, default=os.cpu_count() or 1, help="processes, or CPUs of the local cluster"
    )
    p.add_argument("--out", type=Path, default=Path("out/tuning"))
    p.add_argument("--no-write", action="store_true", help="do not write the motion file")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    """Tune, report and write; return the exit status."""
    args = parse_args(argv)
    if args.trials < 1 or args.episodes < 1:
        print("tune_controller: --trials and --episodes must be at least 1", file=sys.stderr)
        return 2
    if args.address is not None and args.backend != "ray":
        print("tune_controller: --address goes with --backend ray", file=sys.stderr)
        return 2
    controller = args.controller
    ranges = TUNABLE_GAINS[controller]
    try:
        path = motion_file_path(args.motion).resolve()
        loaded = load_motion(path)
        if args.backend == "ray":
            import_ray(local=args.address is None)
            import optuna  # noqa: F401  (the extra's other half, checked before any work)
    except (BackendUnavailableError, H5GymError) as exc:
        print(f"tune_controller: {exc}", file=sys.stderr)
        return 2
    except ImportError:
        print("tune_controller: the tuning needs Optuna: install it with `make setup-ray`", file=sys.stderr)
        return 2
    from h5gym.controllers import make_controller

    defaults = make_controller(controller, **loaded.file.controller.get(controller, {})).gains()
    episodes = tuning_episodes(args.episodes, args.seed)
    started = time.perf_counter()
    search = tune_ray if args.backend == "ray" else tune_process
    trials = search(controller, path, episodes, defaults, args)
    wall_s = time.perf_counter() - started
    done = [t for t in trials if t.get("gains") is not None]
    if not done:
        print("tune_controller: no trial finished", file=sys.stderr)
        return 1
    baseline = next((t for t in done if all(math.isclose(t["gains"][k], defaults[k]) for k in ranges)), None)
    best = min(done, key=lambda t: t["score"])
    gains = rounded(best["gains"], ranges)
    command = " ".join(["python", "scripts/tune_controller.py", *(sys.argv[1:] if argv is None else argv)])
    seeds = f"{episodes[0][1]}-{episodes[-1][1]}"
    beats = baseline is None or best["score"] < baseline["score"]
    summary = {
        "controller": controller,
        "motion": str(args.motion),
        "command": command,
        "tuning_seeds": [s for _, s in episodes],
        "scenarios": [sc.name for sc, _ in episodes],
        "ranges": ranges,
        "defaults": {k: defaults[k] for k in ranges},
        "default_trial": baseline,
        "best": {**best, "gains": gains},
        "beats_defaults": beats,
        "trials": trials,
        "wall_time_s": round(wall_s, 1),
        "backend": args.backend,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / f"{controller}_{path.stem}.json").write_text(json.dumps(summary, indent=1) + "\n")
    base = "–" if baseline is None else f"{baseline['score']:.1f}"
    print(
        f"{controller} on {path.name}: {len(done)} trials of {len(episodes)} episodes (seeds {seeds}) in "
        f"{wall_s / 60:.1f} min; best score {best['score']:.1f} ({best['falls']:g} falls, "
        f"{best['zmp_rms_mm']:.1f} mm) against {base} for the defaults; gains {gains}"
    )
    if args.no_write:
        return 0
    if not beats:
        print(f"tune_controller: the defaults were not beaten; {path} is left as it is")
        return 0
    comment = f"{command}  (tuning seeds {seeds}: score {best['score']:.1f}, defaults {base})"
    try:
        write_gains(path, controller, gains, comment)
    except H5GymError as exc:
        print(f"tune_controller: {exc}", file=sys.stderr)
        return 2
    print(f"tune_controller: wrote {controller}'s gains into {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
