#!/usr/bin/env python3
"""Oracle: open a Sextant run.mcap the way Foxglove does (`mcap` + `mcap-ros2-support`) and
print, as JSON, per channel: schema name and encoding, message encoding, count, the frames
seen in headers, and for /tf and /tf_static the parent -> child pairs.

    check_run_mcap.py RUN.mcap

Every message is decoded with the schema the file carries; a decode failure raises.
"""
import json
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def main():
    out = {"profile": None, "channels": {}}
    with open(sys.argv[1], "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        out["profile"] = reader.get_header().profile
        summary = reader.get_summary()
        for ch in summary.channels.values():
            s = summary.schemas.get(ch.schema_id)
            out["channels"][ch.topic] = {
                "schema": s.name if s else None,
                "schema_encoding": s.encoding if s else None,
                "message_encoding": ch.message_encoding,
                "count": 0, "frames": [], "tf": [],
            }
        for schema, channel, message, m in reader.iter_decoded_messages():
            e = out["channels"][channel.topic]
            e["count"] += 1
            if hasattr(m, "header") and m.header.frame_id not in e["frames"]:
                e["frames"].append(m.header.frame_id)
            if hasattr(m, "transforms"):
                for t in m.transforms:
                    pair = [t.header.frame_id, t.child_frame_id]
                    if pair not in e["tf"]:
                        e["tf"].append(pair)
            if hasattr(m, "poses") and len(m.poses) and hasattr(m.poses[0], "header"):
                f = m.poses[0].header.frame_id
                if f not in e["frames"]:
                    e["frames"].append(f)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
