"""Coupled pressure-velocity step (``solver.viscous_pressure = "coupled"``): velocity and pressure in one system.

The split step (stepper.py: the implicit viscous solve, then the pressure equation) fails for very viscous
materials at rest: where the viscous diffusion over a layer's depth is far faster than a step (nu dt / h^2 >> 1),
the no-slip floor takes up whatever of the weight the pressure does not carry, nearly any pressure is a fixed point
of the projection, and the pressure of a layer at rest swings between 0 and 2.6 times its overburden
(docs/limitations.md, "Granular deposits creep"). A friction law takes its strength from that pressure. Here one
backward-Euler step solves for the new velocity u (fluid particles) and the pressure P (fluid and wall particles
off the free surface) together, with the operators of the split step at x^n:

    rho_i (u_i - u_i^n) / dt - [viscous term of viscous.py]_i + <grad P>_i = rho_i g        (momentum)
    <div u>_k - eps_k <lap P>_k = gamma (n_k - n0) / (n0 dt)                                (continuity)

* the viscous term is the implicit viscous step's own matrix (viscous.py: the Laplacian pair form, or for
  granular pairs the central one, with the case's pair viscosity), rows scaled by rho_i;
* <grad P>_i = (d/n0) sum_j (P_j - P_i) r_ij w_ij / |r_ij|^2 at re_n (Koshizuka & Oka 1996, eq. 11, without the
  minimum-pressure shift, which is not linear in P, and without the corrective matrix), dummy partners left
  out, P = 0 on the free surface (n < beta n0, at x^n);
* <div u>_k = (d/n0) sum_j (u_j - u_k) . r_ij w_ij / |r_ij|^2 (the mixed source's divergence, pressure.py), wall
  particles at rest;
* the density-error term gamma (n - n0) / (n0 dt) with gamma the case's ``solver.relaxation`` (the mixed source's
  weight, Tanaka & Masunaga 2010), which keeps the particle volume from drifting;
* the pressure-stabilising Laplacian (Brezzi & Pitkaranta 1984): on a regular lattice the difference gradient
  does not see a checkerboard pressure, so the continuity row carries eps <lap P> with the MPS Laplacian at re_lap
  and ``eps = beta / (rho (nu / l0^2 + 1 / dt))``: beta l0^2 / (rho nu) where the viscosity dominates (the Stokes
  scaling of the pressure), beta dt / rho for an inviscid fluid (beta = 1 is then the projection's pressure
  equation). beta is ``solver.coupled_stabilization``.

The system is square, not symmetric, and indefinite; it is solved by a sparse LU factorisation (SuperLU): a
first version for cases of up to some 10^4 particles (about 0.2 s per step at 2,900 particles on the 2-core VM).
Collisions, the compressibility term and rigid bodies are not part of this step (case.py refuses bodies with it).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from . import pressure as ppe
from . import operators as op
from .operators import DUMMY, FLUID, number_density

DEFAULT_STABILIZATION = 0.1  # beta (solver.coupled_stabilization)


def _pairs(pos, kind, start, index, re):
    """(i, j, dx (k, dim), r2) of the list's pairs closer than `re` (m), dummy partners left out."""
    i = np.repeat(np.arange(pos.shape[0]), np.diff(start.astype(np.int64)))
    j = index.astype(np.int64)
    dx = pos[j] - pos[i]
    r2 = np.einsum("kd,kd->k", dx, dx)
    keep = (r2 > 0.0) & (r2 < re * re) & (kind[j] != DUMMY)
    return i[keep], j[keep], dx[keep], r2[keep]


def gradient_matrix(pos, kind, start, index, re, n0, row_of, pcol, m, n_p):
    """G (m dim x n_p): (G P)[r dim + d] = <grad P>_i, component d, of the fluid particle i = rows[r] (1/m x Pa)."""
    dim = pos.shape[1]
    i, j, dx, r2 = _pairs(pos, kind, start, index, re)
    cf = dim / n0 * (re / np.sqrt(r2) - 1.0) / r2
    ri, cj, vals = [], [], []
    for other, sign in ((j, 1.0), (i, -1.0)):  # + P_j, - P_i
        ok = (row_of[i] >= 0) & (pcol[other] >= 0)
        for d in range(dim):
            ri.append(dim * row_of[i][ok] + d)
            cj.append(pcol[other][ok])
            vals.append(sign * cf[ok] * dx[ok, d])
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(ri), np.concatenate(cj))), shape=(m * dim, n_p))


def divergence_matrix(pos, kind, start, index, re, n0, row_of, pcol, m, n_p):
    """D (n_p x m dim): (D u)[pcol[k]] = <div u>_k of the pressure particle k; particles that are not velocity
    unknowns (walls) are at rest."""
    dim = pos.shape[1]
    i, j, dx, r2 = _pairs(pos, kind, start, index, re)
    cf = dim / n0 * (re / np.sqrt(r2) - 1.0) / r2
    ri, cj, vals = [], [], []
    for other, sign in ((j, 1.0), (i, -1.0)):  # + u_j, - u_k
        ok = (pcol[i] >= 0) & (row_of[other] >= 0)
        for d in range(dim):
            ri.append(pcol[i][ok])
            cj.append(dim * row_of[other][ok] + d)
            vals.append(sign * cf[ok] * dx[ok, d])
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(ri), np.concatenate(cj))), shape=(n_p, m * dim))


def laplacian_matrix(pos, kind, start, index, re, n0_lap, lam, pcol, n_p):
    """L (n_p x n_p): (L P)[pcol[k]] = (2d / (n0 lambda)) sum_j (P_j - P_k) w_kj, P_j = 0 off the unknowns."""
    dim = pos.shape[1]
    i, j, _, r2 = _pairs(pos, kind, start, index, re)
    w = 2.0 * dim / (n0_lap * lam) * (re / np.sqrt(r2) - 1.0)
    ok = pcol[i] >= 0
    diag = np.bincount(pcol[i][ok], weights=w[ok], minlength=n_p)
    both = ok & (pcol[j] >= 0)
    return sp.csr_matrix((w[both], (pcol[i][both], pcol[j][both])), shape=(n_p, n_p)) - sp.diags(diag)


def direct_solve(K, b):
    """x of K x = b (SuperLU): minimum-degree ordering on K^T + K without pivoting (4-5 times faster than the
    default on these systems), redone with the default ordering and partial pivoting if the residual is poor.
    Returns (x, relative residual)."""
    x = spla.splu(K, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0).solve(b)
    nb = max(float(np.linalg.norm(b)), 1e-300)
    res = float(np.linalg.norm(K @ x - b)) / nb
    if not res <= 1e-8:
        x = spla.splu(K).solve(b)
        res = float(np.linalg.norm(K @ x - b)) / nb
    return x, res


class CoupledStep:
    """One coupled step (module docstring) with the constants of a :class:`stepper.Stepper`."""

    def __init__(self, c, viscous, solver, gravity):
        self.c = c  # stepper.Constants
        self.viscous = viscous  # viscous.ImplicitViscosity: the momentum rows
        self.s = solver  # case.SolverConfig
        self.gravity = gravity
        self.beta = solver.coupled_stabilization
        self.divergence = "adjoint"  # "adjoint": D = -G^T; "mps": the MPS divergence (module docstring)
        self.repulsion = False
        self.collision = True
        self.correct = solver.gradient_correction
        self.residual = 0.0

    def _row_viscosity(self, p, pk, near_s, near_i):
        """Viscosity (m^2/s) of each pressure row's stabilisation: a fluid particle's own; a wall particle's the
        larger of its own and the mean of its fluid neighbours' within re_n (a wall under a very viscous layer
        would otherwise take eps = beta dt / rho, 10^4 times the layer's, and its continuity row would pump)."""
        i, j, _, _ = _pairs(p.position, p.kind, near_s, near_i, self.c.re_n)
        fl = p.kind[j] == FLUID
        n = p.n
        total = np.bincount(i[fl], weights=p.viscosity[j[fl]], minlength=n)
        count = np.bincount(i[fl], minlength=n)
        mean = np.where(count > 0, total / np.maximum(count, 1), 0.0)
        nu = np.where(p.kind == FLUID, p.viscosity, np.maximum(p.viscosity, mean))
        return nu[pk]

    def step(self, p, dt, start, index, near_s, near_i):
        """(u^{n+1} (n, dim), x^{n+1} (n, dim), P^{n+1} (n,), n^n (n,), free surface (n,)) from the particles `p` at
        x^n, u^n (their viscosity already updated), with the neighbour lists at x^n."""
        c, s = self.c, self.s
        dim, n = p.dim, p.n
        nd, count = number_density(p.position, near_s, near_i, c.re_n)
        surface = ppe.free_surface(p.kind, nd, count, c.n0, s.free_surface_threshold, c.count0,
                                   s.neighbor_count_threshold)
        v = self.viscous
        if v.coupled:  # granular pairs: the components coupled, unknown r dim + d (viscous.py)
            A, rhs, rows, known = v.coupled_system(p.position, p.velocity, p.kind, p.viscosity, p.density, start,
                                                   index, self.gravity, dt, None, p.effective_pressure)
        else:  # one matrix for every component: kron(A, I) orders the unknowns r dim + d as well
            A1, rhs1, rows, known = v.system(p.position, p.velocity, p.kind, p.viscosity, p.density, start, index,
                                             self.gravity, dt)
            A, rhs = sp.kron(A1, sp.identity(dim), format="csr"), rhs1.reshape(-1)
        m = rows.size
        row_of = np.full(n, -1, dtype=np.int64)
        row_of[rows] = np.arange(m)
        pk = np.flatnonzero((p.kind != DUMMY) & ~surface)
        pcol = np.full(n, -1, dtype=np.int64)
        pcol[pk] = np.arange(pk.size)
        G = gradient_matrix(p.position, p.kind, near_s, near_i, c.re_n, c.n0, row_of, pcol, m, pk.size)
        if self.correct:  # the corrective matrix M_i^-1 (operators.gradient_correction), row block by row block
            minv = op.gradient_correction(p.position, p.kind, surface, near_s, near_i, c.re_n, c.n0,
                                          op.CORRECTION_MIN_EIGEN)[rows]
            G = (sp.bsr_matrix((minv, np.arange(m), np.arange(m + 1)), shape=(m * dim, m * dim)) @ G).tocsr()
        if self.divergence == "adjoint":
            D = -(G.T.tocsr())
        else:
            D = divergence_matrix(p.position, p.kind, near_s, near_i, c.re_n, c.n0, row_of, pcol, m, pk.size)
        L = laplacian_matrix(p.position, p.kind, start, index, c.re_lap, c.n0_lap, c.lam, pcol, pk.size)
        eps = self.beta / (p.density[pk] * (self._row_viscosity(p, pk, near_s, near_i) / c.l0 ** 2 + 1.0 / dt))
        # momentum rows are scaled by rho_i (viscous.py, modes arithmetic and harmonic): + dt grad P
        K = sp.bmat([[A, dt * G], [D, -sp.diags(eps) @ L]], format="csc")
        b = np.concatenate([rhs, s.relaxation * (nd[pk] - c.n0) / (c.n0 * dt)])
        x, self.residual = direct_solve(K, b)
        u = known.copy()
        u[rows] = x[: m * dim].reshape(m, dim)
        pr = np.zeros(n)
        pr[pk] = x[m * dim:]
        if self.repulsion:  # the minimum-pressure shift of the MPS gradient, explicit with the solved pressure
            a_full = op.pressure_acceleration(p.position, pr, p.kind, p.density, near_s, near_i, c.re_n, c.n0,
                                              False, False, surface, op.CORRECTION_MIN_EIGEN)
            a_lin = np.zeros_like(u)
            a_lin[rows] = -(G @ x[m * dim:]).reshape(m, dim) / p.density[rows, None]
            u[rows] += dt * (a_full[rows] - a_lin[rows])
        pos = p.position.copy()
        pos[rows] += dt * u[rows]
        if self.collision and s.collision_distance > 0:
            dv = op.collision_velocity_change(pos, u, p.kind, p.density, near_s, near_i, s.collision_distance * c.l0,
                                              s.restitution)
            u += dv
            pos += dt * dv
        if s.clip_negative_pressure:
            np.maximum(pr, 0.0, out=pr)
        return u, pos, pr, nd, surface
