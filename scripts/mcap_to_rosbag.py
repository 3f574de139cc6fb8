#!/usr/bin/env python3
"""Write a gazepick MCAP log's ROS 2 messages as the recordings labs have, with `rosbags` (an
independent implementation of both formats), so the tests can check that `gazepick` reads them
as it reads the MCAP:

    python3 scripts/mcap_to_rosbag.py scene.mcap scene.bag --bag lz4      # ROS 1 bag: none, bz2, lz4
    python3 scripts/mcap_to_rosbag.py scene.mcap scene_db3 --db3 iron     # rosbag2 folder, sqlite3
    python3 scripts/mcap_to_rosbag.py scene.mcap scene_db3 --db3 humble   # same, Humble's layout

ROS 1: each CDR message is converted by `rosbags` (`cdr_to_ros1`: the header's `seq` added,
`time` as ROS 1 writes it), with Noetic's definition and md5 as `rosbags` generates them; chunks of
256 KiB so a scene spans many. rosbag2: `rosbags`' writer (schema 4, with `message_definitions`,
as Iron and later write it); `humble` then rewrites the database into Humble's layout (no
`message_definitions` table, no `type_description_hash` column, schema 3), which is what a
Humble robot records. Channels that are not ROS 2 messages (our JSON truth) are left out, as a
recorder would never see them. Prints a JSON summary (messages per topic).
"""
import argparse
import json
import sqlite3
import sys
from pathlib import Path

from mcap.reader import make_reader
from rosbags.rosbag1 import Writer as Bag1Writer
from rosbags.rosbag2 import Writer as Bag2Writer
from rosbags.typesys import Stores, get_typestore, get_types_from_msg


def typestore_for(reader, distro=Stores.ROS2_HUMBLE):
    """A distro's types plus the log's own (gazepick_msgs/msg/Gaze), from its schemas."""
    store = get_typestore(distro)
    for schema in reader.get_summary().schemas.values():
        if schema.encoding != "ros2msg":
            continue
        types = get_types_from_msg(schema.data.decode(), schema.name)
        new = {k: v for k, v in types.items() if k not in store.fielddefs}
        if new:
            store.register(new)
    return store


def ros2_messages(path):
    with open(path, "rb") as f:
        reader = make_reader(f)
        yield typestore_for(reader), typestore_for(reader, Stores.ROS1_NOETIC)
        for schema, channel, message in reader.iter_messages():
            if channel.message_encoding != "cdr" or schema is None or schema.encoding != "ros2msg":
                continue
            yield channel.topic, schema.name, message.log_time, message.data


def write_bag(src, out, compression):
    counts = {}
    messages = ros2_messages(src)
    store, noetic = next(messages)
    writer = Bag1Writer(Path(out))
    if compression != "none":
        writer.set_compression(getattr(Bag1Writer.CompressionFormat, compression.upper()))
    writer.chunk_threshold = 256 * 1024
    conns = {}
    with writer:
        for topic, msgtype, log_time, data in messages:
            if topic not in conns:
                # Noetic's definitions and md5s (std_msgs/Header with its seq), as a ROS 1 robot
                # records them; the bytes converted from CDR with Humble's types.
                conns[topic] = writer.add_connection(topic, msgtype, typestore=noetic)
            writer.write(conns[topic], log_time, store.cdr_to_ros1(data, msgtype))
            counts[topic] = counts.get(topic, 0) + 1
    return counts


def write_db3(src, out, layout):
    counts = {}
    messages = ros2_messages(src)
    store, _ = next(messages)
    conns = {}
    with Bag2Writer(Path(out), version=8) as writer:
        for topic, msgtype, log_time, data in messages:
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=store)
            writer.write(conns[topic], log_time, data)
            counts[topic] = counts.get(topic, 0) + 1
    if layout == "humble":
        db3 = next(Path(out).glob("*.db3"))
        humble_layout(db3)
    return counts


def humble_layout(db3):
    """Rewrite a rosbag2 sqlite3 file into Humble's layout (rosbag2 schema 3)."""
    db = sqlite3.connect(db3)
    db.executescript(
        """
        DROP TABLE message_definitions;
        CREATE TABLE topics_humble(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL,
          serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);
        INSERT INTO topics_humble SELECT id, name, type, serialization_format, offered_qos_profiles FROM topics;
        DROP TABLE topics;
        ALTER TABLE topics_humble RENAME TO topics;
        UPDATE schema SET schema_version = 3, ros_distro = 'humble';
        """
    )
    db.commit()
    db.execute("VACUUM")
    db.close()


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("mcap")
    p.add_argument("out")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--bag", choices=["none", "bz2", "lz4"])
    g.add_argument("--db3", choices=["iron", "humble"])
    a = p.parse_args()
    if Path(a.out).exists():
        sys.exit(f"{a.out} exists; not overwriting")
    counts = write_bag(a.mcap, a.out, a.bag) if a.bag else write_db3(a.mcap, a.out, a.db3)
    print(json.dumps({"out": a.out, "topics": counts}))


if __name__ == "__main__":
    main()
