#!/usr/bin/env python3
"""Writes a ROS 2 bag (rosbag2 folder, MCAP storage) with the `rosbags` package — a recorder
nobody here wrote — from binary PCD files: each file one sensor_msgs/msg/PointCloud2 on TOPIC
(x y z float32 and rgb, 32 bytes a point with padding, as a Kinect driver lays them out,
organised clouds kept organised), with the camera placed by /tf_static (world → base_link) and
/tf (base_link → FRAME, a sample before and after the clouds).

    python3 scripts/rosbags_bag.py OUT_DIR --pose x,y,z,qx,qy,qz,qw [--topic T] [--frame F]
                                   [--compress] [--rise M] A.pcd [B.pcd ...]

--pose is the camera's pose in `world` (sensor → world), halfway between the two /tf samples;
with --rise the camera is M metres higher at the second than at the first. The tests use it to check that
`vantage run --source OUT_DIR` reads a third party's bag and its transforms.
"""

import argparse
import sys

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.typesys import Stores, get_typestore

TS = get_typestore(Stores.ROS2_HUMBLE)
T = TS.types
PCD_TYPES = {("F", 4): "<f4", ("F", 8): "<f8", ("U", 4): "<u4", ("U", 1): "u1", ("I", 4): "<i4"}


def read_binary_pcd(path):
    """x, y, z (float32) and rgb (uint32, 0 without), width, height of a `DATA binary` PCD."""
    with open(path, "rb") as f:
        data = f.read()
    header = {}
    at = 0
    while True:
        end = data.index(b"\n", at)
        line = data[at:end].decode("ascii").strip()
        at = end + 1
        if not line or line.startswith("#"):
            continue
        key, *values = line.split()
        header[key] = values
        if key == "DATA":
            break
    if header["DATA"][0] != "binary":
        sys.exit(f"{path}: DATA {header['DATA'][0]}, this script reads binary PCD only")
    fields, sizes, types = header["FIELDS"], [int(s) for s in header["SIZE"]], header["TYPE"]
    counts = [int(c) for c in header.get("COUNT", ["1"] * len(fields))]
    dtype = np.dtype([
        (name, PCD_TYPES[(t, s)]) if c == 1 else (name, PCD_TYPES[(t, s)], (c,))
        for name, s, t, c in zip(fields, sizes, types, counts)
    ])
    width, height = int(header["WIDTH"][0]), int(header["HEIGHT"][0])
    points = np.frombuffer(data, dtype=dtype, count=width * height, offset=at)
    rgb = None
    for name in ("rgb", "rgba"):
        if name in fields:
            rgb = points[name].view("<u4")
    return points, rgb, width, height


def cloud_message(path, frame, stamp_ns):
    points, rgb, width, height = read_binary_pcd(path)
    step = 32
    out = np.zeros(width * height, dtype=np.dtype(
        {"names": ["x", "y", "z", "rgb"], "formats": ["<f4", "<f4", "<f4", "<u4"],
         "offsets": [0, 4, 8, 16], "itemsize": step}))
    for axis in "xyz":
        out[axis] = points[axis]
    if rgb is not None:
        out["rgb"] = rgb
    field = T["sensor_msgs/msg/PointField"]
    fields = [field(name=n, offset=o, datatype=7, count=1) for n, o in
              (("x", 0), ("y", 4), ("z", 8), ("rgb", 16))]
    return T["sensor_msgs/msg/PointCloud2"](
        header=header(frame, stamp_ns),
        height=height, width=width, fields=fields, is_bigendian=False,
        point_step=step, row_step=step * width,
        data=np.frombuffer(out.tobytes(), dtype=np.uint8),
        is_dense=bool(np.isfinite(out["x"]).all()),
    )


def header(frame, stamp_ns):
    stamp = T["builtin_interfaces/msg/Time"](sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)
    return T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)


def transform(parent, child, stamp_ns, xyz, q):
    tr = T["geometry_msgs/msg/Transform"](
        translation=T["geometry_msgs/msg/Vector3"](x=xyz[0], y=xyz[1], z=xyz[2]),
        rotation=T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]),
    )
    stamped = T["geometry_msgs/msg/TransformStamped"](
        header=header(parent, stamp_ns), child_frame_id=child, transform=tr)
    return T["tf2_msgs/msg/TFMessage"](transforms=[stamped])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out")
    ap.add_argument("pcds", nargs="+")
    ap.add_argument("--pose", required=True, help="camera in world: x,y,z,qx,qy,qz,qw")
    ap.add_argument("--topic", default="/camera/depth_registered/points")
    ap.add_argument("--frame", default="camera_rgb_optical_frame")
    ap.add_argument("--compress", action="store_true", help="zstd chunks")
    ap.add_argument("--rise", type=float, default=0.0,
                    help="metres the camera rises between the two /tf samples")
    args = ap.parse_args()
    x, y, z, qx, qy, qz, qw = (float(v) for v in args.pose.split(","))
    # world → base_link: 0.5 m along x; base_link → camera: the rest of the pose (the rotation
    # whole, the translation less that 0.5 m).
    base = (0.5, 0.0, 0.0)
    start = 1_700_000_000 * 10**9
    period = 500_000_000
    cloud_t = TS.types["sensor_msgs/msg/PointCloud2"].__msgtype__
    tf_t = TS.types["tf2_msgs/msg/TFMessage"].__msgtype__
    writer = Writer(args.out, version=9, storage_plugin=StoragePlugin.MCAP)
    if args.compress:
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    with writer as w:
        static = w.add_connection("/tf_static", tf_t, typestore=TS)
        dynamic = w.add_connection("/tf", tf_t, typestore=TS)
        clouds = w.add_connection(args.topic, cloud_t, typestore=TS)
        w.write(static, start, TS.serialize_cdr(
            transform("world", "base_link", start, base, (0, 0, 0, 1)), tf_t))
        camera = (x - base[0], y - base[1], z - base[2])
        end = start + period * (len(args.pcds) + 1)
        # The camera rises --rise metres from the first /tf sample to the last, so that each
        # cloud's pose is an interpolation: cloud k (from 1) of n is at k/(n+1) of the way.
        for t, dz in ((start, -args.rise / 2), (end, args.rise / 2)):
            at = (camera[0], camera[1], camera[2] + dz)
            w.write(dynamic, t, TS.serialize_cdr(
                transform("base_link", args.frame, t, at, (qx, qy, qz, qw)), tf_t))
        for k, path in enumerate(args.pcds):
            t = start + period * (k + 1)
            w.write(clouds, t, TS.serialize_cdr(cloud_message(path, args.frame, t), cloud_t))
    print(f"wrote {len(args.pcds)} clouds on {args.topic} to {args.out}")


if __name__ == "__main__":
    main()
