#!/usr/bin/env python3
"""Listen to `gazepick live`'s outputs as a ROS 2 node on rmw_zenoh would see them, with
independent implementations: Python `eclipse-zenoh` for the transport and `rosbags` for the CDR
(Jazzy's definitions), and print a JSON summary when nothing has arrived for --idle-s:

    python3 scripts/zenoh_echo.py --connect tcp/127.0.0.1:7448 [--domain 0] [--idle-s 3]

Checked per sample: the key (`<domain>/<topic>/<dds type>/<hash>`), the attachment (two i64s
and a 16-byte GID, 33 bytes as zenoh-ext's serializer writes them: sequence numbers increase per
publisher), the payload decoded by its type. Liveliness tokens under `@ros2_lv/<domain>/` are
listed (what `ros2 node list` / `ros2 topic list` on rmw_zenoh build their graph from).
"""
import argparse
import json
import struct
import sys
import threading
import time

import zenoh
from rosbags.typesys import Stores, get_typestore

TYPES = {
    "geometry_msgs::msg::dds_::PoseStamped_": "geometry_msgs/msg/PoseStamped",
    "std_msgs::msg::dds_::String_": "std_msgs/msg/String",
    "visualization_msgs::msg::dds_::MarkerArray_": "visualization_msgs/msg/MarkerArray",
}


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--connect", required=True)
    p.add_argument("--domain", type=int, default=0)
    p.add_argument("--idle-s", type=float, default=3.0)
    p.add_argument("--timeout-s", type=float, default=120.0)
    a = p.parse_args()
    store = get_typestore(Stores.ROS2_JAZZY)
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps("peer"))
    conf.insert_json5("connect/endpoints", json.dumps([a.connect]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(conf)
    lock = threading.Lock()
    out = {"poses": [], "answers": [], "markers": [], "errors": [], "hashes": {}, "liveliness": []}
    last_seq = {}
    last = [time.time(), False]

    def on_sample(sample):
        key = str(sample.key_expr)
        parts = key.split("/")
        with lock:
            last[0], last[1] = time.time(), True
            ty = TYPES.get(parts[-2]) if len(parts) >= 4 else None
            if ty is None:
                return
            att = bytes(sample.attachment.to_bytes()) if sample.attachment is not None else b""
            if len(att) != 33 or att[16] != 16:
                out["errors"].append(f"{key}: attachment of {len(att)} bytes")
                return
            seq, stamp = struct.unpack_from("<qq", att, 0)
            if seq <= last_seq.get(key, 0):
                out["errors"].append(f"{key}: sequence {seq} after {last_seq.get(key)}")
            last_seq[key] = seq
            out["hashes"]["/" + "/".join(parts[1:-2])] = parts[-1]
            msg = store.deserialize_cdr(bytes(sample.payload.to_bytes()), ty)
            if ty.endswith("PoseStamped"):
                pp, q = msg.pose.position, msg.pose.orientation
                out["poses"].append({
                    "frame": msg.header.frame_id,
                    "stamp_ns": msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec,
                    "position": [pp.x, pp.y, pp.z],
                    "orientation": [q.x, q.y, q.z, q.w],
                })
            elif ty.endswith("String"):
                out["answers"].append(json.loads(msg.data))
            else:
                out["markers"].append({"markers": len(msg.markers),
                                       "points": [len(m.points) for m in msg.markers],
                                       "frame": msg.markers[-1].header.frame_id if msg.markers else ""})

    sub = session.declare_subscriber(f"{a.domain}/gazepick/**", on_sample)
    tokens = session.liveliness().get(f"@ros2_lv/{a.domain}/**")
    start = time.time()
    print("listening", file=sys.stderr, flush=True)
    for reply in tokens:
        if reply.ok is not None:
            out["liveliness"].append(str(reply.ok.key_expr))
    while True:
        time.sleep(0.1)
        with lock:
            idle = last[1] and time.time() - last[0] > a.idle_s
        if idle or time.time() - start > a.timeout_s:
            break
    sub.undeclare()
    session.close()
    print(json.dumps(out))


if __name__ == "__main__":
    main()
