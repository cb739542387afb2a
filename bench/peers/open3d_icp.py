#!/usr/bin/env python3
"""Open3D's point-to-plane ICP for bench/registration.

Reads the scan (source, PLY x y z) and the design's dense sampling (target, PLY x y z nx ny nz),
runs o3d.pipelines.registration.registration_icp with TransformationEstimationPointToPlane from
the given pre-alignment, and prints one JSON line on stdout:

  {"transform": [16 numbers, row-major design_from_scan], "iterations": n, "converged": bool,
   "icp_s": ..., "kdtree_s": ..., "fitness": ..., "inlier_rmse_mm": ..., "open3d": "0.16.1"}

icp_s is the registration_icp call alone; it builds its own KD-tree of the target inside, which
kdtree_s times separately (a second build, outside the call). Open3D's result has no iteration
count, so the ICP runs with Debug verbosity and its "ICP Iteration #k" log lines are counted.
Without open3d it prints {"missing": "..."} and exits with 3.
"""

import argparse
import ctypes
import json
import os
import sys
import tempfile
import time


def parse_args():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--source", required=True, help="scan PLY (x y z)")
    parser.add_argument("--target", required=True, help="design sampling PLY (x y z nx ny nz)")
    parser.add_argument("--guess", required=True, help="16 comma-separated numbers, row-major")
    parser.add_argument("--max-correspondence-mm", type=float, required=True)
    parser.add_argument("--max-iterations", type=int, required=True)
    parser.add_argument("--fitness-change", type=float, required=True)
    parser.add_argument("--rmse-change-mm", type=float, required=True)
    return parser.parse_args()


def run_logging_stdout_to(log_file, function):
    """Runs function() with file descriptor 1 (where Open3D's C++ logger writes) sent to
    log_file, so that our own stdout carries only the JSON line."""
    libc = ctypes.CDLL(None)
    sys.stdout.flush()
    saved = os.dup(1)
    os.dup2(log_file.fileno(), 1)
    try:
        return function()
    finally:
        libc.fflush(None)
        os.dup2(saved, 1)
        os.close(saved)


def main():
    args = parse_args()
    try:
        import numpy as np
        import open3d as o3d
    except ImportError as error:
        print(json.dumps({"missing": f"{sys.executable}: {error}"}))
        return 3

    source = o3d.io.read_point_cloud(args.source)
    target = o3d.io.read_point_cloud(args.target)
    if len(source.points) == 0 or len(target.points) == 0 or not target.has_normals():
        print(json.dumps({"error": "could not read the scan or the target (with normals)"}))
        return 2
    guess = np.array([float(x) for x in args.guess.split(",")]).reshape(4, 4)

    start = time.perf_counter()
    o3d.geometry.KDTreeFlann(target)
    kdtree_s = time.perf_counter() - start

    registration = o3d.pipelines.registration
    criteria = registration.ICPConvergenceCriteria(
        relative_fitness=args.fitness_change,
        relative_rmse=args.rmse_change_mm,
        max_iteration=args.max_iterations)

    def icp():
        begin = time.perf_counter()
        result = registration.registration_icp(
            source, target, args.max_correspondence_mm, guess,
            registration.TransformationEstimationPointToPlane(), criteria)
        return result, time.perf_counter() - begin

    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Debug)
    with tempfile.TemporaryFile(mode="w+") as log:
        result, icp_s = run_logging_stdout_to(log, icp)
        log.seek(0)
        iterations = sum(1 for line in log if "ICP Iteration #" in line)
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Warning)

    print(json.dumps({
        "transform": np.asarray(result.transformation).reshape(-1).tolist(),
        "iterations": iterations,
        # Open3D stops early only by its convergence test; all iterations used = the cap.
        "converged": iterations < args.max_iterations,
        "icp_s": icp_s,
        "kdtree_s": kdtree_s,
        "fitness": result.fitness,
        "inlier_rmse_mm": result.inlier_rmse,
        "open3d": o3d.__version__,
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main())
