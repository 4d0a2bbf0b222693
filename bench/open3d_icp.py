#!/usr/bin/env python3
"""Open3D's point-to-plane ICP, the peer of `osteoscale fit --refine surface` in
bench/command_bench.cpp: SOURCE.stl onto TARGET.stl from the landmark fit START.json
(y = s R x + v, the mirror included), for ITERATIONS iterations at most, on every vertex
of both meshes (duplicates welded, as osteoscale reads them) with the target's vertex
normals. Prints its own figures as "name value" lines: the whole run is timed from outside.

    python3 bench/open3d_icp.py SOURCE.stl TARGET.stl START.json ITERATIONS
"""

import json
import sys
import time

import numpy as np
import open3d as o3d


def main(source_path, target_path, start_path, iterations):
    began = time.perf_counter()
    source = o3d.io.read_triangle_mesh(source_path).remove_duplicated_vertices()
    target = o3d.io.read_triangle_mesh(target_path).remove_duplicated_vertices()
    target.compute_vertex_normals()
    source_points = o3d.geometry.PointCloud(source.vertices)
    target_points = o3d.geometry.PointCloud(target.vertices)
    target_points.normals = target.vertex_normals
    with open(start_path) as f:
        fit = json.load(f)
    start = np.eye(4)
    start[:3, :3] = fit["scale"] * np.array(fit["rotation"])
    start[:3, 3] = fit["translation"]
    loaded = time.perf_counter()
    result = o3d.pipelines.registration.registration_icp(
        source_points, target_points, 5.0, start,
        o3d.pipelines.registration.TransformationEstimationPointToPlane(),
        o3d.pipelines.registration.ICPConvergenceCriteria(max_iteration=iterations))
    done = time.perf_counter()
    print("load_s", loaded - began)
    print("icp_s", done - loaded)
    print("vertices", len(source.vertices) + len(target.vertices))
    print("fitness", result.fitness)
    print("inlier_rmse_mm", result.inlier_rmse)


if __name__ == "__main__":
    if len(sys.argv) != 5:
        raise SystemExit(__doc__)
    main(sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]))
