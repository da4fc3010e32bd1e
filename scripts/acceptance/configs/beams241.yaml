# Tracking on 241 beams instead of the default 61 (squash unchanged, so each beam weighs
# as much as before and the scan four times as much).
#
# Why it exists: issue 6's slip point (APE RMSE <= 0.10 m under a ±20 % odometry scale
# error) is met with it and not with the defaults. On a straight corridor the along-track
# evidence is a few beams on a far wall or a door recess; 61 evenly spaced beams miss
# most of it, so under a 0.8x odometry the cloud lags at the odometry's error rate.
# `experiment slip --runs 4 --seed 0|4` (odd seeds -20 %), session 12, APE RMSE in m:
#   Levine,    seeds 0-7: 0.007 0.021 0.012 0.052 0.012 0.032 0.018 0.029 (defaults: 0.016
#              0.058 0.044 1.597 0.034 1.329 0.047 1.106)
#   Spielberg, seeds 0-7: 0.005 0.007 0.011 0.008 0.008 0.026 0.004 0.031 (defaults: 0.037
#              0.063 0.018 3.19 0.019 0.504 0.009 0.080)
#
# Why it is not the default: it casts four times the rays. `localize` on the 90 s
# Spielberg sim bag took 23.2 s (3.9x real time) against 9.0 s with the defaults, below
# issue 5's 10x. It needs a ray caster about four times faster (issue 4).
filter:
  beams: 241
