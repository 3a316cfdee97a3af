"""Benchmark the multibody ZMP cost per sample: ours against Pinocchio's batched and looped RNEA.

Usage: python scripts/bench_zmp.py [--robot h5] [--samples 2000] [--dt 0.005] [--repeats 21]
                                   [--out out/bench_zmp.json]

On a random smooth whole-body trajectory it times, in one process and on one thread, from ``q`` to
the ZMP on the floor:

1. ``h5gym.dynamics.zmp.multibody_zmp`` (ours: a Python loop of ``computeCentroidalMomentum``, COG
   and angular momentum differenced by the 3-point stencil of eq. 13);
2. ``pin.rneaInParallel(1, pin.ModelPool(model, 1), Q, V, A, TAU)`` (one batched call, samples in
   columns) and the base wrench τ[:6] turned into the ZMP;
3. a Python loop of ``pin.rnea``, same inputs.

(2) and (3) take v and a from ``zmp.velocity`` and ``zmp.acceleration`` (the same 3-point stencils),
so they agree to rounding. Ours differences the momentum instead of the joint motion: the two agree
to O(Δt²), which the script shows by halving Δt. It also splits the time of (1) into its stages and
times cheaper ways to get the centroidal quantities. Times are medians over ``--repeats`` runs.
"""

from __future__ import annotations

import os

# One thread for every library that might start a pool (set before numpy loads its BLAS).
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from dataclasses import replace  # noqa: E402
from functools import partial  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import machine, update_section  # noqa: E402
from _report import table as md_table  # noqa: E402

from h5gym.dynamics import zmp  # noqa: E402
from h5gym.dynamics.kinematics import quaternion_to_rotation  # noqa: E402
from h5gym.dynamics.robot import Robot  # noqa: E402
from h5gym.robots import load_robot  # noqa: E402

#: Per-sample cost to report against, µs (H5, one core).
DOC = Path(__file__).resolve().parents[1] / "docs" / "benchmarks.md"
TARGET_US = 5.0
_POINT = np.zeros(3)
_NORMAL = np.array([0.0, 0.0, 1.0])


def smooth_trajectory(robot: Robot, duration_s: float, dt_s: float, seed: int = 0) -> np.ndarray:
    """A random smooth whole-body trajectory (T, nq) about the standing posture, sampled every Δt.

    Every joint follows two sinusoids of 0.3-1.5 Hz within its limits; the torso translates by a
    few cm and turns by up to 0.08 rad about each axis. The same seed gives the same motion at any
    Δt, so trajectories at Δt and Δt / 2 sample one continuous motion.
    """
    rng = np.random.default_rng(seed)
    model = robot.model
    t = np.arange(round(duration_s / dt_s))[:, None] * dt_s
    lower, upper = model.lowerPositionLimit[7:], model.upperPositionLimit[7:]
    span = upper - lower
    standing = np.array([robot.standing_joints.get(name, 0.0) for name in robot.joint_names])
    centre = np.clip(standing, lower + 0.2 * span, upper - 0.2 * span)
    amplitude = np.minimum(0.15 * span, 0.3)
    freq = rng.uniform(0.3, 1.5, (2, len(centre)))
    phase = rng.uniform(0.0, 2.0 * np.pi, (2, len(centre)))
    q = np.empty((len(t), model.nq))
    q[:, 7:] = centre + amplitude * (
        0.6 * np.sin(2 * np.pi * freq[0] * t + phase[0]) + 0.4 * np.sin(2 * np.pi * freq[1] * t + phase[1])
    )
    base_freq = rng.uniform(0.3, 1.0, (2, 3))
    base_phase = rng.uniform(0.0, 2.0 * np.pi, (2, 3))
    q[:, :3] = [0.0, 0.0, robot.standing_torso_height]
    q[:, :3] += 0.03 * np.sin(2 * np.pi * base_freq[0] * t + base_phase[0])
    rotvec = 0.08 * np.sin(2 * np.pi * base_freq[1] * t + base_phase[1])
    q[:, 3:7] = Rotation.from_rotvec(rotvec).as_quat()  # (x, y, z, w), Pinocchio's order
    return q


class RneaZmp:
    """ZMP on the floor from the base wrench of RNEA (batched or looped), one thread.

    τ[:6] of the free-flyer model is the wrench the environment supplies, in the root frame at the
    root origin; the root pose comes from q[:7] (``rnea`` does not refresh ``data.oMi``).
    """

    def __init__(self, robot: Robot) -> None:
        self.model = robot.model
        self.data = self.model.createData()
        self.pool = pin.ModelPool(self.model, 1)

    def derivatives(self, q: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Root rotations (T, 3, 3), generalized velocities and accelerations (T, nv) of ``q``."""
        rot = quaternion_to_rotation(q[:, 3:7])
        return rot, zmp.velocity(q, rot, dt), zmp.acceleration(q, rot, dt)

    def base_wrench_batched(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """τ[:6] (6, T) of every sample by one ``rneaInParallel`` call."""
        tau = np.empty((self.model.nv, len(q)), order="F")
        pin.rneaInParallel(
            1, self.pool, np.asfortranarray(q.T), np.asfortranarray(v.T), np.asfortranarray(a.T), tau
        )
        return tau[:6]

    def base_wrench_looped(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """τ[:6] (6, T) of every sample by a Python loop of ``rnea``."""
        out = np.empty((6, len(q)))
        for i in range(len(q)):
            out[:, i] = pin.rnea(self.model, self.data, q[i], v[i], a[i])[:6]
        return out

    @staticmethod
    def floor_zmp(q: np.ndarray, rot: np.ndarray, wrench: np.ndarray) -> np.ndarray:
        """ZMP (T, 3) on the floor z = 0 from base wrenches (6, T) in the root frames."""
        force = np.einsum("tij,jt->ti", rot, wrench[:3])
        moment = np.einsum("tij,jt->ti", rot, wrench[3:]) + np.cross(q[:, :3] - _POINT, force)
        return zmp.plane_zmp(force, moment, _POINT, _NORMAL)

    def zmp(self, q: np.ndarray, dt: float, batched: bool) -> np.ndarray:
        """ZMP (T, 3) of ``q`` on the floor, the whole path from ``q``."""
        rot, v, a = self.derivatives(q, dt)
        wrench = (self.base_wrench_batched if batched else self.base_wrench_looped)(q, v, a)
        return self.floor_zmp(q, rot, wrench)


def ours(robot: Robot, q: np.ndarray, dt: float) -> np.ndarray:
    """ZMP (T, 3) on the floor by ``multibody_zmp``."""
    return zmp.multibody_zmp(robot, q, dt, _POINT, _NORMAL)[0]


def timed(fns: dict[str, Callable[[], object]], repeats: int, samples: int) -> dict[str, dict[str, float]]:
    """Median and minimum of ``repeats`` runs of each of ``fns``, µs per sample.

    The runs are interleaved (one of each per round), so a load that comes and goes on the machine
    slows every method alike and the ratios between them stay meaningful.
    """
    runs: dict[str, list[float]] = {name: [] for name in fns}
    for fn in fns.values():
        fn()  # warm-up
    for _ in range(repeats):
        for name, fn in fns.items():
            start = time.perf_counter()
            fn()
            runs[name].append(time.perf_counter() - start)
    return {
        name: {"median_us": 1e6 * float(np.median(r)) / samples, "min_us": 1e6 * min(r) / samples}
        for name, r in runs.items()
    }


def centroidal_loops(model: pin.Model, q: np.ndarray, v: np.ndarray) -> dict[str, Callable[[], object]]:
    """Ways to get the COG and the centroidal angular momentum of every sample (for the profile)."""
    data = model.createData()
    n = len(q)

    def bare() -> None:  # the Pinocchio call alone, results not read
        for i in range(n):
            pin.computeCentroidalMomentum(model, data, q[i], v[i])

    def as_in_zmp_py() -> None:  # what centroidal_trajectory does
        cog, ang = np.empty((n, 3)), np.empty((n, 3))
        for i in range(n):
            ang[i] = pin.computeCentroidalMomentum(model, data, q[i], v[i]).angular
            cog[i] = data.com[0]

    def fewer_conversions() -> None:  # one 6-vector per call, the com list bound once
        momentum, cog = np.empty((n, 6)), np.empty((n, 3))
        com = data.com
        for i in range(n):
            momentum[i] = pin.computeCentroidalMomentum(model, data, q[i], v[i]).vector
            cog[i] = com[0]

    def ccrba() -> None:  # centroidal map A_g as well (not needed for the ZMP)
        momentum, cog = np.empty((n, 6)), np.empty((n, 3))
        com = data.com
        for i in range(n):
            pin.ccrba(model, data, q[i], v[i])
            momentum[i] = data.hg.vector
            cog[i] = com[0]

    def cog_only() -> None:  # centerOfMass(q): COG without momentum, for comparison
        cog = np.empty((n, 3))
        for i in range(n):
            cog[i] = pin.centerOfMass(model, data, q[i], False)

    return {
        "computeCentroidalMomentum, bare": bare,
        "computeCentroidalMomentum + reads as in zmp.py": as_in_zmp_py,
        "computeCentroidalMomentum + .vector, bound data.com": fewer_conversions,
        "ccrba + data.hg": ccrba,
        "centerOfMass(q) only (no momentum)": cog_only,
    }


def agreement(robot: Robot, rnea: RneaZmp, duration_s: float, dt: float) -> dict[str, Any]:
    """Max ZMP differences on interior samples, at Δt and Δt / 2 (O(Δt²) shows as a ratio of 4)."""
    out: dict[str, Any] = {}
    for label, step in (("dt", dt), ("dt/2", dt / 2)):
        q = smooth_trajectory(robot, duration_s, step)
        z_ours, z_batched, z_loop = ours(robot, q, step), rnea.zmp(q, step, True), rnea.zmp(q, step, False)
        inner = slice(2, -2)
        out[label] = {
            "dt_s": step,
            "ours_vs_batched_m": float(np.abs(z_ours - z_batched)[inner].max()),
            "batched_vs_loop_m": float(np.abs(z_batched - z_loop)[inner].max()),
            "zmp_excursion_m": float(np.abs(z_batched[inner, :2]).max()),
        }
    out["ratio_dt_over_dt2"] = out["dt"]["ours_vs_batched_m"] / out["dt/2"]["ours_vs_batched_m"]
    return out


def locked_model(robot: Robot, q: np.ndarray, moving: set[str]) -> tuple[Robot, np.ndarray, np.ndarray]:
    """``robot`` with every joint outside ``moving`` locked at its value in ``q[0]`` (merged bodies).

    Returns the reduced robot, the motion with those joints held (T, nq) on the full model, and the
    same motion on the reduced model (T, nq').
    """
    model = robot.model
    locked = [name for name in robot.joint_names if name not in moving]
    ids = [model.getJointId(name) for name in locked]
    reduced = pin.buildReducedModel(model, ids, q[0]) if ids else model
    held = q.copy()
    for jid in ids:
        held[:, model.joints[jid].idx_q] = q[0, model.joints[jid].idx_q]
    keep = np.r_[np.arange(7), [robot.q_index(name) for name in robot.joint_names if name in moving]]
    return replace(robot, model=reduced), held, held[:, keep.astype(int)]


def reduced_models(robot: Robot, q: np.ndarray, dt: float, repeats: int) -> dict[str, dict[str, Any]]:
    """Ours, its centroidal loop and the batched RNEA call on models with still joints locked."""
    limbs = list(robot.limbs.values())
    cases = {
        "all joints move": set(robot.joint_names),
        "limbs move (other joints locked)": {j for limb in limbs for j in limb.joints},
        "legs move (bend +1 limbs only)": {j for limb in limbs if limb.bend > 0 for j in limb.joints},
    }
    out: dict[str, dict[str, Any]] = {}
    for label, moving in cases.items():
        small, held, q_small = locked_model(robot, q, moving)
        rnea = RneaZmp(small)
        _, v, a = rnea.derivatives(q_small, dt)
        qf, vf, af = np.asfortranarray(q_small.T), np.asfortranarray(v.T), np.asfortranarray(a.T)
        tau = np.empty((small.model.nv, len(q)), order="F")
        out[label] = {
            "nv": small.model.nv,
            **timed(
                {
                    "ours": partial(ours, small, q_small, dt),
                    "centroidal loop, fewer conversions": centroidal_loops(small.model, q_small, v)[
                        "computeCentroidalMomentum + .vector, bound data.com"
                    ],
                    "rneaInParallel call only": partial(pin.rneaInParallel, 1, rnea.pool, qf, vf, af, tau),
                },
                repeats,
                len(q),
            ),
            "max_zmp_diff_to_full_model_m": float(
                np.abs(ours(small, q_small, dt) - ours(robot, held, dt)).max()
            ),
        }
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="h5", help="built-in robot name or robot file path")
    parser.add_argument("--samples", type=int, default=2000, help="trajectory samples")
    parser.add_argument("--dt", type=float, default=0.005, help="sample period, s")
    parser.add_argument("--repeats", type=int, default=21, help="timed runs per method (median)")
    parser.add_argument("--out", type=Path, default=Path("out/bench_zmp.json"), help="JSON report")
    parser.add_argument("--no-doc", action="store_true", help="do not update docs/benchmarks.md")
    args = parser.parse_args(argv)

    robot = load_robot(args.robot)
    n, dt = args.samples, args.dt
    q = smooth_trajectory(robot, n * dt, dt)
    rnea = RneaZmp(robot)
    rot, v, a = rnea.derivatives(q, dt)
    qf, vf, af = np.asfortranarray(q.T), np.asfortranarray(v.T), np.asfortranarray(a.T)
    tau = np.empty((robot.model.nv, n), order="F")

    methods = timed(
        {
            "ours: multibody_zmp (centroidal loop)": lambda: ours(robot, q, dt),
            "rneaInParallel, 1 thread (batched)": lambda: rnea.zmp(q, dt, True),
            "Python loop of pin.rnea": lambda: rnea.zmp(q, dt, False),
        },
        args.repeats,
        n,
    )
    cores = timed(
        {
            "rneaInParallel call only": lambda: pin.rneaInParallel(1, rnea.pool, qf, vf, af, tau),
            "rnea loop only": lambda: rnea.base_wrench_looped(q, v, a),
        },
        args.repeats,
        n,
    )
    cen = zmp.centroidal_trajectory(robot, q, dt)
    stages = timed(
        {
            "quaternion_to_rotation": lambda: quaternion_to_rotation(q[:, 3:7]),
            "velocity (finite differences)": lambda: zmp.velocity(q, rot, dt),
            "acceleration (finite differences, RNEA paths only)": lambda: zmp.acceleration(q, rot, dt),
            "derivatives of COG and L + plane_zmp": lambda: (
                zmp.second_difference(cen.cog, dt),
                zmp.central_difference(cen.angular_momentum, dt),
                zmp.plane_zmp(cen.force, cen.moment(_POINT), _POINT, _NORMAL),
            ),
            "base wrench -> ZMP (RNEA paths only)": lambda: rnea.floor_zmp(q, rot, tau[:6]),
        },
        args.repeats,
        n,
    )
    loops = timed(centroidal_loops(robot.model, q, v), args.repeats, n)
    agree = agreement(robot, rnea, n * dt, dt)
    reduced = reduced_models(robot, q, dt, args.repeats)

    ref = methods["ours: multibody_zmp (centroidal loop)"]["median_us"]
    print(
        f"{robot.name}: nq = {robot.model.nq}, nv = {robot.model.nv}, {n} samples at {dt * 1e3:g} ms, "
        f"median of {args.repeats}, one thread; target <= {TARGET_US:g} µs/sample"
    )
    print(f"{'method (q -> ZMP)':<52} {'µs/sample':>10} {'min':>7} {'ratio':>7}")
    for name, t in methods.items():
        print(f"{name:<52} {t['median_us']:>10.2f} {t['min_us']:>7.2f} {t['median_us'] / ref:>7.2f}")
    for title, table in (
        ("Pinocchio calls alone", cores),
        ("stages of the paths", stages),
        ("COG + centroidal momentum per sample (loop)", loops),
    ):
        print(f"-- {title}")
        for name, t in table.items():
            print(f"   {name:<49} {t['median_us']:>10.2f} {t['min_us']:>7.2f}")
    columns = ("ours", "centroidal loop, fewer conversions", "rneaInParallel call only")
    print("-- joints a motion keeps still locked (pin.buildReducedModel), µs/sample median (min)")
    print(
        f"   {'case':<34} {'nv':>3} {'ours':>13} {'loop, fewer conv.':>18} {'rneaInParallel':>15}  ZMP diff"
    )
    for name, r in reduced.items():
        cells = " ".join(
            f"{r[c]['median_us']:>{w - 7}.2f} ({r[c]['min_us']:.2f})"
            for c, w in zip(columns, (14, 19, 16), strict=True)
        )
        print(f"   {name:<34} {r['nv']:>3} {cells}  {r['max_zmp_diff_to_full_model_m']:.0e} m")
    d1, d2 = agree["dt"], agree["dt/2"]
    print(f"-- agreement on interior samples (ZMP excursion {d1['zmp_excursion_m'] * 1e3:.0f} mm)")
    print(f"   batched vs loop RNEA: {d1['batched_vs_loop_m']:.1e} m")
    print(
        f"   ours vs RNEA: {d1['ours_vs_batched_m']:.2e} m at dt = {d1['dt_s'] * 1e3:g} ms, "
        f"{d2['ours_vs_batched_m']:.2e} m at dt/2 (ratio {agree['ratio_dt_over_dt2']:.2f}: O(dt²))"
    )

    report = {
        "robot": robot.name,
        "nq": robot.model.nq,
        "nv": robot.model.nv,
        "samples": n,
        "dt_s": dt,
        "repeats": args.repeats,
        "threads": 1,
        "target_us_per_sample": TARGET_US,
        "methods": {name: {**t, "ratio_to_ours": t["median_us"] / ref} for name, t in methods.items()},
        "pinocchio_calls": cores,
        "stages": stages,
        "centroidal_loops": loops,
        "reduced_models": reduced,
        "agreement": agree,
        "versions": {
            "python": platform.python_version(),
            "numpy": np.__version__,
            "pinocchio": pin.__version__,
        },
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {args.out}")
    if not args.no_doc:
        _write_doc(report, robot.name, n, dt, args.repeats)
    return 0


def _write_doc(report: dict[str, Any], robot: str, n: int, dt: float, repeats: int) -> None:
    """The ZMP section of docs/benchmarks.md."""
    rows = [
        [name, f"{t['median_us']:.2f}", f"{t['min_us']:.2f}", f"{t['ratio_to_ours']:.2f}"]
        for name, t in report["methods"].items()
    ]
    reduced = [
        [
            name,
            r["nv"],
            *(
                f"{r[c]['median_us']:.2f}"
                for c in ("ours", "centroidal loop, fewer conversions", "rneaInParallel call only")
            ),
        ]
        for name, r in report["reduced_models"].items()
    ]
    agree = report["agreement"]
    update_section(
        DOC,
        "bench_zmp",
        "\n".join(
            [
                "## Multibody ZMP: cost per sample",
                "",
                f"`python scripts/bench_zmp.py --repeats {repeats}` on {machine()}: {robot}, "
                f"{n} samples at {dt * 1e3:g} ms, every joint moving, one thread, median of "
                f"{repeats} (target <= {TARGET_US:g} µs).",
                "",
                md_table(["method (q -> ZMP)", "µs/sample", "min", "ratio to ours"], rows),
                "",
                "Joints a motion keeps still locked into a reduced model (`pin.buildReducedModel`, "
                "the same dynamics): the generator's `ZmpEvaluator` does this and runs the batched "
                "RNEA; on the walk only the legs move.",
                "",
                md_table(
                    ["case", "nv", "centroidal loop", "loop, fewer conversions", "rneaInParallel call"],
                    reduced,
                ),
                "",
                f"Agreement: batched vs looped RNEA {agree['dt']['batched_vs_loop_m']:.1e} m; "
                f"centroidal vs RNEA {agree['dt']['ours_vs_batched_m']:.1e} m at Δt and "
                f"{agree['dt/2']['ours_vs_batched_m']:.1e} m at Δt/2 (ratio "
                f"{agree['ratio_dt_over_dt2']:.2f}: both are O(Δt²) finite-difference schemes).",
            ]
        ),
    )


if __name__ == "__main__":
    raise SystemExit(main())
