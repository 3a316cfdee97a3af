# Walking two steps on a 5 cm platform, then stepping down onto the floor (section 5). The platform is
# the plugin's default scene: top at platform_height, front edge halfway across the step down.
plugin: step_down
robot: h5
params:
  platform_height: 0.05       # m
  platform_steps: 2           # steps on the platform before the edge
  step_length: 0.15           # m, steps on the platform
  down_step_length: 0.26      # m, the first foot down lands this far ahead of the foot left up
  step_width: 0.18            # m
  step_time: 1.0              # s
  step_height: 0.04           # m, swing clearance (also over the edge)
  double_support_ratio: 0.2
  crouch: 0.06                # m, the torso goes this much lower to step down
generator: {gain: 0.5, tol_mm: 1.0}
controller:
  # python scripts/tune_controller.py --controller torso_compliance --motion step_down --trials 12 --episodes 4 --backend process --jobs 2  (tuning seeds 10000-10003: score 2041.7, defaults 2044.9)
  torso_compliance: {k_zmp: 1.277, k_p: 1.361, k_d: 0.03194, leak_rad_s: 7.626, leak_damping: 1.289}
