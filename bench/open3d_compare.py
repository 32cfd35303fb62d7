#!/usr/bin/env python3
"""Open3D 0.20's FPFH + RANSAC + ICP beside our registrar, on the same clouds (issue #4).

    cargo run --release -p registrar --example export_for_open3d -- /tmp/o3d-data
    python3 -m venv /tmp/o3d && /tmp/o3d/bin/pip install open3d==0.20.0   # needs libusb-1.0-0
    /tmp/o3d/bin/python bench/open3d_compare.py /tmp/o3d-data [--iterations 1000000]

For each exported view: the true class's template (as the sensor samples it) registered to the
target segment in 6-DOF, 5 mm voxels, normals oriented towards the sensor (target) and
consistently over the template, FPFH, RANSAC over feature matches (edge-length and distance
checkers) for --iterations, then point-to-point ICP; the pose error in the table plane (x, y,
yaw) against the truth, beside ours (registrar, all six classes, 3-DOF SAC-IA + ICP). A view is
right within 1 cm and 5°. Times are wall clock on this machine, Open3D with all its threads.
"""
import argparse
import json
import math
import pathlib
import time

import numpy as np
import open3d as o3d

reg = o3d.pipelines.registration


def prepare(path, voxel, towards=None):
    cloud = o3d.io.read_point_cloud(str(path))
    down = cloud.voxel_down_sample(voxel)
    down.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=3 * voxel, max_nn=30))
    if towards is not None:
        down.orient_normals_towards_camera_location(np.asarray(towards))
    else:
        down.orient_normals_consistent_tangent_plane(15)
    fpfh = reg.compute_fpfh_feature(
        down, o3d.geometry.KDTreeSearchParamHybrid(radius=5 * voxel, max_nn=100))
    return down, fpfh


def pose_error(transform, truth):
    x, y = transform[0, 3], transform[1, 3]
    yaw = math.atan2(transform[1, 0], transform[0, 0])
    dyaw = (yaw - truth["yaw"] + math.pi) % (2 * math.pi) - math.pi
    return math.hypot(x - truth["x"], y - truth["y"]) * 1e3, abs(math.degrees(dyaw))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("data", type=pathlib.Path)
    ap.add_argument("--iterations", type=int, default=1_000_000)
    ap.add_argument("--voxel", type=float, default=0.005)
    ap.add_argument("--template-normals", choices=["consistent", "up"], default="consistent",
                    help="orient the template's normals consistently over its surface, or all "
                         "towards a point 2 m above it")
    ap.add_argument("--no-mutual", action="store_true",
                    help="keep every feature match, not only mutual nearest ones")
    args = ap.parse_args()
    meta = json.loads((args.data / "views.json").read_text())
    o3d.utility.random.seed(0)
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    rows = []
    for v in meta["views"]:
        truth = v["truth"]
        started = time.perf_counter()
        tgt, tgt_f = prepare(args.data / v["target"], args.voxel, towards=v["sensor"])
        above = [0.0, 0.0, 2.0] if args.template_normals == "up" else None
        src, src_f = prepare(args.data / f"template_{truth['class']}.pcd", args.voxel, above)
        dist = 1.5 * args.voxel
        ransac = reg.registration_ransac_based_on_feature_matching(
            src, tgt, src_f, tgt_f, not args.no_mutual, dist,
            reg.TransformationEstimationPointToPoint(False), 3,
            [reg.CorrespondenceCheckerBasedOnEdgeLength(0.9),
             reg.CorrespondenceCheckerBasedOnDistance(dist)],
            reg.RANSACConvergenceCriteria(args.iterations, 0.999))
        icp = reg.registration_icp(src, tgt, args.voxel, ransac.transformation,
                                   reg.TransformationEstimationPointToPoint())
        ms = (time.perf_counter() - started) * 1e3
        mm, deg = pose_error(np.asarray(icp.transformation), truth)
        ours = v["ours"]
        rows.append((v["view"], v["handle_seen"], ms, mm, deg,
                     ours["ms_all_classes"], ours["error_mm"], ours["error_deg"]))
    print(f"{'view':>4} {'handle':>6} | {'Open3D ms':>9} {'mm':>7} {'deg':>7} | "
          f"{'ours ms':>8} {'mm':>6} {'deg':>6}   (Open3D: 1 class, {args.iterations} "
          f"iterations, {1e3 * args.voxel:g} mm voxels, mutual "
          f"{not args.no_mutual}; ours: {meta['classes']} classes)")
    for r in rows:
        print(f"{r[0]:>4} {100 * r[1]:>5.0f}% | {r[2]:>9.0f} {r[3]:>7.1f} {r[4]:>7.2f} | "
              f"{r[5]:>8.0f} {r[6]:>6.1f} {r[7]:>6.2f}")
    right = lambda mm, deg: mm <= 10.0 and deg <= 5.0
    o_ok = sum(right(r[3], r[4]) for r in rows)
    u_ok = sum(right(r[6], r[7]) for r in rows)
    o_ms = sum(r[2] for r in rows) / len(rows)
    u_ms = sum(r[5] for r in rows) / len(rows)
    print(f"right (≤ 1 cm, ≤ 5°): Open3D {o_ok}/{len(rows)}, ours {u_ok}/{len(rows)}; "
          f"mean time Open3D {o_ms:.0f} ms for one class, ours {u_ms:.0f} ms for "
          f"{meta['classes']}: ours {o_ms / u_ms:.1f}× faster "
          f"({o_ms / (u_ms / meta['classes']):.0f}× per class)")


if __name__ == "__main__":
    main()
