"""Train an RL residual on top of a base controller chosen by name (stable-baselines3).

The base controller (``--base``: ``dcm``, ``online``, ``torso_compliance`` or ``none``; default
the torso compliance, the registered environments' default) runs beside the environment; the
policy's action adds to its command (``--actions``: ``torso``, ``torso+feet``, ``torso+step``, the
table of :class:`h5gym.envs.h5_motion.H5MotionEnv`; zero action = the base alone). The policy
records its base, every one of the base's gains, its action space and its observation layout in
``settings.json``; :func:`h5gym.rl.load_policy` and the benchmark refuse another.
The policy starts near zero, so training starts from the analytic controller: PPO's action net
has SB3's small orthogonal initialisation (gain 0.01) and a small ``--log-std-init``; SAC's
squashed mean starts near 0 and its warm-up with random actions is off (``learning_starts=0``).

Episodes are domain-randomised (:class:`h5gym.rl.PerturbationRandomizer`: pushes with a curriculum,
early touchdowns, floor friction, link masses, sensor noise, actuation delay; ``--randomization``),
seeded per environment. ``--motions`` trains one policy on several motions (one per episode, its
identity in the observation). ``--engine mujoco`` trains on MuJoCo (5-8x the steps per second).
Training runs on ``SubprocVecEnv`` (``--n-envs``, default the CPU count),
normalises observations (and rewards) with ``VecNormalize``, evaluates on a separate environment
with fixed seeds (``EvalCallback``, ``evaluate_policy``), checkpoints (``CheckpointCallback``) and
logs to TensorBoard (``--tensorboard``). ``--out`` receives ``model.zip``, ``vecnormalize.pkl``
and ``settings.json``; ``--work`` the checkpoints, evaluations and the best model.

    python scripts/train_residual.py --env H5Walk-v0 --timesteps 300000 --out policies/walk_residual
    python scripts/train_residual.py --base dcm --actions torso+feet --engine mujoco --out policies/walk_dcm
    python scripts/train_residual.py --env H5Walk-v0 --algo sac --timesteps 50000 --out out/sac
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import git_commit

from h5gym.errors import H5GymError
from h5gym.rl import Randomization
from h5gym.rl.smoothing import DEFAULT_OMEGA_RAD_S

#: The packages of the rl extra whose absence is one line and exit 2, not a traceback.
RL_EXTRA = ("stable_baselines3", "torch")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line (needs the rl extra: its defaults are h5gym.rl.training's)."""
    from h5gym.rl.training import DEFAULT_ENV_KWARGS

    p = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter
    )
    p.add_argument("--env", default="H5Walk-v0", help="environment id")
    p.add_argument(
        "--motions",
        nargs="+",
        default=None,
        help="several environment ids, or 'all' (h5gym.rl.MOTIONS: walk, step_down, squat, stand_up_arms): "
        "one policy, a motion per episode",
    )
    p.add_argument(
        "--env-kwargs", type=json.loads, default=DEFAULT_ENV_KWARGS, help="environment kwargs, JSON"
    )
    p.add_argument(
        "--randomization",
        type=json.loads,
        default=Randomization().to_dict(),
        help="per-reset perturbations (h5gym.rl.Randomization fields), JSON",
    )
    p.add_argument("--no-randomize", action="store_true", help="no per-reset pushes and early touchdowns")
    p.add_argument(
        "--residual-omega",
        type=float,
        default=DEFAULT_OMEGA_RAD_S,
        help="natural frequency of the residual's smoothing filter, rad/s (h5gym.rl.ResidualFilter)",
    )
    p.add_argument(
        "--base",
        "--controller",
        dest="base",
        default=None,
        help="the base controller the residual adds to, by name (h5gym.controllers.controller_names(), "
        "or none for bare playback; default: the environment's, torso_compliance)",
    )
    p.add_argument(
        "--base-gains",
        type=json.loads,
        default=None,
        help="the base controller's gains, JSON (default: its own)",
    )
    p.add_argument(
        "--actions",
        choices=("torso", "torso+feet", "torso+step"),
        default="torso",
        help="the action space (H5MotionEnv's action table; torso+step needs --base online)",
    )
    p.add_argument("--engine", choices=("pybullet", "mujoco"), default="pybullet", help="physics engine")
    p.add_argument("--algo", choices=("ppo", "sac"), default="ppo")
    p.add_argument("--timesteps", type=int, default=300_000, help="environment steps (all environments)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--n-envs", type=int, default=os.cpu_count() or 1, help="training environments")
    p.add_argument(
        "--subproc",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="SubprocVecEnv (else DummyVecEnv, in this process)",
    )
    p.add_argument("--learning-rate", type=float, default=3e-4)
    p.add_argument("--gamma", type=float, default=0.995, help="discount per step (200 Hz: 1 s horizon)")
    p.add_argument("--n-steps", type=int, default=2048, help="PPO rollout length per environment")
    p.add_argument("--batch-size", type=int, default=256)
    p.add_argument("--n-epochs", type=int, default=10, help="PPO epochs per rollout")
    p.add_argument(
        "--log-std-init",
        type=float,
        default=-2.3,
        help="initial log standard deviation of the actions (-2.3: 0.1, i.e. 3 mm of torso target)",
    )
    p.add_argument(
        "--net-arch", type=int, nargs="+", default=[64, 64], help="hidden layers of actor and critic"
    )
    p.add_argument(
        "--norm-reward",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="normalise rewards too (observations always)",
    )
    p.add_argument("--eval-freq", type=int, default=50_000, help="evaluate every this many steps")
    p.add_argument(
        "--eval-episodes", type=int, default=4, help="episodes per evaluation (fixed seeds); 0: no evaluation"
    )
    p.add_argument("--checkpoint-freq", type=int, default=100_000, help="checkpoint every this many steps")
    p.add_argument("--out", type=Path, required=True, help="model.zip, vecnormalize.pkl, settings.json")
    p.add_argument(
        "--work",
        type=Path,
        default=None,
        help="checkpoints, evaluations, best model (default: out/train/<name of OUT>)",
    )
    p.add_argument("--tensorboard", type=Path, default=None, help="TensorBoard log directory")
    p.add_argument("--progress-bar", action=argparse.BooleanOptionalAction, default=True)
    p.add_argument(
        "--resume",
        type=Path,
        default=None,
        help="continue an interrupted run from a checkpoint (WORK/checkpoints/<algo>_<n>_steps.zip); "
        "give the interrupted run's other arguments",
    )
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    """Train, evaluate against the compensator alone, save; return the exit status."""
    try:
        from h5gym.rl import training
    except ModuleNotFoundError as exc:
        if (exc.name or "").split(".")[0] not in RL_EXTRA:
            raise
        print(
            f"train_residual: {exc.name} is not installed: install the rl extra with `make setup-rl`",
            file=sys.stderr,
        )
        return 2
    args = parse_args(argv)
    work: Path = args.work if args.work is not None else Path("out") / "train" / args.out.name
    if args.resume is not None and (problem := training.resume_problem(args.resume, work)) is not None:
        print(f"train_residual: {problem}", file=sys.stderr)
        return 2
    hyper = training.Hyperparameters(
        **{name: getattr(args, name) for name in training.Hyperparameters.__dataclass_fields__}
    )
    env_kwargs = dict(args.env_kwargs)
    env_kwargs["actions"] = args.actions
    env_kwargs["engine"] = args.engine
    if args.base is not None:
        from h5gym.controllers import controller_names

        if args.base not in (*controller_names(), "none"):
            print(
                f"train_residual: unknown --base {args.base!r} "
                f"(known: {', '.join(controller_names())}, none)",
                file=sys.stderr,
            )
            return 2
        env_kwargs["controller"] = None if args.base == "none" else args.base
    if args.actions == "torso+step" and env_kwargs.get("controller") != "online":
        print("train_residual: --actions torso+step moves footholds: it needs --base online", file=sys.stderr)
        return 2
    if args.base_gains is not None:
        if env_kwargs.get("controller") is None:
            print("train_residual: --base-gains needs a --base other than none", file=sys.stderr)
            return 2
        env_kwargs["controller_gains"] = dict(args.base_gains)
    env_id: str | tuple[str, ...] = args.env
    if args.motions:
        from h5gym.envs import BUILTIN_ENVS
        from h5gym.rl import MOTIONS

        ids = {motion: env_id for env_id, motion in BUILTIN_ENVS.items()}
        env_id = tuple(ids[m] for m in MOTIONS) if args.motions == ["all"] else tuple(args.motions)
    try:
        randomization = None if args.no_randomize else Randomization.from_dict(args.randomization)
    except H5GymError as exc:
        print(f"train_residual: --randomization: {exc}", file=sys.stderr)
        return 2
    run = training.TrainingRun(
        env_id=env_id,
        env_kwargs=env_kwargs,
        randomization=randomization,
        out=args.out,
        work=work,
        residual_omega_rad_s=args.residual_omega,
        algo=args.algo,
        timesteps=args.timesteps,
        seed=args.seed,
        hyper=hyper,
        tensorboard=args.tensorboard,
        progress_bar=args.progress_bar,
        resume=args.resume,
        command=shlex.join(
            ["python", "scripts/train_residual.py", *(sys.argv[1:] if argv is None else argv)]
        ),
    )
    settings = training.train(run, git_commit())
    print(
        f"saved {args.out / 'model.zip'}, {args.out / 'vecnormalize.pkl'}, {args.out / 'settings.json'} "
        f"({settings['timesteps']} steps in {settings['wall_time_s'] / 60:.1f} min)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
