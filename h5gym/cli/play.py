"""``h5gym play``: a trajectory or motion file played on the simulated H5, with video and ZMP plot."""

from __future__ import annotations

import argparse
import importlib
import json
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from h5gym.cli._help import examples
from h5gym.errors import H5GymError

if TYPE_CHECKING:  # the rollout (simulator, SciPy's statistics) is imported by run, not by --help
    from h5gym.eval.rollout import EpisodeRecord

#: Video extensions and how they are written: mp4 by ffmpeg (imageio-ffmpeg), gif by imageio.
VIDEO_FORMATS = (".mp4", ".gif")
#: The ``--controller`` of bare playback (``controller=None``).
BARE = "none"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "play",
        help="play a trajectory or motion file on the simulated H5",
        description="Play a motion on the simulated H5 (PyBullet) with a balance controller; print how "
        "it went (fall, distance, ZMP error) and write a video and the measured ZMP plot.",
        epilog=examples(
            "h5gym play walk --video out/walk.mp4 --camera fixed --plots out/plots",
            "h5gym play out/walk.npz --controller dcm --compare torso_compliance --plots out/plots",
        ),
    )
    p.add_argument("motion", help="trajectory file (.npz), motion file (YAML) or built-in motion name")
    p.add_argument("--video", metavar="FILE", help="write a video (.mp4, or .gif) (default: no video)")
    p.add_argument(
        "--plots",
        metavar="DIR",
        help="write the measured and desired ZMP plot to DIR, named after the file played (default: none)",
    )
    from h5gym.controllers import DEFAULT_CONTROLLER, controller_names

    p.add_argument(
        "--controller",
        choices=[*controller_names(), BARE],
        default=DEFAULT_CONTROLLER,
        help=f"balance controller, {BARE!r} for bare playback (default {DEFAULT_CONTROLLER})",
    )
    p.add_argument(
        "--no-compensator",
        dest="controller",
        action="store_const",
        const=BARE,
        help=f"bare playback (the older name of --controller {BARE})",
    )
    p.add_argument(
        "--compare",
        choices=[*controller_names(), BARE],
        metavar="CONTROLLER",
        help="also play the same episode with this controller; --plots draws both on one figure "
        "(default: none)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the episode's perturbations (default 0)")
    p.add_argument(
        "--engine",
        choices=["pybullet", "mujoco"],
        default="pybullet",
        help="physics engine (mujoco: the extra h5gym[mujoco], make setup-mujoco; default pybullet)",
    )
    p.add_argument(
        "--fps",
        type=float,
        default=25.0,
        help="video frame rate, Hz: a frame every round(control rate / fps) steps (default 25)",
    )
    p.add_argument(
        "--size",
        type=_size,
        default=(640, 480),
        metavar="WxH",
        help="video frame size, pixels (default 640x480)",
    )
    p.add_argument(
        "--camera",
        choices=["follow", "fixed"],
        default="follow",
        help="video camera: following the torso, or fixed in the world to show the progress (default follow)",
    )
    p.add_argument(
        "--max-steps", type=int, metavar="N", help="stop after N control steps (default: the whole motion)"
    )
    p.add_argument(
        "--env",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="environment keyword argument, value read as YAML, e.g. --env push_impulse_Ns=5 "
        "(repeatable; see H5MotionEnv)",
    )
    p.add_argument(
        "--policy",
        metavar="DIR",
        help="play a trained RL residual (scripts/train_residual.py's directory) on its own base "
        "controller and action space, and its base alone as the comparison (needs make setup-rl)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON line with the figures")
    p.set_defaults(func=run)


def _size(text: str) -> tuple[int, int]:
    """``--size``: ``WIDTHxHEIGHT`` in pixels, each at least 16."""
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be WIDTHxHEIGHT, e.g. 640x480, got {text!r}") from None
    if min(width, height) < 16:
        raise argparse.ArgumentTypeError(f"width and height must be at least 16 pixels, got {text!r}")
    return width, height


#: The record of one episode and the function that plays it, under their names of before h5gym.eval.
_OLD_NAMES = {"PlaybackRecord": "EpisodeRecord", "play_episode": "rollout"}


def __getattr__(name: str) -> Any:
    """The old names ``PlaybackRecord`` and ``play_episode`` (h5gym.eval.rollout, imported on use)."""
    if name in _OLD_NAMES:
        return getattr(importlib.import_module("h5gym.eval.rollout"), _OLD_NAMES[name])
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def plot_playback(record: EpisodeRecord, path: str | Path, title: str = "") -> Path:
    """The paper's fig. 6: desired and real ZMP, their error and the torso, x and y against time."""
    import matplotlib.pyplot as plt

    from h5gym.plots import save_figure  # selects the Agg backend before the figure is made

    fig, axes = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    for axis, ax in enumerate(axes):
        ax.plot(record.t, record.zmp_desired[:, axis], color="k", lw=1.2, label="desired ZMP")
        ax.plot(record.t, record.zmp[:, axis], color="tab:red", lw=0.8, label="real ZMP")
        ax.plot(
            record.t,
            record.zmp[:, axis] - record.zmp_desired[:, axis],
            color="tab:orange",
            lw=0.8,
            label="error",
        )
        ax.plot(record.t, record.torso[:, axis], color="tab:blue", lw=1.2, label="torso")
        ax.set_ylabel(f"{'xy'[axis]} (m)")
        ax.grid(alpha=0.3)
    axes[0].legend(ncol=4, fontsize=8, loc="upper left")
    axes[-1].set_xlabel("time (s)")
    head = f"{title}\n" if title else f"{record.name}: "
    axes[0].set_title(f"{head}desired ZMP, real ZMP, error and torso position", fontsize=10)
    return save_figure(fig, path)


def plot_comparison(records: dict[str, EpisodeRecord], path: str | Path, title: str = "") -> Path:
    """Fig. 6 for several controllers on one episode: the desired ZMP, and each one's real ZMP and
    torso, x and y against time (world, m)."""
    import matplotlib.pyplot as plt

    from h5gym.plots import save_figure  # selects the Agg backend before the figure is made

    colours = ("tab:red", "tab:blue", "tab:green", "tab:purple")
    fig, axes = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    first = next(iter(records.values()))
    for axis, ax in enumerate(axes):
        ax.plot(first.t, first.zmp_desired[:, axis], color="k", lw=1.2, label="desired ZMP")
        for (name, record), colour in zip(records.items(), colours, strict=False):
            rms = f"{record.zmp_rms_mm:.1f} mm RMS" + (", fell" if record.fell else "")
            ax.plot(record.t, record.zmp[:, axis], color=colour, lw=0.8, label=f"real ZMP, {name} ({rms})")
            ax.plot(record.t, record.torso[:, axis], color=colour, lw=1.2, ls="--", label=f"torso, {name}")
        ax.set_ylabel(f"{'xy'[axis]} (m)")
        ax.grid(alpha=0.3)
    axes[0].legend(ncol=2, fontsize=7, loc="upper left")
    axes[-1].set_xlabel("time (s)")
    head = f"{title}\n" if title else f"{first.name}: "
    axes[0].set_title(f"{head}desired and real ZMP, torso, by controller", fontsize=10)
    return save_figure(fig, path)


def write_video(frames: Sequence[np.ndarray], path: str | Path, fps: float) -> Path:
    """Write RGB frames to ``path``: H.264 mp4 through imageio-ffmpeg, or an animated gif."""
    import imageio.v2 as imageio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    images: list[Any] = list(frames)
    if path.suffix.lower() == ".mp4":
        imageio.mimsave(path, images, fps=fps, codec="libx264", macro_block_size=1, quality=7)
    else:
        imageio.mimsave(path, images, duration=1000.0 / fps, loop=0)
    return path


def _generated(meta: dict[str, Any]) -> str:
    """`` (gain 0.5 fixed, mean ZMP error 0.80 mm)``: how the trajectory played was equilibrated,
    from its file's meta; empty when the file does not say."""
    gain, mode, final = (
        meta.get("generator", {}).get("gain"),
        meta.get("gain_mode"),
        meta.get("final_error_mm"),
    )
    if gain is None or mode is None or final is None:
        return ""
    return f" (gain {gain} {mode}, mean ZMP error {final:.2f} mm)"


def _residual(args: argparse.Namespace, controller: str | None) -> tuple[Any, str]:
    """The policy of ``--policy`` and its base controller's name; one line for a missing rl extra,
    a directory that holds no policy, or a ``--controller`` other than its base."""
    from h5gym.controllers import DEFAULT_CONTROLLER

    try:
        from h5gym.rl import load_policy

        policy = load_policy(args.policy)
    except ModuleNotFoundError as exc:
        raise H5GymError(
            f"--policy: {exc.name} is not installed: install the rl extra with `make setup-rl`"
        ) from None
    if args.controller not in (DEFAULT_CONTROLLER, policy.base):
        raise H5GymError(
            f"--policy {args.policy}: trained on base {policy.base!r}, not --controller {controller!r}"
        )
    return policy, policy.base


def run(args: argparse.Namespace) -> int:
    from h5gym.envs import GENERIC_ENV, make_env
    from h5gym.envs.h5_motion import H5MotionEnv
    from h5gym.eval.rollout import rollout
    from h5gym.motion.loader import parse_overrides

    if args.video and Path(args.video).suffix.lower() not in VIDEO_FORMATS:
        raise H5GymError(f"--video {args.video}: the file must end in {' or '.join(VIDEO_FORMATS)}")
    if args.fps <= 0:
        raise H5GymError(f"--fps must be positive, got {args.fps}")
    if args.max_steps is not None and args.max_steps < 1:
        raise H5GymError(f"--max-steps must be at least 1, got {args.max_steps}")
    kwargs = {"engine": args.engine, **parse_overrides(args.env)}
    controller = None if args.controller == BARE else args.controller
    video = {
        "render_mode": "rgb_array",
        "render_fps": args.fps,
        "render_width": args.size[0],
        "render_height": args.size[1],
        "camera": args.camera,
    }
    policy = None
    if args.policy is not None:
        policy, controller = _residual(args, controller)
        args.controller, args.compare = "residual", f"{policy.base}_alone"
    try:
        if policy is not None:
            env = policy.make_env(
                GENERIC_ENV, motion=args.motion, **{**(video if args.video else {}), **kwargs}
            )
        else:
            env = make_env(args.motion, controller=controller, **{**(video if args.video else {}), **kwargs})
    except TypeError as exc:  # an --env key H5MotionEnv does not take
        raise H5GymError(f"--env: {exc}") from exc
    base = env.unwrapped
    assert isinstance(base, H5MotionEnv)
    try:
        frame_every = base.config.frame_every if args.video else 0
        record, frames = rollout(
            env, policy, seed=args.seed, frame_every=frame_every, progress=True, max_steps=args.max_steps
        )
    finally:
        env.close()
    compared: EpisodeRecord | None = None
    if policy is not None:  # the same episode, the base alone (a zero residual)
        other = policy.make_env(GENERIC_ENV, motion=args.motion, **kwargs)
        try:
            compared, _ = rollout(other, seed=args.seed, progress=True, max_steps=args.max_steps)
        finally:
            other.close()
    elif args.compare:
        other = make_env(args.motion, controller=None if args.compare == BARE else args.compare, **kwargs)
        try:
            compared, _ = rollout(other, seed=args.seed, progress=True, max_steps=args.max_steps)
        finally:
            other.close()
    written = []
    stem = Path(args.motion).stem  # plots named after the file played, not the plugin
    engine = "MuJoCo" if args.engine == "mujoco" else "PyBullet"
    title = (
        f"{Path(args.motion).name}{_generated(base.plan.traj.meta)}: played in {engine}, controller "
        f"{args.controller}; ZMP RMS error {record.zmp_rms_mm:.1f} mm" + (", fell" if record.fell else "")
    )
    if args.video:
        written.append(write_video(frames, args.video, base.metadata["render_fps"]))
    if args.plots and compared is not None:
        records = {args.controller: record, args.compare: compared}
        name = f"{stem}_play_zmp_{args.controller}_vs_{args.compare}.png"
        written.append(plot_comparison(records, Path(args.plots) / name, title=title))
    elif args.plots:
        written.append(plot_playback(record, Path(args.plots) / f"{stem}_play_zmp.png", title=title))
    s = record.summary()
    if args.json:
        files = [str(p) for p in written]
        extra = (
            {"compare": {"controller": args.compare, **compared.summary()}} if compared is not None else {}
        )
        print(
            json.dumps(
                {
                    **s,
                    "controller": controller,
                    "compensator": controller is not None,
                    **extra,
                    "files": files,
                }
            )
        )
    else:
        fell = f"fell at t = {s['fall_time_s']} s" if s["fell"] else "did not fall"
        print(
            f"{s['motion']}: {fell}, "
            f"distance {s['distance_m']:.3f} m (planned {s['planned_distance_m']:.3f} m), "
            f"ZMP RMS error {s['zmp_rms_error_mm']:.1f} mm, ZMP inside the support polygon "
            f"{100 * s['zmp_inside_share']:.1f} % of {s['steps']} steps"
            f"{'' if controller is None else f' ({controller} on)'}"
        )
        if compared is not None:
            c = compared.summary()
            print(
                f"  {args.compare}: {'fell' if c['fell'] else 'did not fall'}, "
                f"distance {c['distance_m']:.3f} m, ZMP RMS error {c['zmp_rms_error_mm']:.1f} mm"
            )
        for path in written:
            print(f"wrote {path}")
    return 0
