#!/usr/bin/python3
"""Writes the ROS 1 bag fixtures under test/unit/bag/data/ros1/ with the upstream serializer.

Run with Debian's interpreter (the ROS 1 Python packages live in /usr/lib/python3/dist-packages):

    apt-get install -y python3-rosbag python3-roslz4 python3-sensor-msgs python3-std-msgs
    /usr/bin/python3 test/unit/bag/make_ros1_fixtures.py

Every byte of every bag is written by python3-rosbag (1.15.15, Debian bookworm) and the message
bodies by genpy's generated serializers; this script only chooses the messages, their receive times
and the writing order. It is deterministic: rerunning it rewrites identical files.

What it writes:
  s3e_none.bag, s3e_bz2.bag, s3e_lz4.bag  the same 80 messages on three topics of robot Alpha in
      the S3E layout (Imu 100 Hz, Velodyne PointCloud2 10 Hz, LinkTrack Float64MultiArray 50 Hz,
      0.5 s), stored uncompressed, bz2 and lz4 (roslz4) in small chunks (chunk_threshold 2048).
      The UWB messages are written 45 ms late (as a slow subscriber queue would), so the write
      order is not the time order and chunk time ranges overlap.
  s3e_unindexed.bag  a copy of s3e_none.bag taken mid-recording, before close(): index_pos 0 and
      a last chunk cut short, what a recorder that crashed leaves behind.
  two_connections.bag  one topic carried by two connections of the same type (python3-rosbag keeps
      one connection per topic, so the script drops its topic->connection cache between writes to
      make the second one), and a second topic.
  type_clash.bag  one topic carried by an Imu connection and a Float64MultiArray connection (made
      the same way): a reader must refuse it.
  empty.bag  a bag opened for writing and closed with no message: an index with nothing in it.
  expected.json  what was written, read back and cross-checked with rosbag's own reader.
"""
import hashlib
import io
import json
import math
import os
import shutil
import struct
import sys

import genpy
import rosbag
from sensor_msgs.msg import Imu, PointCloud2, PointField
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "ros1")
STAMP0_NS = 1_700_000_000_000_000_000
RECEIVE_DELAY_NS = 1_000_000      # every message is received 1 ms after its stamp...
UWB_WRITE_LAG_NS = 45_000_000     # ...but UWB messages reach the writer 45 ms late
DURATION_NS = 500_000_000
CHUNK_THRESHOLD = 2048

TOPIC_CLOUD = "/Alpha/velodyne_points"
TOPIC_IMU = "/Alpha/imu/data"
TOPIC_UWB = "/Alpha/nlink_linktrack_nodeframe2"
# The ROS 2 names of these interfaces, spelled out (not derived) so the test checks the mapping.
ROS2_TYPES = {
    "sensor_msgs/PointCloud2": "sensor_msgs/msg/PointCloud2",
    "sensor_msgs/Imu": "sensor_msgs/msg/Imu",
    "std_msgs/Float64MultiArray": "std_msgs/msg/Float64MultiArray",
}
RINGS, COLUMNS = 16, 3


def ros_time(ns):
    return genpy.Time(ns // 1_000_000_000, ns % 1_000_000_000)


def fnv1a64(data):
    """FNV-1a, 64 bit: a checksum the C++ test recomputes in a few lines."""
    h = 0xCBF29CE484222325
    for b in data:
        h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return "%016x" % h


def serialize(msg):
    buf = io.BytesIO()
    msg.serialize(buf)
    return buf.getvalue()


def make_cloud(k, stamp_ns):
    """A VLP-16 cloud as the ROS 1 velodyne driver lays it out, 16 rings x 3 columns."""
    msg = PointCloud2()
    msg.header.seq = k
    msg.header.stamp = ros_time(stamp_ns)
    msg.header.frame_id = "velodyne"
    names = [("x", 0, PointField.FLOAT32), ("y", 4, PointField.FLOAT32),
             ("z", 8, PointField.FLOAT32), ("intensity", 12, PointField.FLOAT32),
             ("ring", 16, PointField.UINT16), ("time", 18, PointField.FLOAT32)]
    msg.fields = [PointField(name=n, offset=o, datatype=d, count=1) for n, o, d in names]
    msg.height, msg.width = 1, RINGS * COLUMNS
    msg.is_bigendian, msg.point_step = False, 22
    msg.row_step = msg.point_step * msg.width
    msg.is_dense = True
    points = bytearray()
    for c in range(COLUMNS):
        azimuth = math.radians(c * 4.0)
        for r in range(RINGS):
            elevation = math.radians(-15.0 + 2.0 * r)
            distance = 10.0 + 0.1 * k
            x = distance * math.cos(elevation) * math.cos(azimuth)
            y = distance * math.cos(elevation) * math.sin(azimuth)
            z = distance * math.sin(elevation)
            points += struct.pack("<ffffHf", x, y, z, float((7 * r + c) % 256), r, c * 0.1 / 90.0)
    msg.data = bytes(points)
    return msg


def make_imu(k, stamp_ns):
    msg = Imu()
    msg.header.seq = k
    msg.header.stamp = ros_time(stamp_ns)
    msg.header.frame_id = "imu_link"
    msg.orientation.w = 1.0
    msg.orientation_covariance = [-1.0] + [0.0] * 8
    msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = 0.01, -0.02, 0.03 * k
    msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z = 0.1, 0.0, 9.81
    return msg


def make_uwb(k, stamp_ns):
    """S3E's LinkTrack NodeFrame2 as a Float64MultiArray: 5 header values, 2 neighbours x 4."""
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label="node", size=2, stride=8),
                      MultiArrayDimension(label="field", size=4, stride=4)]
    msg.layout.data_offset = 5
    sec, nsec = divmod(stamp_ns, 1_000_000_000)
    local_ms = 1000.0 + (stamp_ns - STAMP0_NS) / 1e6
    msg.data = [0.0, float(sec), float(nsec), local_ms, local_ms + 0.5,
                1.0, 5.0 + 0.01 * k, -80.0 - 0.01 * k, -78.0,
                2.0, 8.0 + 0.02 * k, -80.5, -77.75]
    return msg


def s3e_messages():
    """(write_key_ns, topic, receive_ns, message) in writing order."""
    rows = []
    for topic, period_ns, make in [(TOPIC_CLOUD, 100_000_000, make_cloud),
                                   (TOPIC_IMU, 10_000_000, make_imu),
                                   (TOPIC_UWB, 20_000_000, make_uwb)]:
        for k in range(DURATION_NS // period_ns):
            stamp = STAMP0_NS + k * period_ns
            receive = stamp + RECEIVE_DELAY_NS
            write_key = receive + (UWB_WRITE_LAG_NS if topic == TOPIC_UWB else 0)
            rows.append((write_key, topic, receive, make(k, stamp)))
    order = {TOPIC_CLOUD: 0, TOPIC_IMU: 1, TOPIC_UWB: 2}
    rows.sort(key=lambda row: (row[0], order[row[1]]))  # equal write times: topic order
    return rows


def write_s3e(path, compression, unindexed_copy=None):
    rows = s3e_messages()
    with rosbag.Bag(path, "w", compression=compression, chunk_threshold=CHUNK_THRESHOLD) as bag:
        for i, (_, topic, receive, msg) in enumerate(rows):
            bag.write(topic, msg, ros_time(receive))
            if unindexed_copy and i == len(rows) * 2 // 3:
                bag._file.flush()  # what a crashed recorder leaves: no index, a chunk cut short
                shutil.copyfile(path, unindexed_copy)
    return rows


def write_with_forced_connections(path, writes):
    """writes: (topic, message, receive_ns, new_connection). python3-rosbag caches one connection
    per topic; forgetting that cache makes its next write open a new connection record."""
    with rosbag.Bag(path, "w", chunk_threshold=CHUNK_THRESHOLD) as bag:
        for topic, msg, receive, new_connection in writes:
            if new_connection:
                bag._topic_connections.pop(topic, None)
            bag.write(topic, msg, ros_time(receive))


def topic_summary(rows, topic, ros1_type):
    mine = [(receive, serialize(msg), msg) for _, t, receive, msg in rows if t == topic]
    first = mine[0]
    return {
        "name": topic,
        "ros1_type": ros1_type,
        "ros2_type": ROS2_TYPES[ros1_type],
        "message_count": len(mine),
        "first_receive_ns": mine[0][0],
        "last_receive_ns": mine[-1][0],
        "first_message_bytes": len(first[1]),
        "first_message_hex": first[1].hex(),
        "first_message_sha256": hashlib.sha256(first[1]).hexdigest(),
        "total_bytes": sum(len(m[1]) for m in mine),
        "first_message": describe(first[2]),
    }


def describe(msg):
    header = getattr(msg, "header", None)
    out = {}
    if header is not None:
        out["header"] = {"seq": header.seq, "sec": header.stamp.secs, "nsec": header.stamp.nsecs,
                         "frame_id": header.frame_id}
    if isinstance(msg, PointCloud2):
        out.update(height=msg.height, width=msg.width, point_step=msg.point_step,
                   row_step=msg.row_step, is_dense=msg.is_dense,
                   fields=[{"name": f.name, "offset": f.offset, "datatype": f.datatype,
                            "count": f.count} for f in msg.fields],
                   first_point=list(struct.unpack_from("<ffffHf", msg.data, 0)))
    elif isinstance(msg, Imu):
        out.update(orientation=[msg.orientation.x, msg.orientation.y, msg.orientation.z,
                                msg.orientation.w],
                   orientation_covariance=list(msg.orientation_covariance),
                   angular_velocity=[msg.angular_velocity.x, msg.angular_velocity.y,
                                     msg.angular_velocity.z],
                   linear_acceleration=[msg.linear_acceleration.x, msg.linear_acceleration.y,
                                        msg.linear_acceleration.z])
    elif isinstance(msg, Float64MultiArray):
        out.update(dim=[{"label": d.label, "size": d.size, "stride": d.stride}
                        for d in msg.layout.dim],
                   data_offset=msg.layout.data_offset, data=list(msg.data))
    return out


def receive_order(rows, topics):
    """The order a reader must give: receive time, ties in storage (= writing) order."""
    indexed = sorted(enumerate(rows), key=lambda item: (item[1][2], item[0]))
    return [{"topic": topics.index(row[1]), "receive_ns": row[2],
             "bytes": len(serialize(row[3])), "fnv1a64": fnv1a64(serialize(row[3]))}
            for _, row in indexed]


def read_back(path):
    """What rosbag's own reader sees: per-topic (receive_ns, bytes) and the chunk layout."""
    with rosbag.Bag(path) as bag:
        per_topic = {}
        for topic, raw, t in bag.read_messages(raw=True):
            per_topic.setdefault(topic, []).append((t.to_nsec(), bytes(raw[1])))
        chunks = [{"pos": c.pos, "start_ns": c.start_time.to_nsec(), "end_ns": c.end_time.to_nsec()}
                  for c in bag._chunks]
        connections = sorted((c.id, c.topic, c.datatype) for c in bag._connections.values())
    return per_topic, chunks, connections


def check_against_rosbag(path, rows):
    per_topic, chunks, _ = read_back(path)
    for topic in {r[1] for r in rows}:
        written = sorted(((r[2], serialize(r[3])) for r in rows if r[1] == topic),
                         key=lambda x: x[0])
        if per_topic[topic] != written:
            sys.exit("%s: rosbag reads %s back differently" % (path, topic))
    return chunks


def overlapping(chunks):
    return sum(1 for a, b in zip(chunks, chunks[1:]) if b["start_ns"] <= a["end_ns"])


def small_bags(expected):
    t0 = STAMP0_NS + RECEIVE_DELAY_NS
    two = os.path.join(OUT, "two_connections.bag")
    writes = [(TOPIC_IMU, make_imu(0, t0 - RECEIVE_DELAY_NS), t0, False),
              (TOPIC_UWB, make_uwb(0, t0 - RECEIVE_DELAY_NS), t0 + 5_000_000, False),
              (TOPIC_IMU, make_imu(1, t0 + 9_000_000), t0 + 10_000_000, True),
              (TOPIC_IMU, make_imu(2, t0 + 19_000_000), t0 + 20_000_000, False)]
    write_with_forced_connections(two, writes)
    _, _, connections = read_back(two)
    expected["two_connections"] = {
        "path": "two_connections.bag",
        "connections": [{"id": i, "topic": t, "type": d} for i, t, d in connections],
        "topics": [{"name": TOPIC_IMU, "ros2_type": ROS2_TYPES["sensor_msgs/Imu"],
                    "message_count": 3},
                   {"name": TOPIC_UWB, "ros2_type": ROS2_TYPES["std_msgs/Float64MultiArray"],
                    "message_count": 1}],
        "receive_order": [{"topic": [TOPIC_IMU, TOPIC_UWB].index(t), "receive_ns": r,
                           "fnv1a64": fnv1a64(serialize(m))}
                          for t, m, r, _ in sorted(writes, key=lambda w: w[2])],
    }
    clash = os.path.join(OUT, "type_clash.bag")
    write_with_forced_connections(clash, [("/clash", make_imu(0, t0), t0, False),
                                          ("/clash", make_uwb(0, t0), t0 + 1, True)])
    _, _, connections = read_back(clash)
    expected["type_clash"] = {"path": "type_clash.bag", "topic": "/clash",
                              "connections": [{"id": i, "topic": t, "type": d}
                                              for i, t, d in connections]}
    with rosbag.Bag(os.path.join(OUT, "empty.bag"), "w"):
        pass
    expected["empty"] = {"path": "empty.bag"}


def main():
    os.makedirs(OUT, exist_ok=True)
    topics = [TOPIC_CLOUD, TOPIC_IMU, TOPIC_UWB]
    types = ["sensor_msgs/PointCloud2", "sensor_msgs/Imu", "std_msgs/Float64MultiArray"]
    expected = {
        "description": "Written by make_ros1_fixtures.py with python3-rosbag; every value below "
                       "comes from the messages it serialised and was checked by reading the bags "
                       "back with rosbag's own reader.",
        "generator": {"rosbag": "python3-rosbag 1.15.15 (Debian)",
                      "chunk_threshold": CHUNK_THRESHOLD},
        "topics_in_connection_order": topics,
        "bags": [],
    }
    rows = None
    for name, compression in [("s3e_none.bag", rosbag.Compression.NONE),
                              ("s3e_bz2.bag", rosbag.Compression.BZ2),
                              ("s3e_lz4.bag", rosbag.Compression.LZ4)]:
        path = os.path.join(OUT, name)
        unindexed = os.path.join(OUT, "s3e_unindexed.bag") if compression == "none" else None
        rows = write_s3e(path, compression, unindexed)
        chunks = check_against_rosbag(path, rows)
        if len(chunks) < 3 or overlapping(chunks) == 0:
            sys.exit("%s: expected several chunks with overlapping time ranges" % path)
        expected["bags"].append({"path": name, "compression": compression,
                                 "file_bytes": os.path.getsize(path), "chunks": chunks,
                                 "overlapping_chunk_pairs": overlapping(chunks)})
    expected["message_count"] = len(rows)
    expected["start_ns"] = min(r[2] for r in rows)
    expected["end_ns"] = max(r[2] for r in rows)
    expected["topics"] = [topic_summary(rows, t, ty) for t, ty in zip(topics, types)]
    expected["receive_order"] = receive_order(rows, topics)
    expected["unindexed"] = {"path": "s3e_unindexed.bag"}
    small_bags(expected)
    with open(os.path.join(OUT, "expected.json"), "w") as f:
        json.dump(expected, f, indent=1)
        f.write("\n")
    total = sum(os.path.getsize(os.path.join(OUT, n)) for n in os.listdir(OUT))
    print("wrote %s: %d bytes in all" % (OUT, total))


if __name__ == "__main__":
    main()
