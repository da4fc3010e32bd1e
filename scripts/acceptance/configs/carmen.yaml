# Settings that worked on the GMapping-corrected CARMEN logs (issue 5 note). The logs have
# one odometry step per scan (0.1-1 m, up to 0.6 rad apart) and no usable velocities, so
# the odometry-delta model with more noise per metre; the maps were built from beams
# < 20 m; with scans a metre apart each scan must carry more: 121 of the 181-361 beams,
# the squash lowered so that beams x squash stays near the default's 15; a fixed 2000
# particles (compute is small: a few hundred to a few thousand scans); no random injection
# and no global re-initialisation (a heavy injected cluster made the reported pose jump
# on intel).
filter:
  particles: 2000
  beams: 121
  squash: 0.125
kld:
  enabled: false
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
