#!/usr/bin/env python3
"""htet's soft-tissue tets against fTetWild's on the same domain: inside the remeshed skin
(TET_DIR/outer.obj), outside the remeshed bones (TET_DIR/inner.obj), both as htet wrote them.

    scripts/bench_tetwild.py TET_DIR [--runs 3] [--threads 1] [--edge-mm 2.5] [--epsilon 1e-3]

Why: fTetWild is the robust alternative the paper's authors used for the bone union. Here it
is only a peer for time and quality; no tool of ours depends on it. It comes from PyPI's
pytetwild (pip-installed when missing).

How fTetWild is run: pytetwild's CSG entry point (fTetWild's --csg) with the tree
{"operation": "difference", "left": outer.obj, "right": inner.obj}, so fTetWild's own
per-surface winding numbers pick the region; target edge length --edge-mm (given to it
relative to the bounding-box diagonal, as it takes it), envelope --epsilon (relative to that
diagonal; fTetWild's default), stop energy 10 and 80 optimisation passes (its defaults),
no coarsening, --threads threads. Seconds: median wall time of --runs calls, file reading
included; the mesh figures are those of the last run.

htet's row: its per-step "seconds" and tet/vertex counts from TET_DIR/summary.json; its time
in the table is the "tetgen" step, the one that does what fTetWild does here (tets from given
surfaces). Its hand.ele comes after joint tets were removed, so its volume is short of the
domain's by those. Both meshes' quality figures come from the same numpy code below: minimum
dihedral angle, share of tets whose minimum dihedral is under 10 degrees, mean radius ratio
3 r_in / R_circ (1 for the regular tet), volume. htet keeps the input surfaces as its
boundary; fTetWild does not, so its boundary vertices' distances to the input surfaces are
measured (exactly, point to triangle).

Prints one table, then JSON lines in the format of tests/bench/bench_util.h. Exit 3 when
pytetwild cannot be installed, 4 when fTetWild fails on this input.
"""
import argparse
import importlib.util
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from importlib.metadata import version

import numpy as np


def load_ftetwild():
    """pytetwild's compiled wrapper, or None. pytetwild 0.4.2's __init__ imports pyvista (only
    an optional extra) and fails without it; the compiled module needs nothing else, so it is
    then loaded straight from the installed package."""
    if importlib.util.find_spec("pytetwild") is None:
        print("installing pytetwild (pip install --quiet pytetwild numpy)", file=sys.stderr)
        cmd = [sys.executable, "-m", "pip", "install", "--quiet", "pytetwild", "numpy"]
        if subprocess.run(cmd).returncode != 0 or importlib.util.find_spec("pytetwild") is None:
            return None
    try:
        import pytetwild
        return pytetwild.PyfTetWildWrapper
    except ImportError as e:
        print(f"note: import pytetwild failed ({e}); loading its PyfTetWildWrapper directly",
              file=sys.stderr)
    pkg = os.path.dirname(importlib.util.find_spec("pytetwild").origin)
    so = [f for f in os.listdir(pkg) if f.startswith("PyfTetWildWrapper") and f.endswith((".so", ".pyd"))]
    if not so:
        return None
    spec = importlib.util.spec_from_file_location("PyfTetWildWrapper", os.path.join(pkg, so[0]))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def read_obj(path):
    v, f = [], []
    for line in open(path):
        if line.startswith("v "):
            v.append([float(x) for x in line.split()[1:4]])
        elif line.startswith("f "):
            f.append([int(x.split("/")[0]) - 1 for x in line.split()[1:4]])
    return np.array(v), np.array(f, dtype=np.int64)


def read_tetgen(path, cols):
    """Rows of a TetGen .node/.ele file (comments skipped), columns `cols`, indices made 0-based."""
    lines = [l for l in open(path) if l.strip() and not l.lstrip().startswith("#")]
    rows = np.loadtxt(lines[1:1 + int(lines[0].split()[0])], ndmin=2)
    return rows[:, 0].astype(np.int64)[0], rows[:, cols]


def quality(V, T):
    """Per tet: minimum dihedral angle (degrees), radius ratio 3 r_in / R_circ, signed volume."""
    P = V[T]
    e1, e2, e3 = (P[:, i] - P[:, 0] for i in (1, 2, 3))
    six_v = np.einsum("ij,ij->i", e1, np.cross(e2, e3))
    # Face i is opposite vertex i; its normal is turned away from that vertex.
    opp = ((1, 2, 3), (0, 2, 3), (0, 1, 3), (0, 1, 2))
    N = np.stack([np.cross(P[:, b] - P[:, a], P[:, c] - P[:, a]) for a, b, c in opp], 1)
    N *= -np.sign(np.einsum("ijk,ijk->ij", N, P - P[:, [1, 0, 0, 0]]))[..., None]
    area2 = np.linalg.norm(N, axis=2)
    U = N / area2[..., None]
    cos = np.stack([np.einsum("ij,ij->i", U[:, i], U[:, j]) for i in range(4) for j in range(i + 1, 4)], 1)
    min_dihedral = np.degrees(np.pi - np.arccos(np.clip(cos, -1, 1)).max(1))
    sq = lambda e: np.einsum("ij,ij->i", e, e)[:, None]
    centre = (sq(e1) * np.cross(e2, e3) + sq(e2) * np.cross(e3, e1) + sq(e3) * np.cross(e1, e2)) / (2 * six_v[:, None])
    r_in = np.abs(six_v) / area2.sum(1)  # 3 V / total area = |6V| / (sum of doubled areas)
    return min_dihedral, 3 * r_in / np.linalg.norm(centre, axis=1), six_v / 6


def point_triangle_distance(p, a, b, c):
    """Distance from p[i] to triangle (a[i], b[i], c[i]), all (n, 3)."""
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    h = np.einsum("ij,ij->i", p - a, n)
    q = p - h[:, None] * n
    inside = np.ones(len(p), bool)
    edge = np.full(len(p), np.inf)
    for u, v in ((a, b), (b, c), (c, a)):
        inside &= np.einsum("ij,ij->i", np.cross(v - u, q - u), n) >= 0
        e = v - u
        t = np.clip(np.einsum("ij,ij->i", p - u, e) / np.einsum("ij,ij->i", e, e), 0, 1)
        edge = np.minimum(edge, np.linalg.norm(p - u - t[:, None] * e, axis=1))
    return np.where(inside, np.abs(h), edge)


def surface_distance(P, V, F, reach=2.0):
    """Exact distance from each point of P to the triangles F of V. Triangles are binned by
    centroid in cubes of side reach + (largest centroid-to-corner distance), so every triangle
    within `reach` of a point lies in the 27 cubes around the point's cube; a point with nothing
    that close is measured against all triangles."""
    A, B, C = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    g = (A + B + C) / 3
    side = reach + max(np.linalg.norm(X - g, axis=1).max() for X in (A, B, C))
    bins, groups = {}, {}
    for i, k in enumerate(map(tuple, np.floor(g / side).astype(np.int64))):
        bins.setdefault(k, []).append(i)
    for i, k in enumerate(map(tuple, np.floor(P / side).astype(np.int64))):
        groups.setdefault(k, []).append(i)
    out = np.full(len(P), np.inf)
    near = [(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)]
    for (x, y, z), pts in groups.items():
        tri = [t for i, j, k in near for t in bins.get((x + i, y + j, z + k), ())]
        if tri:
            pi, ti = np.repeat(pts, len(tri)), np.tile(tri, len(pts))
            out[pts] = point_triangle_distance(P[pi], A[ti], B[ti], C[ti]).reshape(len(pts), -1).min(1)
    for i in np.nonzero(out > reach)[0]:
        out[i] = point_triangle_distance(np.broadcast_to(P[i], A.shape), A, B, C).min()
    return out


def boundary_vertices(T):
    faces = np.sort(np.concatenate([T[:, [1, 2, 3]], T[:, [0, 2, 3]], T[:, [0, 1, 3]], T[:, [0, 1, 2]]]), 1)
    u, count = np.unique(faces, axis=0, return_counts=True)
    return np.unique(u[count == 1])


def run_ftetwild(W, csg, a, diag, log):
    """One fTetWild call, its console output sent to `log`; (vertices, tets, seconds)."""
    sys.stdout.flush(), sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    with open(log, "a") as f:
        os.dup2(f.fileno(), 1), os.dup2(f.fileno(), 2)
        try:
            t0 = time.perf_counter()
            V, T, _ = W.tetrahedralize_csg(csg, a.epsilon, a.edge_mm / diag, 10.0, False, a.threads, 6, False)
            seconds = time.perf_counter() - t0
        finally:
            os.dup2(saved[0], 1), os.dup2(saved[1], 2)
            os.close(saved[0]), os.close(saved[1])
    used, T = np.unique(np.asarray(T), return_inverse=True)  # fTetWild leaves removed tets' vertices
    return np.asarray(V)[used], T.reshape(-1, 4), seconds


def figures(V, T):
    dih, rr, vol = quality(V, T)
    flipped = int(np.sum(np.sign(vol) != np.sign(np.median(vol))))
    return {"tets": len(T), "vertices": len(V), "min_dih": dih.min(), "share_lt10": np.mean(dih < 10),
            "mean_rr": rr.mean(), "volume": np.abs(vol).sum(), "flipped": flipped}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("tet_dir")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--threads", type=int, default=1, help="fTetWild threads (default 1)")
    ap.add_argument("--edge-mm", type=float, default=2.5, help="fTetWild target edge length")
    ap.add_argument("--epsilon", type=float, default=1e-3, help="fTetWild envelope / bbox diagonal")
    a = ap.parse_args()
    d = os.path.abspath(a.tet_dir)
    summary = json.load(open(os.path.join(d, "summary.json")))
    ov, of = read_obj(os.path.join(d, "outer.obj"))
    iv, iF = read_obj(os.path.join(d, "inner.obj"))
    SV, SF = np.vstack([ov, iv]), np.vstack([of, iF + len(ov)])
    diag = float(np.linalg.norm(SV.max(0) - SV.min(0)))
    base, nodes = read_tetgen(os.path.join(d, "hand.node"), [1, 2, 3])
    _, ele = read_tetgen(os.path.join(d, "hand.ele"), [1, 2, 3, 4])
    htet = figures(nodes, ele.astype(np.int64) - base)
    steps = summary["seconds"]

    W = load_ftetwild()
    if W is None:
        print("fTetWild comparison skipped: pip could not install pytetwild", file=sys.stderr)
        return 3
    tmp = tempfile.mkdtemp(prefix="bench_tetwild.")
    csg, log = os.path.join(tmp, "csg.json"), os.path.join(tmp, "ftetwild.log")
    json.dump({"operation": "difference", "left": os.path.join(d, "outer.obj"),
               "right": os.path.join(d, "inner.obj")}, open(csg, "w"))
    print(f"pytetwild {version('pytetwild')}: fTetWild CSG difference outer.obj - inner.obj, "
          f"edge {a.edge_mm} mm (relative {a.edge_mm / diag:.6f} of the {diag:.1f} mm diagonal), "
          f"epsilon {a.epsilon} ({a.epsilon * diag:.3f} mm), stop energy 10, no coarsening, "
          f"{a.threads} thread(s), {a.runs} run(s); load average before: "
          + " ".join(f"{x:.2f}" for x in os.getloadavg()))
    times = []
    for _ in range(a.runs):
        try:
            V, T, s = run_ftetwild(W, csg, a, diag, log)
        except Exception as e:  # fTetWild reports failures as exceptions from the wrapper
            tail = open(log).read().splitlines()[-15:]
            print(f"fTetWild failed on this input: {type(e).__name__}: {e}\n(log {log}, last lines:)\n"
                  + "\n".join(tail))
            return 4
        times.append(s)
    shutil.rmtree(tmp)
    ftw = figures(V, T)
    dist = surface_distance(V[boundary_vertices(T)], SV, SF)

    print(f"\nfTetWild wall seconds per run: {' '.join(f'{t:.1f}' for t in times)}")
    print(f"htet seconds per step (summary.json): "
          + ", ".join(f"{k} {v:.2f}" for k, v in steps.items()) + f"; total {sum(steps.values()):.2f}")
    hdr = ("", "seconds", "tets", "vertices", "min dih deg", "dih<10 %", "mean 3r/R", "volume mm3",
           "flipped", "bdry dist mean/max mm")
    rows = [("htet", f"{steps['tetgen']:.2f} (tetgen)", htet, "0 / 0 (keeps input)"),
            ("fTetWild", f"{statistics.median(times):.2f} (median)", ftw, f"{dist.mean():.4f} / {dist.max():.4f}")]
    table = [hdr] + [(n, s, f"{q['tets']}", f"{q['vertices']}", f"{q['min_dih']:.2f}", f"{100 * q['share_lt10']:.3f}",
                      f"{q['mean_rr']:.4f}", f"{q['volume']:.0f}", f"{q['flipped']}", b) for n, s, q, b in rows]
    w = [max(len(r[i]) for r in table) for i in range(len(hdr))]
    for r in table:
        print("  ".join(c.ljust(w[i]) if i == 0 else c.rjust(w[i]) for i, c in enumerate(r)))
    removed = summary.get("tetgen", {}).get("tets", htet["tets"]) - summary.get("tets", htet["tets"])
    print(f"htet's tets are after removing {removed} joint tets (TetGen made {summary.get('tetgen', {}).get('tets')}); "
          f"summary.json says {summary.get('tets')} tets, {summary.get('vertices')} vertices.")

    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    for name, s, q in (("htet tetgen", steps["tetgen"], htet), ("ftetwild", statistics.median(times), ftw)):
        print(json.dumps({"stage": f"tets-vs-ftetwild ({name})", "size": f"{os.path.basename(d)}, {q['tets']} tets",
                          "seconds": s, "peak_mb": peak,
                          "quality": f"min dihedral {q['min_dih']:.2f} deg, {100 * q['share_lt10']:.3f}% < 10 deg, "
                                     f"mean radius ratio {q['mean_rr']:.4f}"}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
