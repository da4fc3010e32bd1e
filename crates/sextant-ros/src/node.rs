//! The DDS side: a ROS 2 participant and node (`ros2-client` on RustDDS), the topics
//! with the QoS that ROS 2 tools expect, the two services, and the threads: DDS
//! callbacks on a local executor push into the [`Inbox`]; one worker thread owns the
//! localizer and the publishers.
//!
//! QoS: scans best-effort (a reliable reader never matches a best-effort sensor
//! publisher), keep-last 5; odometry reliable, keep-last 50; /tf reliable keep-last 100;
//! /tf_static and /map reliable + transient-local; /amcl_pose reliable +
//! transient-local keep-last 1 (a late RViz sees the last pose); the other outputs
//! reliable, volatile.

use crate::NodeConfig;
use crate::msgs::{
    EmptyMsg, LaserScanMsg, OccupancyGridMsg, OdometryMsg, PoseArray, PoseWithCovarianceStamped,
    TfMessage,
};
use crate::worker::{Inbox, Input, Outputs, Worker};
use futures::StreamExt;
use ros2_client::dds::rustdds;
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{
    Context, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, QosProfile,
    ServiceMapping, ServiceTypeName,
};
use sextant::OccupancyGrid;
use std::net::{IpAddr, Ipv4Addr};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Errors of the node.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RosError {
    /// The DDS participant, a topic or an endpoint could not be made.
    #[error("dds: {0}")]
    Dds(String),
    /// A topic or service name is not a valid ROS 2 name.
    #[error("bad name `{name}`: {reason}")]
    Name {
        /// The name.
        name: String,
        /// Why.
        reason: String,
    },
    /// An environment variable has an unusable value.
    #[error("environment variable {var}=`{value}`: {reason}")]
    Env {
        /// The variable.
        var: &'static str,
        /// Its value.
        value: String,
        /// Why.
        reason: &'static str,
    },
}

/// How requests and replies of services are laid out on DDS (the rmw differ).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ServiceKind {
    /// rmw_cyclonedds_cpp: a request header (client GUID half, sequence) in the payload.
    Cyclone,
    /// rmw_fastrtps_cpp / rmw_connextdds: the DDS-RPC "enhanced" mapping.
    Enhanced,
}

/// Discovery settings, from ROS 2's environment variables.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Discovery {
    /// The DDS domain (`ROS_DOMAIN_ID`, default 0).
    pub domain_id: u16,
    /// Restrict the participant to 127.0.0.1 (`ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`
    /// on Jazzy and later, `ROS_LOCALHOST_ONLY=1` on Humble).
    pub localhost_only: bool,
    /// Service layout (`RMW_IMPLEMENTATION`: Cyclone when it names cyclonedds, else the
    /// enhanced mapping of Fast DDS, ROS 2's default rmw).
    pub services: ServiceKind,
}

impl Discovery {
    /// Reads the variables through `var` (e.g. `|k| std::env::var(k).ok()`).
    pub fn from_env(var: impl Fn(&str) -> Option<String>) -> Result<Self, RosError> {
        let domain_id = match var("ROS_DOMAIN_ID").filter(|v| !v.trim().is_empty()) {
            None => 0,
            Some(v) => match v.trim().parse::<u16>() {
                Ok(d) if d <= 232 => d,
                _ => {
                    return Err(RosError::Env {
                        var: "ROS_DOMAIN_ID",
                        value: v,
                        reason: "expected an integer 0..=232",
                    });
                }
            },
        };
        let range = var("ROS_AUTOMATIC_DISCOVERY_RANGE").map(|v| v.trim().to_ascii_uppercase());
        let localhost_only = match range.as_deref() {
            Some("LOCALHOST") => true,
            Some("SUBNET") | Some("SYSTEM_DEFAULT") | Some("OFF") => false,
            Some("") | None => var("ROS_LOCALHOST_ONLY").is_some_and(|v| v.trim() == "1"),
            Some(_) => {
                return Err(RosError::Env {
                    var: "ROS_AUTOMATIC_DISCOVERY_RANGE",
                    value: range.unwrap_or_default(),
                    reason: "expected LOCALHOST, SUBNET, OFF or SYSTEM_DEFAULT",
                });
            }
        };
        let services = if var("RMW_IMPLEMENTATION").is_some_and(|v| v.contains("cyclonedds")) {
            ServiceKind::Cyclone
        } else {
            ServiceKind::Enhanced
        };
        Ok(Self {
            domain_id,
            localhost_only,
            services,
        })
    }
}

fn dds<E: std::fmt::Debug>(what: &str) -> impl Fn(E) -> RosError + '_ {
    move |e| RosError::Dds(format!("{what}: {e:?}"))
}

/// A ROS name from a topic string: absolute (`/a/b`) or relative to `/`.
fn ros_name(topic: &str) -> Result<Name, RosError> {
    let bad = |reason: String| RosError::Name {
        name: topic.to_string(),
        reason,
    };
    let trimmed = topic.trim_start_matches('/');
    let (ns, base) = match trimmed.rsplit_once('/') {
        Some((ns, base)) => (format!("/{ns}"), base),
        None => ("/".to_string(), trimmed),
    };
    Name::new(&ns, base).map_err(|e| bad(format!("{e:?}")))
}

struct DdsOutputs {
    pose: Publisher<PoseWithCovarianceStamped>,
    odom: Publisher<OdometryMsg>,
    cloud: Publisher<PoseArray>,
    tf: Publisher<TfMessage>,
    health: Publisher<String>,
    errors: u64,
}

impl DdsOutputs {
    fn count<T, E>(&mut self, r: Result<T, E>) {
        if r.is_err() {
            self.errors += 1;
        }
    }
}

impl Outputs for DdsOutputs {
    fn pose(&mut self, msg: &PoseWithCovarianceStamped) {
        let r = self.pose.publish(msg.clone());
        self.count(r);
    }
    fn odom(&mut self, msg: &OdometryMsg) {
        let r = self.odom.publish(msg.clone());
        self.count(r);
    }
    fn cloud(&mut self, msg: &PoseArray) {
        let r = self.cloud.publish(msg.clone());
        self.count(r);
    }
    fn tf(&mut self, msg: &TfMessage) {
        let r = self.tf.publish(msg.clone());
        self.count(r);
    }
    fn health(&mut self, json: &str) {
        let r = self.health.publish(json.to_string());
        self.count(r);
    }
    fn log(&mut self, line: &str) {
        eprintln!("[sextant] {line}");
    }
}

fn qos(reliable: bool, transient: bool, depth: usize) -> QosProfile {
    let q = QosProfile::subscription_default().history(History::KeepLast { depth });
    let q = if reliable {
        q.reliability_reliable(WhenFull::Wait(Duration::from_millis(20)))
    } else {
        q.reliability_best_effort()
    };
    if transient {
        q.durability(Durability::TransientLocal)
    } else {
        q
    }
}

/// Runs the node until `stop` is set (SIGINT / SIGTERM in the CLI). `grid` is the map
/// when given as a file; without it the node waits for /map. Prints a summary at exit.
pub fn run(
    config: NodeConfig,
    grid: Option<OccupancyGrid>,
    discovery: Discovery,
    stop: Arc<AtomicBool>,
) -> Result<(), RosError> {
    let mut builder = rustdds::DomainParticipantBuilder::new(discovery.domain_id);
    if discovery.localhost_only {
        builder = builder.with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)]);
    }
    let participant = builder.build().map_err(dds("participant"))?;
    let context = Context::from_domain_participant(participant).map_err(dds("context"))?;
    let mut node = context
        .new_node(
            NodeName::new("/", "amcl").map_err(dds("node name"))?,
            NodeOptions::new().enable_rosout(false),
        )
        .map_err(dds("node"))?;

    let t = &config.topics;
    let topic = |node: &mut Node, name: &str, pkg: &str, ty: &str, q: &QosProfile| {
        node.create_topic(&ros_name(name)?, MessageTypeName::new(pkg, ty), q)
            .map_err(dds(name))
    };
    // Inputs.
    let scan_q = qos(false, false, 5);
    let odom_q = qos(true, false, 50);
    let tf_q = qos(true, false, 100);
    let static_q = qos(true, true, 100);
    let init_q = qos(true, false, 10);
    let map_q = qos(true, true, 1);
    let scan_t = topic(&mut node, &t.scan, "sensor_msgs", "LaserScan", &scan_q)?;
    let odom_t = topic(&mut node, &t.odom, "nav_msgs", "Odometry", &odom_q)?;
    let tf_t = topic(&mut node, &t.tf, "tf2_msgs", "TFMessage", &tf_q)?;
    let static_t = topic(&mut node, &t.tf_static, "tf2_msgs", "TFMessage", &static_q)?;
    let init_t = topic(
        &mut node,
        &t.initial_pose,
        "geometry_msgs",
        "PoseWithCovarianceStamped",
        &init_q,
    )?;
    let scan_s = node
        .create_subscription::<LaserScanMsg>(&scan_t, Some(scan_q))
        .map_err(dds("scan subscription"))?;
    let odom_s = node
        .create_subscription::<OdometryMsg>(&odom_t, Some(odom_q))
        .map_err(dds("odom subscription"))?;
    let tf_s = node
        .create_subscription::<TfMessage>(&tf_t, Some(tf_q.clone()))
        .map_err(dds("tf subscription"))?;
    let static_s = node
        .create_subscription::<TfMessage>(&static_t, Some(static_q))
        .map_err(dds("tf_static subscription"))?;
    let init_s = node
        .create_subscription::<PoseWithCovarianceStamped>(&init_t, Some(init_q))
        .map_err(dds("initialpose subscription"))?;
    let map_s = if grid.is_none() {
        let map_t = topic(&mut node, &t.map, "nav_msgs", "OccupancyGrid", &map_q)?;
        Some(
            node.create_subscription::<OccupancyGridMsg>(&map_t, Some(map_q))
                .map_err(dds("map subscription"))?,
        )
    } else {
        None
    };
    // Outputs.
    let pose_q = qos(true, true, 1);
    let out_q = qos(true, false, 10);
    let cloud_q = qos(true, false, 2);
    let pose_t = topic(
        &mut node,
        &t.amcl_pose,
        "geometry_msgs",
        "PoseWithCovarianceStamped",
        &pose_q,
    )?;
    let pose_odom_t = topic(&mut node, &t.pose_odom, "nav_msgs", "Odometry", &out_q)?;
    let cloud_t = topic(
        &mut node,
        &t.particle_cloud,
        "geometry_msgs",
        "PoseArray",
        &cloud_q,
    )?;
    let health_t = topic(&mut node, &t.health, "std_msgs", "String", &out_q)?;
    let outputs = DdsOutputs {
        pose: node
            .create_publisher(&pose_t, Some(pose_q))
            .map_err(dds("amcl_pose publisher"))?,
        odom: node
            .create_publisher(&pose_odom_t, Some(out_q.clone()))
            .map_err(dds("odometry publisher"))?,
        cloud: node
            .create_publisher(&cloud_t, Some(cloud_q))
            .map_err(dds("particle cloud publisher"))?,
        tf: node
            .create_publisher(&tf_t, Some(tf_q))
            .map_err(dds("tf publisher"))?,
        health: node
            .create_publisher(&health_t, Some(out_q))
            .map_err(dds("health publisher"))?,
        errors: 0,
    };
    // Services, as nav2_amcl names them.
    let mapping = match discovery.services {
        ServiceKind::Cyclone => ServiceMapping::Cyclone,
        ServiceKind::Enhanced => ServiceMapping::Enhanced,
    };
    let srv_q = qos(true, false, 10);
    let server = |node: &mut Node, name: &str| {
        node.create_server::<EmptyMsg, EmptyMsg>(
            mapping,
            &ros_name(name)?,
            &ServiceTypeName::new("std_srvs", "Empty"),
            srv_q.clone(),
            srv_q.clone(),
        )
        .map_err(dds(name))
    };
    let global_srv = server(&mut node, "/reinitialize_global_localization")?;
    let nomotion_srv = server(&mut node, "/request_nomotion_update")?;

    eprintln!(
        "[sextant] node /amcl on ROS_DOMAIN_ID {}{}; scans on {}, odometry on {}, map {}",
        discovery.domain_id,
        if discovery.localhost_only {
            " (localhost only)"
        } else {
            ""
        },
        t.scan,
        t.odom,
        if grid.is_some() {
            "from the file".to_string()
        } else {
            format!("from {}", t.map)
        }
    );

    let inbox = Arc::new(Inbox::new(config.scan_queue));
    let worker_inbox = inbox.clone();
    let worker = std::thread::Builder::new()
        .name("sextant-worker".into())
        .spawn(move || {
            let mut w = Worker::new(config, grid, outputs);
            w.run(&worker_inbox);
            let line = format!("exit: {}", w.summary());
            eprintln!("[sextant] {line}");
            let errors = w.outputs().errors;
            if errors > 0 {
                eprintln!("[sextant] {errors} publications failed");
            }
        })
        .map_err(|e| RosError::Dds(format!("worker thread: {e}")))?;

    let ex = smol::LocalExecutor::new();
    let spinner = node.spinner().map_err(dds("spinner"))?;
    ex.spawn(async move {
        let _ = spinner.spin().await;
    })
    .detach();
    {
        let inbox = inbox.clone();
        ex.spawn(async move {
            let mut s = std::pin::pin!(scan_s.async_stream());
            while let Some(r) = s.next().await {
                if let Ok((m, _)) = r {
                    inbox.push(Input::Scan(m, Instant::now()));
                }
            }
        })
        .detach();
    }
    {
        let inbox = inbox.clone();
        ex.spawn(async move {
            let mut s = std::pin::pin!(odom_s.async_stream());
            while let Some(r) = s.next().await {
                if let Ok((m, _)) = r {
                    inbox.push(Input::Odom(Box::new(m)));
                }
            }
        })
        .detach();
    }
    for (sub, is_static) in [(tf_s, false), (static_s, true)] {
        let inbox = inbox.clone();
        ex.spawn(async move {
            let mut s = std::pin::pin!(sub.async_stream());
            while let Some(r) = s.next().await {
                if let Ok((m, _)) = r {
                    inbox.push(Input::Tf(m.transforms, is_static));
                }
            }
        })
        .detach();
    }
    {
        let inbox = inbox.clone();
        ex.spawn(async move {
            let mut s = std::pin::pin!(init_s.async_stream());
            while let Some(r) = s.next().await {
                if let Ok((m, _)) = r {
                    inbox.push(Input::InitialPose(Box::new(m)));
                }
            }
        })
        .detach();
    }
    if let Some(map_s) = map_s {
        let inbox = inbox.clone();
        ex.spawn(async move {
            let mut s = std::pin::pin!(map_s.async_stream());
            while let Some(r) = s.next().await {
                if let Ok((m, _)) = r {
                    inbox.push(Input::Map(Box::new(m)));
                }
            }
        })
        .detach();
    }
    for (srv, input) in [
        (global_srv, Input::GlobalLocalization),
        (nomotion_srv, Input::NoMotionUpdate),
    ] {
        let inbox = inbox.clone();
        ex.spawn(async move {
            loop {
                match srv.async_receive_request().await {
                    Ok((id, _req)) => {
                        inbox.push(input.clone());
                        let _ = srv.async_send_response(id, EmptyMsg::default()).await;
                    }
                    Err(_) => {
                        smol::Timer::after(Duration::from_millis(10)).await;
                    }
                }
            }
        })
        .detach();
    }
    smol::block_on(ex.run(async {
        while !stop.load(Ordering::Relaxed) {
            smol::Timer::after(Duration::from_millis(50)).await;
        }
    }));
    inbox.push(Input::Shutdown);
    let _ = worker.join();
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env(pairs: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
        let pairs: Vec<(String, String)> = pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        move |k| pairs.iter().find(|(n, _)| n == k).map(|(_, v)| v.clone())
    }

    #[test]
    fn discovery_follows_ros_environment_variables() {
        let d = Discovery::from_env(env(&[])).unwrap();
        assert_eq!((d.domain_id, d.localhost_only), (0, false));
        assert_eq!(d.services, ServiceKind::Enhanced);
        let d = Discovery::from_env(env(&[
            ("ROS_DOMAIN_ID", "42"),
            ("ROS_AUTOMATIC_DISCOVERY_RANGE", "localhost"),
            ("RMW_IMPLEMENTATION", "rmw_cyclonedds_cpp"),
        ]))
        .unwrap();
        assert_eq!((d.domain_id, d.localhost_only), (42, true));
        assert_eq!(d.services, ServiceKind::Cyclone);
        // Humble's variable; Jazzy's takes precedence when both are set.
        assert!(
            Discovery::from_env(env(&[("ROS_LOCALHOST_ONLY", "1")]))
                .unwrap()
                .localhost_only
        );
        assert!(
            !Discovery::from_env(env(&[
                ("ROS_LOCALHOST_ONLY", "1"),
                ("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET")
            ]))
            .unwrap()
            .localhost_only
        );
        for (k, v) in [
            ("ROS_DOMAIN_ID", "300"),
            ("ROS_DOMAIN_ID", "x"),
            ("ROS_AUTOMATIC_DISCOVERY_RANGE", "LAN"),
        ] {
            let e = Discovery::from_env(env(&[(k, v)])).unwrap_err();
            assert!(e.to_string().contains(k), "{e}");
        }
    }

    #[test]
    fn topic_names_absolute_and_relative() {
        assert!(ros_name("/scan").is_ok());
        assert!(ros_name("scan").is_ok());
        assert!(ros_name("/pf/pose/odom").is_ok());
        assert!(ros_name("/sextant/health").is_ok());
        assert!(ros_name("/bad topic").is_err());
    }
}
