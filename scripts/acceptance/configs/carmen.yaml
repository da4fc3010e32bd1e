# Settings that worked on the GMapping-corrected CARMEN logs (issue 5 note). The logs have
# one odometry step per scan (0.1-1 m, up to 0.6 rad apart) and no usable velocities, so
# the odometry-delta model with more noise per metre; the maps were built from beams
# < 20 m; with scans a metre apart each scan must carry more: 121 of the 181-361 beams,
# the squash lowered to 0.0625 (beams x squash about 7.5: with 0.125 the ESS of 2000 particles
# sat at 5-50 and the reported mean jittered from scan to scan; csail 0.058 -> 0.054 m);
# rotation noise 0.2 rad/rad (csail's odometry is off by up to 0.5 rad in one turn between
# scans; 0.1 -> 0.2 took csail to 0.049-0.051 m); a fixed 2000
# particles (compute is small: a few hundred to a few thousand scans); no random injection
# and no global re-initialisation (a heavy injected cluster made the reported pose jump
# on intel); no sensor resetting either: these logs' health is often `lost`, so its
# searches ran all the time (the infinite corridor 510 ms per update, campus more than
# 20 CPU-minutes) for a gain on 079 only (max error 0.31 -> 0.18 m, RMSE 0.0431 -> 0.0423).
# The Freiburg logs (079, campus) report how far the wheels went but not which way: their
# odometry never steps backwards while the robot backs up for metres (079 lost track at
# scan 837 on ten reversed 0.1 m steps), so a tenth of the particles takes each short
# step (<= 0.3 m; backing up is slow) backwards and the scan picks the direction.
# 40 m: campus is open ground, where a scan has 4-30 of its 360 returns within 20 m and
# twice to four times that within 40 m; the walls far away were mapped from nearby.
# alpha_max 0.4 (default 0.07): on open ground most beams are no-returns, also where the
# map has a wall (foliage, glass, far surfaces seen at a slant), so a no-return must be
# weak evidence. With 0.07 the ~90 no-returns of a campus scan pulled the heading 0.86 rad
# off over scans 1053-1060 (error 8.8 m) until walls came back in view; with 0.4 campus
# stays within 0.25 m except at the reference's own one-scan jumps. Raising alpha_max
# leaves every other reading's likelihood ratio between particles unchanged (the mixture
# is renormalised), so the other logs move by at most 0.0015 m.
# Surfaces half a cell inside their occupied cells (sensor_model.surface_depth_cells 0.5,
# now the default; GMapping marks the cell an endpoint falls in): intel 0.0392 -> 0.0353
# m, aces 0.0444 -> 0.0441, csail 0.0485 -> 0.0434, 079 0.0422 -> 0.0405, corridor 0.0525
# -> 0.0528, campus 0.1202 -> 0.1188, and the along-track mean error of intel and csail
# from -0.015 / -0.012 m to -0.005 / +0.000.
# No refinement while tracking (global.track_refine): at this squash the particles it adds
# live on for many scans beside the cloud; with it csail went 0.0485 -> 0.0507 m, the
# infinite corridor 0.0525 -> 0.0533, intel 0.0392 -> 0.0398, 079's max 0.16 -> 0.29 m.
# sigma_hit 0.05 m (default 0.1), GMapping's own scan-matcher sigma: the references are
# GMapping's scan matches and the maps were built from them, so a sharper hit term agrees
# with them more closely. Seed 0, 0.1 -> 0.05: intel 0.0348 -> 0.0326 m, aces 0.0423 ->
# 0.0409, csail 0.0436 -> 0.0412, 079 0.0407 -> 0.0406 (but its max 0.17 -> 0.34 m; seeds
# 1, 2: 0.23, 0.34 m), infinite corridor 0.0524 -> 0.0479
# (seeds 1, 2: 0.0518 / 0.0532 -> 0.0476 / 0.0473; its error is along the corridor),
# campus 0.1249 -> 0.1191; 0.04 gave the corridor 0.0484, 0.07 0.0509.
filter:
  particles: 2000
  beams: 121
  squash: 0.0625
kld:
  enabled: false
motion:
  model: odom_delta
  odom_delta: {trans_per_m: 0.1, trans_per_rad: 0.05, rot_per_rad: 0.2, rot_per_m: 0.05,
               reverse_fraction: 0.1, reverse_max_m: 0.3}
ray_casting:
  max_range_m: 40.0
beam_model:
  alpha_max: 0.4
  sigma_hit_m: 0.05
recovery:
  enabled: false
global:
  reinit_after_lost_s: null
  reset:
    enabled: false
  track_refine:
    enabled: false
