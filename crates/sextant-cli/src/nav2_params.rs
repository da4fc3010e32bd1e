//! nav2 amcl parameter files (`amcl: ros__parameters: …`), accepted as they are by
//! `sextant localize --config` and `sextant ros --config`.
//!
//! Each parameter whose meaning Sextant shares is mapped onto the localizer's config,
//! the recording's topics and frames, or the node's options; each other one is listed
//! as ignored, with the reason, and printed as a warning. Keys a file leaves out keep
//! Sextant's defaults, with two nav2 rules: a file that sets a motion parameter
//! (`robot_model_type`, `alpha1`–`alpha5`) gets nav2's motion model with nav2's defaults
//! for the rest, and a file that sets likelihood-field parameters without
//! `laser_model_type` gets the likelihood field (nav2's default model).
//!
//! Mapping (nav2 → Sextant):
//! - `max_particles`, `min_particles` → KLD-adaptive count between them (fixed count
//!   when equal); `filter.particles` starts at `max_particles`. `kld_err` → ε;
//!   `kld_z` (a standard-normal quantile) → 1 − δ = Φ(kld_z).
//! - `laser_max_beams` → beams per scan. `laser_max_range` (> 0) → model max range.
//! - `laser_model_type`: `beam` → the beam model with α_hit, α_short, α_max, α_rand =
//!   `z_hit`, `z_short`, `z_max`, `z_rand` and σ_hit = `sigma_hit` m;
//!   `likelihood_field` (and `likelihood_field_prob`, without its beam skipping) → the
//!   likelihood field with `z_hit`, `z_rand`, `sigma_hit`, `laser_likelihood_max_dist`.
//! - `recovery_alpha_slow`, `recovery_alpha_fast` → augmented MCL (off when both are 0,
//!   nav2's default).
//! - `robot_model_type` (`nav2_amcl::DifferentialMotionModel` / `OmniMotionModel`, or
//!   `differential` / `omnidirectional`) and `alpha1`–`alpha5` → nav2's odometry models.
//! - `base_frame_id`, `odom_frame_id`, `global_frame_id` → frames (a leading `/` is
//!   removed, with a warning); `scan_topic`, `map_topic` → topics.
//! - Node only: `transform_tolerance`, `tf_broadcast`, `set_initial_pose` +
//!   `initial_pose.{x, y, yaw}`.

use crate::config::{ConfigFile, Settings};
use serde_json::Value;
use sextant::Pose2;
use sextant::filter::KldConfig;
use sextant::localizer::{RecoveryConfig, SensorModel};
use sextant::models::{BeamModelParams, LikelihoodFieldParams, MotionModel, OdomAlphas};

/// The node's options that a nav2 file sets (unset: the node's defaults).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Nav2Node {
    /// `transform_tolerance`, s.
    pub transform_tolerance_s: Option<f64>,
    /// `tf_broadcast`.
    pub tf_broadcast: Option<bool>,
    /// `set_initial_pose: true` with `initial_pose.{x, y, yaw}`.
    pub initial_pose: Option<Pose2>,
    /// `map_topic`.
    pub map_topic: Option<String>,
}

/// A nav2 file, mapped.
#[derive(Debug, Clone)]
pub struct Nav2Config {
    /// The localizer, topics, frames.
    pub settings: Settings,
    /// The node's options.
    pub node: Nav2Node,
    /// `name: reason` for each parameter not used.
    pub ignored: Vec<String>,
}

/// The parameters of the first node in the file that has `ros__parameters`, or `None`
/// when the text is not a nav2 parameter file.
fn ros_parameters(doc: &Value) -> Option<&serde_json::Map<String, Value>> {
    doc.as_object()?
        .values()
        .find_map(|v| v.get("ros__parameters")?.as_object())
}

/// True when `text` is a ROS 2 parameter file (a top-level node with `ros__parameters`),
/// or names `ros__parameters` but does not read as plain data (a `.nan`, which JSON
/// values cannot hold): [`parse`] then says why, instead of the Sextant config reader
/// calling the node name an unknown key.
pub fn is_nav2(text: &str) -> bool {
    match serde_saphyr::from_str::<Value>(text) {
        Ok(doc) => ros_parameters(&doc).is_some(),
        Err(_) => text.contains("ros__parameters"),
    }
}

/// Φ(z), the standard normal CDF (Abramowitz & Stegun 7.1.26 for erf; |error| < 1.5e-7).
fn normal_cdf(z: f64) -> f64 {
    let x = z.abs() / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.327_591_1 * x);
    let poly = t
        * (0.254_829_592
            + t * (-0.284_496_736
                + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    let erf = 1.0 - poly * (-x * x).exp();
    if z >= 0.0 {
        0.5 * (1.0 + erf)
    } else {
        0.5 * (1.0 - erf)
    }
}

fn topic(name: &str) -> String {
    if name.starts_with('/') {
        name.to_string()
    } else {
        format!("/{name}")
    }
}

/// Parses a nav2 parameter file.
pub fn parse(text: &str) -> Result<Nav2Config, String> {
    let doc: Value = serde_saphyr::from_str(text).map_err(|e| e.to_string())?;
    let params = ros_parameters(&doc).ok_or("no `<node>: ros__parameters:` mapping")?;
    let mut settings = ConfigFile::default()
        .settings()
        .map_err(|e| e.to_string())?;
    let mut node = Nav2Node::default();
    let mut ignored = Vec::new();
    let l = &mut settings.localizer;

    let num = |k: &str| -> Result<Option<f64>, String> {
        match params.get(k) {
            None => Ok(None),
            Some(v) => v
                .as_f64()
                .filter(|x| x.is_finite())
                .map(Some)
                .ok_or_else(|| format!("nav2 parameter `{k}`: expected a number, got {v}")),
        }
    };
    let count = |k: &str| -> Result<Option<usize>, String> {
        match num(k)? {
            None => Ok(None),
            Some(x) if x >= 0.0 && x.fract() == 0.0 => Ok(Some(x as usize)),
            Some(x) => Err(format!("nav2 parameter `{k}`: expected a count, got {x}")),
        }
    };
    let string = |k: &str| -> Result<Option<String>, String> {
        match params.get(k) {
            None => Ok(None),
            Some(Value::String(s)) => Ok(Some(s.clone())),
            Some(v) => Err(format!("nav2 parameter `{k}`: expected a string, got {v}")),
        }
    };
    let boolean = |k: &str| -> Result<Option<bool>, String> {
        match params.get(k) {
            None => Ok(None),
            Some(Value::Bool(b)) => Ok(Some(*b)),
            Some(v) => Err(format!(
                "nav2 parameter `{k}`: expected true or false, got {v}"
            )),
        }
    };
    let frame = |k: &str, ignored: &mut Vec<String>| -> Result<Option<String>, String> {
        Ok(string(k)?.map(|f| {
            if f.starts_with('/') {
                ignored.push(format!(
                    "{k}: leading `/` removed from `{f}` (ROS 2 frame ids have none)"
                ));
            }
            f.trim_start_matches('/').to_string()
        }))
    };

    // Particle count and KLD.
    let max_p = count("max_particles")?;
    let min_p = count("min_particles")?;
    if max_p == Some(0) {
        return Err("nav2 parameter `max_particles`: must be at least 1".into());
    }
    if max_p.is_some() || min_p.is_some() {
        let max_p = max_p.unwrap_or(2000).max(1);
        let min_p = min_p.unwrap_or(500).clamp(1, max_p);
        l.filter.particles = max_p;
        l.kld = (min_p < max_p).then(|| KldConfig {
            min_particles: min_p,
            max_particles: max_p,
            ..l.kld.unwrap_or_default()
        });
    }
    if let Some(e) = num("kld_err")? {
        match &mut l.kld {
            Some(k) => k.epsilon = e,
            None => {
                ignored.push("kld_err: fixed particle count (min_particles = max_particles)".into())
            }
        }
    }
    if let Some(z) = num("kld_z")? {
        match &mut l.kld {
            Some(k) => k.quantile_p = normal_cdf(z),
            None => {
                ignored.push("kld_z: fixed particle count (min_particles = max_particles)".into())
            }
        }
    }
    if let Some(b) = count("laser_max_beams")? {
        l.filter.beams = b.max(1);
    }
    if let Some(r) = num("laser_max_range")?
        && r > 0.0
    {
        l.max_range_m = r;
    }
    if let Some(r) = num("laser_min_range")?
        && r > 0.0
    {
        ignored.push(format!(
            "laser_min_range: {r} (the scan's own range_min is used)"
        ));
    }

    // Sensor model.
    let z_hit = num("z_hit")?;
    let z_short = num("z_short")?;
    let z_max = num("z_max")?;
    let z_rand = num("z_rand")?;
    let sigma_hit = num("sigma_hit")?;
    let max_dist = num("laser_likelihood_max_dist")?;
    let lf_given = z_hit.is_some() || z_rand.is_some() || sigma_hit.is_some() || max_dist.is_some();
    let model = string("laser_model_type")?.or_else(|| lf_given.then(|| "likelihood_field".into()));
    match model.as_deref() {
        None => {}
        Some("beam") => {
            let d = BeamModelParams::default();
            l.beam = BeamModelParams {
                alpha_hit: z_hit.unwrap_or(0.5),
                alpha_short: z_short.unwrap_or(0.05),
                alpha_max: z_max.unwrap_or(0.05),
                alpha_rand: z_rand.unwrap_or(0.5),
                ..d
            };
            l.sigma_hit_m = Some(sigma_hit.unwrap_or(0.2));
            l.sensor = SensorModel::Beam;
            if max_dist.is_some() {
                ignored.push(
                    "laser_likelihood_max_dist: not used by the beam model (as in nav2)".into(),
                );
            }
        }
        Some(m @ ("likelihood_field" | "likelihood_field_prob")) => {
            let d = LikelihoodFieldParams::default();
            l.sensor = SensorModel::LikelihoodField(LikelihoodFieldParams {
                z_hit: z_hit.unwrap_or(d.z_hit),
                z_rand: z_rand.unwrap_or(d.z_rand),
                sigma_hit_m: sigma_hit.unwrap_or(d.sigma_hit_m),
                max_dist_m: max_dist.unwrap_or(d.max_dist_m),
                ..d
            });
            if m == "likelihood_field_prob" {
                ignored.push(
                    "laser_model_type: likelihood_field_prob is run as likelihood_field (no beam skipping)"
                        .into(),
                );
            }
        }
        Some(other) => {
            return Err(format!(
                "nav2 parameter `laser_model_type`: unknown model `{other}` (beam, likelihood_field, likelihood_field_prob)"
            ));
        }
    }
    if model.as_deref() != Some("beam") {
        for (k, v) in [("z_short", z_short), ("z_max", z_max)] {
            if v.is_some() {
                ignored.push(format!("{k}: used by the beam model only (as in nav2)"));
            }
        }
    }
    if num("lambda_short")?.is_some() {
        ignored.push(
            "lambda_short: Sextant's beam model has its own short-reading part (the seed's)".into(),
        );
    }

    // Recovery.
    let slow = num("recovery_alpha_slow")?;
    let fast = num("recovery_alpha_fast")?;
    if slow.is_some() || fast.is_some() {
        let (slow, fast) = (slow.unwrap_or(0.0), fast.unwrap_or(0.0));
        l.recovery = (slow > 0.0 && fast > 0.0).then(|| RecoveryConfig {
            alpha_slow: slow,
            alpha_fast: fast,
            ..RecoveryConfig::default()
        });
    }

    // Motion model.
    let alphas: Vec<Option<f64>> = ["alpha1", "alpha2", "alpha3", "alpha4", "alpha5"]
        .iter()
        .map(|k| num(k))
        .collect::<Result<_, _>>()?;
    let robot = string("robot_model_type")?;
    if robot.is_some() || alphas.iter().any(Option::is_some) {
        let d = OdomAlphas::nav2();
        let a = OdomAlphas {
            alpha1: alphas[0].unwrap_or(d.alpha1),
            alpha2: alphas[1].unwrap_or(d.alpha2),
            alpha3: alphas[2].unwrap_or(d.alpha3),
            alpha4: alphas[3].unwrap_or(d.alpha4),
            alpha5: alphas[4].unwrap_or(d.alpha5),
        };
        let name = robot
            .as_deref()
            .unwrap_or("nav2_amcl::DifferentialMotionModel");
        let short = name
            .rsplit("::")
            .next()
            .unwrap_or(name)
            .to_ascii_lowercase();
        l.motion = match short.as_str() {
            "differentialmotionmodel" | "differential" => MotionModel::Differential(a),
            "omnimotionmodel" | "omnidirectional" | "omni" => MotionModel::Omni(a),
            _ => {
                return Err(format!(
                    "nav2 parameter `robot_model_type`: unknown model `{name}` \
                     (nav2_amcl::DifferentialMotionModel, nav2_amcl::OmniMotionModel)"
                ));
            }
        };
        if matches!(l.motion, MotionModel::Differential(_)) && alphas[4].is_some() {
            ignored.push("alpha5: used by the omni model only (as in nav2)".into());
        }
    }

    // Frames and topics.
    if let Some(f) = frame("base_frame_id", &mut ignored)? {
        settings.source.base_frame = f;
    }
    if let Some(f) = frame("odom_frame_id", &mut ignored)? {
        settings.source.odom_frame = f;
    }
    if let Some(f) = frame("global_frame_id", &mut ignored)? {
        settings.source.map_frame = f;
    }
    if let Some(t) = string("scan_topic")? {
        settings.source.scan_topic = topic(&t);
    }
    if let Some(t) = string("map_topic")? {
        node.map_topic = Some(topic(&t));
    }

    // Node options.
    node.transform_tolerance_s = num("transform_tolerance")?;
    node.tf_broadcast = boolean("tf_broadcast")?;
    if boolean("set_initial_pose")? == Some(true) {
        let p = params.get("initial_pose");
        let get = |k: &str| -> Result<f64, String> {
            match p.and_then(|p| p.get(k)) {
                None => Ok(0.0),
                Some(v) => v.as_f64().filter(|x| x.is_finite()).ok_or_else(|| {
                    format!("nav2 parameter `initial_pose.{k}`: expected a number, got {v}")
                }),
            }
        };
        node.initial_pose = Some(Pose2::new(get("x")?, get("y")?, get("yaw")?));
    }

    // Everything else.
    const MAPPED: &[&str] = &[
        "max_particles",
        "min_particles",
        "kld_err",
        "kld_z",
        "laser_max_beams",
        "laser_max_range",
        "laser_min_range",
        "laser_model_type",
        "z_hit",
        "z_short",
        "z_max",
        "z_rand",
        "sigma_hit",
        "lambda_short",
        "laser_likelihood_max_dist",
        "recovery_alpha_slow",
        "recovery_alpha_fast",
        "robot_model_type",
        "alpha1",
        "alpha2",
        "alpha3",
        "alpha4",
        "alpha5",
        "base_frame_id",
        "odom_frame_id",
        "global_frame_id",
        "scan_topic",
        "map_topic",
        "transform_tolerance",
        "tf_broadcast",
        "set_initial_pose",
        "initial_pose",
    ];
    let reason = |k: &str| match k {
        "update_min_d" | "update_min_a" => {
            "Sextant's own motion gate applies (filter.update_min_m 0.002 m, update_min_deg 0.1°: only a robot standing still waits)"
        }
        "resample_interval" => "resampling follows the effective sample size (ESS < 0.5 N)",
        "pf_err" | "pf_z" => "ROS 1 names; use kld_err / kld_z",
        "do_beamskip"
        | "beam_skip_distance"
        | "beam_skip_error_threshold"
        | "beam_skip_threshold" => "beam skipping is not used by the node's sensor models",
        "save_pose_rate" | "always_reset_initial_pose" | "first_map_only" => {
            "not implemented by the Sextant node"
        }
        "use_sim_time" => "the node uses message stamps only, never a clock",
        "bond_timeout" | "introspection_mode" | "service_introspection_mode" => {
            "nav2 lifecycle / introspection option"
        }
        _ => "not a parameter Sextant shares",
    };
    let mut others: Vec<&String> = params
        .keys()
        .filter(|k| !MAPPED.contains(&k.as_str()))
        .collect();
    others.sort();
    for k in others {
        ignored.push(format!("{k}: {}", reason(k)));
    }
    Ok(Nav2Config {
        settings,
        node,
        ignored,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const NAV2_DEFAULTS: &str = "amcl:
  ros__parameters:
    alpha1: 0.2
    alpha2: 0.2
    alpha3: 0.2
    alpha4: 0.2
    alpha5: 0.2
    base_frame_id: \"base_footprint\"
    beam_skip_distance: 0.5
    beam_skip_error_threshold: 0.9
    beam_skip_threshold: 0.3
    do_beamskip: false
    global_frame_id: \"map\"
    lambda_short: 0.1
    laser_likelihood_max_dist: 2.0
    laser_max_range: 100.0
    laser_min_range: -1.0
    laser_model_type: \"likelihood_field\"
    max_beams: 60
    max_particles: 2000
    min_particles: 500
    odom_frame_id: \"odom\"
    pf_err: 0.05
    pf_z: 0.99
    recovery_alpha_fast: 0.0
    recovery_alpha_slow: 0.0
    resample_interval: 1
    robot_model_type: \"nav2_amcl::DifferentialMotionModel\"
    save_pose_rate: 0.5
    sigma_hit: 0.2
    tf_broadcast: true
    transform_tolerance: 1.0
    update_min_a: 0.2
    update_min_d: 0.25
    z_hit: 0.5
    z_max: 0.05
    z_rand: 0.5
    z_short: 0.05
    scan_topic: scan
    set_initial_pose: true
    initial_pose: {x: 1.5, y: -2.0, z: 0.0, yaw: 0.75}
";

    #[test]
    fn nav2_example_file_maps_by_hand() {
        assert!(is_nav2(NAV2_DEFAULTS));
        let c = parse(NAV2_DEFAULTS).unwrap();
        let l = &c.settings.localizer;
        assert_eq!(l.filter.particles, 2000);
        let k = l.kld.unwrap();
        assert_eq!((k.min_particles, k.max_particles), (500, 2000));
        assert_eq!(l.max_range_m, 100.0);
        assert_eq!(
            l.sensor,
            SensorModel::LikelihoodField(LikelihoodFieldParams {
                z_hit: 0.5,
                z_rand: 0.5,
                sigma_hit_m: 0.2,
                max_dist_m: 2.0,
                ..LikelihoodFieldParams::default()
            })
        );
        assert_eq!(l.recovery, None, "both recovery alphas 0 = off, as in nav2");
        assert_eq!(l.motion, MotionModel::Differential(OdomAlphas::nav2()));
        assert_eq!(c.settings.source.base_frame, "base_footprint");
        assert_eq!(c.settings.source.scan_topic, "/scan");
        assert_eq!(c.node.transform_tolerance_s, Some(1.0));
        assert_eq!(c.node.tf_broadcast, Some(true));
        assert_eq!(c.node.initial_pose, Some(Pose2::new(1.5, -2.0, 0.75)));
        // The ignored ones, each named once with a reason.
        let names: Vec<&str> = c
            .ignored
            .iter()
            .map(|s| s.split(':').next().unwrap())
            .collect();
        for k in [
            "update_min_d",
            "update_min_a",
            "resample_interval",
            "save_pose_rate",
            "do_beamskip",
            "max_beams",
            "pf_err",
            "pf_z",
            "z_short",
            "z_max",
            "lambda_short",
            "alpha5",
        ] {
            assert_eq!(
                names.iter().filter(|n| **n == k).count(),
                1,
                "{k}: {:?}",
                c.ignored
            );
        }
        for k in [
            "alpha1",
            "max_particles",
            "sigma_hit",
            "transform_tolerance",
            "laser_min_range",
        ] {
            assert!(!names.contains(&k), "{k} is mapped: {:?}", c.ignored);
        }
    }

    #[test]
    fn beam_model_and_kld_z() {
        let c = parse(
            "amcl:\n  ros__parameters:\n    laser_model_type: beam\n    z_hit: 0.8\n    z_short: 0.1\n    \
             z_max: 0.02\n    z_rand: 0.08\n    sigma_hit: 0.15\n    kld_z: 2.326\n    kld_err: 0.02\n    \
             min_particles: 300\n    max_particles: 3000\n    laser_max_beams: 90\n    \
             recovery_alpha_slow: 0.001\n    recovery_alpha_fast: 0.1\n    robot_model_type: omnidirectional\n    \
             alpha5: 0.3\n    global_frame_id: /map\n",
        )
        .unwrap();
        let l = &c.settings.localizer;
        assert_eq!(l.sensor, SensorModel::Beam);
        assert_eq!(
            (
                l.beam.alpha_hit,
                l.beam.alpha_short,
                l.beam.alpha_max,
                l.beam.alpha_rand
            ),
            (0.8, 0.1, 0.02, 0.08)
        );
        assert_eq!(l.sigma_hit_m, Some(0.15));
        let k = l.kld.unwrap();
        // Φ(2.326) = 0.98999 (tables).
        assert!((k.quantile_p - 0.98999).abs() < 1e-4, "{}", k.quantile_p);
        assert_eq!(
            (k.epsilon, k.min_particles, k.max_particles),
            (0.02, 300, 3000)
        );
        assert_eq!(l.filter.beams, 90);
        let r = l.recovery.unwrap();
        assert_eq!((r.alpha_slow, r.alpha_fast), (0.001, 0.1));
        assert_eq!(
            l.motion,
            MotionModel::Omni(OdomAlphas {
                alpha5: 0.3,
                ..OdomAlphas::nav2()
            })
        );
        assert_eq!(c.settings.source.map_frame, "map");
        assert!(
            c.ignored
                .iter()
                .any(|s| s.starts_with("global_frame_id: leading"))
        );
    }

    #[test]
    fn normal_cdf_values() {
        for (z, p) in [
            (0.0, 0.5),
            (1.0, 0.841_344_7),
            (-1.96, 0.024_997_9),
            (2.326, 0.989_992),
        ] {
            assert!((normal_cdf(z) - p).abs() < 2e-6, "{z}: {}", normal_cdf(z));
        }
    }

    #[test]
    fn empty_params_keep_the_defaults_and_bad_values_are_errors() {
        let c = parse("amcl:\n  ros__parameters: {}\n").unwrap();
        assert_eq!(c.settings.localizer, sextant::LocalizerConfig::default());
        assert!(c.ignored.is_empty());
        assert!(!is_nav2("filter:\n  particles: 10\n"));
        let e = parse("amcl:\n  ros__parameters:\n    max_particles: 0\n").unwrap_err();
        assert!(e.contains("max_particles"), "{e}");
        let nan = "amcl:\n  ros__parameters:\n    alpha1: .nan\n";
        assert!(is_nav2(nan));
        assert!(parse(nan).is_err());
        let e = parse("amcl:\n  ros__parameters:\n    max_particles: many\n").unwrap_err();
        assert!(e.contains("max_particles"), "{e}");
        let e = parse("amcl:\n  ros__parameters:\n    laser_model_type: sonar\n").unwrap_err();
        assert!(e.contains("sonar"), "{e}");
        let e = parse("amcl:\n  ros__parameters:\n    robot_model_type: tank\n").unwrap_err();
        assert!(e.contains("tank"), "{e}");
    }
}
