#!/usr/bin/env python3
"""A ROS 2 camera without ROS: Eclipse Cyclone DDS's Python binding (`cyclonedds`, the DDS
inside rmw_cyclonedds) publishes a PCD file as sensor_msgs/PointCloud2 on TOPIC, again and
again at --rate, with a camera driver's QoS (best effort, keep last 5) and the layout a Kinect
driver writes (rosbags_bag.py's: x y z float32 and rgb, 32 bytes a point); with --pose it also
latches the camera's pose on /tf_static (world -> FRAME, reliable, transient local), as
tf2's static broadcaster does. Meanwhile it listens, as a default ROS 2 subscriber (reliable,
keep last 10), for what vantage answers: /vantage/segments, /vantage/command and
/vantage/next_view. It publishes until SIGTERM or SIGINT (or --seconds), as a camera does,
then prints JSON of what it heard; exit 1 when a topic wanted was never heard. With
--bad, halfway between two clouds it sends one that must be dropped, in turn: a PointCloud2
without z, one whose data is cut short, and a geometry_msgs/PoseStamped on the same topic (a
wrong type, from a second participant).

    python3 scripts/ros2_camera.py A.pcd [--topic T] [--frame F] [--rate HZ] [--pose x,y,z,qx,qy,qz,qw]
"""

import argparse
import json
import os
import signal
import sys
import time

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from ros2_types import (Command, Header, Point, PointCloud2, Pose, PoseStamped, Quaternion,
                        TFMessage, Time, dds_topic)
from rosbags_bag import TS, cloud_message, transform


def to_cyclone(kind, msg, msgtype):
    """A rosbags message as Cyclone's type, through the CDR both speak."""
    return kind.deserialize(bytes(TS.serialize_cdr(msg, msgtype)))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("pcd")
    ap.add_argument("--topic", default="/camera/depth_registered/points")
    ap.add_argument("--frame", default="camera_rgb_optical_frame")
    ap.add_argument("--rate", type=float, default=2.0)
    ap.add_argument("--seconds", type=float, default=90.0)
    ap.add_argument("--pose", help="camera in world, x,y,z,qx,qy,qz,qw, on /tf_static")
    ap.add_argument("--want", default="/vantage/segments,/vantage/command,/vantage/next_view")
    ap.add_argument("--bad", action="store_true", help="a bad sample between two clouds")
    args = ap.parse_args()
    domain = int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)
    dp = DomainParticipant(domain)
    sensor_qos = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(5),
                     Policy.Durability.Volatile)
    latched = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(1),
                  Policy.Durability.TransientLocal)
    default = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(10),
                  Policy.Durability.Volatile)
    cloud_type = "sensor_msgs/msg/PointCloud2"
    camera = DataWriter(dp, Topic(dp, dds_topic(args.topic), PointCloud2, qos=sensor_qos),
                        qos=sensor_qos)
    if args.pose:
        x, y, z, qx, qy, qz, qw = (float(v) for v in args.pose.split(","))
        tf = DataWriter(dp, Topic(dp, dds_topic("/tf_static"), TFMessage, qos=latched),
                        qos=latched)
        tf.write(to_cyclone(TFMessage, transform("world", args.frame, 0, (x, y, z),
                                                  (qx, qy, qz, qw)), "tf2_msgs/msg/TFMessage"))
    bad = []
    if args.bad:
        no_z = cloud_message(args.pcd, args.frame, 0)
        no_z.fields = [f for f in no_z.fields if f.name != "z"]
        short = cloud_message(args.pcd, args.frame, 0)
        short.data = short.data[: len(short.data) // 2]
        other = DomainParticipant(domain)
        wrong = DataWriter(other, Topic(other, dds_topic(args.topic), PoseStamped, qos=sensor_qos),
                           qos=sensor_qos)
        pose = PoseStamped(header=Header(stamp=Time(sec=0, nanosec=0), frame_id=args.frame),
                           pose=Pose(position=Point(x=0.0, y=0.0, z=0.0),
                                     orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)))
        bad = [(camera, to_cyclone(PointCloud2, no_z, cloud_type)),
               (camera, to_cyclone(PointCloud2, short, cloud_type)),
               (wrong, pose)]
    sent_bad = 0
    next_bad = time.monotonic() + 0.5 / args.rate
    kinds = {"/vantage/segments": PointCloud2, "/vantage/command": Command,
             "/vantage/next_view": PoseStamped, "/vantage/grasp": PoseStamped}
    want = [t for t in args.want.split(",") if t]
    readers = {t: DataReader(dp, Topic(dp, dds_topic(t), kinds[t], qos=default), qos=default)
               for t in want}
    got = {t: {"taken": 0} for t in want}
    published = 0
    next_cloud = time.monotonic()
    deadline = time.monotonic() + args.seconds
    stop = []
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.append(True))
    while time.monotonic() < deadline and not stop:
        if time.monotonic() >= next_cloud:
            msg = cloud_message(args.pcd, args.frame, time.time_ns())
            camera.write(to_cyclone(PointCloud2, msg, cloud_type))
            published += 1
            next_cloud += 1.0 / args.rate
        if bad and time.monotonic() >= next_bad:
            writer, sample = bad[sent_bad % len(bad)]
            writer.write(sample)
            sent_bad += 1
            next_bad += 1.0 / args.rate
        for t, reader in readers.items():
            for m in reader.take(N=10):
                g = got[t]
                g["taken"] += 1
                if "first" in g:
                    continue
                if isinstance(m, PointCloud2):
                    g["first"] = {"width": m.width, "height": m.height,
                                  "point_step": m.point_step, "data_bytes": len(m.data),
                                  "fields": [f.name for f in m.fields],
                                  "frame_id": m.header.frame_id}
                elif isinstance(m, Command):
                    g["first"] = {"kind": m.kind, "seq": m.stamp.seq, "theta": m.theta,
                                  "torso": m.torso, "why": m.why}
                else:
                    p = m.pose.position
                    q = m.pose.orientation
                    g["first"] = {"frame_id": m.header.frame_id,
                                  "position": [p.x, p.y, p.z],
                                  "orientation": [q.x, q.y, q.z, q.w]}
        time.sleep(0.01)
    json.dump({"domain": domain, "published": published, "bad": sent_bad, "topics": got}, sys.stdout, indent=1)
    print()
    missing = [t for t, g in got.items() if not g["taken"]]
    if missing:
        print(f"nothing heard on {missing}", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
