"""Online re-equilibration: the paper's generator re-run over a receding horizon, with step adjustment.

The paper closes with "this algorithm can be applied for a realtime walking pattern generation".
This controller does it. At ``rate_hz`` (default 10 Hz), from the step's ``info``:

1. **Step adjustment** (``step_adjustment=1``; off by default, see below; motions whose plugin
   steps, :meth:`~h5gym.motion.MotionPlugin.footholds`):
   the measured DCM ξ is carried to the next touchdown, τ s away, by the LIPM,
   ``ξ(t₁) = g ξ(t₀) − (g − 1) p`` with g = e^{ω (t₁ − t₀)}, through each phase (to the lift-off
   in the support loaded now, then in the stance sole), the ZMP p held at the point of the
   phase's support (``zmp_margin_m`` inside) nearest the one that would bring ξ to the reference
   DCM ξ* at the phase's end. When the support polygon at the touchdown (the stance sole and the
   landed one) would not hold the error ξ(τ) − ξ*(τ) ``capture_margin_m`` inside its edge,
   measured from ξ*(τ) (one-step capturability,
   :func:`h5gym.dynamics.stabilizer.one_step_dcm_limit_m`), the foothold (and every later one)
   moves along the error just far enough that it does, within ``max_step_shift_m`` per axis and
   with the soles at least
   ``min_step_width_m`` apart sideways (they never cross); the plugin
   rebuilds the swing path and the desired ZMP of the remaining steps
   (:meth:`~h5gym.motion.MotionPlugin.with_footholds`). A foothold is not moved in the last
   ``min_adjust_time_s`` before its touchdown. With ``step_timing=1``, a step whose move is at
   its bound, or whose moved footholds the legs cannot follow (the move is then undone), lands
   sooner: ``min_swing_s`` after the later of its lift-off and now, the later steps at their
   times (``retime_later=1``: as much sooner); the plugin re-times them, the soles get the
   rebuilt heights and the base the rebuilt contact schedule.
2. **Re-equilibration** of the next ``horizon_s`` of the plan from the measured COG position and
   velocity (:func:`h5gym.equilibrium.horizon.reequilibrate_horizon`): the recovery path that
   starts at the measured state and ends on the (re-footed) plan, then the paper's multibody
   iteration on it with the first rows held.
3. **Continue**: the torso moves by the new path's increments from where the running path has it
   (the measured deviation at the first sample is where the robot is, not where to send the torso:
   on a stiff servo it is mostly the whole body tipping over a sole edge, and commanding it again
   doubles it); the new COG, COG-rate and ZMP references replace the running ones over ``blend_s``
   (smoothstep weights), without a jump.

With ``contact_timing=1`` (off by default) the contact schedule the base gets comes, at the
control rate, from the soles' measured normal forces, not from the clock (:class:`ContactTiming`):
a touchdown early or late against the plan loads the sole when it carries, a late sole is lowered
until it does, a landed sole stays where it touched down and its foothold moves there, and a
lift-off waits until the other sole carries the body with the DCM inside it.

Between replans, the **base** controller (default ``"dcm"``, :class:`~h5gym.controllers.dcm.DcmStabilizer`)
runs at the control rate on the re-planned references: its ``info`` has the horizon's COG,
COG velocity, desired ZMP and footholds in place of the plan's. The command is the base's plus the
horizon's torso offset from the plan and the moved soles' offsets.

What it achieves on H5, measured (docs/benchmarks.md, "Online re-equilibration" and "Step
adjustment against the capture limits of the walk"): the horizons meet their tolerance within
~5 ms, but re-planning from the measured state does not beat the DCM stabilizer alone (it resets
the DCM error the base feeds back at every replan). With ``state_weight=0`` and
``step_adjustment=1`` (the benchmark's ``online_step``) the largest walk push survived is
14–15 N·s against the DCM's 13.7, where the LIPM limit of one moved step is 17.8 N·s; falls on the
benchmark's walk are the DCM's (18 against 17 of 40). Step timing (``step_timing=1``) adds little
(14.1 N·s): the moved and re-timed steps fail the walk's nearly straight legs' IK; with the torso
8 cm lower (bent knees) it is 14.1–14.9 against the DCM's 14.5–14.7 (the DCM base after and
before its per-phase force gain) and the torso compliance's 16.4 there
("A lower torso for stepping walks"): the body rolls over a moved sole, and the steps land early
or late against the timed contact schedule. With the schedule from the measured contact
(``contact_timing=1``, ``foot_blend_s=0.1``: the benchmark's ``online_contact``; "Touchdown from
measured contact") the largest walk push survived is 16.6 N·s over seeds 0–5 (15.6 with a
non-monotone seed taken below its first fall) against the torso compliance's 15.4, the DCM's 14.0
and ``online_step``'s 13.9, falls 16 of 40 against 17, all with the DCM base's hip strategy off;
with it on (the DCM's default now) 15.4 against the DCM's 15.3 and the torso compliance's 15.4
(seeds 0–5): level, and falls under the 40 walk scenarios (seeds 0–2) 17 against ``online_step``'s
15 and the DCM's 14: over the hip-on base neither stepping nor the measured schedule helps. The
LIPM limit of one step moved within 0.15 m is 18.7 N·s. What stops it now: a swing sole that
lands early, short of its moved foothold, when the body tips towards it, and the straight legs'
reach. Stepping and the contact schedule stay off by default. A swing over its foothold early
(``swing_lead`` 0.6, with 20 Hz replans: the benchmark's ``online_lead``; "Step adjustment,
session 10") lifts one seed's largest push to 23.75 N·s and takes the mean over seeds 0–5 to
14.1 N·s against the DCM's 15.1 (``hip_gain`` 4), with 19 falls of 40 against 15 and a nominal ZMP
RMS of 36 mm: ``swing_lead`` stays 1 by default. Leading the swings only from the step
adjustment's first move on (``lead_after_push``, the benchmark's ``online_push_lead``; "Step
adjustment, session 11") keeps the nominal walk's 3.9 mm and reaches 14.9 N·s against the DCM's
15.2 (16 falls of 40 against 14). The traces there say why: the robot's step lands 0.13–0.25 s
after the push, early and within centimetres of the unmoved foothold, and the base's hip flywheel,
stopped at its tilt bound just after that touchdown, gives back 5–7 cm of DCM that the point-mass
capture limits do not count; adding the tilt's momentum to the measured DCM (``momentum_capture``)
changes one probe of ten. Both stay off by default. The step adjustment at the control rate as
well (``fast_capture``) with a moved swing sole over its foothold within 0.1 s (``retarget_s``;
the benchmark's ``online_fast_capture``, "Step adjustment, session 12") lands a sagittal step
where it is sent (its first catch holds where it fell before) but a lateral one with 3 kN, which
bounces: 14.2 N·s against the DCM's 15.1 (14.5 with ``fast_capture`` alone), 17 falls of 40
against 15; both stay off by default. That lateral bounce starts in the stance leg ("The sideways
touchdown"): its sole riding its inner edge, it pushes the body up (2.2-3.8 times the weight),
which is then airborne for 20-60 ms before the swing sole lands, with or without a moved step; the
swing sole is commanded 3 cm above the floor, coming down at 0.15 m/s, and lands at 0.7 m/s.
Lowering a sole landed early to the floor (``touchdown_settle_s``) or taking the base's torso tilt
off while a moved step swings (``tilt_yield``) does not save a lateral push more often (1 of 7
tuning probes each, the DCM's 4): both stay off by default.

``info`` gains the base's entries and, per replan (constant until the next): ``replan_time_s``,
``replan_error_before_mm`` (the horizon's multibody ZMP error after the linear recovery step),
``replan_error_after_mm`` (after the multibody iterations), ``replan_iterations``,
``replan_elapsed_ms``, ``replan_ok`` (False: the replan failed and the previous path is kept;
``replan_status`` says why), ``replans`` (count), ``footholds_moved`` (count),
``foothold_shift_m`` (the last move, world x, y, m), ``steps_retimed`` (count) and
``touchdown_sooner_s`` (the last re-timing, s); with ``contact_timing``, per control step:
``touchdown_measured_s`` (the last measured touchdown's time, s; −1 before the first),
``touchdown_late_s`` (its time minus the scheduled one, s; negative: early), ``liftoff_held_s``
(how long the last held lift-off was held, s) and ``contact_active_base`` (the schedule the base
got, bool, by contact).

The controller needs the motion plan: :class:`~h5gym.wrappers.ControlledEnv` hands it over
(:meth:`OnlineReequilibration.bind`) before the first reset.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, MutableMapping, Sequence
from dataclasses import asdict, dataclass, replace
from typing import TYPE_CHECKING, Any, ClassVar, NamedTuple

import numpy as np

from h5gym.controllers.base import Command, Controller, Gains, make_controller
from h5gym.controllers.dcm import depth_in_patch
from h5gym.dynamics.stabilizer import capture_point, clamp_to_polygon, patch_hull, ray_distance
from h5gym.dynamics.wbt import EndEffectorTrajectory
from h5gym.dynamics.zmp import GRAVITY, central_difference
from h5gym.envs.commands import FootAdjustment
from h5gym.equilibrium.horizon import HorizonPlan, recovery_path, reequilibrate_horizon
from h5gym.errors import H5GymError
from h5gym.palette import part_rgb

if TYPE_CHECKING:
    from h5gym.envs.plan import MotionPlan
    from h5gym.motion.plugin import Foothold, MotionParams, MotionPlugin

#: Fewest samples a horizon may have (the recovery's boundary rows need six).
MIN_HORIZON_SAMPLES = 6
#: The attributes that hold the footholds as they are and what they ask of the motion (a replan
#: whose moved footholds the legs cannot follow puts them back).
_FOOTING = (
    "_steps",
    "_feet",
    "_feet_before",
    "_feet_since",
    "_feet_until",
    "_zmp_change",
    "_foot_cog",
    "_foot_cog_rate",
    "_own_moves",
    "_schedule",
    "_leading",
)
#: The report's entries that follow the footholds (put back with them).
_FOOTING_REPORT = ("footholds_moved", "foothold_shift_m", "steps_retimed", "touchdown_sooner_s")
#: A sole's commanded position (world x, y, z, m, (3,)) at a time (s), by contact index.
SoleAt = Callable[[int, float], np.ndarray]
#: How many times a replan halves a pending foothold move the legs cannot follow before it keeps
#: the previous path.
MAX_SHRINKS = 3


@dataclass(frozen=True)
class OnlineGains(Gains):
    """The settings of :class:`OnlineReequilibration` (every one finite and non-negative).

    Attributes:
        rate_hz: replanning rate R, Hz; must divide the control rate (default 10).
        horizon_s: horizon H re-equilibrated at each replan, s; at least one step of a stepping
            motion (default 1.6).
        blend_s: time over which a new path replaces the running one, s (default 0.05).
        tol_mm: the horizon's multibody ZMP tolerance, mm (default 1).
        max_iter: multibody corrections per replan at most (default 2).
        step_adjustment: 1 to move footholds, 0 not to (default 0: on H5's walk it made falls
            more frequent, docs/benchmarks.md).
        capture_margin_m: a foothold moves when the DCM error predicted at its touchdown is not
            this far inside the support polygon there (from the reference DCM), and just far
            enough to put it there, m (default 0.02).
        max_step_shift_m: bound on a foothold's move per horizontal axis, m (default 0.15).
        min_step_width_m: least lateral distance between the soles' centres, m (default 0.12).
        min_adjust_time_s: no foothold moves in this last time before its touchdown, s
            (default 0.15).
        zmp_margin_m: the predicted ZMP's distance inside the support polygon, m (default 0.01).
        torso_feedforward: share of the horizon's torso path added to the base's command
            (default 1; 0: the horizon only sets the base's references).
        state_weight: share of the measured COG deviation the horizon's initial rows take
            (default 1; 0: every horizon starts on the re-footed plan).
        shift_later: 1 to move every later foothold with a moved one (the walk goes on from
            there), 0 to move that one step only (default 1).
        step_timing: 1 to land the next step sooner when its foothold move is at its bound or
            beyond the legs' reach (the step's touchdown ``min_swing_s`` after the later of its
            lift-off and now, the later steps as ``retime_later`` says), 0 not to (default 0).
        min_swing_s: the shortest swing a re-timed step is given, s (default 0.3,
            :data:`h5gym.eval.push.MIN_SWING_S`'s bound).
        retime_later: 1 to bring every later step as much sooner as a re-timed one, 0 to keep
            their times, the double support after the re-timed step longer (default 0: the
            compressed walk runs ahead of a body that lags after the push, docs/benchmarks.md).
        contact_timing: 1 to run the base's contact schedule on the soles' measured forces (see
            :class:`ContactTiming`), 0 on the clock (default 0).
        touchdown_force_N: a swing sole carrying more normal force than this, in the second half
            of its swing or later, has touched down, N (default 5).
        liftoff_share: a sole lifts off only when the other sole carries this share of the two
            soles' normal force, or after ``max_hold_s`` (default 0.8).
        max_hold_s: the longest a lift-off is held, s (default 0.4).
        liftoff_dcm_depth_m: a sole lifts off only when the measured DCM lies this deep inside
            the other sole, m (default 0.02).
        refoot_touchdown: 1 to move a foothold to where its sole touched down (and the later
            ones with it, as ``shift_later`` says), 0 to keep it (default 1; with
            ``contact_timing``).
        foot_blend_s: time over which a moved foothold's swing path replaces the running one, s
            (default 0: until the step's touchdown).
        swing_lead: share of a swing (of what is left of it after a move) by which the swing sole
            is over its foothold (a smoothstep in x, y, the height as planned), then stays there
            (default 1: the plugin's swing path, over the foothold at the touchdown only).
        momentum_capture: 1 to add to the measured DCM, in the step adjustment, what the angular
            momentum of the base's torso tilt gives back to the COG when the tilt stops:
            (I_p θ̇_p, −I_r θ̇_r) / (m z_c ω) (world x, y), θ̇ the rate of the base's commanded
            tilt (pitch, roll), I the upper body's inertia (the reset's ``upper_body_inertia_kgm2``),
            m the robot's mass, z_c the COG height; 0 not to (default 0: the point-mass DCM).
        lead_after_push: 1 to lead the swings (``swing_lead``) only from the first foothold the
            step adjustment moves on (that step and every later one; the swings before, and
            every swing of a walk whose footholds the step adjustment never moves, as the plugin
            has them), 0 to lead every swing from the start (default 0).
        fast_capture: 1 to run the step adjustment (``step_adjustment``) at the control rate as
            well, on the measured COG of every control step between the replans (a foothold moves
            as soon as the measured DCM asks for it; the re-equilibration follows at the next
            replan; a move a replan has halved, because the legs could not follow it, grows no
            further), 0 at the replans only (default 0).
        retarget_s: a foothold the step adjustment moves while its sole swings is reached (x, y)
            this long after the move, or at the touchdown if that comes first, from where the
            running path has the sole (a smoothstep), and held there to the touchdown; s
            (default 0: as ``swing_lead`` says).
        late_margin_s: a swing sole still unloaded this long after its scheduled touchdown is
            late, s (default 0.1: on the nominal walk the landed sole carries 5 N 0.07-0.09 s after
            its scheduled touchdown).
        lower_rate_m_s: speed at which a late swing sole is lowered further, m/s (default 0.1).
        max_lower_m: how far a late swing sole is lowered at the most, m (default 0.03).
        lower_leak_s: time constant of the lowering's return to zero after the touchdown, s
            (default 0.5).
        touchdown_settle_s: a sole that lands while it is commanded above its planned landing
            height (an early touchdown, mid-swing: the body tipped onto it) is brought down to
            that height (the floor) within this time after the measured touchdown, a smoothstep
            that ends at rest, x, y held where it touched down; s (default 0: held at its
            touchdown height until ``land_s``, then leaking with ``lower_leak_s``).
        tilt_yield: share (0 to 1) of the base's commanded torso tilt (its hip strategy) taken
            off while a step the step adjustment has moved swings: from that step's first move to
            its touchdown on the clock (``land_s``), smoothstep weights over ``blend_s`` at both
            ends (default 0: the base's tilt throughout).
    """

    controller: ClassVar[str] = "online"

    rate_hz: float = 10.0
    horizon_s: float = 1.6
    blend_s: float = 0.05
    tol_mm: float = 1.0
    max_iter: float = 2.0
    step_adjustment: float = 0.0
    capture_margin_m: float = 0.02
    max_step_shift_m: float = 0.15
    min_step_width_m: float = 0.12
    min_adjust_time_s: float = 0.15
    zmp_margin_m: float = 0.01
    torso_feedforward: float = 1.0
    state_weight: float = 1.0
    shift_later: float = 1.0
    step_timing: float = 0.0
    min_swing_s: float = 0.3
    retime_later: float = 0.0
    contact_timing: float = 0.0
    touchdown_force_N: float = 5.0
    liftoff_share: float = 0.8
    max_hold_s: float = 0.4
    liftoff_dcm_depth_m: float = 0.02
    refoot_touchdown: float = 1.0
    foot_blend_s: float = 0.0
    swing_lead: float = 1.0
    lead_after_push: float = 0.0
    momentum_capture: float = 0.0
    fast_capture: float = 0.0
    retarget_s: float = 0.0
    late_margin_s: float = 0.1
    lower_rate_m_s: float = 0.1
    max_lower_m: float = 0.03
    lower_leak_s: float = 0.5
    touchdown_settle_s: float = 0.0
    tilt_yield: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.rate_hz == 0 or self.horizon_s == 0 or self.swing_lead == 0:
            raise H5GymError("online: rate_hz, horizon_s and swing_lead must be positive")
        if self.tilt_yield > 1.0:
            raise H5GymError(f"online: tilt_yield = {self.tilt_yield:g} must lie in [0, 1]")


@dataclass(frozen=True)
class _Path:
    """A re-planned horizon: from plan sample ``start``, per sample: the torso's offset from the
    plan (m, (N, 2)), the COG's and its rate's (m, m/s, (N, 2)) and the desired ZMP (m, (N, 3))."""

    start: int
    torso_offset: np.ndarray
    cog_offset: np.ndarray
    cog_rate_offset: np.ndarray
    zmp_desired: np.ndarray

    def at(self, f: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The four quantities at plan sample ``f`` (fractional), held beyond the horizon's end."""
        x = min(max(f - self.start, 0.0), len(self.torso_offset) - 1.0)
        i = min(int(x), len(self.torso_offset) - 2)
        w = x - i
        torso, cog, rate, zmp = (
            (1.0 - w) * a[i] + w * a[i + 1]
            for a in (self.torso_offset, self.cog_offset, self.cog_rate_offset, self.zmp_desired)
        )
        return torso, cog, rate, zmp


class _References(NamedTuple):
    """What the base controller and the command take from the running path at one time: the
    torso's, COG's and COG rate's offsets from the plan (m, m/s, (2,)), the desired ZMP (m, (3,);
    None: the plan's) and the moved soles' offsets by contact name (world x, y, z, m, (3,))."""

    torso_offset: np.ndarray
    cog_offset: np.ndarray
    cog_rate_offset: np.ndarray
    zmp_desired: np.ndarray | None
    feet: dict[str, np.ndarray]


def _smoothstep(x: float) -> float:
    """The cubic blend 3x² - 2x³ of ``x`` clipped to [0, 1] (zero slope at both ends): the running
    path's weights against a new one, dimensionless."""
    x = min(max(x, 0.0), 1.0)
    return x * x * (3.0 - 2.0 * x)


@dataclass(eq=False)
class _StepContact:
    """What :class:`ContactTiming` measured of one step (times in s, positions world x, y, z, m)."""

    pin: np.ndarray | None = None  # the lifting sole's commanded position at its scheduled lift-off
    held: bool = False  # whether the lift-off was held
    released_s: float | None = None  # when the lift-off was let go
    release_offset: np.ndarray | None = None  # the hold's offset then
    landed_s: float | None = None  # the measured touchdown
    touch: np.ndarray | None = None  # the sole's commanded position at the measured touchdown


class ContactTiming:
    """The contact schedule of a stepping motion from the soles' measured normal forces.

    Per control step, for every step of the motion (a :class:`~h5gym.motion.Foothold`: its limb's
    sole lifts at ``lift_s`` and lands at ``land_s`` on the clock):

    - **Lift-off**: from ``lift_s`` on, the sole stays loaded in the schedule, and held where it
      is commanded at ``lift_s``, until the other sole carries ``liftoff_share`` of the two soles'
      normal force with the measured DCM ``liftoff_dcm_depth_m`` inside it (on the plan, 5.3 cm
      at every lift-off of the walk), or until ``max_hold_s`` has passed. Once let go, the hold's
      offset decays to zero by the touchdown (smoothstep), never taking the sole under the height
      it was held at.
    - **Touchdown**: the swing sole has landed when its normal force exceeds
      ``touchdown_force_N`` in the second half of its swing (from the lift-off it was let go at)
      or later. Landed early, the schedule loads it at once; still unloaded ``late_margin_s``
      after ``land_s``, it is late: the schedule keeps it unloaded and the sole is lowered
      further at ``lower_rate_m_s``, ``max_lower_m`` at the most, until it lands (until the
      limb's next lift-off at the latest).
    - **Stance**: a landed sole stays where it was commanded at its touchdown (the rest of the
      planned swing does not slide or press a loaded sole), until the limb's next lift-off; its
      height offset from the plan returns to zero from the later of the touchdown and ``land_s``
      with the time constant ``lower_leak_s``. With ``touchdown_settle_s``, a sole landed above
      its planned landing height goes down to it within that time instead.

    Args:
        params: the controller's settings (:class:`OnlineGains`).
        soles: the contact index of each stepping limb's sole (its position in ``info``'s
            ``contact_names``), by limb name.
    """

    def __init__(self, params: OnlineGains, soles: Mapping[str, int]) -> None:
        self.params = params
        self.soles = dict(soles)
        self.state: list[_StepContact] = []
        self._applied: dict[int, np.ndarray] = {}

    def reset(self, n_steps: int) -> None:
        """Forget every measurement (a new episode of ``n_steps`` steps)."""
        self.state = [_StepContact() for _ in range(n_steps)]
        self._applied = {}

    def update(
        self,
        time_s: float,
        force: np.ndarray,
        steps: Sequence[Foothold],
        active: np.ndarray,
        sole_at: SoleAt,
        dcm_depth: Callable[[int], float],
    ) -> tuple[np.ndarray, dict[int, np.ndarray], dict[str, float]]:
        """The schedule and the soles' offsets at ``time_s`` (s) from the measured ``force`` (N,
        (k,), by contact).

        Args:
            steps: the steps as they are now (moved, re-timed), one :class:`_StepContact` each.
            active: the clock's schedule at ``time_s`` (bool, (k,)).
            sole_at: a sole's commanded position (world x, y, z, m, (3,)) at a time, without this
                class's offsets, by contact index.
            dcm_depth: how deep the measured DCM lies in a sole's patch, by contact index (m,
                negative outside, :func:`h5gym.controllers.dcm.depth_in_patch`).

        Returns:
            The schedule (bool, (k,), a copy), the offsets (world x, y, z, m, (3,)) to add to the
            soles' commands by contact index, and the events of this step (``touchdown_s``, the
            measured touchdown's time, and ``late_s``, that time minus the scheduled one, when a
            sole landed now; ``held_s`` when a held lift-off was let go now: how long it held).
        """
        active = np.array(active, dtype=bool)
        offsets: dict[int, np.ndarray] = {}
        events: dict[str, float] = {}
        for j, (step, state) in enumerate(zip(steps, self.state, strict=True)):
            k = self.soles.get(step.limb)
            if k is None or time_s < step.lift_s:
                continue
            if any(s.limb == step.limb and s.lift_s <= time_s for s in steps[j + 1 :]):
                continue  # the limb's next step has begun
            others = [i for i in self.soles.values() if i != k]
            offset = self._step(j, step, (k, others), time_s, force, (sole_at, dcm_depth), events)
            if offset.any():
                offsets[k] = offset
            if state.released_s is None:
                active[k] = True  # held
            elif state.landed_s is None:
                if time_s - step.land_s > self.params.late_margin_s:
                    active[k] = False  # late: not loaded until it carries
            elif time_s < step.land_s:
                active[k] = True  # landed early
        self._applied = offsets
        return active, offsets, events

    def _step(
        self,
        j: int,
        step: Foothold,
        soles: tuple[int, list[int]],
        time_s: float,
        force: np.ndarray,
        measure: tuple[SoleAt, Callable[[int], float]],
        events: dict[str, float],
    ) -> np.ndarray:
        """Step ``j``'s contact at ``time_s`` (:meth:`update`'s arguments; ``soles``: the step's
        sole and the others): updates its state and ``events``; the sole's offset."""
        g = self.params
        state = self.state[j]
        (k, others), (sole_at, dcm_depth) = soles, measure
        if state.released_s is None:
            if state.pin is None:
                state.pin = sole_at(k, time_s) + self._applied.get(k, 0.0)
            other = float(sum(force[i] for i in others))
            total = other + float(force[k])
            share = other / total if total > 0.0 else 0.0
            ready = share >= g.liftoff_share and max(map(dcm_depth, others)) >= g.liftoff_dcm_depth_m
            if not ready and time_s - step.lift_s < g.max_hold_s:
                state.held = True
                return state.pin - sole_at(k, time_s)
            state.released_s = time_s
            state.release_offset = state.pin - sole_at(k, time_s)
            if state.held:
                events["held_s"] = time_s - step.lift_s
        if state.landed_s is None:
            offset = self._released_offset(state, step, k, time_s, sole_at)
            late = time_s - step.land_s - g.late_margin_s
            if late > 0.0:
                offset[2] -= min(g.lower_rate_m_s * late, g.max_lower_m)
            if time_s < 0.5 * (state.released_s + step.land_s) or force[k] <= g.touchdown_force_N:
                return offset
            state.landed_s = time_s
            state.touch = sole_at(k, time_s) + offset
            events["touchdown_s"], events["late_s"] = time_s, time_s - step.land_s
            events["step"] = float(j)
        return self.stance_offset(state, step, k, time_s, sole_at)

    def stance_offset(
        self, state: _StepContact, step: Foothold, k: int, time_s: float, sole_at: SoleAt
    ) -> np.ndarray:
        """A landed sole's offset (world x, y, z, m, (3,)): where it touched down, its height
        offset leaking from the later of the touchdown and ``land_s``."""
        assert state.touch is not None and state.landed_s is not None
        offset = state.touch - sole_at(k, time_s)
        settle_s = self.params.touchdown_settle_s
        floor = float(sole_at(k, step.land_s)[2])
        if settle_s > 0 and state.touch[2] > floor:
            # Landed above the planned landing height: the stiff servo would hold the loaded leg
            # short, and the body drops off it; lower the sole to that height, ending at rest.
            w = _smoothstep((time_s - state.landed_s) / settle_s)
            offset[2] = state.touch[2] + w * (floor - state.touch[2]) - sole_at(k, time_s)[2]
            return offset
        settle = max(state.landed_s, step.land_s)
        if time_s > settle:
            offset[2] *= math.exp(-(time_s - settle) / self.params.lower_leak_s)
        return offset

    @staticmethod
    def _released_offset(
        state: _StepContact, step: Foothold, k: int, time_s: float, sole_at: SoleAt
    ) -> np.ndarray:
        """The offset of a lift-off after its release: smoothstep to zero by the touchdown, the
        sole never under the height it lifted from."""
        assert state.release_offset is not None and state.released_s is not None and state.pin is not None
        if not state.release_offset.any():
            return np.zeros(3)
        span = step.land_s - state.released_s
        weight = 1.0 - (_smoothstep((time_s - state.released_s) / span) if span > 0 else 1.0)
        offset = state.release_offset * weight
        offset[2] = max(offset[2], min(state.pin[2] - sole_at(k, time_s)[2], 0.0))
        return offset


class OnlineReequilibration:
    """The receding-horizon controller of the module docstring as a
    :class:`~h5gym.controllers.Controller`.

    Args:
        base: the controller run underneath at the control rate, by name (default ``"dcm"``).
        base_gains: its gains.
        **gains: :class:`OnlineGains`.
    """

    name = "online"

    def __init__(
        self, base: str = "dcm", base_gains: Mapping[str, float] | None = None, **gains: float
    ) -> None:
        self.params = OnlineGains.from_mapping(gains)
        if base == self.name:
            raise H5GymError("online: the base controller cannot be 'online' itself")
        self.base: Controller = make_controller(base, **dict(base_gains or {}))
        self._plan: MotionPlan | None = None
        self._stepping: tuple[MotionPlugin, MotionParams] | None = None
        self._planned_steps: tuple[Foothold, ...] = ()

    def gains(self) -> dict[str, float]:
        """The settings by name, and the base's gains as ``base.<name>``."""
        return {**asdict(self.params), **{f"base.{k}": v for k, v in self.base.gains().items()}}

    def bind(self, plan: MotionPlan) -> None:
        """Take the motion plan the environment plays (called by :class:`~h5gym.wrappers.ControlledEnv`)."""
        from h5gym.motion.registry import get_plugin

        self._plan = plan
        self._stepping = None
        self._planned_steps = ()
        meta = plan.traj.meta
        try:
            plugin = get_plugin(str(meta["plugin"]))()
            params = plugin.Params.model_validate(meta.get("params", {}))
        except (KeyError, H5GymError, ValueError):
            return  # a trajectory without its plugin: re-equilibration without stepping
        steps = plugin.footholds(params, plan.robot, list(plan.scene))
        if steps:
            self._stepping, self._planned_steps = (plugin, params), steps

    # ----------------------------------------------------------------------------------------------

    def reset(self, info: MutableMapping[str, Any], control_dt_s: float) -> Command:
        """Check the settings against the plan and the control rate; the first command.

        Raises:
            H5GymError: no plan bound, a rate the control rate cannot divide, or a horizon shorter
                than one step.
        """
        g, plan = self.params, self._plan
        if plan is None:
            raise H5GymError("online: no motion plan; run the controller through h5gym's ControlledEnv")
        control_hz = 1.0 / control_dt_s
        ratio = control_hz / g.rate_hz
        if g.rate_hz > control_hz or abs(ratio - round(ratio)) > 1e-9:
            raise H5GymError(
                f"online: rate_hz = {g.rate_hz:g} Hz must divide the control rate {control_hz:g} Hz "
                f"(e.g. {control_hz / max(1, math.ceil(ratio)):g} Hz)"
            )
        step_s = max(
            (b.land_s - a.land_s for a, b in zip(self._planned_steps, self._planned_steps[1:], strict=False)),
            default=0.0,
        )
        if g.horizon_s < step_s:
            raise H5GymError(f"online: horizon_s = {g.horizon_s:g} s is shorter than one step ({step_s:g} s)")
        self._samples = round(g.horizon_s / plan.traj.dt) + 1
        if self._samples < MIN_HORIZON_SAMPLES:
            raise H5GymError(
                f"online: horizon_s = {g.horizon_s:g} s holds fewer than {MIN_HORIZON_SAMPLES} samples of "
                f"the plan (Δt = {plan.traj.dt:g} s)"
            )
        self.dt = float(control_dt_s)
        self._every = round(ratio)
        self._k = 0
        self._steps = list(self._planned_steps)
        n = len(plan.t)
        self._feet = {ik.limb.name: np.zeros((n, 3)) for ik in plan.ik_limbs}
        # Whether the swings are led (``swing_lead``): from the start, or from the step
        # adjustment's first move on (``lead_after_push``).
        self._leading = g.swing_lead < 1.0 and not g.lead_after_push > 0
        if self._leading and self._stepping is not None:
            self._lead_swings(0, -math.inf)
        self._feet_before, self._feet_since, self._feet_until = self._feet, -math.inf, -math.inf
        self._names = list(info["contact_names"])
        self._sizes = np.asarray(info["contact_size_m"], dtype=float)
        self._zmp_change = np.zeros((n, 2))
        self._foot_cog = np.zeros((n, 2))
        self._foot_cog_rate = np.zeros((n, 2))
        self._own_moves: dict[int, np.ndarray] = {}
        # The largest move (per axis, m) of each step whose move a replan has halved.
        self._halved: dict[int, np.ndarray] = {}
        # (time of the first move, step) of the moved step the base's tilt yields to (``tilt_yield``).
        self._yield: tuple[float, int] | None = None
        self._schedule: np.ndarray | None = None
        self._contacts = {plan.robot.limbs[name].end_effector: name for name in self._feet}
        self._path: _Path | None = None
        self._previous: _Path | None = None
        self._since = 0.0
        self._report: dict[str, Any] = {
            "replan_time_s": -1.0,
            "replan_error_before_mm": 0.0,
            "replan_error_after_mm": 0.0,
            "replan_iterations": 0,
            "replan_elapsed_ms": 0.0,
            "replan_ok": True,
            "replan_status": "no replan yet",
            "replans": 0,
            "footholds_moved": 0,
            "foothold_shift_m": np.zeros(2),
            "steps_retimed": 0,
            "touchdown_sooner_s": 0.0,
        }
        self._contact: ContactTiming | None = None
        self._active: np.ndarray | None = None
        # The upper body's inertia (pitch, roll; kg·m²) and the robot's mass (kg), when the reset
        # gives them, and the base's last commanded tilt and its rate (rad, rad/s, (2,); followed
        # with momentum_capture only).
        self._flywheel = (
            (np.asarray(info["upper_body_inertia_kgm2"], dtype=float), float(info["mass_kg"]))
            if "upper_body_inertia_kgm2" in info and "mass_kg" in info
            else None
        )
        self._tilt, self._tilt_rate = np.zeros(2), np.zeros(2)
        if g.contact_timing > 0 and self._stepping is not None:
            stepping = {step.limb for step in self._planned_steps}
            soles = {limb: self._names.index(c) for c, limb in self._contacts.items() if limb in stepping}
            self._contact = ContactTiming(g, soles)
            self._contact.reset(len(self._steps))
            self._report.update(
                touchdown_measured_s=-1.0,
                touchdown_late_s=0.0,
                liftoff_held_s=0.0,
                contact_active_base=np.asarray(info["contact_active_desired"], dtype=bool).copy(),
            )
        refs = self._measured_references(info)
        return self._compose(info, self.base.reset(self._base_info(info, refs), control_dt_s), refs)

    def command(self, info: MutableMapping[str, Any]) -> Command:
        """The next step's command: replan when due, then the base on the re-planned references."""
        self._k += 1
        if self._k % self._every == 0:
            self._replan(info)
        elif self.params.fast_capture > 0 and self.params.step_adjustment > 0 and self._stepping is not None:
            self._capture_now(info)
        refs = self._measured_references(info)
        return self._compose(info, self.base.command(self._base_info(info, refs)), refs)

    def _measured_references(self, info: MutableMapping[str, Any]) -> _References:
        """The references at ``info``'s time; with ``contact_timing``, the contact schedule the
        base gets from the measured sole forces (:class:`ContactTiming`) and its soles' offsets."""
        time_s = float(info["time_s"])
        refs = self._references(time_s)
        if self._contact is None:
            return refs
        plan = self._plan
        assert plan is not None
        if self._schedule is None:
            clock = np.asarray(info["contact_active_desired"], dtype=bool)
        else:
            clock = self._schedule[min(max(round(time_s / plan.traj.dt), 0), len(self._schedule) - 1)]

        def sole_at(k: int, t: float) -> np.ndarray:
            row = self._plan_row(t / plan.traj.dt, plan.contact_position[:, k])
            return row + self._foot_offsets(t).get(self._names[k], 0.0)

        omega = math.sqrt(GRAVITY / max(float(info["cog_height_m"]), 1e-3))
        dcm = capture_point(info["cog"][:2].tolist(), info["cog_velocity"][:2].tolist(), omega)
        rotation = info["contact_rotation_desired"]

        def dcm_depth(k: int) -> float:
            return depth_in_patch(dcm, sole_at(k, time_s), rotation[k], self._sizes[k])

        active, offsets, events = self._contact.update(
            time_s, np.asarray(info["normal_force"], dtype=float), self._steps, clock, sole_at, dcm_depth
        )
        self._active = active
        self._report["contact_active_base"] = active.copy()
        if "touchdown_s" in events:
            self._report.update(touchdown_measured_s=events["touchdown_s"], touchdown_late_s=events["late_s"])
            j = int(events["step"])
            k = self._contact.soles[self._steps[j].limb]
            state = self._contact.state[j]
            assert state.touch is not None
            shift = state.touch[:2] - np.asarray(self._steps[j].position)
            if self._stepping is not None and self.params.refoot_touchdown > 0 and np.abs(shift).max() > 1e-3:
                # The foothold is where the sole landed: the plan's desired ZMP and the later
                # footholds follow it (the next replan re-equilibrates them).
                try:
                    self.move_footholds(j, (float(shift[0]), float(shift[1])), time_s)
                    offsets[k] = self._contact.stance_offset(state, self._steps[j], k, time_s, sole_at)
                except H5GymError:
                    pass  # the plugin cannot rebuild there: the plan keeps the foothold
        if "held_s" in events:
            self._report["liftoff_held_s"] = events["held_s"]
        if not offsets:
            return refs
        feet = dict(refs.feet)
        for k, offset in offsets.items():
            name = self._names[k]
            feet[name] = feet.get(name, np.zeros(3)) + offset
        return refs._replace(feet=feet)

    # ----------------------------------------------------------------------------------------------

    def _sample(self, time_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
        """Torso, COG and COG-rate offsets from the plan and the desired ZMP (None: the plan's) at a time."""
        assert self._plan is not None
        zero = np.zeros(2)
        if self._path is None:
            return zero, zero, zero, None
        f = time_s / self._plan.traj.dt
        new = self._path.at(f)
        w = _smoothstep((time_s - self._since) / self.params.blend_s) if self.params.blend_s > 0 else 1.0
        if w < 1.0:
            if self._previous is not None:
                old = self._previous.at(f)
            else:
                plan_zmp = self._plan_row(f, self._plan.traj.zmp_ref)
                old = (zero, zero, zero, plan_zmp)
            new = tuple(w * a + (1.0 - w) * b for a, b in zip(new, old, strict=True))  # type: ignore[assignment]
        return new

    @staticmethod
    def _plan_row(f: float, array: np.ndarray) -> np.ndarray:
        i = min(int(f), len(array) - 2)
        w = min(max(f - i, 0.0), 1.0)
        return np.asarray((1.0 - w) * array[i] + w * array[i + 1])

    def _foot_offsets(self, time_s: float) -> dict[str, np.ndarray]:
        """The moved soles' offsets (world x, y, z, m) from their planned poses at a time, by
        contact name (a new foothold's path replaces the previous one from the move to its
        touchdown)."""
        assert self._plan is not None
        f = time_s / self._plan.traj.dt
        w = self._feet_weight(time_s)
        out = {}
        for contact, limb in self._contacts.items():
            offset = self._plan_row(f, self._feet[limb])
            if w < 1.0:
                offset = w * offset + (1.0 - w) * self._plan_row(f, self._feet_before[limb])
            if offset.any():
                out[contact] = offset
        return out

    def _references(self, time_s: float) -> _References:
        """The running path's offsets and desired ZMP, and the moved soles' offsets, at a time."""
        return _References(*self._sample(time_s), self._foot_offsets(time_s))

    def _base_info(self, info: MutableMapping[str, Any], refs: _References) -> MutableMapping[str, Any]:
        """``info`` with the re-planned references in place of the plan's (a shallow copy)."""
        _, cog, rate, zmp, feet = refs
        if zmp is None and not feet and self._schedule is None and self._active is None:
            return info
        out = dict(info)
        out["cog_desired"] = info["cog_desired"] + np.r_[cog, 0.0]
        out["cog_velocity_desired"] = info["cog_velocity_desired"] + np.r_[rate, 0.0]
        if zmp is not None:
            out["zmp_desired"] = zmp
        if feet:
            position = info["contact_position_desired"].copy()
            for contact, offset in feet.items():
                position[self._names.index(contact)] += offset
            out["contact_position_desired"] = position
        if self._active is not None:
            out["contact_active_desired"] = self._active.copy()
        elif self._schedule is not None:
            assert self._plan is not None
            i = min(max(round(float(info["time_s"]) / self._plan.traj.dt), 0), len(self._schedule) - 1)
            out["contact_active_desired"] = self._schedule[i].copy()
        return out

    def _compose(self, info: MutableMapping[str, Any], base: Command, refs: _References) -> Command:
        torso = refs.torso_offset
        feet = dict(base.feet)
        for contact, offset in refs.feet.items():
            adj = feet.get(contact, FootAdjustment())
            feet[contact] = replace(
                adj, height_m=adj.height_m + float(offset[2]), x_m=float(offset[0]), y_m=float(offset[1])
            )
        entries = {**base.entries, **self._report}
        entries["foothold_shift_m"] = np.array(self._report["foothold_shift_m"])
        offset = np.asarray(base.torso_offset_m, dtype=float) + self.params.torso_feedforward * torso
        entries["compensation_next_m"] = offset.copy()
        tilt = np.array(base.torso_tilt_rad, dtype=float) * self.tilt_share(float(info["time_s"]))
        if self.params.momentum_capture > 0:  # the tilt's rate, for flywheel_dcm_shift only
            self._tilt_rate, self._tilt = (tilt - self._tilt) / self.dt, tilt
        return Command(offset, entries, feet, tilt)

    # ----------------------------------------------------------------------------------------------

    def _replan(self, info: MutableMapping[str, Any]) -> None:
        """Move the next foothold if the capture point needs it, re-equilibrate the horizon, blend."""
        plan, g = self._plan, self.params
        assert plan is not None
        time_s, i0, e0, v0 = self._cog_deviation(info)
        i1 = min(i0 + self._samples, len(plan.t))
        if i1 - i0 < MIN_HORIZON_SAMPLES:
            return  # the motion ends within the horizon's least length: the last path stays
        start = time.perf_counter()
        status = "ok"
        kept = self._footing()
        moved = False
        if self._stepping is not None and g.step_adjustment > 0:
            try:
                moved = self._adjust_step(info, time_s, e0, v0)
            except H5GymError as exc:
                status = f"foothold kept: {exc}"
        b = g.state_weight
        horizon: HorizonPlan | None = None
        retimed_only = False
        for attempt in range(MAX_SHRINKS + 1):
            try:
                horizon = self._reequilibrate(i0, i1, b * e0, b * v0)
                break
            except H5GymError as exc:
                failure = str(exc)
            if moved:
                # The footholds just moved cannot be followed: back to the previous ones (copies:
                # a re-timing below edits them). Their position is bounded by the legs' reach, so
                # with step timing the next step lands sooner instead.
                moved = False
                self._restore_footing(kept)
                status = f"foothold kept: {failure}"
                if g.step_timing > 0 and not retimed_only:
                    retimed_only = moved = self._retime_next(time_s)
                    if moved:
                        status = f"step landing sooner, foothold kept: {failure}"
                continue
            # A foothold moved earlier, not landed yet (by the clock, and with contact_timing by
            # the measured forces: a landed foothold never moves), that the legs cannot follow
            # from the measured state: halve its move.
            landed = self._contact.state if self._contact is not None else None
            pending = [
                j
                for j, own in self._own_moves.items()
                if own.any()
                and self._steps[j].land_s > time_s
                and (landed is None or landed[j].landed_s is None)
            ]
            if not pending or attempt == MAX_SHRINKS:
                self._report.update(
                    replan_time_s=time_s, replan_ok=False, replan_status=f"previous path kept: {failure}"
                )
                return
            j = pending[-1]
            half = -0.5 * self._own_moves[j]
            self._own_moves[j] = self._own_moves[j] + half
            self._halved[j] = np.abs(self._own_moves[j])
            self.move_footholds(j, (float(half[0]), float(half[1])), time_s)
            status = f"foothold {j} move halved: {failure}"
        assert horizon is not None
        # The torso moves by the recovery's increments from where the running path has it: the
        # measured deviation at the first sample is where the robot is, not a place to go to (on a
        # stiff servo it is mostly the whole body tipping over a sole edge).
        offset = horizon.torso_pos[:, :2] - plan.torso[i0:i1, :2]
        running = self._sample(time_s)[0]
        path = _Path(
            start=i0,
            torso_offset=offset - offset[0] + running,
            cog_offset=horizon.cog_offset,
            cog_rate_offset=central_difference(horizon.cog_offset, plan.traj.dt),
            zmp_desired=horizon.zmp_desired,
        )
        self._previous, self._path, self._since = self._path, path, time_s
        self._report.update(
            replan_time_s=time_s,
            replan_error_before_mm=horizon.error_before_mm,
            replan_error_after_mm=horizon.error_after_mm,
            replan_iterations=horizon.iterations,
            replan_elapsed_ms=(time.perf_counter() - start) * 1e3,
            replan_ok=True,
            replan_status=status if horizon.converged else f"{status}; tolerance not reached",
            replans=int(self._report["replans"]) + 1,
        )

    def _cog_deviation(self, info: Mapping[str, Any]) -> tuple[float, int, np.ndarray, np.ndarray]:
        """A step's time (s), the plan's sample nearest it, and the measured COG's deviation from
        the plan there: position e0 (world x, y, m) and velocity v0 (m/s)."""
        plan = self._plan
        assert plan is not None
        time_s = float(info["time_s"])
        i0 = min(round(time_s / plan.traj.dt), len(plan.t) - 1)
        e0 = np.asarray(info["cog"][:2]) - plan.cog[i0, :2]
        v0 = np.asarray(info["cog_velocity"][:2]) - plan.cog_velocity[i0, :2]
        return time_s, i0, e0, v0

    def _footing(self) -> dict[str, Any]:
        """The footholds as they are and what they ask of the motion, and their report's entries
        (copies: for :meth:`_restore_footing` to put back)."""
        kept = {name: getattr(self, name) for name in _FOOTING}
        kept["_steps"] = list(self._steps)
        kept["_own_moves"] = {j: own.copy() for j, own in self._own_moves.items()}
        kept["_report"] = {k: self._report[k] for k in _FOOTING_REPORT}
        return kept

    def _restore_footing(self, kept: Mapping[str, Any]) -> None:
        """Put back the footholds :meth:`_footing` kept (copies of them: a re-timing may edit them)."""
        for name in _FOOTING:
            setattr(self, name, kept[name])
        self._steps = list(self._steps)
        self._own_moves = {k: own.copy() for k, own in self._own_moves.items()}
        self._report.update(kept["_report"])

    def _capture_now(self, info: MutableMapping[str, Any]) -> None:
        """The step adjustment between replans (``fast_capture``) on the measured COG of this
        control step (:meth:`_adjust_step`); a move the plugin cannot rebuild is undone."""
        time_s, _, e0, v0 = self._cog_deviation(info)
        kept = self._footing()
        try:
            self._adjust_step(info, time_s, e0, v0)
        except H5GymError:
            self._restore_footing(kept)

    def _reequilibrate(self, i0: int, i1: int, e0: np.ndarray, v0: np.ndarray) -> HorizonPlan:
        """Plan samples ``i0:i1`` re-equilibrated from the COG deviation (e0, m; v0, m/s), feet moved."""
        plan, g = self._plan, self.params
        assert plan is not None
        seg = plan.wbt.at(np.arange(i0, i1))
        if any(self._feet[limb][i0:i1].any() for limb in seg.end_effectors):
            moved = {
                limb: EndEffectorTrajectory(ee.position + self._feet[limb][i0:i1], ee.rotation)
                for limb, ee in seg.end_effectors.items()
            }
            seg = replace(seg, end_effectors=moved)
        return reequilibrate_horizon(
            seg,
            plan.k_cog[i0:i1],
            plan.cog_height[i0:i1],
            e0,
            v0,
            self._zmp_change[i0:i1],
            plan.zmp_residual[i0:i1],
            tol_mm=g.tol_mm,
            max_iter=int(g.max_iter),
        )

    def _foot_path(self, limb: str, time_s: float) -> np.ndarray:
        """A limb's offset path (T, 2) as it runs now (mid-blend: the blend frozen at ``time_s``)."""
        w = self._feet_weight(time_s)
        return w * self._feet[limb] + (1.0 - w) * self._feet_before[limb] if w < 1.0 else self._feet[limb]

    def _feet_weight(self, time_s: float) -> float:
        """Weight of the latest footholds' paths against the previous ones: a smoothstep from the
        move to the moved step's touchdown (the swing foot reaches its new path as it lands)."""
        span = self._feet_until - self._feet_since
        return _smoothstep((time_s - self._feet_since) / span) if span > 0 else 1.0

    def _adjust_step(
        self, info: MutableMapping[str, Any], time_s: float, e0: np.ndarray, v0: np.ndarray
    ) -> bool:
        """Move the next foothold to the capture point predicted at its touchdown, and every later
        foothold by as much (see the module docstring); whether footholds moved."""
        plan, g = self._plan, self.params
        assert plan is not None and self._stepping is not None
        j = self._next_adjustable(time_s)
        if j is None:
            return False
        step, planned = self._steps[j], self._planned_steps[j]
        omega = math.sqrt(GRAVITY / max(float(info["cog_height_m"]), 1e-3))
        # The measured DCM (world) carried to the touchdown (LIPM), the ZMP held in the support of
        # each phase (before the lift-off: as loaded now; in the swing: the stance sole) where it
        # brings the DCM nearest the reference at the phase's end: the DCM error the touchdown's
        # support must hold. What is measured against the reference is only that target, not the
        # drift: after a move the reference is the re-footed plan's, which the body lags.
        f = time_s / plan.traj.dt
        i = min(max(round(f), 0), len(plan.t) - 1)
        dcm = np.array(
            capture_point((plan.cog[i, :2] + e0).tolist(), (plan.cog_velocity[i, :2] + v0).tolist(), omega)
        )
        if g.momentum_capture > 0 and self._flywheel is not None:
            dcm += self.flywheel_dcm_shift(float(info["cog_height_m"]))
        lift = max(step.lift_s, time_s)
        dcm = self._carry(dcm, time_s, lift, omega)
        dcm = self._carry(dcm, lift, step.land_s, omega)
        dcm_ref, support = self._reference_dcm(step.land_s, omega), self._loaded_hull(step.land_s)
        predicted = dcm - dcm_ref  # the DCM error at the touchdown, m
        # Move the foothold only when the support at the touchdown, footholds as they are now,
        # cannot hold the predicted DCM error ``capture_margin_m`` inside its edges (one-step
        # capturability, h5gym.dynamics.stabilizer.one_step_dcm_limit_m), and only as far as that
        # takes, along the error.
        before = np.array(step.position) - np.array(planned.position)
        size = float(np.linalg.norm(predicted))
        if size == 0.0:
            return False
        reserve = ray_distance(dcm_ref, predicted, support)
        shortfall = size - max(reserve - g.capture_margin_m, 0.0)
        if shortfall <= 0.0:
            return False
        move = predicted * (shortfall / size)
        # A step already moved moves further the same way only: the measured DCM is noisy while a
        # sole tips, and a swing foot sent back and forth pushes the body more than it saves.
        own = self._own_moves.setdefault(j, np.zeros(2))
        move[own * move < 0.0] = 0.0
        asked = before + move
        wanted = np.clip(asked, -g.max_step_shift_m, g.max_step_shift_m)
        # The other sole, where it stands at this touchdown: the soles never come closer sideways.
        other = next((s for s in reversed(self._steps[:j]) if s.limb != step.limb), None)
        other_y = other.position[1] if other is not None else -planned.position[1]
        side = 1.0 if planned.position[1] > other_y else -1.0
        if side * (planned.position[1] + wanted[1] - other_y) < g.min_step_width_m:
            wanted[1] = other_y + side * g.min_step_width_m - planned.position[1]
        move = wanted - before
        cap = self._halved.get(j) if g.fast_capture > 0 else None
        if cap is not None:  # a replan halved this step's move: the legs could not follow more
            move = np.clip(own + move, -cap, cap) - own
        # The foothold at its bound: the step lands sooner, so that the error has less time to grow.
        retimed = g.step_timing > 0 and np.abs(wanted - asked).max() > 1e-4 and self._retime(j, time_s)
        if not np.abs(move).max() > 1e-4 and not retimed:
            return False
        own += move
        self._leading = self._leading or g.swing_lead < 1.0
        if g.tilt_yield > 0 and (self._yield is None or self._yield[1] != j):
            # Yielding already (the previous moved step's ramp): at once, else from now.
            self._yield = (time_s - (g.blend_s if self.tilt_share(time_s) < 1.0 else 0.0), j)
        self.move_footholds(j, (float(move[0]), float(move[1])), time_s, retarget=g.retarget_s > 0)
        return True

    def tilt_share(self, time_s: float) -> float:
        """The share of the base's torso tilt commanded at ``time_s`` (s): 1, less ``tilt_yield``
        while the moved step swings (the module docstring, :class:`OnlineGains`)."""
        if self._yield is None:
            return 1.0
        since, j = self._yield
        land_s, blend = self._steps[j].land_s, self.params.blend_s

        def ramp(t: float) -> float:
            return _smoothstep(t / blend) if blend > 0 else float(t >= 0.0)

        return 1.0 - self.params.tilt_yield * ramp(time_s - since) * (1.0 - ramp(time_s - land_s))

    def flywheel_dcm_shift(self, cog_height_m: float) -> np.ndarray:
        """The DCM shift (world x, y, m) that the angular momentum of the base's torso tilt, as it
        turns now, makes when the tilt stops: (I_p θ̇_p, −I_r θ̇_r) / (m z_c ω) with z_c
        ``cog_height_m`` (m) and ω = √(g / z_c) (a pitch towards +x carries the COG on towards +x
        when it is stopped, a roll towards −y (positive) towards −y); zeros without the reset's
        inertia and mass."""
        if self._flywheel is None:
            return np.zeros(2)
        inertia, mass = self._flywheel
        z = max(cog_height_m, 1e-3)
        momentum = inertia * self._tilt_rate  # (L_y, L_x), N·m·s
        return np.array([momentum[0], -momentum[1]]) / (mass * z * math.sqrt(GRAVITY / z))

    def _next_adjustable(self, time_s: float) -> int | None:
        """The index of the next step that may still change at ``time_s`` (s): the first landing
        at least ``min_adjust_time_s`` later (and, with ``contact_timing``, not landed yet by the
        measured forces); None when there is none."""
        landed = self._contact.state if self._contact is not None else None
        return next(
            (
                k
                for k, s in enumerate(self._steps)
                if s.land_s - time_s >= self.params.min_adjust_time_s
                and (landed is None or landed[k].landed_s is None)
            ),
            None,
        )

    def _retime_next(self, time_s: float) -> bool:
        """Land the next step that may still change sooner (:meth:`_retime`), its foothold where it
        is, and rebuild; whether it comes sooner."""
        j = self._next_adjustable(time_s)
        if j is None or not self._retime(j, time_s):
            return False
        self.move_footholds(j, (0.0, 0.0), time_s)
        return True

    def _retime(self, j: int, time_s: float) -> bool:
        """Land step j ``min_swing_s`` after the later of its lift-off and ``time_s`` (s, on the
        plan's grid), the later steps at their times (a longer double support after it), or with
        ``retime_later`` every later step as much sooner; whether it comes sooner."""
        plan = self._plan
        assert plan is not None
        step, dt = self._steps[j], plan.traj.dt
        earliest = max(step.lift_s, time_s) + self.params.min_swing_s
        early = math.floor((step.land_s - earliest) / dt + 1e-9) * dt
        if early < dt:
            return False
        self._steps[j] = replace(step, land_s=step.land_s - early)
        if self.params.retime_later > 0:
            self._steps[j + 1 :] = [
                replace(s, lift_s=s.lift_s - early, land_s=s.land_s - early) for s in self._steps[j + 1 :]
            ]
        self._report["steps_retimed"] = int(self._report["steps_retimed"]) + 1
        self._report["touchdown_sooner_s"] = early
        return True

    def _reference_dcm(self, time_s: float, omega: float) -> np.ndarray:
        """The reference DCM (world x, y, m) at ``time_s`` (s), footholds as they are now: the
        plan's COG plus what the moved footholds ask of it."""
        plan = self._plan
        assert plan is not None
        i = min(max(round(time_s / plan.traj.dt), 0), len(plan.t) - 1)
        cog = plan.cog[i, :2] + self._foot_cog[i]
        rate = plan.cog_velocity[i, :2] + self._foot_cog_rate[i]
        return np.array(capture_point(cog.tolist(), rate.tolist(), omega))

    def _carry(self, dcm: np.ndarray, t0: float, t1: float, omega: float) -> np.ndarray:
        """The DCM (world x, y, m) at ``t1`` from ``dcm`` at ``t0`` (s) by the LIPM,
        ξ(t1) = g ξ − (g − 1) p with g = e^{ω (t1 − t0)}, the ZMP p held at the point of the
        support loaded at the middle of the interval (its patches ``zmp_margin_m`` smaller on each
        side) nearest the one that brings the DCM to the reference there, (g ξ − ξ*(t1)) / (g − 1)."""
        growth = math.exp(omega * (t1 - t0))
        if growth - 1.0 < 1e-9:
            return dcm
        ideal = (growth * dcm - self._reference_dcm(t1, omega)) / (growth - 1.0)
        hull = self._loaded_hull(0.5 * (t0 + t1), self.params.zmp_margin_m)
        zmp = np.array(clamp_to_polygon(ideal.tolist(), hull, 0.0))
        return np.asarray(growth * dcm - (growth - 1.0) * zmp)

    def _loaded_hull(self, time_s: float, shrink_m: float = 0.0) -> list[tuple[float, float]]:
        """The support polygon (CCW, world x, y, m) of the contacts loaded at ``time_s`` (s) by the
        contact schedule as it is now (re-timed steps re-timed), moved soles moved, each patch
        ``shrink_m`` (m) smaller on every side."""
        plan = self._plan
        assert plan is not None
        i = min(max(round(time_s / plan.traj.dt), 0), len(plan.t) - 1)
        schedule = plan.contact_active if self._schedule is None else self._schedule
        active = np.flatnonzero(schedule[i])
        centres = plan.contact_position[i, active].copy()
        for row, k in enumerate(active):
            limb = self._contacts.get(self._names[k])
            if limb is not None:
                centres[row] += self._feet[limb][i]
        sizes = np.maximum(self._sizes[active] - 2.0 * shrink_m, 0.0)
        return patch_hull(centres, plan.contact_rotation[i, active], sizes)

    def overlay_footholds(
        self, time_s: float, count: int = 2
    ) -> list[tuple[np.ndarray, tuple[int, int, int]]]:
        """The next ``count`` footholds not landed by ``time_s`` (s), as they are now (moved ones
        moved): each its sole's corners (4, 2), world x, y, m, and the sole's colour (for the
        video's overlay, :class:`~h5gym.wrappers.ControlledEnv`)."""
        plan = self._plan
        if plan is None or self._stepping is None:
            return []
        out = []
        for step in [s for s in self._steps if s.land_s > time_s][:count]:
            i = min(round(step.land_s / plan.traj.dt), len(plan.t) - 1)
            contact = plan.robot.limbs[step.limb].end_effector
            k = self._names.index(contact)
            centre = np.r_[step.position, plan.contact_position[i, k, 2]]
            corners = plan.robot.contacts[contact].corners(centre, plan.contact_rotation[i, k])[:, :2]
            out.append((corners, part_rgb(step.limb)))
        return out

    def move_footholds(
        self, first: int, move: tuple[float, float], time_s: float, *, retarget: bool = False
    ) -> None:
        """Move foothold ``first`` (an index of the plugin's steps) by ``move`` (world x, y, m) at
        ``time_s``, and every later one too unless ``shift_later`` is 0; rebuild the soles' paths
        and the desired ZMP (the next replan re-equilibrates them). With ``retarget``, a sole
        swinging to foothold ``first`` reaches it within ``retarget_s`` from where it runs now
        (:meth:`_retarget_swing`), without the paths' blend.

        Raises:
            H5GymError: the motion does not step, or its plugin cannot rebuild these footholds.
        """
        plan, g = self._plan, self.params
        if plan is None or self._stepping is None:
            raise H5GymError("online: this motion does not step: no footholds to move")
        later = len(self._steps) if g.shift_later > 0 else first + 1
        self._steps[first:later] = [
            replace(s, position=(s.position[0] + move[0], s.position[1] + move[1]))
            for s in self._steps[first:later]
        ]
        planned, target = self._planned_steps[first], self._steps[first].position
        self._feet_before = {limb: self._foot_path(limb, time_s) for limb in self._feet}
        self._feet_since, self._feet_until = time_s, self._steps[first].land_s
        if g.foot_blend_s > 0:
            self._feet_until = min(self._feet_until, time_s + g.foot_blend_s)
        plugin, params = self._stepping
        rebuilt = plugin.with_footholds(
            params, plan.robot, list(plan.scene), plan.traj.dt, self._steps, balance=False
        )
        n = len(plan.t)
        for limb, ee in rebuilt.end_effectors.items():
            if limb in self._feet:  # a new dict: a replan that puts the footholds back keeps the old
                self._feet = {**self._feet, limb: ee.position[:n] - plan.wbt.end_effectors[limb].position}
        retarget = retarget and self._steps[first].lift_s < time_s < self._steps[first].land_s
        if self._leading:
            self._lead_swings(first + 1 if retarget else first, time_s, self._feet_before)
        if retarget:
            self._retarget_swing(first, time_s, self._feet_before)
            self._feet_until = self._feet_since  # no blend: the retargeted path starts where the sole runs
        if any(s.land_s != p.land_s for s, p in zip(self._steps, self._planned_steps, strict=True)):
            self._schedule = plan.contact_active.copy()
            for contact, loaded in rebuilt.contacts.items():
                if contact in self._names:
                    self._schedule[:, self._names.index(contact)] = loaded[:n]
        self._zmp_change = rebuilt.zmp_ref[:n, :2] - plan.traj.zmp_ref[:, :2]
        # The COG path the moved footholds ask for (the linear recovery from the plan's state at the
        # move): the reference the next decisions measure the DCM error against.
        i = min(round(time_s / plan.traj.dt), n - MIN_HORIZON_SAMPLES)
        self._foot_cog = np.zeros((n, 2))
        self._foot_cog[i:] = recovery_path(
            np.zeros(2), np.zeros(2), self._zmp_change[i:], plan.cog_height[i:], np.zeros(n - i), plan.traj.dt
        )
        self._foot_cog_rate = central_difference(self._foot_cog, plan.traj.dt)
        self._report.update(
            footholds_moved=int(self._report["footholds_moved"]) + 1,
            foothold_shift_m=np.array([target[0] - planned.position[0], target[1] - planned.position[1]]),
        )

    def _retarget_swing(self, j: int, time_s: float, running: Mapping[str, np.ndarray]) -> None:
        """Send step ``j``'s swinging sole from its ``running`` path (offsets by limb, (T, 3), m,
        kept before ``time_s``) to its foothold within ``retarget_s``: in x, y,
        p(t) = r(t) + w(t) (f − r(t)), r the running sole, f the foothold,
        w = smoothstep((t − ``time_s``) / ``retarget_s``) (the running sole's position and velocity
        at ``time_s``; a later move blends from this path again), then f to the touchdown; the
        height as rebuilt."""
        plan = self._plan
        assert plan is not None
        step, dt, n = self._steps[j], plan.traj.dt, len(plan.t)
        now = min(math.ceil(time_s / dt - 1e-9), n - 1)
        ib = min(round(step.land_s / dt), n - 1)
        path = self._feet[step.limb].copy()
        path[:now] = running[step.limb][:now]
        planned = plan.wbt.end_effectors[step.limb].position[now : ib + 1, :2]
        sole = planned + running[step.limb][now : ib + 1, :2]
        weight = np.array(
            [_smoothstep(float(x)) for x in (plan.t[now : ib + 1] - time_s) / self.params.retarget_s]
        )
        path[now : ib + 1, :2] = sole + weight[:, None] * (np.asarray(step.position) - sole) - planned
        self._feet = {**self._feet, step.limb: path}

    def _lead_swings(
        self, first: int, time_s: float, running: Mapping[str, np.ndarray] | None = None
    ) -> None:
        """Bring the soles of steps ``first`` on, in their swings (their paths: the plan's plus
        ``_feet``; from the later of their lift-off and ``time_s``, s), over their footholds
        within ``swing_lead`` of the time left to the touchdown (a smoothstep in x, y; the height
        as it is), held there to the touchdown: a sole the body sets down early is there (the
        plugin's path gets there at the touchdown only). A swing under way starts from where the
        ``running`` paths (offsets by limb, (T, 3), m) have it, and they are kept before ``time_s``."""
        plan = self._plan
        assert plan is not None
        dt, n = plan.traj.dt, len(plan.t)
        if running is not None:
            now = min(math.ceil(time_s / dt - 1e-9), n - 1)
            self._feet = {
                limb: np.concatenate([running[limb][:now], path[now:]]) for limb, path in self._feet.items()
            }
        for step in self._steps[first:]:
            begin = max(step.lift_s, time_s)
            ia, ib = min(math.ceil(begin / dt - 1e-9), n - 1), min(round(step.land_s / dt), n - 1)
            if ib <= ia:
                continue
            planned = plan.wbt.end_effectors[step.limb].position[:, :2]
            path = self._feet[step.limb].copy()
            source = running[step.limb] if running is not None and step.lift_s < time_s else path
            start = planned[ia] + source[ia, :2]
            end = planned[ib] + path[ib, :2]
            tau = (plan.t[ia : ib + 1] - plan.t[ia]) / (self.params.swing_lead * (plan.t[ib] - plan.t[ia]))
            weight = np.array([_smoothstep(float(x)) for x in tau])
            sole = start + weight[:, None] * (end - start)
            path[ia : ib + 1, :2] = sole - planned[ia : ib + 1]
            self._feet = {**self._feet, step.limb: path}
