#!/usr/bin/env python3
"""hseg's random walker against scikit-image's (mode 'cg_j'), bone by bone, on the exact
problems `hand_bench_seg export DIR` wrote: same box, same normalised intensities, same seeds
(this bone = 1, every other seed and the domain's rim = 2), same domain (outside it: label -1,
which skimage drops from the graph), same relative CG tolerance.

    scripts/bench_skimage.py EXPORT_DIR [--repeats 3] [--bones mc1,mc3,...]

Prints one row per bone and a total, then two JSON lines in the format of
tests/bench/bench_util.h for scripts/bench.sh. Exit 3 when scikit-image cannot be installed.

Beta. Ours:     w_ij = max(1e-6, exp(-beta (g_i - g_j)^2)) / h^2.
skimage 0.2x:   w_ij = exp(-(beta_sk / (10 std(data))) ((g_i - g_j) / h)^2) + 1e-10
(skimage/segmentation/random_walker_segmentation.py, _compute_weights_3d; std over the whole
array passed in). On an isotropic grid the two give the same linear system up to a common
factor 1/h^2 (which leaves the solution unchanged) when
    beta_sk = beta * 10 * std(data) * h^2,
computed per bone from the very array handed to skimage. What still differs: the weight floor
(ours 1e-6 relative, skimage 1e-10), skimage solves both labels' systems (we solve one and
take 1 - x), and its CG starts from 0 (ours from 0.5). Anisotropic grids have no exact
conversion (spacing is inside skimage's exponent, outside ours): the script refuses them.
"""
import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time
import warnings

# One thread, as our per-bone solves (numpy's BLAS would otherwise spread CG's dot products).
for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")


def ensure_skimage():
    try:
        import skimage  # noqa: F401
        import numpy  # noqa: F401
        return True
    except ImportError:
        pass
    print("installing scikit-image (pip install --quiet scikit-image numpy)", file=sys.stderr)
    r = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "scikit-image", "numpy"])
    if r.returncode != 0:
        return False
    try:
        import skimage  # noqa: F401
        return True
    except ImportError:
        return False


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("export_dir")
    ap.add_argument("--repeats", type=int, default=3, help="skimage runs per bone (median)")
    ap.add_argument("--bones", default="", help="comma-separated subset of the exported bones")
    a = ap.parse_args()
    if not ensure_skimage():
        print("scikit-image could not be installed: comparison skipped", file=sys.stderr)
        return 3
    import numpy as np
    import skimage
    from skimage.segmentation import random_walker
    from skimage.util import img_as_float

    index = json.load(open(os.path.join(a.export_dir, "index.json")))
    h = index["spacing"]
    if max(h) - min(h) > 1e-9 * max(h):
        print(f"anisotropic spacing {h}: no exact beta conversion to skimage", file=sys.stderr)
        return 2
    h = h[0]
    beta, tol = index["beta"], index["tolerance"]
    want = [b for b in a.bones.split(",") if b]
    bones = [b for b in index["bones"] if not want or b["name"] in want]

    def load(name, what, dtype, dims):
        nx, ny, nz = dims
        path = os.path.join(a.export_dir, f"{name}_{what}")
        return np.fromfile(path, dtype=dtype).reshape(nz, ny, nx)

    def dice(mask, truth, truth_total):
        # The truth outside the box counts as missed: compare against the bone's whole truth.
        inter = np.count_nonzero(mask & truth)
        return 2.0 * inter / (np.count_nonzero(mask) + truth_total)

    print(f"scikit-image {skimage.__version__}, numpy {np.__version__}; pose {index['pose']}, "
          f"{h} mm voxels, beta {beta} (ours), tol {tol}; skimage median of {a.repeats} runs, "
          f"ours median of 3 (one thread each)\n")
    hdr = ("bone", "unknowns", "ours s", "skimage s", "ratio", "CPU ratio", "Dice ours",
           "Dice skimage", "agree", "beta_sk")
    rows, tot = [], {"u": 0, "ours": 0.0, "sk": 0.0, "ours_cpu": 0.0, "sk_cpu": 0.0}
    dices_ours, dices_sk, notes, warned = [], [], [], {}
    for b in bones:
        name, dims = b["name"], b["dims"]
        g = load(name, "intensity.f32", np.float32, dims)
        seeds = load(name, "seeds.i32", np.int32, dims)
        dom = load(name, "domain.i32", np.int32, dims).astype(bool)
        ours = load(name, "ours.i32", np.int32, dims).astype(bool)
        truth = load(name, "truth.i32", np.int32, dims).astype(bool)
        labels = seeds.copy()
        labels[~dom] = -1
        std = float(img_as_float(g)[..., np.newaxis].std())  # what skimage divides by
        beta_sk = beta * 10.0 * std * h * h
        secs, cpu, caught = [], [], []
        for _ in range(a.repeats):
            with warnings.catch_warnings(record=True) as w:
                warnings.simplefilter("always")
                t, c = time.perf_counter(), time.process_time()
                out = random_walker(g, labels, beta=beta_sk, mode="cg_j", tol=tol,
                                    spacing=(h, h, h), return_full_prob=False)
                secs.append(time.perf_counter() - t)
                cpu.append(time.process_time() - c)
            caught = [str(x.message) for x in w]
        sk = out == 1
        unknowns = int(np.count_nonzero(labels == 0))
        if unknowns != b["unknowns"]:
            notes.append(f"{name}: {unknowns} free voxels here, {b['unknowns']} in ours")
        for m in set(caught):
            warned.setdefault(m, []).append(name)
        s_sk, c_sk = statistics.median(secs), statistics.median(cpu)
        s_ours, c_ours = b["ours_seconds"], b["ours_cpu_seconds"]
        d_ours = dice(ours, truth, b["truth_voxels_total"])
        d_sk = dice(sk, truth, b["truth_voxels_total"])
        agree = 2.0 * np.count_nonzero(ours & sk) / max(1, np.count_nonzero(ours) + np.count_nonzero(sk))
        dices_ours.append(d_ours)
        dices_sk.append(d_sk)
        tot["u"] += unknowns
        tot["ours"] += s_ours
        tot["sk"] += s_sk
        tot["ours_cpu"] += c_ours
        tot["sk_cpu"] += c_sk
        rows.append((name, str(unknowns), f"{s_ours:.3f}", f"{s_sk:.3f}", f"{s_sk / s_ours:.1f}x",
                     f"{c_sk / c_ours:.1f}x",
                     f"{d_ours:.4f}", f"{d_sk:.4f}", f"{agree:.4f}", f"{beta_sk:.3f}"))
        print(f"  {name}: ours {s_ours:.3f} s, skimage {s_sk:.3f} s", file=sys.stderr, flush=True)
    ratio, cpu_ratio = tot["sk"] / tot["ours"], tot["sk_cpu"] / tot["ours_cpu"]
    rows.append((f"total ({len(bones)})", str(tot["u"]), f"{tot['ours']:.3f}", f"{tot['sk']:.3f}",
                 f"{ratio:.1f}x", f"{cpu_ratio:.1f}x", f"{statistics.mean(dices_ours):.4f}",
                 f"{statistics.mean(dices_sk):.4f}", "", ""))
    w = [max(len(r[i]) for r in rows + [hdr]) for i in range(len(hdr))]
    fmt = "  ".join("{:<%d}" % n for n in w)
    print(fmt.format(*hdr))
    print(fmt.format(*("-" * n for n in w)))
    for r in rows[:-1]:
        print(fmt.format(*r))
    print(fmt.format(*("-" * n for n in w)))
    print(fmt.format(*rows[-1]))
    print("(s: wall seconds; ratio: skimage / ours, wall; CPU ratio: the same in CPU seconds, "
          "steadier on a shared machine; Dice vs truth/seg/p00-cancellous of each bone's own "
          "two-label result, before merging; total Dice: mean; agree: Dice of ours vs skimage)")
    for m, names in warned.items():
        notes.append(f"skimage warned on {len(names)} bones ({' '.join(names)}): {m}")
    for n in notes:
        print("note:", n)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    size = f"{len(bones)} bones p00 {h} mm, {tot['u']} unknowns"
    q_ours = (f"per-bone solves, 1 thread; Dice min {min(dices_ours):.4f} mean "
              f"{statistics.mean(dices_ours):.4f}")
    q_sk = (f"time skimage/ours {ratio:.2f} (CPU {cpu_ratio:.2f}); Dice min {min(dices_sk):.4f} mean "
            f"{statistics.mean(dices_sk):.4f}")
    for stage, s, q in (("hseg random walker", tot["ours"], q_ours),
                        ("skimage random_walker cg_j", tot["sk"], q_sk)):
        print(json.dumps({"stage": stage, "size": size, "seconds": round(s, 6),
                          "peak_mb": round(peak, 1), "quality": q}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
