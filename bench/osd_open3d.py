#!/usr/bin/env python3
"""Open3D's usual segmentation on OSD frames, for `vantage bench segment --osd DIR --open3d PY`.

Open3D 0.20 (pip install open3d==0.20.0; its wheel needs Debian's libusb-1.0-0). The pipeline
is the one people reach for: `segment_plane` (1 cm, 3 points, 1000 iterations), DBSCAN (eps 1 cm,
10 points) on the rest, and the target of a hint is the cluster of the non-plane point nearest
it (nothing when that point is DBSCAN noise).

Input: a JSON job that vantage writes: {"frames": [{"name", "path", "hints": [[x, y, z], ...]}]}
with the hints in the camera frame. Output (OUT folder): for every frame NAME.targets, the target
of each hint as a list of point indices into the file's points (input order, NaN kept), written
as one JSON line per hint, and times.json with the per-frame time of plane + DBSCAN (ms).
vantage computes the IoU from these, with the same labels and the same code as for its own.
"""

import json
import os
import sys
import time

import numpy as np
import open3d as o3d


def main():
    if len(sys.argv) != 3:
        sys.exit("usage: osd_open3d.py JOB.json OUT_DIR")
    job = json.load(open(sys.argv[1]))
    out = sys.argv[2]
    os.makedirs(out, exist_ok=True)
    # segment_plane's RANSAC draws from Open3D's global generator: seeded, so that a run repeats.
    o3d.utility.random.seed(0)
    times = []
    for frame in job["frames"]:
        pcd = o3d.io.read_point_cloud(
            frame["path"], remove_nan_points=False, remove_infinite_points=False
        )
        pts = np.asarray(pcd.points)
        finite = np.flatnonzero(np.isfinite(pts).all(axis=1))
        cloud = pcd.select_by_index(finite.tolist())
        start = time.perf_counter()
        _, plane = cloud.segment_plane(
            distance_threshold=0.01, ransac_n=3, num_iterations=1000
        )
        rest = cloud.select_by_index(plane, invert=True)
        labels = np.asarray(rest.cluster_dbscan(eps=0.01, min_points=10))
        elapsed = (time.perf_counter() - start) * 1e3
        times.append({"frame": frame["name"], "ms": elapsed})
        # Indices of the rest's points in the file's order.
        keep = np.ones(len(finite), dtype=bool)
        keep[np.asarray(plane, dtype=np.int64)] = False
        rest_index = finite[keep]
        rest_pts = np.asarray(rest.points)
        with open(os.path.join(out, frame["name"] + ".targets"), "w") as f:
            for hint in frame["hints"]:
                if len(rest_pts) == 0:
                    f.write("[]\n")
                    continue
                d = np.linalg.norm(rest_pts - np.asarray(hint), axis=1)
                label = labels[int(np.argmin(d))]
                members = [] if label < 0 else rest_index[labels == label].tolist()
                f.write(json.dumps(sorted(members)) + "\n")

    json.dump(times, open(os.path.join(out, "times.json"), "w"))


if __name__ == "__main__":
    main()
