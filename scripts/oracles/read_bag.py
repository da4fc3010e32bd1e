#!/usr/bin/env python3
"""Oracle: read a rosbag2 bag with both Python readers and print what they saw as JSON.

    read_bag.py BAG_DIR

`rosbags` (AnyReader on the folder, metadata.yaml included) and `mcap` +
`mcap-ros2-support` (every .mcap file, decoded with the schemas the file carries) must both
read every message. Printed: per topic the type and count from each reader, and for
/scan and /odom the stamps and a few values, so the Rust test can compare them with what
Sextant wrote.
"""
import json
import sys
from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader


def stamp_ns(h):
    return h.stamp.sec * 1_000_000_000 + h.stamp.nanosec


def main():
    bag = Path(sys.argv[1])
    out = {"rosbags": {}, "mcap": {}, "scans": [], "odom": [], "tf_static": []}
    with AnyReader([bag]) as r:
        for c in r.connections:
            out["rosbags"].setdefault(c.topic, {"type": c.msgtype, "count": 0})
        for conn, t_ns, raw in r.messages():
            msg = r.deserialize(raw, conn.msgtype)
            out["rosbags"][conn.topic]["count"] += 1
            if conn.topic == "/scan":
                out["scans"].append({
                    "t": stamp_ns(msg.header), "log_time": t_ns, "frame": msg.header.frame_id,
                    "n": len(msg.ranges), "angle_min": float(msg.angle_min),
                    "angle_increment": float(msg.angle_increment),
                    "range_max": float(msg.range_max),
                    "r0": float(msg.ranges[0]), "rmid": float(msg.ranges[len(msg.ranges) // 2]),
                })
            elif conn.topic == "/odom":
                p, tw = msg.pose.pose, msg.twist.twist
                out["odom"].append({
                    "t": stamp_ns(msg.header), "frame": msg.header.frame_id,
                    "child": msg.child_frame_id, "x": p.position.x, "y": p.position.y,
                    "qz": p.orientation.z, "qw": p.orientation.w,
                    "v": tw.linear.x, "w": tw.angular.z,
                })
            elif conn.topic == "/tf_static":
                for t in msg.transforms:
                    out["tf_static"].append({
                        "parent": t.header.frame_id, "child": t.child_frame_id,
                        "x": t.transform.translation.x, "y": t.transform.translation.y,
                        "qz": t.transform.rotation.z, "qw": t.transform.rotation.w,
                    })
    for f in sorted(bag.glob("*.mcap")):
        with open(f, "rb") as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            for schema, channel, message, decoded in reader.iter_decoded_messages():
                e = out["mcap"].setdefault(channel.topic, {"type": schema.name, "count": 0})
                e["count"] += 1
    print(json.dumps(out))


if __name__ == "__main__":
    main()
