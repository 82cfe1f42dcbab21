#!/usr/bin/env python3
"""hreg's ICP against Open3D's point-to-plane registration_icp on the exact problems
`hand_bench_reg export DIR` wrote: each bone's neutral truth cancellous vertices (source)
onto its jittered truth mesh in a pose (target vertices with our area-weighted vertex
normals), both from the same initial guess (the truth perturbed by 5 degrees and 2 mm).

    scripts/bench_open3d.py EXPORT_DIR [--repeats 3]

Same settings where the two have them: pairs farther than 5 mm are never used (ours:
IcpOptions::max_distance_mm; Open3D: max_correspondence_distance), at most 100 iterations,
relative convergence 1e-7, one thread (OMP_NUM_THREADS=1; ours runs single-threaded per
call). What differs: ours trims to the closest 90% of pairs and damps unconstrained
directions; Open3D uses every pair within the distance. Errors: rotation angle against the
truth, and displacement at the bone's centroid.

Prints one row per pose, a total, then JSON lines in the format of tests/bench/bench_util.h
for scripts/bench.sh. Exit 3 when Open3D cannot be installed.
"""
import argparse
import json
import math
import os
import resource
import statistics
import subprocess
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")


def ensure_open3d():
    try:
        import open3d  # noqa: F401
        return True
    except ImportError:
        pass
    print("installing open3d (pip install --quiet open3d)", file=sys.stderr)
    if subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "open3d"]).returncode != 0:
        return False
    try:
        import open3d  # noqa: F401
        return True
    except ImportError:
        return False


def errors(T, truth, c):
    import numpy as np
    R = T[:3, :3].T @ truth[:3, :3]
    rot = math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(R) - 1) / 2))))
    p = T[:3, :3] @ c + T[:3, 3]
    q = truth[:3, :3] @ c + truth[:3, 3]
    return rot, float(np.linalg.norm(p - q))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("export_dir")
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    if not ensure_open3d():
        print("open3d is not available", file=sys.stderr)
        return 3
    import numpy as np
    import open3d as o3d
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    pairs = json.load(open(os.path.join(a.export_dir, "pairs.json")))
    reg = o3d.pipelines.registration
    crit = reg.ICPConvergenceCriteria(relative_fitness=1e-7, relative_rmse=1e-7, max_iteration=100)
    rows = []
    for p in pairs:
        s = np.loadtxt(os.path.join(a.export_dir, p["stem"] + "-source.xyz"))
        t = np.loadtxt(os.path.join(a.export_dir, p["stem"] + "-target.xyzn"))
        src = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(s))
        tgt = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(t[:, :3]))
        tgt.normals = o3d.utility.Vector3dVector(t[:, 3:])
        init = np.array(p["init"])
        times = []
        for _ in range(a.repeats):
            t0 = time.perf_counter()
            r = reg.registration_icp(src, tgt, 5.0, init, reg.TransformationEstimationPointToPlane(), crit)
            times.append(time.perf_counter() - t0)
        rot, tr = errors(np.array(r.transformation), np.array(p["truth"]), np.array(p["centroid"]))
        rows.append({"name": p["name"], "o3d_s": statistics.median(times), "o3d_rot": rot, "o3d_tr": tr,
                     "ours_s": p["ours"]["seconds"], "ours_rot": p["ours"]["rot_deg"], "ours_tr": p["ours"]["trans_mm"]})
    med = lambda k: statistics.median(r[k] for r in rows)
    top = lambda k: max(r[k] for r in rows)
    ours_s, o3d_s = sum(r["ours_s"] for r in rows), sum(r["o3d_s"] for r in rows)
    print(f"{len(rows)} bone poses, same source points, target points and normals, initial guesses")
    print(f"{'':10} {'total s':>9} {'ms/pair':>8} {'rot med deg':>12} {'rot max deg':>12} {'trans med mm':>13} {'trans max mm':>13}")
    for who, k in (("ours", "ours"), ("open3d", "o3d")):
        tot = ours_s if who == "ours" else o3d_s
        print(f"{who:10} {tot:9.3f} {1000 * tot / len(rows):8.2f} {med(k + '_rot'):12.5f} {top(k + '_rot'):12.5f} "
              f"{med(k + '_tr'):13.5f} {top(k + '_tr'):13.5f}")
    print(f"ours is {o3d_s / ours_s:.2f}x the speed of Open3D (one thread each)")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    for who, k, tot in (("ours", "ours", ours_s), ("open3d", "o3d", o3d_s)):
        print(json.dumps({"stage": f"icp-vs-open3d ({who})", "size": f"{len(rows)} bone poses, 1 thread",
                          "seconds": tot, "peak_mb": peak,
                          "quality": f"rotation median {med(k + '_rot'):.4f}, max {top(k + '_rot'):.4f} deg; "
                                     f"translation median {med(k + '_tr'):.4f} mm"}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
