#!/usr/bin/env python
"""The pressure of a very viscous layer at rest: the split step against a coupled pressure-velocity step.

The layer of ``scripts/granular_incline.py --angle 0 --newtonian NU`` (12 spacings of 2.5 mm deep, 0.4 m long, a
Newtonian fluid of the beads' density, free toe) should stand with its hydrostatic pressure. The project's split
step (the implicit viscous solve with the last step's pressure gradient, then the pressure equation; stepper.py)
lets the pressure of its lower half swing far from the overburden once nu dt / h^2 >> 1 (docs/limitations.md,
"Granular deposits creep"). This script runs the same layer with a prototype of the remedy that page names: one
monolithic backward-Euler step for the velocity u and the pressure P together,

    rho (u - u^n) / dt - rho nu lap u + grad P = rho g      (fluid particles; no slip on the walls)
    div u - eps lap P = gamma (n^n - n0) / (n0 dt)          (fluid and wall particles off the free surface)

with the MPS operators of the stepper: the implicit viscous matrix of viscous.py (Laplacian at re_lap), the
difference gradient (d/n0) sum (P_j - P_i) r_ij w_ij / r_ij^2 at re_n (no minimum-pressure shift: a linear
operator; the corrective matrix with --correct-surface), P = 0 on the free surface. The continuity row uses either the MPS divergence
(d/n0) sum (u_j - u_i) . r_ij w_ij / r_ij^2 ("--divergence mps") or the negative transpose of the gradient
("adjoint"). The system is solved with a sparse LU factorisation (a prototype: small layers only).

Collocated velocity and pressure with these operators admit a pressure that alternates row by row, which the
difference gradient does not see; eps lap P damps it (pressure stabilisation, Brezzi & Pitkaranta 1984), with
eps = beta / (rho (nu / l0^2 + 1 / dt)): beta l0^2 / (rho nu) where the viscosity dominates (the Stokes scaling),
beta dt / rho for an inviscid fluid. Four forms (--stabilization):

* "laplacian": eps L, L the MPS Laplacian at re_lap; it also perturbs a smooth pressure (L P != 0 at the
  boundaries);
* "rhie-chow": eps (L - D G), only the part of L that the product of the divergence and the gradient misses,
  which vanishes for a smooth pressure and not for the alternating one (the idea of Rhie & Chow 1983);
* "rhie-chow-surface": the same, but the rows within re_lap of a free-surface particle keep eps L, where D G,
  truncated by the surface, does not approximate L;
* "linear-exact": eps S, S the MPS Laplacian less its first-moment term, c sum_j w_kj (P_j - P_k - r_kj . g_k)
  with g_k the corrected gradient at k (walls keep L): zero for any linear pressure, truncated or not.

``--correct-surface`` multiplies every fluid row's gradient, the free surface's included, by the inverse of its
corrective matrix (operators.gradient_correction, Khayyer & Gotoh 2011; smallest eigenvalue 0.2), which makes the
one-sided gradient of the surface rows exact for a linear pressure. ``--surface-pressure half-spacing`` gives
the free-surface particles the pressure rho |g| l0 / 2 of a point half a spacing below the surface instead of 0.
``--density-source compression`` keeps only the compression part of the number-density term (n > n0), which a
truncated neighbourhood under the free surface does not trigger; ``--gamma 0`` drops the term. ``--closed``
makes the layer fill its tank (walls at both ends): a still tank. ``--collision`` adds the stepper's collision
step (operators.collision_velocity_change) after each step.

Printed for each: the pressure of the lower half of the layer's mid part against its overburden per 0.1 s (the
measure of granular_incline.py), its min / mean / max after 0.1 s, and the mid part's largest row-mean speed along
the layer over the last 1 s; then, for the coupled runs, each row's mean pressure at the end against the
hydrostatic rho g (y_top - y): a mean over the lower half can hide a pressure that alternates row by row.

    python scripts/coupled_layer.py --newtonian 50 --end-time 1
    python scripts/coupled_layer.py --newtonian 50 --end-time 0.3 --no-split --stabilization rhie-chow --beta 0.3
    python scripts/coupled_layer.py --no-split --stabilization rhie-chow-surface --correct-surface --gamma 0
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))

from granular_incline import make_case, measure  # noqa: E402
from mps_cli import pressure as ppe  # noqa: E402
from mps_cli.neighbors import neighbor_lists  # noqa: E402
from mps_cli.operators import DUMMY, FLUID, collision_velocity_change, gradient_correction, number_density  # noqa: E402
from mps_cli.particles import build_particles  # noqa: E402
from mps_cli.stepper import Stepper  # noqa: E402

LENGTH, ROWS, L0 = 0.4, 12, 0.0025  # the layer of granular_incline.make_case's defaults
STABILIZATIONS = ("laplacian", "rhie-chow", "rhie-chow-surface", "linear-exact")
DEFAULT_BETA = {"laplacian": 0.1, "rhie-chow": 1.0, "rhie-chow-surface": 3.0, "linear-exact": 1.0}


def _pairs(pos, kind, start, index, re):
    """(i, j, dx (k, dim), r2) of the pairs within `re`, dummy partners left out."""
    i = np.repeat(np.arange(pos.shape[0]), np.diff(start.astype(np.int64)))
    j = index.astype(np.int64)
    dx = pos[j] - pos[i]
    r2 = (dx * dx).sum(axis=1)
    keep = (r2 > 0.0) & (r2 < re * re) & (kind[j] != DUMMY)
    return i[keep], j[keep], dx[keep], r2[keep]


def _block_diagonal(minv):
    """The (dim m) x (dim m) sparse matrix applying minv[r] (m, dim, dim) to row r's components (unknown d m + r)."""
    dim = minv.shape[1]
    return sp.bmat([[sp.diags(minv[:, d, e]) for e in range(dim)] for d in range(dim)], format="csr")


def direct_solve(K, b):
    """x of K x = b by SuperLU: minimum-degree ordering on K^T + K without pivoting (5 times faster here than the
    default), redone with COLAMD and partial pivoting if the residual is poor."""
    x = spla.splu(K, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0).solve(b)
    if not np.linalg.norm(K @ x - b) <= 1e-8 * np.linalg.norm(b):
        x = spla.splu(K).solve(b)
    return x


def coupled_step(st: Stepper, p, dt: float, beta: float, adjoint: bool, gamma: float,
                 stabilization: str = "rhie-chow-surface", correct_surface: bool = False,
                 surface_pressure: str = "zero", density_source: str = "full", collision: bool = False) -> None:
    """One monolithic step (module docstring) of the particles `p`, in place, with the pressure stabilisation
    `stabilization` (STABILIZATIONS)."""
    c, s = st.c, st.case.solver
    dim, n = p.dim, p.n
    start, index, s_start, s_index, _ = neighbor_lists(p.position, max(c.re_lap, c.re_n), c.re_n)
    nd, count = number_density(p.position, s_start, s_index, c.re_n)
    surface = ppe.free_surface(p.kind, nd, count, c.n0, s.free_surface_threshold, c.count0, s.neighbor_count_threshold)
    A, rhs, rows, _known = st.viscous.system(p.position, p.velocity, p.kind, p.viscosity, p.density, start, index,
                                             st.gravity, dt)  # rows scaled by rho_i: rho (1 - dt nu lap) u = rho (u^n + dt g)
    m = rows.size
    row_of = np.full(n, -1, dtype=np.int64)
    row_of[rows] = np.arange(m)
    pk = np.flatnonzero((p.kind != DUMMY) & ~surface)
    pcol = np.full(n, -1, dtype=np.int64)
    pcol[pk] = np.arange(pk.size)

    # gradient over every non-dummy particle's pressure, (dim m) x (non-dummy): grad_i P = sum_j cf (P_j - P_i) dx;
    # its columns split into the unknowns (G) and the free-surface particles, whose known pressure p_s goes to the
    # right-hand side
    i, j, dx, r2 = _pairs(p.position, p.kind, s_start, s_index, c.re_n)
    cf = dim / c.n0 * (c.re_n / np.sqrt(r2) - 1.0) / r2
    carry = np.flatnonzero(p.kind != DUMMY)
    qcol = np.full(n, -1, dtype=np.int64)
    qcol[carry] = np.arange(carry.size)
    gi, gj, gv = [], [], []
    for d in range(dim):
        for b, sign in ((j, 1.0), (i, -1.0)):
            ok = row_of[i] >= 0
            gi.append(d * m + row_of[i][ok])
            gj.append(qcol[b][ok])
            gv.append(sign * cf[ok] * dx[ok, d])
    G_all = sp.csr_matrix((np.concatenate(gv), (np.concatenate(gi), np.concatenate(gj))), shape=(dim * m, carry.size))
    G = G_all[:, qcol[pk]]
    ps = np.flatnonzero(surface & (p.kind != DUMMY))  # the free-surface particles: P = p_s, known
    p_s = (0.5 * c.l0 * float(np.linalg.norm(st.gravity)) * p.density[ps] if surface_pressure == "half-spacing"
           else np.zeros(ps.size))  # Pa
    scol = np.full(n, -1, dtype=np.int64)
    scol[ps] = np.arange(ps.size)
    if correct_surface:  # the corrective matrix M_i^-1 on every fluid row, the free surface's included
        M = _block_diagonal(gradient_correction(p.position, p.kind, np.zeros(n, dtype=np.bool_), s_start, s_index,
                                                c.re_n, c.n0, 0.2)[rows])
        G, G_all = M @ G, M @ G_all
    g_s = G_all[:, qcol[ps]] @ p_s  # the surface pressures' part of the gradient, to the right-hand side
    if adjoint:
        D = -G.T.tocsr()
    else:  # div_k u = sum_j cf (u_j - u_k) . dx  (walls at rest: no right-hand side)
        di, dj, dv = [], [], []
        for d in range(dim):
            for b, sign in ((j, 1.0), (i, -1.0)):
                ok = (pcol[i] >= 0) & (row_of[b] >= 0)
                di.append(pcol[i][ok])
                dj.append(d * m + row_of[b][ok])
                dv.append(sign * cf[ok] * dx[ok, d])
        D = sp.csr_matrix((np.concatenate(dv), (np.concatenate(di), np.concatenate(dj))), shape=(pk.size, dim * m))

    # pressure-stabilising Laplacian at re_lap over the pressure unknowns (free-surface partners: P = 0)
    li, lj, ldx, lr2 = _pairs(p.position, p.kind, start, index, c.re_lap)
    lw = 2.0 * dim / (c.n0_lap * c.lam) * (c.re_lap / np.sqrt(lr2) - 1.0)
    lok = pcol[li] >= 0
    diag = np.bincount(pcol[li][lok], weights=lw[lok], minlength=pk.size)
    both = lok & (pcol[lj] >= 0)
    L = sp.csr_matrix((lw[both], (pcol[li][both], pcol[lj][both])), shape=(pk.size, pk.size)) - sp.diags(diag)
    oks = lok & (scol[lj] >= 0)
    l_s = np.bincount(pcol[li][oks], weights=lw[oks] * p_s[scol[lj][oks]], minlength=pk.size)  # L's known part
    rho = p.density[pk]
    nu = np.where(p.kind[pk] == FLUID, p.viscosity[pk], 0.0)
    eps = beta / (rho * (nu / c.l0 ** 2 + 1.0 / dt))

    if stabilization == "linear-exact":  # L less its first-moment term: zero for any linear pressure
        # (S P)_k = c sum_j w_kj (P_j - P_k - r_kj . g_k), g_k the corrected gradient at k (fluid rows; walls keep L)
        Gc = _block_diagonal(gradient_correction(p.position, p.kind, surface, s_start, s_index, c.re_n, c.n0,
                                                 0.5)[rows]) @ G
        okf = lok & (row_of[li] >= 0)
        fi, fj, fv = [], [], []
        for d in range(dim):
            mom = np.bincount(li[okf], weights=lw[okf] * ldx[okf, d], minlength=n)  # c sum_j w_kj r_kj,d
            sel = (pcol >= 0) & (row_of >= 0)
            fi.append(pcol[sel])
            fj.append(d * m + row_of[sel])
            fv.append(mom[sel])
        F = sp.csr_matrix((np.concatenate(fv), (np.concatenate(fi), np.concatenate(fj))), shape=(pk.size, dim * m))
        L = L - F @ Gc
    elif stabilization != "laplacian":  # Rhie-Chow: only the part of L that D G does not already hold
        DG = (-G.T.tocsr() if adjoint else D) @ G
        if stabilization == "rhie-chow-surface":  # rows within re_lap of the free surface keep the whole L
            near = np.zeros(n, dtype=bool)
            near[li[surface[lj]]] = True
            DG = sp.diags((~near[pk]).astype(float)) @ DG
        L = L - DG
    K = sp.bmat([[sp.kron(sp.identity(dim), A), dt * G], [D, -sp.diags(eps) @ L]], format="csc")
    excess = nd[pk] - c.n0
    if density_source == "compression":  # only a compression is undone: a truncated neighbourhood is no expansion
        excess = np.maximum(excess, 0.0)
    b = np.concatenate([rhs.T.reshape(-1) - dt * g_s, gamma * excess / (c.n0 * dt) + eps * l_s])
    x = direct_solve(K, b)
    u = x[: dim * m].reshape(dim, m).T
    p.velocity[rows] = u
    p.position[rows] += dt * u
    if collision and s.collision_distance > 0:  # the stepper's collision step, after the move
        dv = collision_velocity_change(p.position, p.velocity, p.kind, p.density, s_start, s_index,
                                       s.collision_distance * c.l0, s.restitution)
        p.velocity += dv
        p.position += dt * dv
    p.pressure[:] = 0.0
    p.pressure[pk] = x[dim * m:]
    p.pressure[ps] = p_s


def coupled_measure(nu: float, end_time: float, beta: float, adjoint: bool, gamma: float, dt: float,
                    stabilization: str, correct_surface: bool = False, surface_pressure: str = "zero",
                    density_source: str = "full", closed: bool = False, collision: bool = False) -> dict:
    """The layer run with :func:`coupled_step`: times and the lower half's pressure / overburden per 0.1 s, the mid
    part's largest row-mean speed along the layer over the last 1 s (m/s), and at the end each row's mean pressure
    against rho g (y_top - y) (y_top the top row's centre, where P = 0) (Pa)."""
    fill = [f"tank.max=[{LENGTH}, {2 * ROWS * L0}]"] if closed else None  # the layer fills the tank: no toe
    case = make_case(0.0, L0, ROWS, LENGTH, end_time, fill, nu)
    p = build_particles(case)
    st = Stepper(case, p)
    grains = np.flatnonzero(p.kind == FLUID)
    mid = (p.position[grains, 0] > 0.25 * LENGTH) & (p.position[grains, 0] < 0.75 * LENGTH)
    row = np.floor(p.position[grains[mid], 1] / L0).astype(int)
    rho_g = case.materials[0].density * 9.81
    times, ratio, positions = [], [], []
    every, steps = max(1, int(round(0.1 / dt))), int(round(end_time / dt))
    for k in range(steps + 1):
        if k % every == 0 or k == steps:  # every 0.1 s and at the end
            x = p.position[grains[mid]]
            positions.append(x.copy())
            top = float(np.percentile(x[:, 1], 99.5)) + 0.5 * L0  # as granular_incline.measure
            low = x[:, 1] < 0.5 * ROWS * L0
            times.append(k * dt)
            ratio.append(float(p.pressure[grains[mid]][low].mean() / (rho_g * (top - x[low, 1])).mean()))
            if not np.isfinite(ratio[-1]) or np.abs(p.velocity).max() > 10.0:
                break
        if k < steps:
            coupled_step(st, p, dt, beta, adjoint, gamma, stabilization, correct_surface, surface_pressure,
                         density_source, collision)
    times = np.array(times)
    j = int(np.searchsorted(times, times[-1] - 1.0 - 1e-9))  # the snapshot 1 s before the last (or the first)
    ux = (positions[-1][:, 0] - positions[j][:, 0]) / max(times[-1] - times[j], dt)
    speed = float(max(abs(ux[row == r].mean()) for r in np.unique(row)))
    x, pr = positions[-1], p.pressure[grains[mid]]
    y_top = float(x[row == row.max(), 1].mean())
    profile = [(float(pr[row == r].mean()), float(rho_g * (y_top - x[row == r, 1].mean()))) for r in range(ROWS)]
    return {"times": times, "pressure_ratio": np.array(ratio), "speed": speed, "profile": profile}


def _row(label: str, times, ratio, speed) -> str:
    r = ratio[times > 0.1 - 1e-9]
    series = " ".join(f"{v:.2f}" for v in ratio)
    spread = f"{r.min():.2f} / {r.mean():.2f} / {r.max():.2f}" if r.size else "-"
    return f"| {label} | {spread} | {1e3 * speed:.3f} | {series} |"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--newtonian", type=float, default=50.0, help="kinematic viscosity of the layer, m^2/s (default 50)")
    ap.add_argument("--end-time", type=float, default=1.0, help="s (default 1)")
    ap.add_argument("--dt", type=float, default=1e-3, help="the coupled step's fixed time step, s (default 1e-3)")
    ap.add_argument("--stabilization", choices=STABILIZATIONS, action="append", default=None,
                    help="the pressure stabilisation (repeatable; default all four)")
    ap.add_argument("--beta", type=float, default=None,
                    help="its factor (default: 0.1 for laplacian, 1 for rhie-chow and linear-exact, 3 for "
                         "rhie-chow-surface)")
    ap.add_argument("--divergence", choices=("mps", "adjoint"), default="mps", help="the continuity row's divergence")
    ap.add_argument("--gamma", type=float, default=0.01, help="number-density relaxation of the continuity row")
    ap.add_argument("--correct-surface", action="store_true",
                    help="the corrective matrix on every fluid row's gradient, the free surface's included")
    ap.add_argument("--surface-pressure", choices=("zero", "half-spacing"), default="zero",
                    help="the free-surface particles' pressure: 0, or rho |g| l0 / 2 (half a spacing deep)")
    ap.add_argument("--density-source", choices=("full", "compression"), default="full",
                    help="the number-density term: gamma (n - n0) / (n0 dt), or only its compression part, n > n0")
    ap.add_argument("--closed", action="store_true",
                    help="the layer fills the tank (walls at both ends, no free toe): a still tank (coupled runs)")
    ap.add_argument("--collision", action="store_true", help="the stepper's collision step after each coupled step")
    ap.add_argument("--no-split", action="store_true", help="skip the split step's run")
    a = ap.parse_args(argv)
    print("| step | pressure / overburden, lower half, min / mean / max after 0.1 s | mid part: largest row-mean x speed "
          "over the last 1 s (mm/s) | pressure / overburden every 0.1 s |")
    print("|---|---|---|---|")
    if not a.no_split:
        m = measure(0.0, None, a.end_time, newtonian=a.newtonian)
        sel = np.isclose((m["times"] / 0.1) % 1.0, 0.0, atol=1e-6) | np.isclose((m["times"] / 0.1) % 1.0, 1.0, atol=1e-6)
        print(_row("split (stepper.py)", m["times"][sel], m["pressure_ratio"][sel], float(np.abs(m["by_row"]).max())),
              flush=True)
    profiles = {}
    for stab in a.stabilization or list(STABILIZATIONS):
        beta = a.beta if a.beta is not None else DEFAULT_BETA[stab]
        m = coupled_measure(a.newtonian, a.end_time, beta, a.divergence == "adjoint", a.gamma, a.dt, stab,
                            a.correct_surface, a.surface_pressure, a.density_source, a.closed, a.collision)
        label = f"coupled, {stab}, beta {beta:g}" + (", corrected surface" if a.correct_surface else "")
        profiles[label] = m["profile"]
        print(_row(label, m["times"], m["pressure_ratio"], m["speed"]), flush=True)
    print(f"\nMid part at {a.end_time:g} s, each row's mean pressure (Pa) against rho g (y_top - y), bottom row first:\n")
    print("| row | rho g (y_top - y) | " + " | ".join(profiles) + " |")
    print("|---|---|" + "---|" * len(profiles))
    for r in range(ROWS):
        ref = next(iter(profiles.values()))[r][1]
        print(f"| {r} | {ref:.0f} | " + " | ".join(f"{prof[r][0]:.0f}" for prof in profiles.values()) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
