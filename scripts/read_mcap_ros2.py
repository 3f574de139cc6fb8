#!/usr/bin/env python3
"""Decode a gazepick MCAP log with the Python `mcap-ros2-support` package and print a JSON
summary: one entry per ROS 2 message (topic, schema, decoded fields that matter).

Used by sim/tests/mcap.rs to prove that logs are readable outside gazepick:
    python3 scripts/read_mcap_ros2.py scene.mcap
"""
import json
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def main(path):
    out = []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        ros_topics = [c.topic for c in reader.get_summary().channels.values() if c.message_encoding == "cdr"]
        for schema, channel, message, ros in reader.iter_decoded_messages(topics=ros_topics):
            entry = {"topic": channel.topic, "schema": schema.name, "log_time": message.log_time}
            if schema.name == "sensor_msgs/msg/Image":
                entry.update(
                    width=ros.width,
                    height=ros.height,
                    encoding=ros.encoding,
                    step=ros.step,
                    frame_id=ros.header.frame_id,
                    bytes=len(ros.data),
                    first_bytes=list(bytes(ros.data[:8])),
                )
            elif schema.name == "sensor_msgs/msg/CompressedImage":
                entry.update(format=ros.format, frame_id=ros.header.frame_id, bytes=len(ros.data),
                             first_bytes=list(bytes(ros.data[:4])))
            elif schema.name == "gazepick_msgs/msg/Gaze":
                entry.update(stamp_ns=ros.header.stamp.sec * 1_000_000_000 + ros.header.stamp.nanosec,
                             x_px=ros.x_px, y_px=ros.y_px, worn=bool(ros.worn))
            elif schema.name == "sensor_msgs/msg/CameraInfo":
                entry.update(width=ros.width, height=ros.height, k=list(ros.k), d=list(ros.d), model=ros.distortion_model)
            elif schema.name == "tf2_msgs/msg/TFMessage":
                entry["transforms"] = [
                    {
                        "parent": t.header.frame_id,
                        "child": t.child_frame_id,
                        "translation": [t.transform.translation.x, t.transform.translation.y, t.transform.translation.z],
                        "rotation": [t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z, t.transform.rotation.w],
                    }
                    for t in ros.transforms
                ]
            out.append(entry)
        truth = [json.loads(m.data) for _, _, m in reader.iter_messages(topics=["/gazepick/ground_truth"])]
    json.dump({"messages": out, "ground_truth_objects": [len(t["objects"]) for t in truth]}, sys.stdout)


if __name__ == "__main__":
    main(sys.argv[1])
