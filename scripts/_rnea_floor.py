"""The machine-independent unit of the generator benchmarks: one pass of the full model's RNEA.

A *pass* is ``pin.rneaInParallel`` on one thread over every sample of a trajectory, on the full
model (no joint locked): the paper's INV() done once. Figures divided by it move little from
machine to machine; it is measured in the same process as the figure it divides.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from h5gym.dynamics.kinematics import quaternion_to_rotation
from h5gym.dynamics.robot import Robot
from h5gym.dynamics.zmp import acceleration, velocity


def rnea_pass_s(
    robot: Robot, q: np.ndarray, dt: float, repeat: int = 9, clock: Callable[[], float] = time.perf_counter
) -> float:
    """Median time, s, of one full-model ``rneaInParallel`` (one thread) over ``q`` (T, nq).

    Wall time by default; ``clock=time.process_time`` gives the CPU time, which a machine shared
    with other jobs inflates less (time spent waiting for a core is not counted).
    """
    rot = quaternion_to_rotation(q[:, 3:7])
    qf = np.asfortranarray(q.T)
    vf = np.asfortranarray(velocity(q, rot, dt).T)
    af = np.asfortranarray(acceleration(q, rot, dt).T)
    pool = pin.ModelPool(robot.model, 1)
    tau = np.empty((robot.model.nv, len(q)), order="F")
    times = []
    for _ in range(repeat):
        start = clock()
        pin.rneaInParallel(1, pool, qf, vf, af, tau)
        times.append(clock() - start)
    return statistics.median(times)
