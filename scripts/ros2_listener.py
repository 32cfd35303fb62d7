#!/usr/bin/env python3
"""A ROS 2 subscriber without ROS: Eclipse Cyclone DDS's Python binding (`cyclonedds`, the DDS
inside rmw_cyclonedds) with the PointCloud2 type written from its ROS 2 definition. It takes
sensor_msgs/PointCloud2 on the topics given (as ROS 2 names them: /vantage/scan is DDS topic
rt/vantage/scan, type sensor_msgs::msg::dds_::PointCloud2_), with a default ROS 2 subscriber's
QoS (reliable, keep last 10, volatile), on the domain ROS_DOMAIN_ID names, and prints JSON: per
topic the messages taken, what the first held, and the latency of each (receive time − header
stamp, which vantage sets to the monotonic clock of this machine).

    python3 scripts/ros2_listener.py [--seconds 30] [--count 1] /vantage/scan /vantage/segments
"""

import argparse
import json
import os
import sys
import time

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from ros2_types import PointCloud2, dds_topic


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("topics", nargs="+")
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--count", type=int, default=1, help="messages per topic before it ends")
    args = ap.parse_args()
    domain = int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)
    dp = DomainParticipant(domain)
    qos = Qos(
        Policy.Reliability.Reliable(duration(seconds=1)),
        Policy.History.KeepLast(10),
        Policy.Durability.Volatile,
    )
    readers = {}
    for name in args.topics:
        topic = Topic(dp, dds_topic(name), PointCloud2, qos=qos)
        readers[name] = DataReader(dp, topic, qos=qos)
    got = {name: {"taken": 0, "latency_ms": []} for name in args.topics}
    deadline = time.monotonic() + args.seconds
    while time.monotonic() < deadline:
        if all(g["taken"] >= args.count for g in got.values()):
            break
        idle = True
        for name, reader in readers.items():
            for msg in reader.take(N=10):
                now = time.monotonic_ns()
                idle = False
                g = got[name]
                g["taken"] += 1
                stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
                g["latency_ms"].append((now - stamp) / 1e6)
                if "first" not in g:
                    g["first"] = {
                        "frame_id": msg.header.frame_id,
                        "width": msg.width,
                        "height": msg.height,
                        "point_step": msg.point_step,
                        "row_step": msg.row_step,
                        "data_bytes": len(msg.data),
                        "fields": [[f.name, f.offset, f.datatype, f.count] for f in msg.fields],
                    }
        if idle:
            time.sleep(0.005)
    json.dump({"domain": domain, "topics": got}, sys.stdout, indent=1)
    print()
    missing = [n for n, g in got.items() if g["taken"] == 0]
    if missing:
        print(f"nothing taken on {missing}", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
