"""Reinforcement learning on the H5 environments: a residual on top of the torso compliance.

A thin layer over Gymnasium and stable-baselines3 (SB3):

- :class:`~h5gym.rl.randomization.PerturbationRandomizer`: domain randomisation of the pushes and
  of the early touchdown, drawn at each reset from the episode's seed;
- :class:`~h5gym.rl.smoothing.ResidualFilter`: the action drives the torso offset through a
  second-order filter, so that exploration does not shake the ZMP;
- :class:`~h5gym.rl.observation.CompensatorObservation`: the observation extended with the state
  the compensator acts on, so that the residual sees what its base controller sees;
- :func:`~h5gym.rl.policy.load_policy`: a trained residual (SB3 model and its ``VecNormalize``
  statistics) as a deterministic ``obs -> action`` function, e.g. the committed
  ``policies/walk_residual``.

Training is ``scripts/train_residual.py``; the comparison with the analytic controller is
``scripts/benchmark.py``. Only :mod:`h5gym.rl.policy` needs stable-baselines3 (``make setup-rl``),
and imports it when a policy is loaded.
"""

from h5gym.rl.observation import CompensatorObservation
from h5gym.rl.policy import ResidualPolicy, load_policy, make_residual_env
from h5gym.rl.randomization import PerturbationRandomizer, Randomization
from h5gym.rl.smoothing import ResidualFilter

__all__ = [
    "CompensatorObservation",
    "PerturbationRandomizer",
    "Randomization",
    "ResidualFilter",
    "ResidualPolicy",
    "load_policy",
    "make_residual_env",
]
