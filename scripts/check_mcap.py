#!/usr/bin/env python3
"""Reads a vantage MCAP log with the Python reader the ROS 2 world uses (mcap-ros2-support):
every message of every channel must decode against the schema stored in the file.

    pip install mcap-ros2-support && python3 scripts/check_mcap.py runs/scene1-greedy-seed0.mcap
"""
import sys
from collections import Counter

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def main(path: str) -> int:
    counts: Counter = Counter()
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            counts[(channel.topic, schema.name)] += 1
            if schema.name == "sensor_msgs/msg/PointCloud2":
                assert len(decoded.data) == decoded.width * decoded.point_step, channel.topic
        for topic, schema in sorted(counts):
            print(f"{topic:28} {schema:34} {counts[(topic, schema)]:4} messages")
        channels = {c.topic for c in summary.channels.values()}
        print(f"{len(channels)} channels, {sum(counts.values())} messages decoded, profile "
              f"{reader.get_header().profile!r}, metadata: "
              f"{sorted(m.name for m in reader.iter_metadata())}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
