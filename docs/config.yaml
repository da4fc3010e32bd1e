# Sextant localizer config (`sextant localize --config FILE`): every key with its default.
# Every key is optional (a missing key keeps its default; an empty file is this file);
# unknown keys are an error that names them. Units are in the key names: m, rad, s, deg.
# A test (crates/sextant-cli/src/config.rs) keeps this file equal to the defaults.

filter:
  particles: 1000              # particles while tracking (the start count under kld)
  beams: 61                    # beams used per scan, selected evenly by index
  resample_ess_fraction: 0.5   # resample when the effective sample size < this x N
  squash: 1.0                  # exponent on the scan likelihood (the seed's 0.25 lets a wrong odometry scale outrun the scan)
  beam_selection: even         # even (by index) | boxed (SynPF: evenly along a virtual rectangle)
  boxed_aspect_ratio: 3.0      # boxed: rectangle length / width (more beams down the track)
  boxed_forward_rad: 0.0       # boxed: the rectangle's long axis in the laser frame, rad
  informative_beams:           # while tracking, beams added where the estimate's translation is least constrained
    enabled: true
    max_extra: 8               # most beams added per scan
    candidates: 121            # candidate beams, evenly by index (plus the selected ones)
    target: 4.0                # information wanted in the weakest direction, in beams square on a wall
    delta_m: 0.1               # finite-difference step of the range gradients, m
  update_min_m: 0.002          # while tracking, weigh a scan only after this much odometry travel, m (a robot standing still sees one scan again and again) ...
  update_min_deg: 0.1          # ... or this much turning, degrees (0 and 0: every scan)

motion:
  model: odom_delta            # odom_delta (pose deltas) | velocity (the seed's eq. 2, twist-driven) | diff | omni (nav2) | speed_aware (TUM/SynPF)
  velocity:
    sigma_v_mps: 0.05          # speed noise, m/s per sqrt(s) (per message with per_message)
    sigma_v_frac: 0.05         # extra speed noise, fraction of |v|
    sigma_theta_rad: 0.02      # heading noise, rad per sqrt(s)
    sigma_theta_frac: 0.05     # extra heading noise, fraction of |yaw rate|
    scaling: per_second        # per_second (densities) | per_message (the seed report's)
    mid_heading: true          # move along the step's mid heading (false: eq. 2 literally)
  odom_delta:
    trans_per_m: 0.05          # translation sigma per metre travelled, m/m
    trans_per_rad: 0.05        # translation sigma per radian turned, m/rad
    rot_per_rad: 0.3           # rotation sigma per radian turned, rad/rad
    rot_per_sqrt_rad: 0.02     # rotation sigma per sqrt(radian) turned (a random walk: rate-independent), rad/sqrt(rad)
    rot_per_m: 0.02            # rotation sigma per metre travelled, rad/m
    trans_per_sqrt_s: 0.02     # translation sigma floor, m per sqrt(s) of the step
    rot_per_sqrt_s: 0.005      # rotation sigma floor, rad per sqrt(s) of the step
    reverse_fraction: 0.0      # probability a particle drives the step's translation backwards (odometry that loses the sign)
    reverse_max_m: 0.3         # longest step (m) that may be reversed: backing up is slow
  alphas:                      # diff and omni: nav2's alpha1-alpha5, coefficients of variances
    alpha1: 0.2                # rotation from rotation, rad^2/rad^2
    alpha2: 0.2                # rotation from translation, rad^2/m^2
    alpha3: 0.2                # translation from translation, m^2/m^2
    alpha4: 0.2                # translation from rotation, m^2/rad^2
    alpha5: 0.2                # omni: strafe from translation, m^2/m^2
  speed_aware:                 # heading sigma a1|drot| + a2/max(dtrans, lambda); translation sigma a3 dtrans + a4(|drot1|+|drot2|)
    alpha1: 0.5                # rad/rad
    alpha2: 0.015              # rad m
    alpha3: 1.0                # m/m
    alpha4: 0.1                # m/rad
    lambda_m: 0.1
    min_trans_m: 0.01          # below this translation the alpha2 term is off, m
    trans_bias_frac: 0.0
    reverse_noise_scale: 1.0

sensor_model:
  model: beam                  # beam (the seed's model: ray casting, beam_model + ray_casting) | likelihood_field
  surface_depth_cells: 0.5     # returns are shortened by this many map cells before either model sees them: a wall's surface lies inside its occupied cell (about 0.5 in SLAM maps, f1tenth_gym's LiDAR and Sextant's simulator; 0: at the boundary, as ray casting reports it)
  likelihood_field:            # used with model: likelihood_field (no ray casting); z_max = ray_casting.max_range_m
    z_hit: 0.5
    z_rand: 0.5
    sigma_hit_m: 0.2           # Gaussian on the endpoint's distance to the nearest obstacle, m
    max_dist_m: 2.0            # distances clamp here, m
    hit_density: normalized    # normalized (Probabilistic Robotics) | nav2 (unnormalised, as nav2_amcl)
    off_map: max_dist          # endpoints off the map: max_dist | random_only
    unknown: distance          # endpoints in unknown cells: distance | max_dist | random_only
    occupied_log: 0.0          # ln penalty (<= 0) for a laser origin in an occupied cell
    unknown_log: 0.0           # ... in an unknown cell
    off_map_log: 0.0           # ... off the map

beam_model:
  sigma_hit_m: 0.1             # sigma_hit, m (null: use sigma_hit_cells)
  sigma_hit_cells: 8.0         # sigma_hit in sensor-table cells, when sigma_hit_m is null
  alpha_hit: 0.74
  alpha_short: 0.07
  alpha_max: 0.07
  alpha_rand: 0.12

ray_casting:
  backend: march_exact         # march_exact | cone_step | exact (exact) | facet (faster, p99 <= 2 cells on clean maps) | lut | cddt | pcddt | ray_marching | bresenham
  max_range_m: 30.0            # model max range, m; longer beams count as max range
  unknown_blocks: false        # unknown map cells stop rays
  table_cell_m: null           # sensor-table cell, m (null: one map cell)

# base_from_laser: {x_m: 0.0, y_m: 0.0, yaw_rad: 0.0}   # override the recording's mounting (default: from /tf_static)

odometry:
  max_extrapolation_s: 0.1     # longest extrapolation past the last odometry message, s
  max_pending_scans: 400       # most scans that wait for odometry
  scale_estimation:            # learn the odometry's scale where the scan constrains the motion
    enabled: true
    window_m: 2.5              # odometry travel per window, m: ratio of estimate chord to odometry chord
    gain: 0.3                  # per window, towards the median of the last 5 ratios (a running mean at first)
    min_scale: 0.5
    max_scale: 1.5
    max_jump_m: 0.5            # an estimate step this far from the scaled odometry step ends the window
    prior_sigma: 0.2           # scale uncertainty before any window; added to the translation noise per metre
    min_particles_unlearned: 1000 # while the scale is unlearned, tracking keeps at least this many particles (capped at kld.max_particles)

kld:                           # adaptive particle count while tracking (starts from filter.particles)
  enabled: true
  min_particles: 400           # steady tracking sits here
  max_particles: 2000
  epsilon: 0.05                # K-L divergence bound
  quantile_p: 0.99             # 1 - delta
  bin_xy_m: 0.5
  bin_theta_deg: 10.0

recovery:                      # augmented MCL (random injection from the free space)
  enabled: true
  alpha_slow: 0.001
  alpha_fast: 0.1
  max_inject_fraction: 0.25

clustering:                    # report the heaviest cluster's mean and covariance
  enabled: true
  xy_m: 0.5
  theta_deg: 10.0

global:                        # global localization (--global) and re-initialisation
  particles: 60000
  kld:
    enabled: true              # ignored here: global localization always uses KLD
    min_particles: 500
    max_particles: 60000
    epsilon: 0.05
    quantile_p: 0.99
    bin_xy_m: 0.5
    bin_theta_deg: 10.0
  reinit_after_lost_s: 0.5     # re-initialise globally after `lost` this long, s (null: never)
  reinit_min_lost_scans: 10    # ... and for at least this many consecutive scans
  restart_after_s: 3.0         # start a global phase over when its estimate has explained under health.lost_fraction of the beams this long, s (null: never)
  squash: 0.025                # exponent on the scan likelihood while global, per `beams` beams (softer: aliased places survive; ray casting applies it scaled by beams / cast_beams)
  min_particles: 4000          # fewest particles while global
  update_min_m: 0.1            # while global, weigh a scan only after this much odometry travel, m (a robot standing still sees one scan again and again) ...
  update_min_deg: 5.0          # ... or this much turning, degrees (0 and 0: every scan)
  exit_cluster_weight: 0.95    # the global phase ends once one cluster holds this share of the weight and is converged or explains the scan inside the health spread bounds (null: on converged alone)
  beams: 241                   # beams per scan while weighing with the field (null: filter.beams); the field is cheap, aliased places differ in small features
  cast_beams: null             # beams per scan while global and ray casting (null: filter.beams; 241 traded failures on 370 runs for others, see GlobalConfig::cast_beams)
  likelihood_field: false      # true: weigh with sensor_model.likelihood_field while global (cheap, smooth, but blind to far openings); false: the beam model (ray cast, cast_beams) throughout
  ray_cast_below: 10000        # with the field on (a reset, or likelihood_field: true): ray casting once the set has this many particles or fewer (cast_beams, squash scaled to the same total; 0: the field throughout)
  search:                      # seed the global set from a scan-matching search of the first scan
    enabled: true              # false: a uniform start over the free space
    block_cells: 4             # coarse level: laser positions in blocks of this many cells a side
    heading_step_deg: 1.5      # coarse level: heading step, degrees
    max_beams: 60              # coarse level: beams used (evenly spaced)
    candidates: 6000           # (block, heading) pairs refined at cell and step/3 resolution
    hypotheses: 1500           # best poses kept after suppression
    suppress_m: 0.3            # suppression radius, m ...
    suppress_deg: 10.0         # ... and degrees
    uniform_fraction: 0.1      # share of the global particles still drawn uniformly
    sigma_xy_m: 0.1            # particles around each hypothesis: sigma in x and y, m
    sigma_yaw_deg: 2.0         # ... and in heading, degrees
  refine:                      # while global, match the heaviest clusters against the scan (needs search.enabled, whose field it scores on)
    enabled: true              # every interval_s, each cluster's mean: a local grid search; a better pose takes part of the cluster's weight
    interval_s: 0.5            # seconds of global phase between two refinements (the first after the seeding scan)
    clusters: 16               # heaviest clusters refined ...
    min_weight: 0.01           # ... of those holding at least this share of the weight
    window_m: 1.2              # window half-width in x and y, m ...
    step_m: 0.1                # ... on this grid step, m
    window_deg: 6.0            # window half-width in heading, degrees ...
    step_deg: 2.0              # ... on this step, degrees
    beams: 120                 # beams scored (evenly spaced)
    margin_per_beam: 0.02      # the best pose must beat the mean by this many nats per used beam (no move along a featureless straight)
    mass: 0.2                  # share of the cluster's weight moved to the best pose, in [0, 1]
    particles: 200             # particles drawn there (global.search sigmas)
  track_refine:                # the same while tracking: moves a cloud stuck on a local optimum near the truth (a reset ignores poses within reset.min_distance_m)
    enabled: true
    interval_s: 0.5
    clusters: 1                # the tracked cloud
    min_weight: 0.01
    window_m: 0.6
    step_m: 0.1
    window_deg: 2.0
    step_deg: 1.0
    beams: 120                 # of the tracking beams (filter.beams and the informative ones)
    margin_per_beam: 0.02
    mass: 0.2
    particles: 200
  reset:                       # sensor resetting while tracking (needs search.enabled)
    enabled: true              # the search runs beside the filter (apply_after_s), so tracking and the live node go on meanwhile
    trigger_ratio: 0.6         # a scan is suspicious when w_fast / w_slow is below this (or health is lost)
    drop_per_beam: 0.6         # ... or when its mean per-beam ln p drops this far below the recent average, nats
    field_drop_per_beam: 0.05  # ... or when the estimate's per-beam ln p on the likelihood field drops this far below its slow average
    min_interval_s: 1.0        # fewest seconds between two searches (doubling after each search that found nothing) ...
    max_interval_s: 16.0       # ... up to this
    margin_per_beam: 0.1       # a hypothesis must beat the estimate by this many nats per used beam
    fraction: 0.5              # then global again: this share of global.particles seeded from the search joins the tracked cloud
    tracked_mass: 0.5          # prior weight the tracked cloud keeps beside the added particles (they share the rest), in [0, 1]
    min_distance_m: 1.0        # hypotheses nearer the estimate (and within 0.3 rad) are its own place
    apply_after_s: 0.25        # the search runs beside the filter; its answer is taken this long after the scan it searched, s (0: inside that update)
    likelihood_field: true     # weigh the global phase a reset starts with the search's likelihood field, whatever global.likelihood_field says (false: as global.likelihood_field)

health:
  explain_tolerance_m: 0.3     # a beam is explained when |measured - expected| <= this, m
  fraction_low: 0.4
  fraction_high: 0.75
  spread_low_m: 0.15
  spread_high_m: 0.6
  spread_low_rad: 0.05
  spread_high_rad: 0.3
  cluster_low: 0.8             # score factor of the reported cluster's weight: 0 at this share ...
  cluster_high: 0.97           # ... 1 at this one (converged then needs about 0.885: a 0.85 : 0.15 split is uncertain)
  converged_score: 0.5
  lost_fraction: 0.45
  smoothing: 0.3

source:                        # topics and frames of the recording
  scan_topic: /scan
  odom_topic: /odom
  tf_topic: /tf
  tf_static_topic: /tf_static
  imu_topic: /imu
  initial_pose_topic: /initialpose
  base_frame: base_link
  laser_frame: null            # null: the first scan's frame_id (laser when empty)
  odom_frame: odom
  map_frame: map
  yaw_rate_from_imu: false     # replace the odometry yaw rate with the IMU's angular_velocity.z
  reorder_window_s: 1.0        # topics are merged by stamp within this window, s
  carmen_period_s: 1.0         # CARMEN logs with broken stamps: t = index x this, s

init_sigma:                    # initial spread around --init / --init-file (--init-sigma overrides)
  x_m: 0.1
  y_m: 0.1
  yaw_rad: 0.05
