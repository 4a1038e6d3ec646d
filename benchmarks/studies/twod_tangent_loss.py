"""Does the 2D run on the polar mesh (the default) lose stability where the border-mode analysis says?

Paper model, circle gap r0, default 2D settings (polar mesh, 60 um). The polar mesh is exactly
axisymmetric, so a border mode n has no seed and the 2D run follows the axisymmetric branch past
the mode's loss; the loss shows instead in the 2D tangent K = dR/dx (symmetric: hyperelastic stress
+ line tension): its smallest eigenvalue changes sign where some mode's K_n does. At output times
every 0.05 h around the mode analysis' first loss, print the 4 eigenvalues of K nearest 0
(shift-invert Lanczos) and the dominant angular mode of each eigenvector's border displacement.
usage: python benchmarks/studies/twod_tangent_loss.py OUT.json [preset ...]
"""

from __future__ import annotations

import json
import os
import sys
import time

import numpy as np
import scipy.sparse.linalg as spla

import woundflow as wf
from woundflow import geometry
from woundflow.errors import SolverError
from woundflow.solvers import fem2d, twod

WINDOW = {"control-fiber": (6.2, 7.45), "treated-fiber": (8.9, 9.9), "reference": (11.5, 12.5)}
out = sys.argv[1]
presets = sys.argv[2:] or list(WINDOW)
results = {}
for name in presets:
    p = wf.preset(name)
    prob = fem2d.build_problem(p, twod.make_mesh(p, geometry.Circle(p.r0)), "border", 2)
    t0 = time.perf_counter()
    st = twod.Stepper2D(prob, twod.check_options({}))
    a, b = WINDOW[name]
    rows = []
    try:
        st.advance(a)
        for t in np.arange(a, b + 1e-9, 0.05):
            if t > st.t + 1e-9:
                st.advance(float(t))
            s = st.state
            k = prob.tangent(s.x, fem2d.inv2(s.g))[1]
            k = (0.5 * (k + k.T)).tocsc()
            scale = float(np.max(np.abs(k.diagonal())))
            vals, vecs = spla.eigsh(k, k=4, sigma=-1e-9 * scale, which="LM")
            order = np.argsort(vals)
            modes = []
            nodes = prob.border
            for j in order:
                u = np.zeros(prob.points.size)
                u[prob.free] = vecs[:, j]
                u = u.reshape(-1, 2)[nodes]
                xb = s.x[nodes]
                c = xb.mean(axis=0)
                th = np.arctan2(xb[:, 1] - c[1], xb[:, 0] - c[0])
                ur = (u * (xb - c)).sum(1) / np.linalg.norm(xb - c, axis=1)
                amp = [abs(np.sum(ur * np.exp(-1j * n * th))) for n in range(0, 33)]
                modes.append(int(np.argmax(amp)))
            row = dict(t=float(s.t), eig=[float(vals[j] / scale) for j in order], mode=modes)
            rows.append(row)
            print(
                name,
                f"t={s.t:.3f}",
                "eig/scale",
                " ".join(f"{v:+.3e}" for v in row["eig"]),
                "modes",
                modes,
                f"({time.perf_counter() - t0:.0f} s, load {os.getloadavg()[0]:.1f})",
                flush=True,
            )
    except SolverError as exc:
        print(name, "stopped:", str(exc)[:200], flush=True)
        rows.append(dict(stopped=str(exc)))
    results[name] = rows
    json.dump(results, open(out, "w"), indent=1)
