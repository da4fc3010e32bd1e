# Tracking on 241 beams instead of the default 61, at the seed's squash of 0.25 with which
# it was measured (the default is 1 since session 13).
#
# Session 12 made it for issue 6's slip point (APE RMSE <= 0.10 m under a ±20 % odometry
# scale error), which the then defaults (61 beams, squash 0.25) missed: on a straight the
# along-track evidence is a few beams on a far wall or a door recess that 61 evenly spaced
# beams mostly miss. `experiment slip --runs 4 --seed 0|4` (odd seeds -20 %), APE RMSE m:
#   Levine,    seeds 0-7: 0.007 0.021 0.012 0.052 0.012 0.032 0.018 0.029
#   Spielberg, seeds 0-7: 0.005 0.007 0.011 0.008 0.008 0.026 0.004 0.031
# (those defaults: Levine 1.597 / 1.329 / 1.106 on seeds 3 / 5 / 7, Spielberg 3.19 on 3).
# Since session 13 the defaults hold that bar on 61 beams (squash 1 and informative beams:
# see `sextant::beams`), so this file is an option: somewhat more accurate on the sim
# bags, at about three times the casting (`localize` on the 90 s Spielberg sim bag ran at
# 3.9x real time with it in session 12, below issue 5's 10x).
filter:
  beams: 241
  squash: 0.25
