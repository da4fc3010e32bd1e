//! The node's logic without the DDS layer: messages in (in arrival order, from an
//! [`Inbox`]), the [`Localizer`] fed with them, and the answers out through an
//! [`Outputs`] sink. The DDS side (`crate::node`) only moves messages between topics
//! and this worker, so everything here is tested without a network.
//!
//! # What the worker keeps true
//! - It holds no algorithm: odometry and scans go to [`Localizer::push_odometry`] and
//!   [`Localizer::push_scan`] as they arrive, converted by the same rules as the bag
//!   reader. The localizer's results depend on stamps, not on the arrival order between
//!   the two streams, so the answers equal `sextant localize`'s on the same recording
//!   and seed, unless a scan was dropped (flood) or released by the odometry timeout
//!   (both counted and reported).
//! - Every output carries the stamp of the scan it answers; map→odom on /tf is stamped
//!   scan time + `transform_tolerance`. Message stamps are compared with each other,
//!   never with the wall clock; the wall clock only measures latency and bounds waits
//!   (for odometry, for the LiDAR transform) from the moment a message was received.
//! - A flood of scans drops the oldest waiting scans (counted): the inbox holds at most
//!   `scan_queue` unprocessed scans.

use crate::NodeConfig;
use crate::msgs::{
    Covariance6, Header, LaserScanMsg, OccupancyGridMsg, OdometryMsg, Pose, PoseArray,
    PoseWithCovariance, PoseWithCovarianceStamped, TfMessage, Transform, TransformStamped,
    TwistWithCovariance,
};
use crate::tf::TfTree;
use serde_json::json;
use sextant::localizer::{Localizer, ScanResult, arc_delta};
use sextant::{OccupancyGrid, Odometry, Pose2, Stamp};
use std::collections::VecDeque;
use std::sync::{Condvar, Mutex};
use std::time::{Duration, Instant};

/// One message or request, as received.
#[derive(Debug, Clone)]
pub enum Input {
    /// A scan and when it was received.
    Scan(LaserScanMsg, Instant),
    /// Odometry.
    Odom(Box<OdometryMsg>),
    /// Transforms; `true` for /tf_static.
    Tf(Vec<TransformStamped>, bool),
    /// /initialpose.
    InitialPose(Box<PoseWithCovarianceStamped>),
    /// The reinitialize_global_localization service.
    GlobalLocalization,
    /// The request_nomotion_update service.
    NoMotionUpdate,
    /// A map from /map.
    Map(Box<OccupancyGridMsg>),
    /// Stop the worker.
    Shutdown,
}

#[derive(Debug, Default)]
struct InboxState {
    items: VecDeque<Input>,
    scans: usize,
    dropped: u64,
    /// While the localizer is being built (once at start, and on a map swap), no scan is
    /// dropped: the backlog is a one-off, not a flood.
    holding: bool,
    /// Scans of that backlog still waiting: the queue may hold this many more than
    /// `scan_queue` until the worker has caught up.
    catch_up: usize,
}

/// The queue between the DDS callbacks and the worker: arrival order kept, at most
/// `scan_queue` scans waiting (the oldest one goes, counted).
#[derive(Debug)]
pub struct Inbox {
    state: Mutex<InboxState>,
    ready: Condvar,
    scan_queue: usize,
}

impl Inbox {
    /// An inbox holding at most `scan_queue` (≥ 1) waiting scans.
    pub fn new(scan_queue: usize) -> Self {
        Self {
            state: Mutex::new(InboxState::default()),
            ready: Condvar::new(),
            scan_queue: scan_queue.max(1),
        }
    }

    /// Queues an input.
    pub fn push(&self, input: Input) {
        let mut s = self.state.lock().unwrap_or_else(|p| p.into_inner());
        if matches!(input, Input::Scan(..)) {
            if !s.holding
                && s.scans >= self.scan_queue + s.catch_up
                && let Some(i) = s.items.iter().position(|x| matches!(x, Input::Scan(..)))
            {
                s.items.remove(i);
                s.scans -= 1;
                s.dropped += 1;
            }
            s.scans += 1;
        }
        s.items.push_back(input);
        self.ready.notify_one();
    }

    /// The next input, waiting at most `timeout`.
    pub fn next(&self, timeout: Duration) -> Option<Input> {
        let mut s = self.state.lock().unwrap_or_else(|p| p.into_inner());
        if s.items.is_empty() {
            s = self
                .ready
                .wait_timeout(s, timeout)
                .unwrap_or_else(|p| p.into_inner())
                .0;
        }
        let item = s.items.pop_front()?;
        if matches!(item, Input::Scan(..)) {
            s.scans -= 1;
            s.catch_up = s.catch_up.saturating_sub(1);
        }
        Some(item)
    }

    /// Holds (`true`) or releases the drop rule; on release, the scans waiting then are
    /// kept until processed.
    pub fn hold(&self, holding: bool) {
        let mut s = self.state.lock().unwrap_or_else(|p| p.into_inner());
        if s.holding && !holding {
            s.catch_up = s.scans;
        }
        s.holding = holding;
    }

    /// Scans dropped so far because newer ones arrived while they waited.
    pub fn dropped(&self) -> u64 {
        self.state.lock().unwrap_or_else(|p| p.into_inner()).dropped
    }
}

/// Where the worker's answers go (DDS publishers in the node, vectors in tests).
pub trait Outputs {
    /// /amcl_pose.
    fn pose(&mut self, msg: &PoseWithCovarianceStamped);
    /// The estimate as odometry (/pf/pose/odom).
    fn odom(&mut self, msg: &OdometryMsg);
    /// /particlecloud.
    fn cloud(&mut self, msg: &PoseArray);
    /// map→odom on /tf.
    fn tf(&mut self, msg: &TfMessage);
    /// /sextant/health (JSON text).
    fn health(&mut self, json: &str);
    /// A line for the operator (stderr in the node).
    fn log(&mut self, line: &str);
}

/// What the worker counted (reported in every health message and at exit).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WorkerCounters {
    /// Scans received.
    pub scans_received: u64,
    /// Scans answered with a pose.
    pub poses: u64,
    /// Scans dropped in a flood (newer scans arrived while they waited).
    pub dropped_scans: u64,
    /// Scans ignored because no initial pose was set yet.
    pub uninitialized_scans: u64,
    /// Scans dropped while waiting for the base→laser transform or a map.
    pub waiting_scans: u64,
    /// Scans released by the odometry timeout (extrapolated instead of interpolated).
    pub odometry_timeouts: u64,
    /// Odometry messages received (from /odom, or from /tf when /odom is silent).
    pub odometry: u64,
    /// Messages that could not be used (bad map, initial pose in another frame, …).
    pub rejected: u64,
    /// Maps applied.
    pub maps: u64,
    /// Scans received while the localizer was being built (kept out of the latency
    /// percentiles).
    pub warmup_scans: u64,
}

enum Start {
    Pose {
        pose: Pose2,
        sigma: [f64; 3],
        stamp: Option<Stamp>,
    },
    Global,
}

/// Most odometry messages kept for map→odom and for a map swap (about 10 s at 50 Hz).
const ODOM_HISTORY: usize = 512;
/// Most latencies kept for the percentiles.
const LATENCY_HISTORY: usize = 100_000;

/// The node's state and logic.
pub struct Worker<O: Outputs> {
    config: NodeConfig,
    out: O,
    grid: Option<OccupancyGrid>,
    loc: Option<Localizer>,
    mirrored: bool,
    laser_frame: Option<String>,
    tf: TfTree,
    odom_history: VecDeque<Odometry>,
    odom_from_topic: bool,
    last_tf_odom: Option<Odometry>,
    start: Option<Start>,
    receipts: VecDeque<(Stamp, Instant)>,
    waiting_since: Option<Instant>,
    last_scan_stamp: Option<Stamp>,
    last_estimate: Option<ScanResult>,
    counters: WorkerCounters,
    latencies_ms: Vec<f64>,
    mount_logged: bool,
    initialized: bool,
    cloud_due: bool,
    ready_at: Option<Instant>,
}

impl<O: Outputs> Worker<O> {
    /// A worker; `grid` is the map when given as a file (else it waits for /map).
    pub fn new(config: NodeConfig, grid: Option<OccupancyGrid>, out: O) -> Self {
        let start = match config.initial_pose {
            Some(pose) => Some(Start::Pose {
                pose,
                sigma: config.init_sigma,
                stamp: None,
            }),
            None => config.start_global.then_some(Start::Global),
        };
        Self {
            laser_frame: config.frames.laser.clone(),
            config,
            out,
            grid,
            loc: None,
            mirrored: false,
            tf: TfTree::default(),
            odom_history: VecDeque::new(),
            odom_from_topic: false,
            last_tf_odom: None,
            start,
            receipts: VecDeque::new(),
            waiting_since: None,
            last_scan_stamp: None,
            last_estimate: None,
            counters: WorkerCounters::default(),
            latencies_ms: Vec::new(),
            mount_logged: false,
            initialized: false,
            cloud_due: true,
            ready_at: None,
        }
    }

    /// The counters.
    pub fn counters(&self) -> WorkerCounters {
        self.counters
    }

    /// The localizer, once built (after the first scan with a known mounting).
    pub fn localizer(&self) -> Option<&Localizer> {
        self.loc.as_ref()
    }

    /// The sink.
    pub fn outputs(&self) -> &O {
        &self.out
    }

    /// The sink, taken out.
    pub fn into_outputs(self) -> O {
        self.out
    }

    /// Scan-to-pose latencies so far, ms (receipt of the scan to its pose published),
    /// without the scans that waited for the localizer's build.
    pub fn latencies_ms(&self) -> &[f64] {
        &self.latencies_ms
    }

    /// p50 and p99 of the latencies, ms.
    pub fn latency_percentiles(&self) -> Option<(f64, f64)> {
        if self.latencies_ms.is_empty() {
            return None;
        }
        let mut v = self.latencies_ms.clone();
        v.sort_by(f64::total_cmp);
        let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
        Some((at(0.5), at(0.99)))
    }

    /// Runs until [`Input::Shutdown`], reading `inbox`.
    pub fn run(&mut self, inbox: &Inbox) {
        let mut last_log = Instant::now();
        loop {
            let item = inbox.next(Duration::from_millis(10));
            self.counters.dropped_scans = inbox.dropped();
            match item {
                Some(Input::Shutdown) => break,
                Some(i) => {
                    // Handling this may build the localizer (seconds on a large map).
                    let building = self.loc.is_none() || matches!(i, Input::Map(_));
                    if building {
                        inbox.hold(true);
                    }
                    self.handle(i);
                    if building {
                        inbox.hold(false);
                    }
                }
                // Idle: every odometry message received so far has been fed, so a scan
                // still waiting for odometry has really waited since its receipt.
                None => self.poll_timeouts(Instant::now()),
            }
            if last_log.elapsed() >= Duration::from_secs(10) {
                last_log = Instant::now();
                let line = self.summary();
                self.out.log(&line);
            }
        }
        self.counters.dropped_scans = inbox.dropped();
    }

    /// One line of counts and latency percentiles.
    pub fn summary(&self) -> String {
        let c = &self.counters;
        let lat = self
            .latency_percentiles()
            .map_or("n/a".to_string(), |(a, b)| {
                format!("p50 {a:.2} ms, p99 {b:.2} ms")
            });
        format!(
            "scans {} received, {} poses, {} dropped (flood), {} before an initial pose, \
             {} waiting for tf/map, {} odometry timeouts; odometry {}; scan-to-pose latency {lat} \
             ({} scans received during the start-up build left out)",
            c.scans_received,
            c.poses,
            c.dropped_scans,
            c.uninitialized_scans,
            c.waiting_scans,
            c.odometry_timeouts,
            c.odometry,
            c.warmup_scans
        )
    }

    /// Handles one input.
    pub fn handle(&mut self, input: Input) {
        match input {
            Input::Scan(msg, received) => self.on_scan(msg, received),
            Input::Odom(msg) => {
                self.odom_from_topic = true;
                self.on_odometry(msg.to_core());
            }
            Input::Tf(transforms, _is_static) => self.on_tf(transforms),
            Input::InitialPose(msg) => self.on_initial_pose(msg),
            Input::GlobalLocalization => {
                let stamp = self.latest_stamp();
                match &mut self.loc {
                    Some(loc) => {
                        loc.initialize_global(stamp.unwrap_or(Stamp(0)));
                        self.initialized = true;
                        self.cloud_due = true;
                        self.out
                            .log("global localization: particles spread over the free space");
                    }
                    None => {
                        self.start = Some(Start::Global);
                        self.out
                            .log("global localization: starts with the first scan");
                    }
                }
            }
            Input::NoMotionUpdate => {
                // Standing still, scans wait for motion (`filter.update_min_m` while
                // tracking, `global.update_min_m` while global); the next scan is the
                // update asked for.
                if let Some(loc) = &mut self.loc {
                    loc.request_update();
                }
                self.out
                    .log("no-motion update: the next scan updates the filter");
            }
            Input::Map(msg) => self.on_map(&msg),
            Input::Shutdown => {}
        }
    }

    fn latest_stamp(&self) -> Option<Stamp> {
        let odom = self.odom_history.back().map(|o| o.stamp);
        match (self.last_scan_stamp, odom) {
            (Some(a), Some(b)) => Some(a.max(b)),
            (a, b) => a.or(b),
        }
    }

    fn on_odometry(&mut self, odom: Odometry) {
        self.counters.odometry += 1;
        if self
            .odom_history
            .back()
            .is_none_or(|l| odom.stamp > l.stamp)
        {
            self.odom_history.push_back(odom);
            while self.odom_history.len() > ODOM_HISTORY {
                self.odom_history.pop_front();
            }
        }
        if let Some(loc) = &mut self.loc {
            let results = loc.push_odometry(odom);
            self.publish(results);
        }
    }

    fn on_tf(&mut self, transforms: Vec<TransformStamped>) {
        let (odom_frame, base_frame, map_frame) = (
            self.config.frames.odom.clone(),
            self.config.frames.base.clone(),
            self.config.frames.map.clone(),
        );
        for t in transforms {
            let (parent, child) = (
                t.header.frame().to_string(),
                t.child_frame_id.trim_start_matches('/').to_string(),
            );
            if parent == odom_frame && child == base_frame {
                // odom→base_link from /tf stands in for /odom while /odom is silent.
                if !self.odom_from_topic {
                    self.on_tf_odometry(&t);
                }
                continue;
            }
            let touches = |f: &str| f == odom_frame || f == map_frame;
            if touches(&parent) || touches(&child) {
                continue;
            }
            self.tf.insert(&parent, &child, t.transform.to_io());
        }
    }

    fn on_tf_odometry(&mut self, t: &TransformStamped) {
        let Some(pose) = t.transform.to_io().to_pose2() else {
            self.counters.rejected += 1;
            return;
        };
        let stamp = t.header.stamp();
        let (speed_mps, yaw_rate_rps) = match self.last_tf_odom {
            Some(prev) if stamp > prev.stamp => {
                let dt = stamp.secs_since(prev.stamp);
                let d = prev.pose.between(pose);
                (d.x / dt, d.theta / dt)
            }
            Some(_) => return,
            None => (0.0, 0.0),
        };
        let odom = Odometry {
            stamp,
            pose,
            speed_mps,
            yaw_rate_rps,
        };
        self.last_tf_odom = Some(odom);
        self.on_odometry(odom);
    }

    fn on_initial_pose(&mut self, msg: Box<PoseWithCovarianceStamped>) {
        let frame = msg.header.frame();
        if !frame.is_empty() && frame != self.config.frames.map {
            self.counters.rejected += 1;
            let line = format!(
                "initial pose ignored: frame `{frame}`, expected `{}`",
                self.config.frames.map
            );
            self.out.log(&line);
            return;
        }
        let Some(pose) = msg.pose.pose.to_pose2() else {
            self.counters.rejected += 1;
            self.out.log("initial pose ignored: not a finite pose");
            return;
        };
        let sigma = msg.pose.covariance.planar_sigmas();
        // A zero stamp (a hand-typed message, a tool without a clock) means "now": the
        // newest data stamp (0 before any data, as a recording starting at t = 0 has it).
        let stamp = match msg.header.stamp.nanos() {
            0 => self.latest_stamp().unwrap_or(Stamp(0)),
            _ => msg.header.stamp(),
        };
        let line = format!(
            "initial pose ({:.3}, {:.3}, {:.3}) sigma ({:.3}, {:.3}, {:.3})",
            pose.x, pose.y, pose.theta, sigma[0], sigma[1], sigma[2]
        );
        self.out.log(&line);
        match self.loc.as_mut() {
            Some(loc) => {
                // As `sextant localize` does for /initialpose in a bag: scans up to the
                // pose's stamp are answered first.
                let results = loc.flush_until(stamp);
                self.publish(results);
                if let Some(loc) = self.loc.as_mut() {
                    loc.initialize(pose, sigma, stamp);
                    self.initialized = true;
                    self.cloud_due = true;
                }
            }
            None => {
                self.start = Some(Start::Pose {
                    pose,
                    sigma,
                    stamp: Some(stamp),
                })
            }
        }
    }

    fn on_map(&mut self, msg: &OccupancyGridMsg) {
        let grid = match msg.to_grid() {
            Ok(g) => g,
            Err(e) => {
                self.counters.rejected += 1;
                let line = format!("map ignored: {e}");
                self.out.log(&line);
                return;
            }
        };
        self.counters.maps += 1;
        let line = format!(
            "map {} x {} cells at {} m",
            grid.geometry().width(),
            grid.geometry().height(),
            grid.geometry().resolution_m()
        );
        self.out.log(&line);
        let previous = self.last_estimate;
        self.grid = Some(grid);
        if let Some(old) = self.loc.take() {
            // A new map: a new localizer on it, started at the current estimate with its
            // spread, and the recent odometry fed again (so the next scan predicts from it).
            let config = *old.config();
            if let Err(e) = self.build(config) {
                let line = format!("map swap failed, keeping the old map: {e}");
                self.out.log(&line);
                self.loc = Some(old);
                return;
            }
            if let (Some(r), Some(loc)) = (previous, self.loc.as_mut()) {
                let c = r.estimate.covariance;
                let sigma = [c[0][0], c[1][1], c[2][2]].map(|v| v.max(0.0).sqrt().max(0.05));
                loc.initialize(r.estimate.pose, sigma, r.stamp);
                for o in &self.odom_history {
                    loc.push_odometry(*o);
                }
            } else {
                self.initialized = false;
                self.start_localizer();
            }
        }
    }

    fn build(&mut self, mut config: sextant::LocalizerConfig) -> Result<(), String> {
        let grid = self.grid.as_ref().ok_or("no map")?;
        // The live node keeps nav2's uniform global start and no sensor resetting: the
        // scan-matching search (`sextant::global_search`) takes 0.2-1 s (seconds in a
        // debug build). The global start runs it inside one update; a sensor reset runs it
        // beside the filter but waits for its answer `apply_after_s` (0.25 s) after the
        // scan it searched, mostly before it is done on two cores. Either would stall the
        // worker and drop scans. Offline runs (`sextant localize`) use both. Without the
        // search there is no refinement either (`global.refine`, `global.track_refine`:
        // they score on its field, built on first use).
        config.global.search = None;
        config.global.reset = None;
        // ... and weighs its global phase with the likelihood field while the set is
        // large: ray casting 60 000 uniform particles takes about 0.3 s a scan, far past
        // a 40 Hz scan's period (the field: a lookup per beam). Below
        // `global.ray_cast_below` particles the tracking sensor takes over. The field
        // stays on the tracking beam count (a denser fan over 60 000 particles costs
        // about 50 ms a scan); the squash keeps its strength per beam.
        if config.global.likelihood_field.is_none() {
            config.global.likelihood_field =
                Some(sextant::models::LikelihoodFieldParams::default());
        }
        let tracking_beams = config.filter.beams.max(1);
        if let Some(k) = config.global.beams.filter(|&k| k > tracking_beams) {
            config.global.squash *= k as f64 / tracking_beams as f64;
            config.global.beams = Some(tracking_beams);
        }
        let mut loc = Localizer::new(grid, config, self.config.seed).map_err(|e| e.to_string())?;
        let epoch = Instant::now();
        loc.set_clock(Box::new(move || epoch.elapsed().as_nanos() as u64));
        self.loc = Some(loc);
        self.ready_at = Some(Instant::now());
        Ok(())
    }

    /// Initialises a fresh localizer from the pending start and feeds it the odometry
    /// heard so far.
    fn start_localizer(&mut self) {
        let first_odom = self.odom_history.front().map(|o| o.stamp);
        let Some(loc) = self.loc.as_mut() else {
            return;
        };
        match self.start.take() {
            Some(Start::Pose { pose, sigma, stamp }) => {
                let stamp = stamp.or(first_odom).unwrap_or(Stamp(0));
                loc.initialize(pose, sigma, stamp);
                self.initialized = true;
            }
            Some(Start::Global) => {
                loc.initialize_global(first_odom.unwrap_or(Stamp(0)));
                self.initialized = true;
            }
            None => {}
        }
        for o in &self.odom_history {
            loc.push_odometry(*o);
        }
    }

    fn on_scan(&mut self, msg: LaserScanMsg, received: Instant) {
        self.counters.scans_received += 1;
        if self.loc.is_none() {
            if self.grid.is_none() {
                self.counters.waiting_scans += 1;
                self.wait_note(received, "no map yet (give --map or publish /map)");
                return;
            }
            let laser = self.laser_frame.clone().unwrap_or_else(|| {
                let f = msg.header.frame();
                if f.is_empty() {
                    "laser".into()
                } else {
                    f.to_string()
                }
            });
            let base = self.config.frames.base.clone();
            let (base_from_laser, mirrored, how) = match self.config.base_from_laser {
                Some(p) => (p, false, "from the config".to_string()),
                None => match self.tf.chain(&base, &laser) {
                    Some(c) => (
                        c.base_from_frame,
                        c.mirrored,
                        format!("tf {}", c.frames.join(" -> ")),
                    ),
                    None => {
                        self.counters.waiting_scans += 1;
                        let what =
                            format!("no transform {base} -> {laser} on /tf_static or /tf yet");
                        self.wait_note(received, &what);
                        return;
                    }
                },
            };
            let mut config = self.config.localizer;
            config.base_from_laser = base_from_laser;
            if let Err(e) = self.build(config) {
                self.counters.rejected += 1;
                let line = format!("cannot start the localizer: {e}");
                self.out.log(&line);
                return;
            }
            self.mirrored = mirrored;
            self.laser_frame = Some(laser.clone());
            if !self.mount_logged {
                self.mount_logged = true;
                let line = format!(
                    "laser `{laser}` at base_from_laser = ({:.4}, {:.4}, {:.4}) ({how}){}",
                    base_from_laser.x,
                    base_from_laser.y,
                    base_from_laser.theta,
                    if mirrored { ", mirrored" } else { "" }
                );
                self.out.log(&line);
            }
            self.waiting_since = None;
            self.start_localizer();
        }
        if !self.initialized {
            self.counters.uninitialized_scans += 1;
            if self.counters.uninitialized_scans == 1 {
                self.out.log(
                    "waiting for an initial pose (/initialpose) or the global localization service",
                );
            }
            return;
        }
        let scan = msg.to_core(self.mirrored);
        self.last_scan_stamp = Some(scan.stamp);
        self.receipts.push_back((scan.stamp, received));
        let results = self
            .loc
            .as_mut()
            .map(|l| l.push_scan(scan))
            .unwrap_or_default();
        self.publish(results);
    }

    fn wait_note(&mut self, received: Instant, what: &str) {
        let since = *self.waiting_since.get_or_insert(received);
        let waited = received.saturating_duration_since(since);
        if self.counters.waiting_scans == 1
            || waited >= Duration::from_secs_f64(self.config.transform_wait_s)
        {
            let line = format!("scan dropped: {what}");
            self.out.log(&line);
            self.waiting_since = Some(received);
        }
    }

    /// Releases scans that waited longer than `odom_wait_s` (wall clock, from receipt)
    /// for odometry covering their stamp: they are processed with extrapolated odometry.
    pub fn poll_timeouts(&mut self, now: Instant) {
        let wait = Duration::from_secs_f64(self.config.odom_wait_s);
        let Some(loc) = self.loc.as_mut() else {
            return;
        };
        if loc.pending_scans() == 0 {
            return;
        }
        let Some(stamp) = self
            .receipts
            .iter()
            .take_while(|(_, at)| now.saturating_duration_since(*at) >= wait)
            .map(|(s, _)| *s)
            .last()
        else {
            return;
        };
        let results = loc.flush_until(stamp);
        self.counters.odometry_timeouts += results.len() as u64;
        self.publish(results);
    }

    /// odom_from_base at `t` from the odometry history, as the localizer interpolates it.
    fn odom_at(&self, t: Stamp) -> Option<Pose2> {
        let h = &self.odom_history;
        let last = *h.back()?;
        if t >= last.stamp {
            let dt = t
                .secs_since(last.stamp)
                .min(self.config.localizer.max_extrapolation_s);
            return Some(
                last.pose
                    .compose(arc_delta(last.speed_mps, last.yaw_rate_rps, dt)),
            );
        }
        if t <= h[0].stamp {
            return Some(h[0].pose);
        }
        let i = h.partition_point(|o| o.stamp <= t) - 1;
        let (a, b) = (h[i], h[i + 1]);
        Some(
            a.pose
                .interpolate(b.pose, t.secs_since(a.stamp) / b.stamp.secs_since(a.stamp)),
        )
    }

    fn publish(&mut self, results: Vec<ScanResult>) {
        if results.iter().any(|r| r.report.reinitialized) {
            self.cloud_due = true;
        }
        let n = results.len();
        for (k, r) in results.into_iter().enumerate() {
            self.publish_one(&r, k + 1 == n);
            self.last_estimate = Some(r);
        }
    }

    fn publish_one(&mut self, r: &ScanResult, last_of_batch: bool) {
        let frames = &self.config.frames;
        let pose = r.estimate.pose;
        if !pose.is_finite() {
            self.counters.rejected += 1;
            return;
        }
        let header = Header::new(r.stamp, &frames.map);
        let with_cov = PoseWithCovariance {
            pose: Pose::from_pose2(pose),
            covariance: Covariance6::from_planar(r.estimate.covariance),
        };
        self.out.pose(&PoseWithCovarianceStamped {
            header: header.clone(),
            pose: with_cov,
        });
        let received = loop {
            match self.receipts.front() {
                Some(&(s, at)) if s < r.stamp => {
                    self.receipts.pop_front();
                    let _ = at;
                }
                Some(&(s, at)) if s == r.stamp => {
                    self.receipts.pop_front();
                    break Some(at);
                }
                _ => break None,
            }
        };
        let latency_ms = received.map(|at| at.elapsed().as_secs_f64() * 1e3);
        // A scan received before the localizer was ready (its one-off build) waited for
        // the build: its latency is reported but kept out of the percentiles.
        let warmup = received.is_some_and(|at| self.ready_at.is_none_or(|r| at < r));
        if warmup {
            self.counters.warmup_scans += 1;
        } else if let Some(l) = latency_ms
            && self.latencies_ms.len() < LATENCY_HISTORY
        {
            self.latencies_ms.push(l);
        }
        self.counters.poses += 1;
        self.out.odom(&OdometryMsg {
            header: header.clone(),
            child_frame_id: frames.base.clone(),
            pose: with_cov,
            twist: TwistWithCovariance::default(),
        });
        if self.config.publish_tf
            && let Some(odom_from_base) = self.odom_at(r.stamp)
        {
            let map_from_odom = pose.compose(odom_from_base.inverse());
            let stamp = Stamp(r.stamp.0 + (self.config.transform_tolerance_s * 1e9).round() as i64);
            self.out.tf(&TfMessage {
                transforms: vec![TransformStamped {
                    header: Header::new(stamp, &frames.map),
                    child_frame_id: frames.odom.clone(),
                    transform: Transform::from_pose2(map_from_odom),
                }],
            });
        }
        let odometry_stale = r.report.extrapolated;
        let state = if odometry_stale && r.health.state.name() == "converged" {
            "uncertain"
        } else {
            r.health.state.name()
        };
        let c = &self.counters;
        let health = json!({
            "stamp_ns": r.stamp.0,
            "state": state,
            "score": r.health.score,
            "particles": r.report.particles,
            "beams_used": r.report.beams.used,
            "ess": r.report.ess,
            "resampled": r.report.resampled,
            "global": r.report.global,
            "odometry_extrapolated": odometry_stale,
            "update_ms": r.report.update_ns.map(|ns| ns as f64 * 1e-6),
            "latency_ms": latency_ms,
            "warmup": warmup,
            "scans_received": c.scans_received,
            "poses": c.poses,
            "dropped_scans": c.dropped_scans,
            "uninitialized_scans": c.uninitialized_scans,
            "waiting_scans": c.waiting_scans,
            "odometry_timeouts": c.odometry_timeouts,
        });
        self.out.health(&health.to_string());
        let every = self.config.cloud_every;
        // The cloud every `cloud_every` poses, and on the first pose after a
        // (re)initialisation, so that a viewer sees the spread at once.
        if last_of_batch
            && every > 0
            && (self.cloud_due || self.counters.poses.is_multiple_of(every as u64))
            && let Some(loc) = &self.loc
        {
            self.cloud_due = false;
            let poses = loc.filter().particles().poses();
            self.out.cloud(&PoseArray {
                header,
                poses: poses.into_iter().map(Pose::from_pose2).collect(),
            });
        }
    }
}
