#!/usr/bin/env python3
"""End-to-end harness of `sextant ros`: a ROS 2 peer in Python on Eclipse Cyclone DDS.

Run it inside a network namespace with only loopback up (the Rust test
crates/sextant-cli/tests/ros_harness.rs and scripts/acceptance/ros_latency.sh make one):
DDS discovery multicasts on every interface, and nothing here may reach the machine's
real network. Cyclone is configured for `lo` only (CYCLONEDDS_URI, set below).

`run` starts the node, then plays a recorded rosbag2 bag's /scan, /odom and /tf_static
at real-time pace from a separate peer process (`peer`, this script again), listens to
/amcl_pose, /tf, /particlecloud and /sextant/health, and checks:

  1. no scan dropped, one /amcl_pose per scan, each within 1 mm (and 1 mrad) of
     `sextant localize`'s pose for the same scan and seed (--expected, its estimate.tum);
     map->odom on /tf (stamped scan + transform_tolerance) composed with the bag's
     odometry at the scan stamp reproduces /amcl_pose within 1 mm;
  2. /initialpose moves the estimate (a later stretch of the bag, re-stamped);
  3. the reinitialize_global_localization service spreads the particle cloud;
  4. the peer killed (SIGKILL) mid-stream and restarted: the node keeps running and
     answers the new peer's scans.

It reports the scan-to-pose latency p50/p99 that the node measured (receipt of the
scan to publication of its pose, from /sextant/health) and writes everything to
OUT/harness.json. Every wait is bounded; the exit status is 0 only if every check held.
"""

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass

CYCLONE_LO = (
    "<CycloneDDS><Domain Id='any'><General><Interfaces>"
    "<NetworkInterface name='lo' multicast='true'/></Interfaces>"
    "<AllowMulticast>true</AllowMulticast></General>"
    "<Discovery><ParticipantIndex>auto</ParticipantIndex>"
    "<MaxAutoParticipantIndex>40</MaxAutoParticipantIndex>"
    "<Peers><Peer address='127.0.0.1'/></Peers></Discovery></Domain></CycloneDDS>"
)
os.environ.setdefault("CYCLONEDDS_URI", CYCLONE_LO)

from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.idl import IdlStruct  # noqa: E402
from cyclonedds.idl.types import array, float32, float64, int8, int32, int64, sequence, uint8, uint32, uint64  # noqa: E402,F401
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402

# ---------------------------------------------------------------- ROS 2 message types


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64
    y: float64
    z: float64
    w: float64


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point
    orientation: Quaternion


@dataclass
class PoseWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
    pose: Pose
    covariance: array[float64, 36]


@dataclass
class PoseWithCovarianceStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovarianceStamped_"):
    header: Header
    pose: PoseWithCovariance


@dataclass
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3
    angular: Vector3


@dataclass
class TwistWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::TwistWithCovariance_"):
    twist: Twist
    covariance: array[float64, 36]


@dataclass
class Odometry(IdlStruct, typename="nav_msgs::msg::dds_::Odometry_"):
    header: Header
    child_frame_id: str
    pose: PoseWithCovariance
    twist: TwistWithCovariance


@dataclass
class LaserScan(IdlStruct, typename="sensor_msgs::msg::dds_::LaserScan_"):
    header: Header
    angle_min: float32
    angle_max: float32
    angle_increment: float32
    time_increment: float32
    scan_time: float32
    range_min: float32
    range_max: float32
    ranges: sequence[float32]
    intensities: sequence[float32]


@dataclass
class Transform(IdlStruct, typename="geometry_msgs::msg::dds_::Transform_"):
    translation: Vector3
    rotation: Quaternion


@dataclass
class TransformStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TransformStamped_"):
    header: Header
    child_frame_id: str
    transform: Transform


@dataclass
class TFMessage(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
    transforms: sequence[TransformStamped]


@dataclass
class PoseArray(IdlStruct, typename="geometry_msgs::msg::dds_::PoseArray_"):
    header: Header
    poses: sequence[Pose]


@dataclass
class String(IdlStruct, typename="std_msgs::msg::dds_::String_"):
    data: str


# rmw_cyclonedds lays a service request / reply out as a header (the client GUID's
# second half, a sequence number) followed by the message; std_srvs/Empty has one byte.
@dataclass
class EmptyRequest(IdlStruct, typename="std_srvs::srv::dds_::Empty_Request_"):
    client_guid: uint64
    sequence_number: int64
    structure_needs_at_least_one_member: uint8


@dataclass
class EmptyResponse(IdlStruct, typename="std_srvs::srv::dds_::Empty_Response_"):
    client_guid: uint64
    sequence_number: int64
    structure_needs_at_least_one_member: uint8


# ---------------------------------------------------------------- helpers


def qos(reliable, transient=False, depth=10):
    policies = [
        Policy.Reliability.Reliable(duration(milliseconds=100)) if reliable else Policy.Reliability.BestEffort,
        Policy.History.KeepLast(depth),
        Policy.Durability.TransientLocal if transient else Policy.Durability.Volatile,
    ]
    return Qos(*policies)


def stamp_ns(t):
    return t.sec * 1_000_000_000 + t.nanosec


def to_time(ns):
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def yaw_of(q):
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def quat(yaw):
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def wrap(a):
    return math.atan2(math.sin(a), math.cos(a))


def compose(a, b):
    x, y, t = a
    c, s = math.cos(t), math.sin(t)
    return (x + c * b[0] - s * b[1], y + s * b[0] + c * b[1], wrap(t + b[2]))


def interp(a, b, s):
    return (a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1]), wrap(a[2] + s * wrap(b[2] - a[2])))


def percentile(values, q):
    v = sorted(values)
    if not v:
        return None
    return v[int(round((len(v) - 1) * q))]


def no_health_note(pose_stamps, health):
    """Where the poses without a health message lie in the stream ('' when none)."""
    have = {h.get("stamp_ns") for h in health}
    idx = [i for i, s in enumerate(pose_stamps) if s not in have]
    if not idx:
        return ""
    return f"; {len(idx)} poses without a health message, at pose indices {idx[:5]}"


def wait_matched(entity, what, timeout_s):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            m = entity.get_matched_subscriptions() if isinstance(entity, DataWriter) else entity.get_matched_publications()
        except Exception:  # older bindings: fall back to a plain wait
            time.sleep(min(2.0, timeout_s))
            return True
        if m:
            return True
        time.sleep(0.05)
    raise SystemExit(f"harness: {what}: no match within {timeout_s} s")


# ---------------------------------------------------------------- the bag


def read_bag(bag):
    """All /scan, /odom and /tf_static messages as (log_ns, topic, msg) in log order."""
    from rosbags.highlevel import AnyReader
    from pathlib import Path

    out = []
    with AnyReader([Path(bag)]) as reader:
        conns = [c for c in reader.connections if c.topic in ("/scan", "/odom", "/tf_static")]
        for conn, t, raw in reader.messages(connections=conns):
            out.append((t, conn.topic, reader.deserialize(raw, conn.msgtype)))
    out.sort(key=lambda m: m[0])
    return out


def hdr(h, shift_ns):
    return Header(stamp=to_time(h.stamp.sec * 1_000_000_000 + h.stamp.nanosec + shift_ns), frame_id=h.frame_id)


def convert(topic, m, shift_ns):
    if topic == "/scan":
        return LaserScan(
            header=hdr(m.header, shift_ns), angle_min=m.angle_min, angle_max=m.angle_max,
            angle_increment=m.angle_increment, time_increment=m.time_increment, scan_time=m.scan_time,
            range_min=m.range_min, range_max=m.range_max, ranges=[float(r) for r in m.ranges],
            intensities=[float(i) for i in m.intensities])
    if topic == "/odom":
        p, tw = m.pose.pose, m.twist.twist
        return Odometry(
            header=hdr(m.header, shift_ns), child_frame_id=m.child_frame_id,
            pose=PoseWithCovariance(
                pose=Pose(position=Point(x=p.position.x, y=p.position.y, z=p.position.z),
                          orientation=Quaternion(x=p.orientation.x, y=p.orientation.y,
                                                 z=p.orientation.z, w=p.orientation.w)),
                covariance=[float(c) for c in m.pose.covariance]),
            twist=TwistWithCovariance(
                twist=Twist(linear=Vector3(x=tw.linear.x, y=tw.linear.y, z=tw.linear.z),
                            angular=Vector3(x=tw.angular.x, y=tw.angular.y, z=tw.angular.z)),
                covariance=[float(c) for c in m.twist.covariance]))
    if topic == "/tf_static":
        return TFMessage(transforms=[
            TransformStamped(
                header=hdr(t.header, 0), child_frame_id=t.child_frame_id,
                transform=Transform(
                    translation=Vector3(x=t.transform.translation.x, y=t.transform.translation.y,
                                        z=t.transform.translation.z),
                    rotation=Quaternion(x=t.transform.rotation.x, y=t.transform.rotation.y,
                                        z=t.transform.rotation.z, w=t.transform.rotation.w)))
            for t in m.transforms])
    raise ValueError(topic)


def odometry_track(bag_msgs):
    """(stamp_ns, (x, y, yaw)) of the bag's odometry, in stamp order."""
    track = []
    for _, topic, m in bag_msgs:
        if topic == "/odom":
            p = m.pose.pose
            track.append((m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec,
                          (p.position.x, p.position.y, yaw_of(p.orientation))))
    track.sort()
    return track


def odom_at(track, t):
    import bisect
    stamps = [s for s, _ in track]
    i = bisect.bisect_right(stamps, t) - 1
    if i < 0:
        return track[0][1]
    if i >= len(track) - 1:
        return track[-1][1]
    (a, pa), (b, pb) = track[i], track[i + 1]
    return interp(pa, pb, (t - a) / (b - a))


# ---------------------------------------------------------------- the peer process


def peer(args):
    """Publishes a stretch of the bag (log times in [start, end) s from the bag's start),
    stamps shifted by `shift` s, at real-time pace; /tf_static first."""
    msgs = read_bag(args.bag)
    t0 = msgs[0][0]
    dp = DomainParticipant(args.domain)
    scan_w = DataWriter(dp, Topic(dp, "rt/scan", LaserScan), qos(False, depth=5))
    odom_w = DataWriter(dp, Topic(dp, "rt/odom", Odometry), qos(True, depth=50))
    static_w = DataWriter(dp, Topic(dp, "rt/tf_static", TFMessage), qos(True, True, 1))
    for w, what in ((scan_w, "scan"), (odom_w, "odom")):
        wait_matched(w, f"peer {what} writer", args.match_timeout)
    for _, topic, m in msgs:
        if topic == "/tf_static":
            static_w.write(convert(topic, m, 0))
    time.sleep(0.3)
    shift_ns = int(round(args.shift * 1e9))
    start_ns, end_ns = t0 + int(args.start * 1e9), t0 + int(args.end * 1e9)
    chosen = [(t, topic, m) for t, topic, m in msgs if start_ns <= t < end_ns and topic != "/tf_static"]
    wall0 = time.monotonic()
    scans = 0
    for t, topic, m in chosen:
        due = wall0 + (t - chosen[0][0]) * 1e-9 / args.rate
        delay = due - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        if topic == "/scan":
            scan_w.write(convert(topic, m, shift_ns))
            scans += 1
        else:
            odom_w.write(convert(topic, m, shift_ns))
    lag = time.monotonic() - (wall0 + (chosen[-1][0] - chosen[0][0]) * 1e-9 / args.rate)
    print(json.dumps({"peer_scans": scans, "end_lag_s": lag}), flush=True)
    time.sleep(1.0)  # let reliable odometry drain before the participant goes


# ---------------------------------------------------------------- the listener


class Listener:
    def __init__(self, dp):
        self.poses, self.tfs, self.health, self.clouds, self.replies = [], [], [], [], []
        self.lock = threading.Lock()
        # (reader, sink, topic)
        self.readers = [
            (DataReader(dp, Topic(dp, "rt" + name, ty), q), sink, name)
            for name, ty, q, sink in (
                ("/amcl_pose", PoseWithCovarianceStamped, qos(True, True, 100), self.poses),
                ("/tf", TFMessage, qos(True, depth=100), self.tfs),
                ("/sextant/health", String, qos(True, depth=100), self.health),
                ("/particlecloud", PoseArray, qos(True, depth=2), self.clouds),
            )
        ]
        self.stop = False
        self.thread = threading.Thread(target=self.loop, daemon=True)
        self.thread.start()

    def loop(self):
        while not self.stop:
            got = False
            for reader, sink, _ in self.readers:
                for s in reader.take(N=200):
                    got = True
                    arrival = time.monotonic()
                    with self.lock:
                        if sink is self.clouds:
                            poses = s.poses
                            xs = [p.position.x for p in poses]
                            ys = [p.position.y for p in poses]
                            sink.append((stamp_ns(s.header.stamp), len(poses), spread(xs), spread(ys), arrival))
                        elif sink is self.health:
                            sink.append(json.loads(s.data))
                        elif sink is self.tfs:
                            for t in s.transforms:
                                r = t.transform
                                sink.append((stamp_ns(t.header.stamp), t.header.frame_id, t.child_frame_id,
                                             (r.translation.x, r.translation.y, yaw_of(r.rotation))))
                        else:
                            p = s.pose.pose
                            sink.append((stamp_ns(s.header.stamp),
                                         (p.position.x, p.position.y, yaw_of(p.orientation)), arrival))
            if not got:
                time.sleep(0.002)

    def snapshot(self):
        with self.lock:
            return list(self.poses), list(self.tfs), list(self.health), list(self.clouds)


def spread(v):
    if not v:
        return 0.0
    m = sum(v) / len(v)
    return math.sqrt(sum((x - m) ** 2 for x in v) / len(v))


def read_tum(path):
    out = {}
    with open(path) as f:
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            t, x, y, _z, qx, qy, qz, qw = line.split()[:8]
            s, _, frac = t.partition(".")
            ns = int(s) * 1_000_000_000 + (int((frac + "000000000")[:9]) if frac else 0)
            if t.startswith("-"):
                ns = -(abs(int(s)) * 1_000_000_000 + int((frac + "000000000")[:9]))
            out[ns] = (float(x), float(y), 2.0 * math.atan2(float(qz), float(qw)))
    return out


# ---------------------------------------------------------------- the run


def run(args):
    os.makedirs(args.out, exist_ok=True)
    results = {"checks": {}, "particles": args.particles}
    failures = []

    def check(name, ok, detail):
        results["checks"][name] = {"ok": bool(ok), "detail": detail}
        print(f"harness: {'ok  ' if ok else 'FAIL'} {name}: {detail}", flush=True)
        if not ok:
            failures.append(name)

    bag_msgs = read_bag(args.bag)
    t0 = bag_msgs[0][0]
    bag_scans = [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
                 for _, topic, m in bag_msgs if topic == "/scan"
                 and bag_msgs[0][0] + int(args.start * 1e9) <= _ < bag_msgs[0][0] + int(args.end * 1e9)]
    all_scans = [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
                 for _, topic, m in bag_msgs if topic == "/scan"]
    track = odometry_track(bag_msgs)
    expected = read_tum(args.expected) if args.expected else {}
    truth = read_tum(args.truth) if args.truth else {}
    with open(args.init_file) as f:
        init = json.load(f)

    node_log = open(os.path.join(args.out, "node.log"), "w")
    env = dict(os.environ, RMW_IMPLEMENTATION="rmw_cyclonedds_cpp", ROS_DOMAIN_ID=str(args.domain))
    # The cloud every 10th pose: decoding 40 clouds a second in Python would take the CPU
    # the node needs (the node's default is every pose, as nav2_amcl).
    cmd = [args.sextant, "ros", "--map", args.map, "--seed", str(args.seed), "--domain-id", str(args.domain),
           "--cloud-every", str(args.cloud_every), "--scan-queue", str(args.scan_queue)]
    if args.config:
        cmd += ["--config", args.config]
    node = subprocess.Popen(cmd, stdout=node_log, stderr=subprocess.STDOUT, env=env)

    def start_peer(start, end, shift):
        return subprocess.Popen(
            [sys.executable, __file__, "peer", "--bag", args.bag, "--domain", str(args.domain),
             "--start", str(start), "--end", str(end), "--shift", str(shift), "--rate", str(args.rate)],
            stdout=subprocess.PIPE, stderr=sys.stderr, text=True)

    def wait_peer(p, timeout):
        try:
            out, _ = p.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            p.kill()
            out, _ = p.communicate()
            check("peer finished", False, f"peer ran past {timeout} s")
        return out

    try:
        dp = DomainParticipant(args.domain)
        listener = Listener(dp)
        init_w = DataWriter(dp, Topic(dp, "rt/initialpose", PoseWithCovarianceStamped), qos(True, depth=10))
        req_w = DataWriter(dp, Topic(dp, "rq/reinitialize_global_localizationRequest", EmptyRequest), qos(True, depth=10))
        rep_r = DataReader(dp, Topic(dp, "rr/reinitialize_global_localizationReply", EmptyResponse), qos(True, depth=10))
        wait_matched(init_w, "initialpose writer", args.match_timeout)
        # The node's outputs are volatile (but /amcl_pose): a message published before
        # the listener's reader has matched its writer never reaches it, and the checks
        # below count every pose and health message.
        for reader, _, name in listener.readers:
            wait_matched(reader, f"listener {name} reader", args.match_timeout)

        def initial_pose(x, y, yaw, ns, sigma):
            cov = [0.0] * 36
            cov[0], cov[7], cov[35] = sigma[0] ** 2, sigma[1] ** 2, sigma[2] ** 2
            init_w.write(PoseWithCovarianceStamped(
                header=Header(stamp=to_time(ns), frame_id="map"),
                pose=PoseWithCovariance(pose=Pose(position=Point(x=x, y=y, z=0.0), orientation=quat(yaw)),
                                        covariance=cov)))

        # Phase 1: the bag at real-time pace from the initial pose localize starts from.
        init_ns = int(round(init.get("t", 0.0) * 1e9))
        initial_pose(init["x"], init["y"], init["yaw"], init_ns, args.init_sigma)
        time.sleep(0.5)
        p = start_peer(args.start, args.end, 0.0)
        dur = min(args.end, (bag_msgs[-1][0] - t0) * 1e-9) - args.start
        out = wait_peer(p, dur / args.rate + 60)
        # A node slower than the pace works off its queue: wait until every scan has its
        # pose or none came for 5 s (bounded).
        deadline, last_n, last_change = time.monotonic() + 120, -1, time.monotonic()
        while time.monotonic() < deadline:
            n = len(listener.snapshot()[0])
            if n >= len(bag_scans):
                break
            if n != last_n:
                last_n, last_change = n, time.monotonic()
            elif time.monotonic() - last_change > 5.0:
                break
            time.sleep(0.2)
        time.sleep(1.0)
        poses, tfs, health, clouds = listener.snapshot()
        results["peer"] = out.strip()
        stamps = [s for s, _, _ in poses]
        dropped = health[-1]["dropped_scans"] if health else None
        results["dropped_scans"] = dropped
        check("no scan dropped", dropped == 0, f"dropped_scans = {dropped} (node's count)")
        missing = sorted(set(bag_scans) - set(stamps))
        results["scans_without_pose"] = {"count": len(missing), "first": missing[:20]}
        check("one /amcl_pose per scan", sorted(stamps) == sorted(bag_scans),
              f"{len(stamps)} poses for {len(bag_scans)} scans, {len(set(stamps))} distinct stamps")
        if expected:
            diffs, yaw_diffs, missing = [], [], 0
            for s, pose, _ in poses:
                e = expected.get(s)
                if e is None:
                    missing += 1
                    continue
                diffs.append(math.hypot(pose[0] - e[0], pose[1] - e[1]))
                yaw_diffs.append(abs(wrap(pose[2] - e[2])))
            md = max(diffs) if diffs else float("inf")
            my = max(yaw_diffs) if yaw_diffs else float("inf")
            results["max_pose_diff_m"], results["max_yaw_diff_rad"] = md, my
            check("poses equal sextant localize's", diffs and md <= 1e-3 and my <= 1e-3 and missing == 0,
                  f"max position difference {md:.3e} m, max yaw difference {my:.3e} rad over {len(diffs)} scans, "
                  f"{missing} stamps not in localize's output")
        tol_ns = int(round(args.transform_tolerance * 1e9))
        tf_by_stamp = {s: pose for s, parent, child, pose in tfs if parent == "map" and child == "odom"}
        errs, unmatched = [], 0
        for s, pose, _ in poses:
            m = tf_by_stamp.get(s + tol_ns)
            if m is None:
                unmatched += 1
                continue
            c = compose(m, odom_at(track, s))
            errs.append(max(math.hypot(c[0] - pose[0], c[1] - pose[1]), abs(wrap(c[2] - pose[2]))))
        me = max(errs) if errs else float("inf")
        results["max_tf_composition_error"] = me
        check("map->odom composed with the bag's odometry reproduces /amcl_pose",
              errs and me <= 1e-3 and unmatched == 0,
              f"max error {me:.3e} (m or rad) over {len(errs)} poses; {unmatched} poses without a transform "
              f"stamped scan + {args.transform_tolerance} s")
        # Scans received while the node built its localizer (ray-casting tables, once) are
        # reported apart: they waited for the build, not for the filter.
        lat = [h["latency_ms"] for h in health if h.get("latency_ms") is not None and not h.get("warmup")]
        results["warmup_scans"] = sum(1 for h in health if h.get("warmup"))
        results["latency_ms"] = {"p50": percentile(lat, 0.5), "p99": percentile(lat, 0.99),
                                 "max": max(lat) if lat else None, "n": len(lat)}
        upd = [h["update_ms"] for h in health if h.get("update_ms") is not None]
        results["update_ms"] = {"p50": percentile(upd, 0.5), "p99": percentile(upd, 0.99)}
        check("latency measured", len(lat) + results["warmup_scans"] == len(poses) and lat,
              f"scan-to-pose latency p50 {results['latency_ms']['p50']:.2f} ms, p99 "
              f"{results['latency_ms']['p99']:.2f} ms over {len(lat)} scans at {args.particles} particles "
              f"({results['warmup_scans']} scans received during the node's start-up build left out; "
              f"{len(health)} health messages for {len(poses)} poses, "
              f"{sum(1 for h in health if h.get('latency_ms') is None)} without a latency"
              f"{no_health_note(stamps, health)})"
              if lat else "no latency reported")
        last_cloud = clouds[-1] if clouds else None
        results["tracking_cloud_spread_m"] = last_cloud[2:4] if last_cloud else None

        if not args.latency_only:
            # Phase 2: /initialpose moves the estimate. The stretch from 45 s is replayed
            # 100 s later (stamps must keep increasing), from the truth at 45 s.
            before = poses[-1][1] if poses else None
            shift = 100.0
            t_a = t0 + int(45.0 * 1e9)
            truth_at = min(truth, key=lambda s: abs(s - t_a)) if truth else None
            target = truth[truth_at] if truth_at is not None else odom_at(track, t_a)
            base = len(poses)
            initial_pose(target[0], target[1], target[2], t_a + int(shift * 1e9), (0.1, 0.1, 0.05))
            time.sleep(0.5)
            wait_peer(start_peer(45.0, 47.0, shift), 60)
            time.sleep(1.0)
            poses, _, health, clouds = listener.snapshot()
            after = [pose for s, pose, _ in poses[base:] if s >= t_a + int(shift * 1e9)]
            first = after[0] if after else None
            moved = first is not None and before is not None and math.hypot(first[0] - target[0], first[1] - target[1]) < 0.5 \
                and math.hypot(before[0] - target[0], before[1] - target[1]) > 5.0
            check("/initialpose moves the estimate", moved,
                  f"before {fmt(before)}, set {fmt(target)}, first pose after {fmt(first)} ({len(after)} poses)")

            # Phase 3: the global-localization service spreads the cloud.
            cbase = len(clouds)
            track_spread = max(clouds[-1][2:4]) if clouds else None
            req_w.write(EmptyRequest(client_guid=0x5EC7A47, sequence_number=1, structure_needs_at_least_one_member=0))
            deadline, replies = time.monotonic() + 5.0, []
            while time.monotonic() < deadline and not replies:
                replies = rep_r.take(N=10)
                time.sleep(0.02)
            wait_peer(start_peer(50.0, 52.0, 200.0), 60)
            time.sleep(2.0)
            _, _, health, clouds = listener.snapshot()
            new = clouds[cbase:]
            global_spread = max(new[0][2:4]) if new else None
            check("global localization spreads the cloud",
                  new and track_spread is not None and global_spread > 5.0 and track_spread < 1.0,
                  f"service reply {'received' if replies else 'NOT received'}; cloud spread (max of x, y std) "
                  f"{track_spread and round(track_spread, 3)} m while tracking, "
                  f"{global_spread and round(global_spread, 1)} m on the first cloud after the call "
                  f"({new[0][1] if new else 0} particles)")
            results["service_reply"] = bool(replies)

            # Phase 4: the peer killed mid-stream and restarted.
            doomed = start_peer(60.0, 70.0, 300.0)
            time.sleep(3.0)
            doomed.send_signal(signal.SIGKILL)
            doomed.wait()
            time.sleep(1.0)
            pbase = len(listener.snapshot()[0])
            restart_from = t0 + int(66.0 * 1e9) + int(310.0 * 1e9)
            wait_peer(start_peer(66.0, 68.0, 310.0), 60)
            time.sleep(1.0)
            poses, _, health, _ = listener.snapshot()
            resumed = [s for s, _, _ in poses[pbase:] if s >= restart_from]
            expected_n = sum(1 for s in all_scans if t0 + int(66e9) <= s < t0 + int(68e9))
            check("node survives a killed peer and resumes",
                  node.poll() is None and expected_n > 0 and len(resumed) >= 0.9 * expected_n,
                  f"node {'running' if node.poll() is None else 'EXITED'}; {len(resumed)} poses for the "
                  f"{expected_n} scans of the restarted peer")
        results["health_last"] = health[-1] if health else None
        listener.stop = True
    finally:
        if node.poll() is None:
            node.send_signal(signal.SIGINT)
            try:
                node.wait(timeout=10)
            except subprocess.TimeoutExpired:
                node.kill()
                node.wait()
        node_log.close()
    with open(os.path.join(args.out, "node.log")) as f:
        log = f.read()
    results["node_exit_summary"] = [line for line in log.splitlines() if "exit:" in line]
    results["failures"] = failures
    with open(os.path.join(args.out, "harness.json"), "w") as f:
        json.dump(results, f, indent=2)
    print(json.dumps({k: results[k] for k in ("latency_ms", "dropped_scans", "max_pose_diff_m") if k in results}))
    if failures:
        print("harness: node log tail:\n" + "\n".join(log.splitlines()[-30:]), file=sys.stderr)
        sys.exit(1)


def fmt(p):
    return "none" if p is None else f"({p[0]:.2f}, {p[1]:.2f}, {p[2]:.2f})"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    pp = sub.add_parser("peer")
    pp.add_argument("--bag", required=True)
    pp.add_argument("--domain", type=int, required=True)
    pp.add_argument("--start", type=float, default=0.0)
    pp.add_argument("--end", type=float, default=1e9)
    pp.add_argument("--shift", type=float, default=0.0)
    pp.add_argument("--rate", type=float, default=1.0)
    pp.add_argument("--match-timeout", type=float, default=20.0)
    rp = sub.add_parser("run")
    rp.add_argument("--sextant", required=True, help="the sextant binary")
    rp.add_argument("--bag", required=True)
    rp.add_argument("--map", required=True)
    rp.add_argument("--init-file", required=True)
    rp.add_argument("--expected", help="estimate.tum of `sextant localize` on the same bag, seed and config")
    rp.add_argument("--truth", help="truth.tum (for the /initialpose check)")
    rp.add_argument("--config")
    rp.add_argument("--particles", type=int, default=None, help="for the report only")
    rp.add_argument("--seed", type=int, default=0)
    rp.add_argument("--domain", type=int, default=42)
    rp.add_argument("--start", type=float, default=0.0)
    rp.add_argument("--end", type=float, default=1e9)
    rp.add_argument("--rate", type=float, default=1.0)
    rp.add_argument("--init-sigma", type=float, nargs=3, default=(0.1, 0.1, 0.05))
    rp.add_argument("--transform-tolerance", type=float, default=1.0)
    rp.add_argument("--latency-only", action="store_true", help="phase 1 only")
    rp.add_argument("--cloud-every", type=int, default=10)
    rp.add_argument("--scan-queue", type=int, default=4, help="the node's --scan-queue")
    rp.add_argument("--match-timeout", type=float, default=20.0)
    rp.add_argument("--out", required=True)
    args = ap.parse_args()
    if args.cmd == "peer":
        peer(args)
    else:
        run(args)


if __name__ == "__main__":
    main()
