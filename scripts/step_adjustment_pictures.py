"""Pictures of a pushed walk saved by a moved foothold: the online controller's step adjustment
against the DCM stabilizer alone, on the same episode (same push: time and direction from the seed).

Writes, to ``--out`` (default docs/img):

- ``walk_push_step_adjustment_frames.png``: four frames of the online controller's episode (fixed
  camera), from the push to the recovery, with the measured capture point (cyan cross) and the
  coming footholds (outlined in the sole's colour) on the floor;
- ``walk_push_step_adjustment.png``: the measured capture point (DCM) of both episodes against time,
  lateral and sagittal, with the online controller's landed footholds, and where the DCM
  stabilizer's episode ends in a fall;

and, with ``--video FILE``, the online controller's whole episode as a video (what
``h5gym play walk --controller online --env push_impulse_Ns=... --video FILE`` writes).

    python scripts/step_adjustment_pictures.py [--seed 0] [--impulse 14] [--out docs/img]
        [--video out/pushed_walk.mp4]
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from h5gym.envs import make_env
from h5gym.envs.h5_motion import H5MotionEnv
from h5gym.eval.setups import SETUP_KWARGS

OUT = Path(__file__).resolve().parents[1] / "docs" / "img"
#: Frames after the push, s.
FRAME_DELAYS_S = (0.05, 0.35, 0.9, 1.8)


def play(
    setup: str, seed: int, impulse: float, frames_at: tuple[float, ...] = (), video: bool = False
) -> dict[str, Any]:
    """One episode of the walk with ``setup``'s controller and the seed's push of ``impulse`` N·s:
    time, measured DCM, whether it fell, the landed footholds' moves, and frames at ``frames_at`` (s)."""
    kwargs: dict[str, Any] = {"push_impulse_Ns": impulse, "push_direction": "any", **SETUP_KWARGS[setup]}
    if frames_at or video:
        kwargs.update(render_mode="rgb_array", camera="fixed")
    env = make_env("walk", **kwargs)
    try:
        _, info = env.reset(seed=seed)
        base = env.unwrapped
        assert isinstance(base, H5MotionEnv) and base.episode is not None
        push = base.episode.pushes[-1]
        times: list[float] = []
        dcm: list[np.ndarray] = []
        frames: list[Any] = []
        movie: list[Any] = []
        moves: list[tuple[float, np.ndarray]] = []
        pending = [push.time_s + d for d in frames_at]
        every = max(1, round(base.control_hz / 25.0))
        k, terminated = 0, False
        while True:
            _, _, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
            k += 1
            times.append(float(info["time_s"]))
            dcm.append(np.asarray(info["dcm"], dtype=float)[:2])
            if info.get("footholds_moved", 0) > len(moves):
                moves.append((float(info["time_s"]), np.asarray(info["foothold_shift_m"], dtype=float)))
            if pending and info["time_s"] >= pending[0]:
                frames.append(env.render())
                pending.pop(0)
            if video and k % every == 0:
                movie.append(env.render())
            if terminated or truncated:
                break
    finally:
        env.close()
    return {
        "t": np.array(times),
        "dcm": np.array(dcm),
        "fell": bool(terminated),
        "moves": moves,
        "frames": frames,
        "movie": movie,
        "push_time_s": float(push.time_s),
        "push_direction": np.asarray(push.force_N[:2]) / np.linalg.norm(push.force_N[:2]),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seed", type=int, default=0, help="the episode's seed: the push's time and direction")
    p.add_argument("--impulse", type=float, default=14.0, help="the push, N·s")
    p.add_argument("--out", type=Path, default=OUT, help="folder of the pictures")
    p.add_argument(
        "--video", type=Path, default=None, help="also write the online episode's video (.mp4 or .gif)"
    )
    args = p.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from PIL import Image

    from h5gym.cli.play import write_video

    online = play("online_step", args.seed, args.impulse, FRAME_DELAYS_S, video=args.video is not None)
    dcm = play("dcm", args.seed, args.impulse)
    args.out.mkdir(parents=True, exist_ok=True)
    frames = online["frames"]
    if len(frames) == 4:
        grid = np.concatenate(
            [np.concatenate(frames[:2], axis=1), np.concatenate(frames[2:], axis=1)], axis=0
        )
        path = args.out / "walk_push_step_adjustment_frames.png"
        Image.fromarray(grid).save(path, optimize=True)
        print(f"wrote {path}")
    if args.video is not None:
        print(f"wrote {write_video(online['movie'], args.video, 25.0)}")
    fig, axes = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    for ax, axis, name in ((axes[0], 1, "lateral y"), (axes[1], 0, "sagittal x")):
        for run, label, colour in ((online, "online (step adjustment)", "tab:blue"), (dcm, "dcm", "tab:red")):
            end = " (fell)" if run["fell"] else ""
            ax.plot(run["t"], run["dcm"][:, axis], color=colour, label=f"{label}{end}")
            if run["fell"]:
                ax.plot(run["t"][-1], run["dcm"][-1, axis], "x", color=colour, markersize=10)
        ax.axvline(online["push_time_s"], color="0.4", linestyle=":", label="push")
        for t_s, _ in online["moves"]:
            ax.axvline(t_s, color="tab:blue", alpha=0.15)
        ax.set_ylabel(f"capture point {name}, m")
        ax.grid(alpha=0.3)
    moved = max((np.abs(s).max() for _, s in online["moves"]), default=0.0)
    axes[0].legend(loc="best", fontsize=8)
    axes[1].set_xlabel("motion time, s")
    u = online["push_direction"]
    fig.suptitle(
        f"walk, push {args.impulse:g} N·s towards ({u[0]:+.2f}, {u[1]:+.2f}) at "
        f"t = {online['push_time_s']:.2f} s (seed {args.seed}); {len(online['moves'])} foothold moves "
        f"(light lines), largest {100 * moved:.1f} cm",
        fontsize=9,
    )
    fig.tight_layout()
    path = args.out / "walk_push_step_adjustment.png"
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")
    dcm_end = f"fell at t = {dcm['t'][-1]:.2f} s" if dcm["fell"] else "no fall"
    print(f"online: {'fell' if online['fell'] else 'no fall'}, {len(online['moves'])} moves; dcm: {dcm_end}")


if __name__ == "__main__":
    main()
