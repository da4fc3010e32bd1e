# Settings that worked on the GMapping-corrected CARMEN logs (issue 5 note). The logs have
# one odometry step per scan (0.1-1 m, up to 0.6 rad apart) and no usable velocities, so
# the odometry-delta model; the maps were built from beams < 20 m; sigma_hit 0.1 m; no
# random injection and no global re-initialisation (a heavy injected cluster made the
# reported pose jump on intel).
filter:
  particles: 2000
motion:
  model: odom_delta
  odom_delta: {trans_per_m: 0.1, trans_per_rad: 0.05, rot_per_rad: 0.1, rot_per_m: 0.05}
ray_casting:
  max_range_m: 20.0
beam_model:
  sigma_hit_m: 0.1
recovery:
  enabled: false
global:
  reinit_after_lost_s: null
