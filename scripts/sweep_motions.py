"""Robustness sweep of motion authoring: random and edge parameter sets of every built-in plugin.

For each plugin, parameter sets are drawn inside the bounds its ``Params`` model declares (read
from the pydantic fields' metadata: ``ge``/``gt``/``le``/``lt``), plus the edges of each bound (one
parameter at its edge, the others at the built-in motion's values) and the two corners (every
parameter at its lower, then upper edge). Each set is written as a motion file (the plugin's
built-in motion file with its ``params`` replaced) and run through :func:`h5gym.pipeline.generate`,
the function ``h5gym generate`` calls, in this process. Each run is one of:

- ``converged``: the mean ZMP error is within the tolerance, finite, ``stop_reason`` tolerance;
- ``reported``: a result above the tolerance that says so (``stop_reason`` stalled or max_iter);
- ``user_error``: a clear user error: an :class:`~h5gym.errors.H5GymError` other than
  :class:`~h5gym.motion.exceptions.PluginError`, one line, naming the file, and the field (a
  :class:`~h5gym.errors.MotionSpecError`) or the time or limb (an
  :class:`~h5gym.errors.InfeasibleMotionError`);
- ``defect``: anything else: another exception type (a traceback at the command line), a
  ``PluginError`` (a built-in plugin failing), a message without its where, NaN in the result, a
  result above the tolerance claiming ``tolerance``.

``--play K`` plays the K shortest converged random draws per plugin (at most ``--play-max-s`` s
long) in PyBullet, bare (``controller=None``), and counts the falls. Prints a table per plugin,
writes JSON (``--json``).

Usage::

    nice python scripts/sweep_motions.py --draws 40 --seed 0 --json out/sweep_motions.json
    nice python scripts/sweep_motions.py --plugins squat --draws 5 --play 2
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
import traceback
from collections import Counter
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, get_args

import annotated_types
import numpy as np
import yaml
from pydantic.fields import FieldInfo

from h5gym.errors import H5GymError, InfeasibleMotionError, MotionSpecError, NotConvergedError
from h5gym.motion.builtin_files import builtin_motion_files
from h5gym.motion.exceptions import PluginError
from h5gym.motion.plugin import MotionParams
from h5gym.motion.registry import get_plugin

#: The built-in plugins and the built-in motion file each starts from.
PLUGINS = ("walk", "step_down", "squat", "stand_up_arms", "stand_up_seated")
#: Span of a draw above a lower bound that has no upper bound (a torso height), in the field's unit.
UNBOUNDED_SPAN = 1.0
#: The upper edge tried for a field without an upper bound, in the field's unit.
UNBOUNDED_EDGE = 10.0
#: How far inside an open bound (``gt``, ``lt``) its edge is taken, relative.
OPEN_EDGE = 1e-6
CLASSES = ("converged", "reported", "user_error", "defect")


@dataclass(frozen=True)
class Bounds:
    """What a parameter accepts: its kind, bounds (None: unbounded) and whether they are open."""

    kind: str  # "int", "float", "bool", "other"
    lo: float | None
    hi: float | None
    lo_open: bool
    hi_open: bool
    optional: bool


def field_bounds(info: FieldInfo) -> Bounds:
    """The bounds a pydantic field declares (its ``Ge``/``Gt``/``Le``/``Lt`` metadata)."""
    lo = hi = None
    lo_open = hi_open = False
    for m in info.metadata:
        if isinstance(m, annotated_types.Ge):
            lo, lo_open = float(m.ge), False  # type: ignore[arg-type]
        elif isinstance(m, annotated_types.Gt):
            lo, lo_open = float(m.gt), True  # type: ignore[arg-type]
        elif isinstance(m, annotated_types.Le):
            hi, hi_open = float(m.le), False  # type: ignore[arg-type]
        elif isinstance(m, annotated_types.Lt):
            hi, hi_open = float(m.lt), True  # type: ignore[arg-type]
    args = set(get_args(info.annotation)) or {info.annotation}
    optional = type(None) in args
    args.discard(type(None))
    kind = "other"
    if args == {bool}:
        kind = "bool"
    elif args == {int}:
        kind = "int"
    elif args == {float}:
        kind = "float"
    return Bounds(kind, lo, hi, lo_open, hi_open, optional)


def edges(b: Bounds) -> list[Any]:
    """The values at the edges of a parameter's bounds (inside an open bound by :data:`OPEN_EDGE`)."""
    if b.kind == "bool":
        return [False, True]
    if b.kind not in ("int", "float"):
        return []
    out: list[Any] = []
    if b.lo is not None:
        lo = b.lo + (1 if b.kind == "int" else OPEN_EDGE * max(1.0, abs(b.lo))) * b.lo_open
        out.append(lo)
    if b.hi is not None:
        hi = b.hi - (1 if b.kind == "int" else OPEN_EDGE * max(1.0, abs(b.hi))) * b.hi_open
        out.append(hi)
    elif b.lo is not None:
        out.append(b.lo + UNBOUNDED_EDGE)
    return [int(v) if b.kind == "int" else float(v) for v in out]


def draw(b: Bounds, default: Any, rng: np.random.Generator) -> Any:
    """A random value inside a parameter's bounds; an optional parameter keeps its default half the
    time; a parameter that is not a number or a flag keeps its default."""
    if b.kind == "bool":
        return bool(rng.integers(2))
    if b.kind not in ("int", "float") or (b.optional and rng.random() < 0.5):
        return default
    lo = b.lo if b.lo is not None else (b.hi or 0.0) - UNBOUNDED_SPAN
    hi = b.hi if b.hi is not None else lo + UNBOUNDED_SPAN
    if b.kind == "int":
        return int(rng.integers(int(lo) + b.lo_open, int(hi) - b.hi_open + 1))
    value = float(rng.uniform(lo, hi))
    return min(max(value, lo + OPEN_EDGE * b.lo_open), hi - OPEN_EDGE * b.hi_open)


@dataclass(frozen=True)
class Case:
    """One parameter set of one plugin: what it is (``draw 3``, ``edge depth=0.2``...) and the values."""

    plugin: str
    label: str
    params: dict[str, Any]


def cases(plugin: str, base_params: dict[str, Any], draws: int, seed: int) -> Iterator[Case]:
    """The corners, the edges of each parameter and ``draws`` random sets of ``plugin``."""
    model: type[MotionParams] = get_plugin(plugin).Params
    bounds = {name: field_bounds(info) for name, info in model.model_fields.items()}
    base = {**model().model_dump(), **base_params} if _has_defaults(model) else dict(base_params)
    for side, label in ((0, "lower"), (-1, "upper")):
        corner = dict(base)
        for name, b in bounds.items():
            e = edges(b)
            if e and not b.optional:
                corner[name] = e[side]
        yield Case(plugin, f"corner {label}", corner)
    for name, b in bounds.items():
        for value in edges(b):
            yield Case(plugin, f"edge {name}={value:g}", {**base, name: value})
    rng = np.random.default_rng([seed, PLUGINS.index(plugin) if plugin in PLUGINS else 99])
    for k in range(draws):
        params = {name: draw(b, base.get(name), rng) for name, b in bounds.items()}
        yield Case(plugin, f"draw {k}", params)


def _has_defaults(model: type[MotionParams]) -> bool:
    return all(not f.is_required() for f in model.model_fields.values())


@dataclass
class Outcome:
    """How one case ended: its class, why (for a defect), the message or the figures."""

    plugin: str
    label: str
    params: dict[str, Any]
    cls: str
    why: str = ""
    message: str = ""
    error_type: str = ""
    final_error_mm: float | None = None
    tol_mm: float | None = None
    stop_reason: str | None = None
    duration_s: float | None = None
    elapsed_s: float = 0.0
    fell: bool | None = None
    extra: dict[str, Any] = field(default_factory=dict)


def classify_error(exc: BaseException, file: Path) -> tuple[str, str]:
    """(class, why) of an exception of the pipeline: a clear user error or a defect."""
    text = str(exc)
    if not isinstance(exc, H5GymError):
        return "defect", f"unexpected {type(exc).__name__} (a traceback at the command line)"
    if isinstance(exc, PluginError):
        return "defect", "a built-in plugin failed (PluginError)"
    if "\n" in text:
        return "defect", "message of more than one line"
    if str(file) not in text and file.name not in text:
        return "defect", "message does not name the motion file"
    if isinstance(exc, InfeasibleMotionError) and exc.time_s is None and exc.limb is None:
        return "defect", "infeasible without a time or limb"
    if isinstance(exc, MotionSpecError) and not exc.field:
        return "defect", "spec error without a field"
    if not isinstance(exc, MotionSpecError | InfeasibleMotionError | NotConvergedError):
        return "defect", f"{type(exc).__name__} is no motion error"
    return "user_error", ""


def run_case(case: Case, template: dict[str, Any], folder: Path) -> tuple[Outcome, Any]:
    """Write the case's motion file, generate it as ``h5gym generate`` does; its outcome and the
    generated motion (None unless it converged)."""
    from h5gym.pipeline import generate

    file = folder / f"{case.plugin}_{case.label.replace(' ', '_').replace('=', '-')}.yaml"
    file.write_text(yaml.safe_dump({**template, "params": case.params}, sort_keys=False))
    out = Outcome(case.plugin, case.label, case.params, "defect")
    start = time.process_time()
    try:
        gen = generate(file)
    except Exception as exc:  # the sweep's point: whatever comes out is classified
        out.cls, out.why = classify_error(exc, file)
        out.message, out.error_type = str(exc), type(exc).__name__
        if out.cls == "defect" and not isinstance(exc, H5GymError):
            out.extra["traceback"] = traceback.format_exc(limit=-3)
        return out, None
    finally:
        out.elapsed_s = time.process_time() - start
    r = gen.result
    out.final_error_mm, out.stop_reason = float(r.final_error_mm), str(r.stop_reason)
    out.tol_mm, out.duration_s = float(gen.motion.generator.tol_mm), float(gen.input.duration)
    finite = all(np.isfinite(a).all() for a in (r.q, r.zmp, r.wbt.torso_pos)) and math.isfinite(
        out.final_error_mm
    )
    if not finite:
        out.why = "NaN or infinity in the result"
    elif out.final_error_mm <= out.tol_mm:
        out.cls = "converged"
    elif out.stop_reason in ("stalled", "max_iter"):
        out.cls = "reported"
    else:
        out.why = (
            f"final error {out.final_error_mm:.2f} mm > tol {out.tol_mm} mm, stop_reason {out.stop_reason}"
        )
    return out, gen if out.cls == "converged" else None


def play(gen: Any, folder: Path, name: str) -> bool:
    """Whether the generated motion falls when played bare in PyBullet (``controller=None``)."""
    from h5gym.envs import make_env
    from h5gym.eval.rollout import rollout
    from h5gym.trajfile import save_trajectory

    path = save_trajectory(folder / f"{name}.npz", gen.trajectory)
    env = make_env(str(path), controller=None)
    try:
        record, _ = rollout(env, seed=0)
    finally:
        env.close()
    return bool(record.fell)


def table(outcomes: list[Outcome], examples: int) -> str:
    """Counts per class per plugin, then examples of each defect and user error."""
    lines = [f"{'plugin':<16}" + "".join(f"{c:>12}" for c in CLASSES) + f"{'played':>8}{'fell':>6}"]
    for plugin in dict.fromkeys(o.plugin for o in outcomes):
        mine = [o for o in outcomes if o.plugin == plugin]
        n = Counter(o.cls for o in mine)
        played = [o for o in mine if o.fell is not None]
        lines.append(
            f"{plugin:<16}"
            + "".join(f"{n[c]:>12}" for c in CLASSES)
            + f"{len(played):>8}{sum(bool(o.fell) for o in played):>6}"
        )
    for cls in ("defect", "reported", "user_error"):
        shown = [o for o in outcomes if o.cls == cls]
        if not shown:
            continue
        lines.append(f"\n{cls} ({len(shown)}), up to {examples} per plugin and reason:")
        seen: Counter[tuple[str, str, str]] = Counter()
        for o in shown:
            key = (o.plugin, o.why, o.error_type)
            seen[key] += 1
            if seen[key] <= examples:
                what = o.message or f"final {o.final_error_mm:.2f} mm ({o.stop_reason})"
                reason = f" [{o.why}]" if o.why else ""
                lines.append(f"  {o.plugin} {o.label}{reason}: {o.error_type} {what[:300]}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--plugins", nargs="+", default=list(PLUGINS), choices=PLUGINS)
    ap.add_argument("--draws", type=int, default=40, help="random parameter sets per plugin")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-edges", action="store_true", help="only the random draws")
    ap.add_argument(
        "--play",
        type=int,
        default=0,
        metavar="K",
        help="play the K shortest converged draws per plugin, bare",
    )
    ap.add_argument("--play-max-s", type=float, default=30.0, help="play only draws this long at most, s")
    ap.add_argument("--examples", type=int, default=2, help="examples per plugin and reason in the table")
    ap.add_argument("--json", type=Path, help="write every outcome here")
    args = ap.parse_args(argv)
    files = builtin_motion_files()
    outcomes: list[Outcome] = []
    with tempfile.TemporaryDirectory(prefix="h5gym-sweep-") as tmp:
        folder = Path(tmp)
        for plugin in args.plugins:
            template = yaml.safe_load(files[plugin].read_text())
            template.pop("controller", None)
            playable: list[tuple[float, int, Outcome, Any]] = []
            for case in cases(plugin, template.get("params") or {}, args.draws, args.seed):
                if args.no_edges and not case.label.startswith("draw"):
                    continue
                out, gen = run_case(case, template, folder)
                short = out.duration_s is not None and out.duration_s <= args.play_max_s
                if gen is not None and args.play and case.label.startswith("draw") and short:
                    playable.append((gen.input.duration, len(playable), out, gen))
                outcomes.append(out)
                print(f"{plugin:<16} {case.label:<34} {out.cls:<11} {out.elapsed_s:6.2f} s", file=sys.stderr)
            for k, (_, _, out, gen) in enumerate(sorted(playable, key=lambda item: item[:2])[: args.play]):
                out.fell = play(gen, folder, f"{plugin}_{k}")
                print(
                    f"{plugin:<16} played {out.label:<27} {'fell' if out.fell else 'stood'}", file=sys.stderr
                )
    print(table(outcomes, args.examples))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        summary = {
            plugin: dict(Counter(o.cls for o in outcomes if o.plugin == plugin)) for plugin in args.plugins
        }
        args.json.write_text(
            json.dumps(
                {
                    "draws": args.draws,
                    "seed": args.seed,
                    "summary": summary,
                    "outcomes": [asdict(o) for o in outcomes],
                },
                indent=1,
                default=str,
            )
        )
        print(f"wrote {args.json}")
    return 1 if any(o.cls == "defect" for o in outcomes) else 0


if __name__ == "__main__":
    sys.exit(main())
