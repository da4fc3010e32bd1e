#!/usr/bin/env python3
"""Oracle: rewrite the start of a rosbag2 bag with `rosbags`' writers, as a ROS 1 bag and
as a rosbag2 MCAP bag, message for message.

    write_bags.py SRC_BAG_DIR SECONDS OUT_DIR [--compression none|bz2|lz4]

Writes OUT_DIR/slice.bag (ROS 1, format 2.0; messages converted CDR -> ROS 1 by the
typestore) and OUT_DIR/slice/ (rosbag2, version 8, MCAP storage), each with the messages
whose bag time is below SECONDS (relative to the first), in the source order.
"""
import sys
from pathlib import Path

from rosbags.highlevel import AnyReader
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin, Writer as Writer2
from rosbags.typesys import Stores, get_typestore


def main():
    src, seconds, out = Path(sys.argv[1]), float(sys.argv[2]), Path(sys.argv[3])
    compression = "none"
    if "--compression" in sys.argv:
        compression = sys.argv[sys.argv.index("--compression") + 1]
    out.mkdir(parents=True, exist_ok=True)
    ts = get_typestore(Stores.ROS2_HUMBLE)
    with AnyReader([src], default_typestore=ts) as r:
        start = r.start_time
        w1 = Writer1(out / "slice.bag")
        if compression != "none":
            w1.set_compression(getattr(Writer1.CompressionFormat, compression.upper()))
        w2 = Writer2(out / "slice", version=8, storage_plugin=StoragePlugin.MCAP)
        with w1, w2:
            c1, c2 = {}, {}
            for conn, t_ns, raw in r.messages():
                if t_ns - start >= seconds * 1e9:
                    continue
                if conn.topic not in c1:
                    # The ROS 1 writer names the type the ROS 1 way (pkg/Type) and writes
                    # a ROS 1 definition; cdr_to_ros1 adds the Header's seq.
                    c1[conn.topic] = w1.add_connection(conn.topic, conn.msgtype, typestore=ts)
                    c2[conn.topic] = w2.add_connection(conn.topic, conn.msgtype, typestore=ts)
                w1.write(c1[conn.topic], t_ns, ts.cdr_to_ros1(raw, conn.msgtype))
                w2.write(c2[conn.topic], t_ns, raw)


if __name__ == "__main__":
    main()
