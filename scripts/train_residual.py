"""Train an RL residual on top of the torso-position compliance controller (stable-baselines3).

The base controller is the paper's online compensator (:class:`h5gym.wrappers.TorsoCompliance`,
on by default in the registered environments); the policy's action is a torso offset added to the
compensator's (:class:`h5gym.envs.h5_motion.H5MotionEnv`: zero action = the compensator alone).
The policy starts near zero, so training starts from the analytic controller: PPO's action net
has SB3's small orthogonal initialisation (gain 0.01) and a small ``--log-std-init``; SAC's
squashed mean starts near 0 and its warm-up with random actions is off (``learning_starts=0``).

Episodes are domain-randomised (:class:`h5gym.rl.PerturbationRandomizer`: push impulse, time and
direction, early touchdown; the environment's own ``link_mass_error`` and ``sensor_noise``),
seeded per environment. Training runs on ``SubprocVecEnv`` (``--n-envs``, default the CPU count),
normalises observations (and rewards) with ``VecNormalize``, evaluates on a separate environment
with fixed seeds (``EvalCallback``, ``evaluate_policy``), checkpoints (``CheckpointCallback``) and
logs to TensorBoard (``--tensorboard``). ``--out`` receives ``model.zip``, ``vecnormalize.pkl``
and ``settings.json``; ``--work`` the checkpoints, evaluations and the best model.

    python scripts/train_residual.py --env H5Walk-v0 --timesteps 300000 --out policies/walk_residual
    python scripts/train_residual.py --env H5Walk-v0 --algo sac --timesteps 50000 --out out/sac
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EvalCallback
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import (
    DummyVecEnv,
    SubprocVecEnv,
    VecEnv,
    VecNormalize,
    sync_envs_normalization,
)

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import git_commit

import h5gym
from h5gym.rl import Randomization, make_residual_env
from h5gym.rl.smoothing import DEFAULT_OMEGA_RAD_S
from h5gym.wrappers import DEFAULT_GAINS

#: Environment kwargs of training by default: the model errors the environment draws itself.
DEFAULT_ENV_KWARGS: dict[str, Any] = {
    "link_mass_error": 0.1,
    "sensor_noise": {"zmp_m": 0.002, "imu_rad": 0.002, "gyro_rad_s": 0.01},
}
#: The algorithms of ``--algo``.
ALGORITHMS: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "sac": SAC}
#: Seed offset of the evaluation environment (its episodes never coincide with training's).
EVAL_SEED_OFFSET = 10_000


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line."""
    p = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter
    )
    p.add_argument("--env", default="H5Walk-v0", help="environment id")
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


def env_factory(
    env_id: str, kwargs: dict[str, Any], randomization: Randomization | None, omega_rad_s: float
) -> Callable[[], gym.Env]:
    """A picklable constructor of one monitored training or evaluation environment."""

    def make() -> gym.Env:
        return Monitor(make_residual_env(env_id, randomization, omega_rad_s=omega_rad_s, **kwargs))

    return make


def make_vec_env(
    args: argparse.Namespace, n_envs: int, seed: int, randomization: Randomization | None
) -> VecEnv:
    """``n_envs`` environments, seeded ``seed``, ``seed + 1``, ... at their first reset."""
    factories = [
        env_factory(args.env, args.env_kwargs, randomization, args.residual_omega) for _ in range(n_envs)
    ]
    venv: VecEnv = SubprocVecEnv(factories) if args.subproc and n_envs > 1 else DummyVecEnv(factories)
    venv.seed(seed)
    return venv


def build_model(args: argparse.Namespace, venv: VecEnv, tensorboard: str | None) -> BaseAlgorithm:
    """The PPO or SAC model with the command line's hyperparameters."""
    policy_kwargs: dict[str, Any] = {"net_arch": list(args.net_arch), "log_std_init": args.log_std_init}
    common: dict[str, Any] = {
        "learning_rate": args.learning_rate,
        "gamma": args.gamma,
        "batch_size": args.batch_size,
        "seed": args.seed,
        "device": "cpu",
        "verbose": 1,
        "tensorboard_log": tensorboard,
    }
    if args.algo == "ppo":
        # ortho_init (default) gives the action net SB3's gain 0.01: the mean action starts at ~0.
        return PPO(
            "MlpPolicy",
            venv,
            n_steps=args.n_steps,
            n_epochs=args.n_epochs,
            policy_kwargs=policy_kwargs,
            **common,
        )
    # Random actions during warm-up would leave the compensator's behaviour: learn from the policy,
    # explore by gSDE (whose noise starts at log_std_init) and start the mean near 0 like PPO's.
    model = SAC("MlpPolicy", venv, learning_starts=0, use_sde=True, policy_kwargs=policy_kwargs, **common)
    mean_layer = model.actor.mu[0]  # with gSDE: Sequential(Linear, Hardtanh)
    with torch.no_grad():
        mean_layer.weight.mul_(0.01)
        mean_layer.bias.zero_()
    return model


def initial_actions(model: BaseAlgorithm, venv: VecNormalize, resets: int = 4) -> dict[str, float]:
    """Statistics of the untrained policy's actions on the first observations of ``resets`` episodes
    per training environment."""
    obs = np.concatenate([venv.reset() for _ in range(resets)])  # type: ignore[misc]
    mean, _ = model.predict(obs, deterministic=True)
    sampled, _ = model.predict(obs, deterministic=False)
    return {
        "mean_abs_action": float(np.abs(mean).mean()),
        "max_abs_mean_action": float(np.abs(mean).max()),
        "sampled_action_std": float(np.std(sampled)),
        "observations": len(obs),
    }


class _ZeroResidual:
    """The compensator alone, as a predictor for ``evaluate_policy``: the residual is always zero."""

    def __init__(self, action_dim: int) -> None:
        self.action_dim = action_dim

    def predict(
        self, obs: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        return np.zeros((len(obs), self.action_dim), dtype=np.float32), None


class SeededEvalCallback(EvalCallback):
    """``EvalCallback`` that re-seeds its environment before each evaluation: every evaluation plays
    the same episodes, so evaluations differ by the policy only."""

    def __init__(self, *args: Any, eval_seed: int, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.eval_seed = eval_seed

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
            self.eval_env.seed(self.eval_seed)
        return super()._on_step()


class SaveVecNormalize(BaseCallback):
    """Saves the training ``VecNormalize`` next to the best model (``callback_on_new_best``)."""

    def __init__(self, path: Path) -> None:
        super().__init__()
        self.path = path

    def _on_step(self) -> bool:
        venv = self.model.get_vec_normalize_env()
        if venv is not None:
            venv.save(str(self.path))
        return True


def versions() -> dict[str, str]:
    """Versions of Python and of the packages training depends on."""
    from importlib.metadata import version

    import stable_baselines3

    return {
        "python": platform.python_version(),
        "h5gym": h5gym.__version__,
        "torch": torch.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "gymnasium": gym.__version__,
        "numpy": np.__version__,
        "pybullet": version("pybullet"),
    }


def evaluations(work: Path) -> list[dict[str, float]]:
    """The evaluation curve written by ``EvalCallback`` (``evaluations*.npz`` of ``work``, one file per
    segment of a resumed run): one row per evaluation, in order of timesteps."""
    rows = []
    for path in work.glob("evaluations*.npz"):
        data = np.load(path)
        rows += [
            {
                "timesteps": int(t),
                "mean_reward": float(np.mean(r)),
                "std_reward": float(np.std(r)),
                "mean_length": float(np.mean(n)),
            }
            for t, r, n in zip(data["timesteps"], data["results"], data["ep_lengths"], strict=True)
        ]
    return sorted(rows, key=lambda row: row["timesteps"])


def checkpoint_statistics(checkpoint: Path) -> Path:
    """The ``VecNormalize`` file that ``CheckpointCallback`` saves beside a checkpoint.

    ``<prefix>_<n>_steps.zip`` -> ``<prefix>_vecnormalize_<n>_steps.pkl``.
    """
    prefix, steps = checkpoint.stem.rsplit("_", 2)[0], checkpoint.stem.rsplit("_", 2)[1]
    return checkpoint.with_name(f"{prefix}_vecnormalize_{steps}_steps.pkl")


def evaluate(model: Any, eval_env: VecNormalize, seed: int, episodes: int) -> dict[str, float]:
    """Return and falls of ``model`` on the evaluation episodes of ``seed`` (``evaluate_policy``)."""
    eval_env.seed(seed)
    returns, lengths = evaluate_policy(
        model, eval_env, n_eval_episodes=episodes, deterministic=True, return_episode_rewards=True
    )
    full = eval_env.get_attr("max_episode_steps")[0]
    return {
        "mean_reward": float(np.mean(returns)),
        "std_reward": float(np.std(returns)),
        "episodes": len(returns),
        "falls": int(sum(n < full for n in lengths)),
    }  # type: ignore[union-attr]


def resume_problem(checkpoint: Path, work: Path) -> str | None:
    """Why ``--resume checkpoint`` cannot continue a run whose work folder is ``work``, or None."""
    if not checkpoint.is_file():
        return f"--resume {checkpoint}: no such checkpoint (expected WORK/checkpoints/<algo>_<n>_steps.zip)"
    statistics = checkpoint_statistics(checkpoint)
    if not statistics.is_file():
        return f"--resume {checkpoint}: its normalisation statistics {statistics} are missing"
    if not (work / "run.json").is_file():
        return (
            f"--resume {checkpoint}: {work / 'run.json'} of the interrupted run is missing "
            "(give the interrupted run's --work and --out)"
        )
    return None


def main(argv: list[str] | None = None) -> int:
    """Train, evaluate against the compensator alone, save; return the exit status."""
    args = parse_args(argv)
    torch.set_num_threads(1)  # the environments use the other cores
    out: Path = args.out
    work: Path = args.work if args.work is not None else Path("out") / "train" / out.name
    if args.resume is not None and (problem := resume_problem(args.resume, work)) is not None:
        print(f"train_residual: {problem}", file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    work.mkdir(parents=True, exist_ok=True)
    randomization = None if args.no_randomize else Randomization.from_dict(args.randomization)
    if args.env_kwargs.get("compensator", True):
        # Recorded, so that the policy meets the same base controller if the defaults change.
        args.env_kwargs = {
            **args.env_kwargs,
            "compensator_gains": {**DEFAULT_GAINS, **args.env_kwargs.get("compensator_gains", {})},
        }

    raw_venv = make_vec_env(args, args.n_envs, args.seed, randomization)
    tensorboard = str(args.tensorboard) if args.tensorboard else None
    run_file = work / "run.json"  # what a resumed run takes over from the interrupted one
    if args.resume is None:
        venv = VecNormalize(raw_venv, norm_obs=True, norm_reward=args.norm_reward, gamma=args.gamma)
        model = build_model(args, venv, tensorboard)
        run: dict[str, Any] = {"initial_policy": initial_actions(model, venv), "segments": []}
        print(f"initial policy: {run['initial_policy']}", flush=True)
        for old in work.glob("evaluations*.npz"):
            old.unlink()
    else:
        venv = VecNormalize.load(str(checkpoint_statistics(args.resume)), raw_venv)
        model = ALGORITHMS[args.algo].load(args.resume, env=venv, device="cpu", tensorboard_log=tensorboard)
        run = json.loads(run_file.read_text())
        if (work / "evaluations.npz").is_file():
            (work / "evaluations.npz").rename(work / f"evaluations_until_{model.num_timesteps}.npz")
        print(f"resumed from {args.resume} at {model.num_timesteps} steps", flush=True)
    per_env = max(1, args.n_envs)
    callbacks: list[BaseCallback] = [
        CheckpointCallback(
            save_freq=max(1, args.checkpoint_freq // per_env),
            save_path=str(work / "checkpoints"),
            name_prefix=args.algo,
            save_vecnormalize=True,
        )
    ]
    eval_seed = args.seed + EVAL_SEED_OFFSET
    eval_env = None
    results: dict[str, Any] = {}
    if args.eval_episodes > 0:
        eval_env = VecNormalize(
            make_vec_env(args, min(args.n_envs, args.eval_episodes), eval_seed, randomization),
            norm_obs=True,
            norm_reward=False,
            training=False,
        )
        if "eval_compensator" not in run:
            run["eval_compensator"] = evaluate(
                _ZeroResidual(venv.action_space.shape[0]), eval_env, eval_seed, args.eval_episodes
            )
        results["eval_compensator"] = run["eval_compensator"]
        print(
            f"compensator alone (zero residual) on the evaluation seeds: {results['eval_compensator']}",
            flush=True,
        )
        callbacks.append(
            SeededEvalCallback(
                eval_env,
                eval_seed=eval_seed,
                n_eval_episodes=args.eval_episodes,
                eval_freq=max(1, args.eval_freq // per_env),
                log_path=str(work),
                best_model_save_path=str(work / "best"),
                deterministic=True,
                callback_on_new_best=SaveVecNormalize(work / "best" / "vecnormalize.pkl"),
            )
        )

    run_file.write_text(json.dumps(run, indent=1))
    start, first_step = time.perf_counter(), model.num_timesteps
    commit = git_commit()  # the code that trains, not what HEAD is when training ends
    model.learn(
        total_timesteps=args.timesteps - model.num_timesteps,
        callback=callbacks,
        progress_bar=args.progress_bar,
        tb_log_name=f"{args.algo}_{args.env}_seed{args.seed}",
        reset_num_timesteps=args.resume is None,
    )
    run["segments"].append(
        {
            "from_timesteps": first_step,
            "to_timesteps": model.num_timesteps,
            "wall_time_s": time.perf_counter() - start,
        }
    )
    run_file.write_text(json.dumps(run, indent=1))
    wall_s = sum(segment["wall_time_s"] for segment in run["segments"])
    model.save(out / "model.zip")
    venv.save(str(out / "vecnormalize.pkl"))
    if eval_env is not None:
        sync_envs_normalization(venv, eval_env)
        results["eval_final"] = evaluate(model, eval_env, eval_seed, args.eval_episodes)
        results["eval_curve"] = evaluations(work)
        print(f"final policy on the evaluation seeds: {results['eval_final']}", flush=True)

    hyper = {
        k: v
        for k, v in vars(args).items()
        if k
        not in (
            "env",
            "env_kwargs",
            "randomization",
            "no_randomize",
            "residual_omega",
            "algo",
            "timesteps",
            "seed",
            "out",
            "work",
            "tensorboard",
            "progress_bar",
            "resume",
        )
    }
    settings = {
        "env_id": args.env,
        "env_kwargs": args.env_kwargs,
        "randomization": randomization.to_dict() if randomization is not None else None,
        "residual_omega_rad_s": args.residual_omega,
        "wrappers": [
            "h5gym.rl.PerturbationRandomizer (training and evaluation)",
            "h5gym.rl.ResidualFilter",
            "h5gym.rl.CompensatorObservation",
        ],
        "algo": args.algo,
        "hyperparameters": hyper,
        "seed": args.seed,
        "eval_seed": eval_seed,
        "timesteps": int(model.num_timesteps),
        "wall_time_s": round(wall_s, 1),
        "steps_per_s": round(model.num_timesteps / wall_s, 1),
        "initial_policy": run["initial_policy"],
        "segments": run["segments"],
        **results,
        "command": shlex.join(
            ["python", "scripts/train_residual.py", *(sys.argv[1:] if argv is None else argv)]
        ),
        "git_commit": commit,
        "versions": versions(),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores",
    }
    (out / "settings.json").write_text(json.dumps(settings, indent=2) + "\n")
    venv.close()
    if eval_env is not None:
        eval_env.close()
    print(
        f"saved {out / 'model.zip'}, {out / 'vecnormalize.pkl'}, {out / 'settings.json'} "
        f"({model.num_timesteps} steps in {wall_s / 60:.1f} min)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
