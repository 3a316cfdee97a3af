"""Training an RL residual on top of a base controller with stable-baselines3 (the ``rl`` extra).

The vectorised environments (``SubprocVecEnv`` or ``DummyVecEnv`` of monitored
:func:`~h5gym.rl.policy.make_residual_env`, under ``VecNormalize``), the PPO or SAC model, the
callbacks (checkpoints, seeded evaluation, the best model's statistics), the resumption of an
interrupted run from a checkpoint and the ``settings.json`` record of a trained policy
(see :mod:`h5gym.rl.policy`). ``scripts/train_residual.py`` is its command line.

This module imports stable-baselines3 and torch; :mod:`h5gym.rl` does not import it.
"""

from __future__ import annotations

import json
import math
import os
import platform
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, cast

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

import h5gym
from h5gym.controllers import DEFAULT_CONTROLLER, DEFAULT_GAINS
from h5gym.rl.observation import BALANCE_OBSERVATION, EXTRA_OBSERVATION
from h5gym.rl.policy import base_of, make_residual_env
from h5gym.rl.randomization import Randomization
from h5gym.rl.smoothing import DEFAULT_OMEGA_RAD_S

#: Environment kwargs of training by default: the model errors the environment draws itself.
DEFAULT_ENV_KWARGS: dict[str, Any] = {
    "link_mass_error": 0.1,
    "sensor_noise": {"zmp_m": 0.002, "imu_rad": 0.002, "gyro_rad_s": 0.01},
}
#: The algorithms a run may use.
ALGORITHMS: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "sac": SAC}
#: Seed offset of the evaluation environment (its episodes never coincide with training's).
EVAL_SEED_OFFSET = 10_000
#: The wrappers of the trained policy's environment, as recorded in its settings.
WRAPPERS = (
    "h5gym.rl.PerturbationRandomizer (training and evaluation)",
    "h5gym.rl.MultiMotionEnv (several motions)",
    "h5gym.rl.ResidualFilter",
    "h5gym.rl.CompensatorObservation",
    "h5gym.rl.BalanceObservation",
)
#: Environment steps per row of the learning curve (``settings.json``'s ``learning_curve``).
CURVE_EVERY_STEPS = 20_000


@dataclass(frozen=True)
class Hyperparameters:
    """How a run trains (recorded as ``settings.json``'s ``hyperparameters``).

    Attributes:
        n_envs: training environments.
        subproc: ``SubprocVecEnv`` (else ``DummyVecEnv``, in this process).
        learning_rate: the optimiser's step size.
        gamma: discount per control step (200 Hz: 0.995 is a 1 s horizon).
        n_steps: PPO rollout length per environment.
        batch_size: minibatch size.
        n_epochs: PPO epochs per rollout.
        log_std_init: initial log standard deviation of the actions (−2.3: 0.1, 3 mm of torso target).
        net_arch: hidden layer sizes of actor and critic.
        norm_reward: normalise the rewards too (the observations always).
        eval_freq: evaluate every this many environment steps (all environments).
        eval_episodes: episodes per evaluation, fixed seeds; 0: no evaluation.
        checkpoint_freq: checkpoint every this many environment steps.
    """

    n_envs: int = 1
    subproc: bool = True
    learning_rate: float = 3e-4
    gamma: float = 0.995
    n_steps: int = 2048
    batch_size: int = 256
    n_epochs: int = 10
    log_std_init: float = -2.3
    net_arch: list[int] = field(default_factory=lambda: [64, 64])
    norm_reward: bool = True
    eval_freq: int = 50_000
    eval_episodes: int = 4
    checkpoint_freq: int = 100_000


@dataclass(frozen=True)
class TrainingRun:
    """What a run trains, and where it writes.

    Attributes:
        env_id: environment id, or several (one motion per episode, :class:`~h5gym.rl.MultiMotionEnv`).
        env_kwargs: environment kwargs (the base controller's full gains are added by :func:`train`).
        randomization: per-reset perturbations, or None.
        residual_omega_rad_s: natural frequency of the residual's smoothing filter, rad/s.
        algo: ``"ppo"`` or ``"sac"``.
        timesteps: environment steps to reach (all environments; a resumed run counts its past).
        seed: seed of the model and of the training environments (``seed``, ``seed + 1``, ...).
        hyper: the hyperparameters.
        out: receives ``model.zip``, ``vecnormalize.pkl`` and ``settings.json``.
        work: receives the checkpoints, evaluations, the best model and ``run.json``.
        tensorboard: TensorBoard log directory, or None.
        progress_bar: show SB3's progress bar.
        resume: a checkpoint (``WORK/checkpoints/<algo>_<n>_steps.zip``) to continue from, or None.
        command: the command line, recorded in the settings.
    """

    env_id: str | tuple[str, ...]
    env_kwargs: Mapping[str, Any]
    randomization: Randomization | None
    out: Path
    work: Path
    residual_omega_rad_s: float = DEFAULT_OMEGA_RAD_S
    algo: str = "ppo"
    timesteps: int = 300_000
    seed: int = 0
    hyper: Hyperparameters = field(default_factory=Hyperparameters)
    tensorboard: Path | None = None
    progress_bar: bool = True
    resume: Path | None = None
    command: str = ""


def env_factory(
    env_id: str | tuple[str, ...],
    kwargs: Mapping[str, Any],
    randomization: Randomization | None,
    omega_rad_s: float,
) -> Callable[[], gym.Env]:
    """A picklable constructor of one monitored training or evaluation environment."""

    def make() -> gym.Env:
        return Monitor(make_residual_env(env_id, randomization, omega_rad_s=omega_rad_s, **kwargs))

    return make


def make_vec_env(run: TrainingRun, n_envs: int, seed: int) -> VecEnv:
    """``n_envs`` environments of ``run``, seeded ``seed``, ``seed + 1``, ... at their first reset."""
    factories = [
        env_factory(run.env_id, run.env_kwargs, run.randomization, run.residual_omega_rad_s)
        for _ in range(n_envs)
    ]
    subproc = run.hyper.subproc and n_envs > 1
    venv: VecEnv = SubprocVecEnv(factories) if subproc else DummyVecEnv(factories)
    venv.seed(seed)
    return venv


def build_model(run: TrainingRun, venv: VecEnv) -> BaseAlgorithm:
    """The PPO or SAC model of ``run``, its mean action starting near 0 (the compensator alone)."""
    hyper = run.hyper
    policy_kwargs: dict[str, Any] = {"net_arch": list(hyper.net_arch), "log_std_init": hyper.log_std_init}
    common: dict[str, Any] = {
        "learning_rate": hyper.learning_rate,
        "gamma": hyper.gamma,
        "batch_size": hyper.batch_size,
        "seed": run.seed,
        "device": "cpu",
        "verbose": 1,
        "tensorboard_log": str(run.tensorboard) if run.tensorboard else None,
    }
    if run.algo == "ppo":
        # ortho_init (default) gives the action net SB3's gain 0.01: the mean action starts at ~0.
        return PPO(
            "MlpPolicy",
            venv,
            n_steps=hyper.n_steps,
            n_epochs=hyper.n_epochs,
            policy_kwargs=policy_kwargs,
            **common,
        )
    # Random actions during warm-up would leave the compensator's behaviour: learn from the policy,
    # explore by gSDE (whose noise starts at log_std_init) and start the mean near 0 like PPO's.
    model = SAC("MlpPolicy", venv, learning_starts=0, use_sde=True, policy_kwargs=policy_kwargs, **common)
    mu = model.actor.mu
    assert isinstance(mu, torch.nn.Sequential)  # with gSDE: Sequential(Linear, Hardtanh)
    mean_layer = mu[0]
    assert isinstance(mean_layer, torch.nn.Linear)
    with torch.no_grad():
        mean_layer.weight.mul_(0.01)
        mean_layer.bias.zero_()
    return model


def initial_actions(model: BaseAlgorithm, venv: VecNormalize, resets: int = 4) -> dict[str, float]:
    """Statistics of the untrained policy's actions on the first observations of ``resets`` episodes
    per training environment."""
    obs = np.concatenate([venv.reset() for _ in range(resets)])
    mean, _ = model.predict(obs, deterministic=True)
    sampled, _ = model.predict(obs, deterministic=False)
    return {
        "mean_abs_action": float(np.abs(mean).mean()),
        "max_abs_mean_action": float(np.abs(mean).max()),
        "sampled_action_std": float(np.std(sampled)),
        "observations": len(obs),
    }


class ZeroResidual:
    """The compensator alone, as a predictor for ``evaluate_policy``: the residual is always zero."""

    def __init__(self, action_dim: int) -> None:
        self.action_dim = action_dim

    def predict(
        self, obs: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        """Zero actions, one row per observation."""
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
    falls = [0]

    def count(local: dict[str, Any], _: dict[str, Any]) -> None:
        if local["done"] and local["info"].get("fallen", False):
            falls[0] += 1

    returns, _ = cast(
        tuple[list[float], list[int]],
        evaluate_policy(
            model,
            eval_env,
            n_eval_episodes=episodes,
            deterministic=True,
            return_episode_rewards=True,
            callback=count,
        ),
    )
    return {
        "mean_reward": float(np.mean(returns)),
        "std_reward": float(np.std(returns)),
        "episodes": len(returns),
        "falls": falls[0],
    }


def resume_problem(checkpoint: Path, work: Path) -> str | None:
    """Why ``checkpoint`` cannot continue a run whose work folder is ``work``, or None."""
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


class LearningCurve(BaseCallback):
    """Per :data:`CURVE_EVERY_STEPS` training steps: episodes ended, falls, falls of pushed episodes,
    the mean push impulse and the curriculum's high end (``info["randomization"]`` at an episode's
    end) and the mean return (``Monitor``'s ``info["episode"]``). Each new row rewrites ``record`` to
    ``path`` (the run's ``run.json``), so that an interrupted run keeps its curve."""

    def __init__(
        self, record: dict[str, Any], path: Path | None = None, every: int = CURVE_EVERY_STEPS
    ) -> None:
        super().__init__()
        self.record, self.path, self.every = record, path, every
        self.rows: list[dict[str, Any]] = record.setdefault("learning_curve", [])
        self._episodes: list[tuple[bool, float, float, float]] = []

    def _on_step(self) -> bool:
        for done, info in zip(self.locals["dones"], self.locals["infos"], strict=True):
            if done:
                draw = info.get("randomization", {})
                self._episodes.append(
                    (
                        bool(info.get("fallen", False)),
                        float(draw.get("push_impulse_Ns", 0.0)),
                        float(draw.get("push_impulse_high_Ns", 0.0)),
                        float(info.get("episode", {}).get("r", math.nan)),
                    )
                )
        last = self.rows[-1]["timesteps"] if self.rows else 0
        if self.num_timesteps - last >= self.every and self._episodes:
            fallen, impulse, high, ret = (np.array(c) for c in zip(*self._episodes, strict=True))
            pushed = impulse > 0
            self.rows.append(
                {
                    "timesteps": int(self.num_timesteps),
                    "episodes": len(fallen),
                    "falls": int(fallen.sum()),
                    "pushed_episodes": int(pushed.sum()),
                    "pushed_falls": int((fallen & pushed).sum()),
                    "mean_push_Ns": float(impulse[pushed].mean()) if pushed.any() else 0.0,
                    "curriculum_high_Ns": float(high.max()),
                    "mean_return": float(np.nanmean(ret)),
                }
            )
            self._episodes = []
            if self.path is not None:
                self.path.write_text(json.dumps(self.record, indent=1))
        return True


def with_controller_gains(env_kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """``env_kwargs`` with the torso compliance's full gains (the defaults under the given ones) when
    it is the base controller, under the kwarg name given (``compensator_gains`` by default):
    recorded, so that the policy meets the same base controller if the defaults change."""
    kwargs = dict(env_kwargs)
    default = DEFAULT_CONTROLLER if kwargs.get("compensator", True) else None
    if kwargs.get("controller", default) != DEFAULT_CONTROLLER:
        return kwargs
    key = "controller_gains" if "controller_gains" in kwargs else "compensator_gains"
    kwargs[key] = {**DEFAULT_GAINS, **(kwargs.get(key) or {})}
    return kwargs


def _start(run: TrainingRun, raw_venv: VecEnv) -> tuple[VecNormalize, BaseAlgorithm, dict[str, Any]]:
    """The normalised environments, the model and the run record of a new or a resumed run."""
    work, hyper = run.work, run.hyper
    if run.resume is None:
        venv = VecNormalize(raw_venv, norm_obs=True, norm_reward=hyper.norm_reward, gamma=hyper.gamma)
        model = build_model(run, venv)
        record: dict[str, Any] = {
            "initial_policy": initial_actions(model, venv),
            "segments": [],
            "learning_curve": [],
        }
        print(f"initial policy: {record['initial_policy']}", flush=True)
        for old in work.glob("evaluations*.npz"):
            old.unlink()
        return venv, model, record
    venv = VecNormalize.load(str(checkpoint_statistics(run.resume)), raw_venv)
    tensorboard = str(run.tensorboard) if run.tensorboard else None
    model = ALGORITHMS[run.algo].load(run.resume, env=venv, device="cpu", tensorboard_log=tensorboard)
    record = json.loads((work / "run.json").read_text())
    if (work / "evaluations.npz").is_file():
        (work / "evaluations.npz").rename(work / f"evaluations_until_{model.num_timesteps}.npz")
    print(f"resumed from {run.resume} at {model.num_timesteps} steps", flush=True)
    return venv, model, record


def train(run: TrainingRun, git_commit: str | None = None) -> dict[str, Any]:
    """Train ``run`` (or continue it from ``run.resume``), evaluate it against the compensator
    alone, save the policy to ``run.out`` and return its settings (``settings.json``).

    ``git_commit`` is recorded as the code that trained. The caller checks a resumption first
    (:func:`resume_problem`).
    """
    torch.set_num_threads(1)  # the environments use the other cores
    run = replace(run, env_kwargs=with_controller_gains(run.env_kwargs))
    hyper = run.hyper
    run.out.mkdir(parents=True, exist_ok=True)
    run.work.mkdir(parents=True, exist_ok=True)
    probe = make_residual_env(
        run.env_id, None, omega_rad_s=run.residual_omega_rad_s, **run.env_kwargs
    )  # the base controller and the observation, recorded
    base, obs_size = base_of(probe), probe.observation_space.shape
    probe.close()
    venv, model, record = _start(run, make_vec_env(run, hyper.n_envs, run.seed))
    per_env = max(1, hyper.n_envs)
    callbacks: list[BaseCallback] = [
        LearningCurve(record, run.work / "run.json"),
        CheckpointCallback(
            save_freq=max(1, hyper.checkpoint_freq // per_env),
            save_path=str(run.work / "checkpoints"),
            name_prefix=run.algo,
            save_vecnormalize=True,
        ),
    ]
    eval_seed = run.seed + EVAL_SEED_OFFSET
    eval_env = None
    results: dict[str, Any] = {}
    if hyper.eval_episodes > 0:
        eval_env = VecNormalize(
            make_vec_env(run, min(hyper.n_envs, hyper.eval_episodes), eval_seed),
            norm_obs=True,
            norm_reward=False,
            training=False,
        )
        if "eval_base" not in record:
            shape = venv.action_space.shape
            assert shape is not None
            record["eval_base"] = evaluate(ZeroResidual(shape[0]), eval_env, eval_seed, hyper.eval_episodes)
        results["eval_base"] = record["eval_base"]
        print(
            f"base {base['controller']} alone (zero residual), evaluation seeds: {results['eval_base']}",
            flush=True,
        )
        callbacks.append(
            SeededEvalCallback(
                eval_env,
                eval_seed=eval_seed,
                n_eval_episodes=hyper.eval_episodes,
                eval_freq=max(1, hyper.eval_freq // per_env),
                log_path=str(run.work),
                best_model_save_path=str(run.work / "best"),
                deterministic=True,
                callback_on_new_best=SaveVecNormalize(run.work / "best" / "vecnormalize.pkl"),
            )
        )

    run_file = run.work / "run.json"  # what a resumed run takes over from the interrupted one
    run_file.write_text(json.dumps(record, indent=1))
    start, first_step = time.perf_counter(), model.num_timesteps
    model.learn(
        total_timesteps=run.timesteps - model.num_timesteps,
        callback=callbacks,
        progress_bar=run.progress_bar,
        tb_log_name=f"{run.algo}_{run.env_id}_seed{run.seed}",
        reset_num_timesteps=run.resume is None,
    )
    record["segments"].append(
        {
            "from_timesteps": first_step,
            "to_timesteps": model.num_timesteps,
            "wall_time_s": time.perf_counter() - start,
        }
    )
    run_file.write_text(json.dumps(record, indent=1))
    wall_s = sum(segment["wall_time_s"] for segment in record["segments"])
    model.save(run.out / "model.zip")
    venv.save(str(run.out / "vecnormalize.pkl"))
    if eval_env is not None:
        sync_envs_normalization(venv, eval_env)
        results["eval_final"] = evaluate(model, eval_env, eval_seed, hyper.eval_episodes)
        results["eval_curve"] = evaluations(run.work)
        print(f"final policy on the evaluation seeds: {results['eval_final']}", flush=True)

    ids = [run.env_id] if isinstance(run.env_id, str) else list(run.env_id)
    settings = {
        "env_id": ids[0],
        "env_ids": ids,
        "env_kwargs": dict(run.env_kwargs),
        "base": base,
        "actions": run.env_kwargs.get("actions", "torso"),
        "observation": {
            "layout": "balance",
            "size": obs_size[0] if obs_size else None,
            "appended": [*EXTRA_OBSERVATION, *BALANCE_OBSERVATION],
        },
        "randomization": run.randomization.to_dict() if run.randomization is not None else None,
        "residual_omega_rad_s": run.residual_omega_rad_s,
        "wrappers": list(WRAPPERS),
        "algo": run.algo,
        "hyperparameters": asdict(hyper),
        "seed": run.seed,
        "eval_seed": eval_seed,
        "timesteps": int(model.num_timesteps),
        "wall_time_s": round(wall_s, 1),
        "steps_per_s": round(model.num_timesteps / wall_s, 1),
        "initial_policy": record["initial_policy"],
        "segments": record["segments"],
        "learning_curve": record["learning_curve"],
        **results,
        "command": run.command,
        "git_commit": git_commit,
        "versions": versions(),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores",
    }
    (run.out / "settings.json").write_text(json.dumps(settings, indent=2) + "\n")
    venv.close()
    if eval_env is not None:
        eval_env.close()
    return settings
