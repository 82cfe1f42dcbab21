#!/usr/bin/env python3
"""lib/sim's quasi-static Newton solve against pbatoolkit's on the problem that
`hand_bench_sim export DIR` wrote: htet's phantom mesh of bench case sim-hand-pip30 (151,591
tets), its bone constraints as 10 N/mm zero-length springs to the bones posed with PIP II-V
flexed 20 degrees (at sim-hand-pip30's 30, plain StVK collapses crease tets and no line search
gets through).

    scripts/bench_pbat.py EXPORT_DIR [--max-iterations 50]

The same energy on both sides: plain Saint-Venant–Kirchhoff, mu |E|^2 + lambda/2 tr(E)^2 per
unit rest volume (ours with ElasticModel's volume_weight 0, which drops the paper's extra
lambda/2 (J-1)^2), plus sum k/2 |x_i - p_i|^2 over the springs (pbatoolkit has no springs:
they are added here, in numpy). Units mm and N/mm^2 on both sides.

The same Newton method: per-element Hessians made positive semi-definite by clamping the
negative eigenvalues of d2psi/dF2 (pbatoolkit's HyperElasticSpdCorrection.Projection does it
to the 9x9 matrix per quadrature point, as ours does: the same element matrix to 1e-15, so on
this problem both take the same steps), spring stiffness on the diagonal,
a sparse factorization with the symbolic analysis once (pbatoolkit's PyPI build has no
CHOLMOD: its Eigen SimplicialLDLT with AMD ordering; ours: CHOLMOD supernodal), a backtracking
line search that halves while a tet has J <= 0 or the Armijo condition (c = 1e-4) fails, and
the stop at |g| <= 1e-6 |g0|. pbatoolkit's quadrature weights are the exact rest volumes here
(its own are 1/6 rounded to 6 digits times det, 2e-6 off).

Figures: seconds per Newton step (whole solve / steps: assembly, factorization, line search)
for both; energy at each solution, both evaluated by pbatoolkit's StVK (with the springs) and
their relative difference; max and mean vertex distance between the two solutions (mm).
Prints a text table, then JSON lines in the format of tests/bench/bench_util.h for
scripts/bench.sh. Exit 3 when pbatoolkit cannot be installed.
"""
import argparse
import json
import os
import resource
import subprocess
import sys
import time

import numpy as np


def ensure_pbat():
    try:
        import pbatoolkit  # noqa: F401
        return True
    except ImportError:
        pass
    print("installing pbatoolkit (pip install --quiet pbatoolkit)", file=sys.stderr)
    cmd = [sys.executable, "-m", "pip", "install", "--quiet", "pbatoolkit"]
    if subprocess.run(cmd).returncode != 0:
        return False
    try:
        import pbatoolkit  # noqa: F401
        return True
    except ImportError:
        return False


class Problem:
    """The exported mesh, materials and springs, in pbatoolkit's layout: X 3 x #V, E 4 x #T
    (Fortran order), unknowns vertex-major x = (x0, y0, z0, x1, ...)."""

    def __init__(self, d):
        self.V = np.loadtxt(os.path.join(d, "rest.txt"), ndmin=2)
        self.T = np.loadtxt(os.path.join(d, "tets.txt"), dtype=np.int64, ndmin=2)
        mat = np.loadtxt(os.path.join(d, "materials.txt"), ndmin=2)
        sp = np.loadtxt(os.path.join(d, "springs.txt"), ndmin=2)
        self.ours = np.loadtxt(os.path.join(d, "ours.txt"), ndmin=2)
        self.ours_json = json.load(open(os.path.join(d, "ours.json")))
        self.spring_vertex = sp[:, 0].astype(np.int64)
        self.spring_target = sp[:, 1:4]
        self.spring_k = sp[:, 4]
        Y, nu = mat[:, 0] * 1e-6, mat[:, 1]  # Pa -> N/mm^2
        self.mu = Y / (2 * (1 + nu))
        self.lam = Y * nu / ((1 + nu) * (1 - 2 * nu))
        D = self.edges(self.V.T)
        self.volume = np.linalg.det(D) / 6
        # DOFs of vertices in no tet and on no spring: a unit diagonal, as lib/sim does.
        used = np.zeros(len(self.V), bool)
        used[self.T.ravel()] = True
        used[self.spring_vertex[self.spring_k > 0]] = True
        self.floating = np.flatnonzero(np.repeat(~used, 3))

    def edges(self, X):
        """#T x 3 x 3 edge matrices [x1 - x0, x2 - x0, x3 - x0] of positions X (3 x #V)."""
        P = X.T[self.T]
        return np.transpose(P[:, 1:] - P[:, :1], (0, 2, 1))


class PbatEnergy:
    """pbatoolkit's StVK on the problem plus the springs: W, gradient, PSD Hessian."""

    def __init__(self, p):
        import pbatoolkit as pbat
        self.fem = pbat.pbat.fem
        self.p = p
        self.el = self.fem.Element.Tetrahedron
        self.X = np.asfortranarray(p.V.T)
        self.E = np.asfortranarray(p.T.T)
        self.n = p.V.shape[0]
        self.wg = np.ascontiguousarray(p.volume)  # one quadrature point per tet: its volume
        self.eg = np.arange(p.T.shape[0], dtype=np.int64)
        self.GNeg = self.fem.shape_function_gradients(self.E, self.X, element=self.el, order=1, dims=3,
                                                      quadrature_order=1)
        idx = 3 * p.spring_vertex[:, None] + np.arange(3)[None, :]
        self.spring_dofs = idx.ravel()
        self.spring_diag = np.repeat(p.spring_k, 3)
        self.spring_target = p.spring_target.ravel()

    def __call__(self, x, flags):
        f = self.fem.ElementElasticityComputationFlags
        U, g, H = self.fem.hyper_elastic_potential(
            self.E, self.n, eg=self.eg, wg=self.wg, GNeg=self.GNeg, mug=self.p.mu, lambdag=self.p.lam, x=x,
            energy=self.fem.HyperElasticEnergy.SaintVenantKirchhoff, flags=flags,
            spd_correction=self.fem.HyperElasticSpdCorrection.Projection, element=self.el, order=1, dims=3)
        r = x[self.spring_dofs] - self.spring_target
        U += 0.5 * np.dot(self.spring_diag * r, r)
        if flags & f.Gradient:
            g = np.array(g)
            np.add.at(g, self.spring_dofs, self.spring_diag * r)
        if flags & f.Hessian:
            import scipy.sparse as sp
            d = np.zeros(3 * self.n)
            np.add.at(d, self.spring_dofs, self.spring_diag)
            d[self.p.floating] = 1
            H = (H + sp.diags(d)).tocsc()
        return U, g, H

    def energy(self, x):
        return self(x, self.fem.ElementElasticityComputationFlags.Potential)[0]

    def all(self, x):
        f = self.fem.ElementElasticityComputationFlags
        return self(x, f.Potential | f.Gradient | f.Hessian)


def min_det(p, x):
    """Smallest det of the deformed edge matrices (J = that / det Dm, det Dm > 0)."""
    return np.linalg.det(p.edges(x.reshape(-1, 3).T)).min()


def newton(p, W, max_iterations, tol=1e-6, armijo=1e-4, max_halvings=40):
    """lib/sim's static_solve in numpy around pbatoolkit's energy and solver."""
    import pbatoolkit as pbat
    x = np.ravel(p.V)  # vertex-major
    t0 = time.perf_counter()
    solver = pbat.pbat.math.linalg.SimplicialLdlt_Csc_AMD()
    it, g0, halvings, factor_s, assemble_s = 0, None, 0, 0.0, 0.0
    while True:
        t = time.perf_counter()
        U, g, H = W.all(x)
        assemble_s += time.perf_counter() - t
        gn = np.linalg.norm(g)
        g0 = gn if g0 is None else g0
        if gn <= tol * g0 or it >= max_iterations:
            break
        t = time.perf_counter()
        if it == 0:
            solver.analyze(H)
        solver.factorize(H)
        d = solver.solve(-g)
        factor_s += time.perf_counter() - t
        slope = float(np.dot(g, d))
        a = 1.0
        for _ in range(max_halvings + 1):
            xn = x + a * d
            if min_det(p, xn) > 0 and W.energy(xn) <= U + armijo * a * slope:
                break
            a *= 0.5
            halvings += 1
        else:
            raise RuntimeError("pbatoolkit Newton: line search failed")
        x = xn
        it += 1
    return {"x": x.reshape(-1, 3), "iterations": it, "seconds": time.perf_counter() - t0, "energy": U,
            "gradient_norm": gn, "initial_gradient_norm": g0, "halvings": halvings,
            "factorize_seconds": factor_s, "assemble_seconds": assemble_s,
            "converged": gn <= tol * g0}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("export_dir")
    ap.add_argument("--max-iterations", type=int, default=50)
    a = ap.parse_args()
    if not ensure_pbat():
        print("pbatoolkit is not available", file=sys.stderr)
        return 3
    from importlib.metadata import version
    p = Problem(a.export_dir)
    W = PbatEnergy(p)
    r = newton(p, W, a.max_iterations)
    o = p.ours_json
    e_ours = W.energy(np.ravel(p.ours))  # our solution under pbatoolkit's evaluator
    e_pbat = r["energy"]
    dist = np.linalg.norm(r["x"] - p.ours, axis=1)
    ours_step = o["seconds"] / max(o["iterations"], 1)
    pbat_step = r["seconds"] / max(r["iterations"], 1)
    size = (f"{p.T.shape[0]} tets, {3 * p.V.shape[0]} DOFs, PIP II-V {o.get('pip_flexion_deg', float('nan')):g} deg, "
            f"plain StVK + {len(p.spring_k)} springs")
    print(f"{size}; pbatoolkit {version('pbatoolkit')} (Eigen SimplicialLDLT, AMD) vs ours (CHOLMOD supernodal)")
    print(f"{'':11} {'steps':>5} {'s/step':>8} {'total s':>8} {'factor s':>9} {'assemble s':>11} {'|g|/|g0|':>9} {'energy N mm':>14}")
    print(f"{'ours':11} {o['iterations']:5d} {ours_step:8.3f} {o['seconds']:8.2f} {o['factorize_seconds']:9.2f} "
          f"{o['assemble_seconds']:11.2f} {o['gradient_norm'] / o['initial_gradient_norm']:9.1e} {e_ours:14.8f}")
    print(f"{'pbatoolkit':11} {r['iterations']:5d} {pbat_step:8.3f} {r['seconds']:8.2f} {r['factorize_seconds']:9.2f} "
          f"{r['assemble_seconds']:11.2f} {r['gradient_norm'] / r['initial_gradient_norm']:9.1e} {e_pbat:14.8f}")
    rel = (e_ours - e_pbat) / abs(e_pbat)
    print(f"energy (pbatoolkit's evaluator at both solutions): ours - pbatoolkit = {e_ours - e_pbat:.3e} N mm "
          f"({rel:.2e} relative); our own evaluator at ours: {o['energy']:.8f}")
    print(f"vertex distance between the solutions: max {dist.max():.2e} mm, mean {dist.mean():.2e} mm")
    print(f"ours is {pbat_step / ours_step:.1f}x the speed of pbatoolkit per Newton step")
    # Peak memory: this process's for pbatoolkit, the export's (mesh, model, solve) for ours.
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    for stage, steps, s, e, mb in (("sim peer pbatoolkit", r["iterations"], pbat_step, e_pbat, peak),
                                   ("sim peer pbatoolkit (ours)", o["iterations"], ours_step, e_ours,
                                    o.get("peak_mb", float("nan")))):
        print(json.dumps({"stage": stage, "size": size, "seconds": s, "peak_mb": mb,
                          "quality": f"s per Newton step; {steps} steps, energy {e:.8f} N mm; solutions differ "
                                     f"by max {dist.max():.2e}, mean {dist.mean():.2e} mm"}))
    return 0 if r["converged"] else 4


if __name__ == "__main__":
    sys.exit(main())
