"""h5gym.rl.training: the rl extra stays optional, the resumption's bookkeeping, and a run resumed
from a checkpoint through the package (stable-baselines3 tests skipped without ``make setup-rl``)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "train_residual.py"


def _python(code: str, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", code, *args], cwd=ROOT, capture_output=True, text=True, timeout=120
    )


def test_h5gym_rl_and_eval_do_not_import_the_rl_extra() -> None:
    """``import h5gym.rl`` (and h5gym.eval, h5gym play) loads neither stable-baselines3 nor torch."""
    run = _python(
        "import sys, h5gym.rl, h5gym.eval, h5gym.cli.play; "
        "print([m for m in ('stable_baselines3', 'torch') if m in sys.modules])"
    )
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip().splitlines()[-1] == "[]"


@pytest.mark.parametrize("missing", ["stable_baselines3", "torch"])
def test_script_without_the_rl_extra_is_one_line_and_exit_2(missing: str, tmp_path: Path) -> None:
    """Without stable-baselines3 (or torch) the script names ``make setup-rl`` on one line, exits 2,
    writes nothing and shows no traceback."""
    out = tmp_path / "policy"
    run = _python(
        f"import runpy, sys; sys.modules[{missing!r}] = None; sys.argv[0] = {str(SCRIPT)!r}; "
        f"runpy.run_path({str(SCRIPT)!r}, run_name='__main__')",
        "--out",
        str(out),
    )
    assert run.returncode == 2
    lines = [
        line
        for line in run.stderr.splitlines()
        if line.strip() and not line.startswith(("argv[0]", "pybullet build time"))
    ]
    assert len(lines) == 1 and "make setup-rl" in lines[0] and missing in lines[0], run.stderr
    assert not out.exists()


@pytest.fixture(scope="module")
def training():  # type: ignore[no-untyped-def]
    pytest.importorskip("stable_baselines3")
    from h5gym.rl import training

    return training


def test_checkpoint_statistics_is_the_callbacks_name(training) -> None:  # type: ignore[no-untyped-def]
    """``<prefix>_<n>_steps.zip`` -> ``<prefix>_vecnormalize_<n>_steps.pkl``, beside it."""
    path = Path("/w/checkpoints/ppo_64_steps.zip")
    assert training.checkpoint_statistics(path) == Path("/w/checkpoints/ppo_vecnormalize_64_steps.pkl")


def test_resume_problem_names_what_is_missing(training, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """Checkpoint, then its statistics, then the run record: the first one missing is named."""
    checkpoint = tmp_path / "checkpoints" / "sac_128_steps.zip"
    assert "no such checkpoint" in training.resume_problem(checkpoint, tmp_path)
    checkpoint.parent.mkdir()
    checkpoint.write_bytes(b"")
    assert "sac_vecnormalize_128_steps.pkl are missing" in training.resume_problem(checkpoint, tmp_path)
    training.checkpoint_statistics(checkpoint).write_bytes(b"")
    assert "run.json of the interrupted run is missing" in training.resume_problem(checkpoint, tmp_path)
    (tmp_path / "run.json").write_text("{}")
    assert training.resume_problem(checkpoint, tmp_path) is None


def test_evaluations_join_the_segments_in_step_order(training, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """The evaluation files of an interrupted run and of its resumption make one curve by timesteps."""
    for name, steps, reward in (
        ("evaluations.npz", [300, 400], 2.0),
        ("evaluations_until_200.npz", [100, 200], 1.0),
    ):
        results = np.array([[reward, reward + 1.0]] * len(steps))
        np.savez(tmp_path / name, timesteps=steps, results=results, ep_lengths=np.full((len(steps), 2), 10))
    curve = training.evaluations(tmp_path)
    assert [row["timesteps"] for row in curve] == [100, 200, 300, 400]
    assert [row["mean_reward"] for row in curve] == [1.5, 1.5, 2.5, 2.5]
    assert curve[0]["std_reward"] == 0.5 and curve[0]["mean_length"] == 10.0


def test_controller_gains_are_recorded_in_full(training) -> None:  # type: ignore[no-untyped-def]
    """The defaults under the given gains, under the name given; nothing added for bare playback."""
    from h5gym.controllers import DEFAULT_GAINS

    kwargs = training.with_controller_gains({"link_mass_error": 0.1, "compensator_gains": {"k_zmp": 0.5}})
    assert kwargs == {"link_mass_error": 0.1, "compensator_gains": {**DEFAULT_GAINS, "k_zmp": 0.5}}
    assert training.with_controller_gains({}) == {"compensator_gains": DEFAULT_GAINS}
    named = {"controller": "torso_compliance", "controller_gains": {"k_p": 2.0}}
    assert training.with_controller_gains(named)["controller_gains"] == {**DEFAULT_GAINS, "k_p": 2.0}
    assert training.with_controller_gains({"compensator": False}) == {"compensator": False}
    assert training.with_controller_gains({"controller": None}) == {"controller": None}


def test_train_resumes_from_a_checkpoint(training, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """A run of 128 steps checkpointed every 64, resumed from step 64 to 192: the steps continue from
    the checkpoint's count, the segments are recorded and the first run's initial policy kept."""
    hyper = training.Hyperparameters(
        n_envs=1, n_steps=64, batch_size=32, n_epochs=1, eval_episodes=0, checkpoint_freq=64
    )

    def run(out: str, timesteps: int, resume: Path | None = None) -> dict:  # type: ignore[type-arg]
        return training.train(  # type: ignore[no-any-return]
            training.TrainingRun(
                env_id="H5Walk-v0",
                env_kwargs={},
                randomization=None,
                out=tmp_path / out,
                work=tmp_path / "work",
                timesteps=timesteps,
                hyper=hyper,
                progress_bar=False,
                resume=resume,
            )
        )

    first = run("first", 128)
    resumed = run("resumed", 192, tmp_path / "work" / "checkpoints" / "ppo_64_steps.zip")
    assert first["timesteps"] == 128 and resumed["timesteps"] == 192
    assert [s["from_timesteps"] for s in resumed["segments"]] == [0, 64]
    assert resumed["initial_policy"] == first["initial_policy"]
    assert resumed["hyperparameters"]["n_steps"] == 64
    saved = json.loads((tmp_path / "resumed" / "settings.json").read_text())
    assert saved["timesteps"] == 192 and saved["env_kwargs"]["compensator_gains"]
