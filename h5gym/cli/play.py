"""``h5gym play``: a trajectory or motion file played on the simulated H5, with video and ZMP plot."""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from h5gym.errors import H5GymError
from h5gym.motion.loader import parse_overrides

#: Video extensions and how they are written: mp4 by ffmpeg (imageio-ffmpeg), gif by imageio.
VIDEO_FORMATS = (".mp4", ".gif")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("play", help="play a trajectory or motion file on the simulated H5")
    p.add_argument("motion", help="trajectory file (.npz), motion file (YAML) or built-in motion name")
    p.add_argument("--video", metavar="FILE", help="write a video (.mp4, or .gif)")
    p.add_argument("--plots", metavar="DIR", help="write the measured and desired ZMP plot to DIR")
    p.add_argument("--no-compensator", action="store_true", help="bare playback (no torso compliance)")
    p.add_argument("--seed", type=int, default=0, help="seed of the episode's perturbations (default 0)")
    p.add_argument("--fps", type=float, default=25.0, help="video frame rate, Hz (default 25)")
    p.add_argument(
        "--env",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="environment keyword argument, value read as YAML, e.g. --env push_impulse_Ns=5 "
        "(repeatable; see H5MotionEnv)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON line with the figures")
    p.set_defaults(func=run)


@dataclass(frozen=True)
class PlaybackRecord:
    """One episode of zero-action playback, one row per control step (world frame, m, s).

    Attributes:
        name: motion name.
        t: motion time of each row, s, (N,).
        zmp: measured ZMP, m, (N, 3) (NaN when airborne).
        zmp_desired: desired ZMP, m, (N, 3).
        torso: torso position, m, (N, 3).
        torso_desired: planned torso position, m, (N, 3).
        margin: ZMP margin inside the support polygon, m, (N,).
        torso_start: torso position at the start of the motion (after the settling), m, (3,).
        fell: whether the robot fell.
        planned_distance_m: planned horizontal travel of the torso, m.
    """

    name: str
    t: np.ndarray
    zmp: np.ndarray
    zmp_desired: np.ndarray
    torso: np.ndarray
    torso_desired: np.ndarray
    margin: np.ndarray
    torso_start: np.ndarray
    fell: bool
    planned_distance_m: float

    @property
    def zmp_error(self) -> np.ndarray:
        """Horizontal distance of the measured from the desired ZMP, m, (N,) (NaN when airborne)."""
        return np.asarray(np.linalg.norm(self.zmp[:, :2] - self.zmp_desired[:, :2], axis=1))

    def summary(self) -> dict[str, Any]:
        """The figures of the summary line."""
        err = self.zmp_error
        return {
            "motion": self.name,
            "fell": self.fell,
            "fall_time_s": round(float(self.t[-1]), 3) if self.fell else None,
            "distance_m": round(float(np.linalg.norm(self.torso[-1, :2] - self.torso_start[:2])), 4),
            "planned_distance_m": round(self.planned_distance_m, 4),
            "zmp_rms_error_mm": round(1000.0 * math.sqrt(float(np.nanmean(err**2))), 2),
            "zmp_inside_share": round(float(np.mean(self.margin > 0.0)), 4),
            "steps": len(self.t),
        }


def play_episode(
    env: Any, *, seed: int = 0, frame_every: int = 0, progress: bool = False
) -> tuple[PlaybackRecord, list[np.ndarray]]:
    """Run one zero-action episode of ``env``; every ``frame_every`` steps grab a frame (0: none)."""
    base = env.unwrapped
    _, info = env.reset(seed=seed)
    start = info["torso_position"]
    action = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
    rows: list[dict[str, Any]] = []
    frames: list[np.ndarray] = []
    fell = False
    with tqdm(
        total=base.max_episode_steps,
        desc=f"playing {base.plan.name}",
        unit="step",
        disable=not progress,
        leave=False,
    ) as bar:
        for step in range(base.max_episode_steps):
            if frame_every and step % frame_every == 0:
                frames.append(env.render())
            _, _, terminated, truncated, info = env.step(action)
            rows.append(info)
            bar.update()
            if terminated or truncated:
                fell = bool(terminated)
                break
    record = PlaybackRecord(
        name=base.plan.name,
        t=np.array([r["time_s"] for r in rows]),
        zmp=np.array([r["zmp_measured"] for r in rows]),
        zmp_desired=np.array([r["zmp_desired"] for r in rows]),
        torso=np.array([r["torso_position"] for r in rows]),
        torso_desired=np.array([r["torso_position_desired"] for r in rows]),
        margin=np.array([r["zmp_margin_m"] for r in rows]),
        torso_start=np.asarray(start, dtype=float),
        fell=fell,
        planned_distance_m=base.plan.distance_m,
    )
    return record, frames


def plot_playback(record: PlaybackRecord, path: str | Path, title: str = "") -> Path:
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
    axes[0].set_title(title or f"{record.name}: desired ZMP, real ZMP, error and torso position")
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


def run(args: argparse.Namespace) -> int:
    from h5gym.envs import make_env
    from h5gym.envs.h5_motion import H5MotionEnv

    if args.video and Path(args.video).suffix.lower() not in VIDEO_FORMATS:
        raise H5GymError(f"--video {args.video}: the file must end in {' or '.join(VIDEO_FORMATS)}")
    if args.fps <= 0:
        raise H5GymError(f"--fps must be positive, got {args.fps}")
    kwargs = parse_overrides(args.env)
    try:
        env = make_env(
            args.motion,
            compensator=not args.no_compensator,
            render_mode="rgb_array" if args.video else None,
            **kwargs,
        )
    except TypeError as exc:  # an --env key H5MotionEnv does not take
        raise H5GymError(f"--env: {exc}") from exc
    base = env.unwrapped
    assert isinstance(base, H5MotionEnv)
    try:
        frame_every = max(1, round(base.control_hz / args.fps)) if args.video else 0
        record, frames = play_episode(env, seed=args.seed, frame_every=frame_every, progress=True)
    finally:
        env.close()
    written = []
    if args.video:
        written.append(write_video(frames, args.video, base.control_hz / frame_every))
    if args.plots:
        written.append(plot_playback(record, Path(args.plots) / f"{record.name}_play_zmp.png"))
    s = record.summary()
    if args.json:
        print(json.dumps({**s, "compensator": not args.no_compensator, "files": [str(p) for p in written]}))
    else:
        fell = f"fell at t = {s['fall_time_s']} s" if s["fell"] else "did not fall"
        print(
            f"{s['motion']}: {fell}, "
            f"distance {s['distance_m']:.3f} m (planned {s['planned_distance_m']:.3f} m), "
            f"ZMP RMS error {s['zmp_rms_error_mm']:.1f} mm, ZMP inside the support polygon "
            f"{100 * s['zmp_inside_share']:.1f} % of {s['steps']} steps"
            f"{'' if args.no_compensator else ' (torso compliance on)'}"
        )
        for path in written:
            print(f"wrote {path}")
    return 0
