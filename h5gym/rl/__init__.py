"""Reinforcement learning on the H5 environments: a residual on top of a base controller.

A thin layer over Gymnasium and stable-baselines3 (SB3). The residual's action adds to the command
of a base controller chosen by name (``dcm``, ``online``, ``torso_compliance`` or none;
:mod:`h5gym.controllers`), in an action space chosen by name (``torso``, ``torso+feet``,
``torso+step``; :class:`~h5gym.envs.h5_motion.H5MotionEnv`):

- :class:`~h5gym.rl.randomization.PerturbationRandomizer`: domain randomisation drawn at each
  reset from the episode's seed (pushes with a curriculum, early touchdowns, floor friction, link
  masses, sensor noise, actuation delay), the values drawn in ``info``;
- :class:`~h5gym.rl.smoothing.ResidualFilter`: the action drives the environment's through a
  second-order filter, so that exploration does not shake the ZMP;
- :class:`~h5gym.rl.observation.CompensatorObservation` and
  :class:`~h5gym.rl.observation.BalanceObservation`: the observation extended with the base
  controller's state, the measured DCM against the support polygon, the contact phase, the time
  to the next touchdown and the motion's identity;
- :class:`~h5gym.rl.multi.MultiMotionEnv`: several motions, one per episode;
- :func:`~h5gym.rl.policy.load_policy`: a trained residual (SB3 model and its ``VecNormalize``
  statistics) as a deterministic ``obs -> action`` function that refuses an environment of another
  base, action space or observation layout (e.g. the committed ``policies/walk_dcm_feet``).

Training is ``scripts/train_residual.py``; the verdict against the base alone is
``scripts/eval_residual.py``. Only :mod:`h5gym.rl.policy`'s loading and :mod:`h5gym.rl.training`
need stable-baselines3 (``make setup-rl``), imported when used.
"""

from h5gym.rl.multi import MOTIONS, MultiMotionEnv, active_env
from h5gym.rl.observation import BalanceObservation, CompensatorObservation
from h5gym.rl.policy import ResidualPolicy, load_policy, make_residual_env
from h5gym.rl.randomization import PerturbationRandomizer, Randomization
from h5gym.rl.smoothing import ResidualFilter

__all__ = [
    "MOTIONS",
    "BalanceObservation",
    "CompensatorObservation",
    "MultiMotionEnv",
    "PerturbationRandomizer",
    "Randomization",
    "ResidualFilter",
    "ResidualPolicy",
    "active_env",
    "load_policy",
    "make_residual_env",
]
