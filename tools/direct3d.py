#!/usr/bin/python3
"""The direct3d peer of `stipple bench`: Open3D's sample_points_poisson_disk(N)
(weighted sample elimination, Yuksel 2015) on a triangle mesh built from the same 3D
points. Times the sampling call only (mesh loading is not counted), on whatever CPUs
the caller allows (the bench pins itself to one core).

    direct3d.py MESH.ply N OUT.xyz [--runs R] [--seed S]

Writes the last run's points as raw little-endian float32 x y z triples and prints
{"ms": [...], "count": n} on stdout.
"""
import argparse
import json
import sys
import time

import numpy
import open3d


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mesh")
    ap.add_argument("n", type=int)
    ap.add_argument("out")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    mesh = open3d.io.read_triangle_mesh(args.mesh)
    if len(mesh.triangles) == 0:
        print(f"{args.mesh}: no triangles", file=sys.stderr)
        return 2
    times = []
    points = None
    for r in range(args.runs):
        open3d.utility.random.seed(args.seed + r)
        t0 = time.perf_counter()
        pcd = mesh.sample_points_poisson_disk(args.n)
        times.append(1000 * (time.perf_counter() - t0))
        points = numpy.asarray(pcd.points, dtype="<f4")
    points.tofile(args.out)
    print(json.dumps({"ms": times, "count": int(points.shape[0])}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
