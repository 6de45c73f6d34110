"""Coupled pressure-velocity step (``solver.viscous_pressure = "coupled"``): velocity and pressure in one system.

Why: the split step (stepper.py: the implicit viscous solve, then the pressure equation) fails for very viscous
materials at rest. Where the viscous diffusion over a layer's depth is far faster than a step (nu dt / h^2 >> 1),
the no-slip floor takes up whatever of the weight the pressure does not carry, nearly any pressure is a fixed
point of the split, and the pressure of a layer at rest swings between 0 and 2.6 times its overburden
(docs/limitations.md, "Granular deposits creep"). A friction law takes its strength from that pressure.

What: one backward-Euler step for the new velocity u (the viscous solve's unknown particles) and the pressure P
(fluid and wall particles off the free surface, P = 0 on it), with the operators at x^n:

    rho_i u_i - dt [viscous term of viscous.py]_i + dt <grad P>_i = rho_i (u_i^n + dt g)          (momentum)
    <div u>_k - <lap_eps P>_k + <div (beta dt / a) grad P>_k = gamma_k (n_k - n0) / (n0 dt)       (continuity)

* the viscous term is the implicit viscous step's own matrix, rows scaled by rho_i (viscous.py: the Laplacian
  pair form, or for granular pairs the central one, with the case's pair viscosity);
* <grad P>_i = M_i^-1 (d/n0) sum_j (P_j - P_i) r_ij w_ij / |r_ij|^2 at re_n (Koshizuka & Oka 1996, eq. 11, without
  the minimum-pressure shift, which is not linear in P), with the corrective matrix M_i^-1 (Khayyer & Gotoh 2011)
  on every row, the free surface's included: its one-sided gradient is then exact for a linear pressure, which
  the weight of a layer at rest is. Dummy partners are left out;
* <div u>_k = (d/n0) sum_j (u_j - u_k) . r_ij w_ij / |r_ij|^2 (the mixed source's divergence, pressure.py), wall
  particles at rest;
* pressure stabilisation in the form of Rhie & Chow (1983): collocated velocity and pressure with a difference
  gradient admit a pressure that alternates row by row, which <grad P> does not see. The continuity row carries
  (L_eps - D diag(beta dt / a) G) P, with the momentum matrix's own coefficients: a_i its diagonal at particle i
  (the mean over the components), L_eps the MPS Laplacian at re_lap whose pair (k, j) is weighted by beta dt
  times the pair's mean mobility (1/a_k + 1/a_j) / 2 (a fluid-wall pair: the fluid particle's 1/a, the wall does
  not move; a wall-wall pair: 1/rho), beta = ``solver.coupled_stabilization`` (default 1). Wherever A^-1 is
  close to diag(1/a), D A^-1 dt G cancels the product part and the pressure's operator is L_eps, a
  variable-coefficient Laplacian. For an inviscid fluid (a = rho) at beta = 1 the continuity row is exactly the
  split step's pressure equation (D u* - dt/rho L P = 0). Two simpler forms failed, both eps_k (L - D G) with
  one coefficient per row: eps = beta / (rho (nu / l0^2 + 1 / dt)) reads the diagonal as rho (1 + nu dt /
  l0^2) where it is about rho (1 + 3 nu dt / l0^2) (the granular pairs of the a = 2 dry collapse), and the part
  of -eps D G that D A^-1 dt G does not cancel drove +-150 kPa beside close pairs (0.6 l0) and blew that collapse
  up at 0.30 s (l0 = 0.01 m); eps_k = beta dt / a_k left the row of a very viscous sand particle next to a water
  particle with almost no stabilisation of the water's pressure, which the row sees through D G: at the
  drained slope's toe one step took the pressure from 3.5 to 426 kPa (its smallest singular mode 57% in that
  water; 4.8 kPa with L_eps on the same state);
* the number-density term gamma_k (n - n0) / (n0 dt) keeps the particle volume, gamma_k = gamma / (1 + nu_k dt /
  l0^2) with gamma = ``solver.relaxation`` (default 0.01, the mixed source's weight; Tanaka & Masunaga 2010): the
  pressure the correction asks for is then an inviscid fluid's, not rho nu times its rate. Undivided, a granular
  viscosity, which grows with the pressure, and the pressure fed each other (the dry collapse: 3.3 to 12 kPa
  within 0.03 s at n / n0 = 1.003, the viscosity 60 to 350 m^2/s, then a blow-up). Within re_n of a free-surface
  particle it undoes a compression only: there the truncated neighbourhood reads as an expansion (some -0.08 1/s on a layer
  at rest), which at nu = 50 m^2/s would be some 6 kPa of viscous stress. Deeper, both signs (with the
  compression part alone everywhere, the bottom pressure of still water swings 0.2-1.9 times rho g h from one
  snapshot to the next, tests/test_coupled.py's tank; with both signs 0.93-1.00);
* after the move, the stepper's collision step (still water's particle speeds grow to 0.8 m/s in 0.13 s without).

The study that chose this form, against three other stabilisations, the full density term, the adjoint
divergence and a half-spacing surface pressure, is the study script ``git show 5fe1fc7:scripts/coupled_layer.py`` (docs/limitations.md).

The system is square, not symmetric, and indefinite; it is solved by a sparse LU factorisation (SuperLU): a
version for cases of up to some 10^4 particles (about 0.2 s per step at 2,900 particles on the 2-core VM).
Rigid bodies are not part of this step (mps_cli/case/parse.py refuses them with it).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from . import operators as op
from . import pressure as ppe
from .operators import DUMMY, FLUID

# smallest eigenvalue kept in the corrective matrix: the free surface's one-sided neighbourhoods have about half
# of a full lattice's second moment across the surface; 0.2 bounds the inverse of a near-empty one (the value of
# the study script coupled_layer.py --correct-surface, docs/limitations.md)
SURFACE_MIN_EIGEN = 0.2


def pairs(pos, kind, start, index, re):
    """(i, j, dx (k, dim) m, r2 m^2) of the list's pairs closer than `re` (m), dummy partners left out."""
    i = np.repeat(np.arange(pos.shape[0]), np.diff(start.astype(np.int64)))
    j = index.astype(np.int64)
    dx = pos[j] - pos[i]
    r2 = np.einsum("kd,kd->k", dx, dx)
    keep = (r2 > 0.0) & (r2 < re * re) & (kind[j] != DUMMY)
    return i[keep], j[keep], dx[keep], r2[keep]


def gradient_matrix(near, re, n0, row_of, pcol, m, n_p, minv=None):
    """G (m dim x n_p), 1/m: (G P)[r dim + d] = <grad P>_i, component d, of the unknown particle i (row_of[i] = r)
    from the pressure unknowns (pcol >= 0; other partners at P = 0), over the pairs `near` (:func:`pairs` at re);
    `minv` (m, dim, dim): the corrective matrix of each row, applied if given."""
    i, j, dx, r2 = near
    dim = dx.shape[1]
    cf = dim / n0 * (re / np.sqrt(r2) - 1.0) / r2
    ri, cj, vals = [], [], []
    for other, sign in ((j, 1.0), (i, -1.0)):  # + P_j, - P_i
        ok = (row_of[i] >= 0) & (pcol[other] >= 0)
        for d in range(dim):
            ri.append(dim * row_of[i][ok] + d)
            cj.append(pcol[other][ok])
            vals.append(sign * cf[ok] * dx[ok, d])
    G = sp.csr_matrix((np.concatenate(vals), (np.concatenate(ri), np.concatenate(cj))), shape=(m * dim, n_p))
    if minv is not None:  # block diagonal: row r's components mixed by minv[r]
        G = sp.bsr_matrix((minv, np.arange(m), np.arange(m + 1)), shape=(m * dim, m * dim)) @ G
    return G.tocsr()


def divergence_matrix(near, re, n0, row_of, pcol, m, n_p):
    """D (n_p x m dim), 1/m: (D u)[pcol[k]] = <div u>_k of the pressure particle k over the pairs `near`
    (:func:`pairs` at re); particles that are not velocity unknowns (walls) are at rest."""
    i, j, dx, r2 = near
    dim = dx.shape[1]
    cf = dim / n0 * (re / np.sqrt(r2) - 1.0) / r2
    ri, cj, vals = [], [], []
    for other, sign in ((j, 1.0), (i, -1.0)):  # + u_j, - u_k
        ok = (pcol[i] >= 0) & (row_of[other] >= 0)
        for d in range(dim):
            ri.append(pcol[i][ok])
            cj.append(dim * row_of[other][ok] + d)
            vals.append(sign * cf[ok] * dx[ok, d])
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(ri), np.concatenate(cj))), shape=(n_p, m * dim))


def laplacian_matrix(lap, re, n0_lap, lam, pcol, n_p, coef=None):
    """L (n_p x n_p), 1/m^2: (L P)[pcol[k]] = (2d / (n0 lambda)) sum_j c_kj (P_j - P_k) w_kj (Koshizuka & Oka 1996,
    eq. 12) over the pairs `lap` (:func:`pairs` at re), P_j = 0 off the unknowns (the free surface); c_kj = `coef`
    (one per pair; 1 if not given)."""
    i, j, dx, r2 = lap
    dim = dx.shape[1]
    w = 2.0 * dim / (n0_lap * lam) * (re / np.sqrt(r2) - 1.0)
    if coef is not None:
        w = w * coef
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
        self.residual = 0.0  # relative residual of the last solve

    def step(self, p, dt, start, index, near_s, near_i, velocity=None, marker=None):
        """(u^{n+1} (n, dim) m/s, x^{n+1} (n, dim) m, P^{n+1} (n,) Pa, n^n (n,), free surface (n,)) from the
        particles `p` at x^n, u^n (their viscosity already updated), with the neighbour lists at x^n (`start`,
        `index` at re_lap; `near_s`, `near_i` at re_n). `velocity`: u^n in the momentum rows if not p.velocity
        (elasto-plastic sand: u^n + dt div(r s)/rho); `marker`: the central-pair marker of viscous._pair if not
        p.effective_pressure (rheology/elastoplastic.py)."""
        c, s = self.c, self.s
        dim, n = p.dim, p.n
        nd, count = op.number_density(p.position, near_s, near_i, c.re_n)
        surface = ppe.free_surface(p.kind, nd, count, c.n0, s.free_surface_threshold, c.count0,
                                   s.neighbor_count_threshold)
        v = self.viscous
        if v.coupled:  # granular pairs: the components coupled, unknown r dim + d (viscous.py)
            A, rhs, rows, known = v.coupled_system(p.position, p.velocity if velocity is None else velocity, p.kind,
                                                   p.viscosity, p.density, start, index, self.gravity, dt, None,
                                                   p.effective_pressure if marker is None else marker)
        else:  # one matrix for every component: kron(A, I) orders the unknowns r dim + d as well
            A1, rhs1, rows, known = v.system(p.position, p.velocity if velocity is None else velocity, p.kind,
                                             p.viscosity, p.density, start, index, self.gravity, dt)
            A, rhs = sp.kron(A1, sp.identity(dim), format="csr"), rhs1.reshape(-1)
        m = rows.size
        row_of = np.full(n, -1, dtype=np.int64)
        row_of[rows] = np.arange(m)
        pk = np.flatnonzero((p.kind != DUMMY) & ~surface)  # the pressure unknowns
        pcol = np.full(n, -1, dtype=np.int64)
        pcol[pk] = np.arange(pk.size)

        minv = op.gradient_correction(p.position, p.kind, np.zeros(n, dtype=np.bool_), near_s, near_i, c.re_n, c.n0,
                                      SURFACE_MIN_EIGEN)[rows]  # every row, the free surface's included
        near = pairs(p.position, p.kind, near_s, near_i, c.re_n)  # once for G, D and the surface's neighbours
        G = gradient_matrix(near, c.re_n, c.n0, row_of, pcol, m, pk.size, minv)
        D = divergence_matrix(near, c.re_n, c.n0, row_of, pcol, m, pk.size)
        # Rhie-Chow stabilisation with the momentum matrix's own coefficients: mob = 1/a, a its diagonal at the
        # particle (the mean over the components; rho on walls, which do not move); the Laplacian's pair
        # coefficient is the pair's mean mobility, the product D G carries each velocity particle's own
        a_diag = A.diagonal().reshape(m, dim).mean(axis=1)
        mob = 1.0 / p.density
        mob[rows] = 1.0 / a_diag
        lap = pairs(p.position, p.kind, start, index, c.re_lap)
        fk, fj = row_of[lap[0]] >= 0, row_of[lap[1]] >= 0
        mk, mj = mob[lap[0]], mob[lap[1]]  # a fluid-wall pair takes the fluid particle's (the wall does not move)
        coef = self.beta * dt * np.where(fk == fj, 0.5 * (mk + mj), np.where(fk, mk, mj))
        L_eps = laplacian_matrix(lap, c.re_lap, c.n0_lap, c.lam, pcol, pk.size, coef)
        stab = L_eps - D @ sp.diags(np.repeat(self.beta * dt * mob[rows], dim)) @ G
        K = sp.bmat([[A, dt * G], [D, -stab]], format="csc")
        # the number-density term: both signs where the neighbourhood is whole (no free-surface particle within
        # re_n), only a compression where it may be truncated by the surface
        excess = nd[pk] - c.n0
        nu = np.where(p.kind[pk] == FLUID, p.viscosity[pk], 0.0)
        i_s, j_s = near[0], near[1]
        near_surface = np.zeros(n, dtype=np.bool_)
        near_surface[i_s[surface[j_s]]] = True
        excess = np.where(near_surface[pk], np.maximum(excess, 0.0), excess)
        # divided by 1 + nu dt / l0^2: the pressure this correction asks for is that of an inviscid fluid's, not
        # rho nu times its rate (a granular viscosity grows with that pressure: a feedback that blew up flows)
        relax = s.relaxation / (1.0 + nu * dt / c.l0 ** 2)
        b = np.concatenate([rhs, relax * excess / (c.n0 * dt)])
        x, self.residual = direct_solve(K, b)

        u = known.copy()  # walls keep theirs
        u[rows] = x[: m * dim].reshape(m, dim)
        pos = p.position.copy()
        pos[rows] += dt * u[rows]
        if s.collision_distance > 0:  # the stepper's collision step (4), after the move
            dv = op.collision_velocity_change(pos, u, p.kind, p.density, near_s, near_i, s.collision_distance * c.l0,
                                              s.restitution)
            u += dv
            pos += dt * dv
        pr = np.zeros(n)
        pr[pk] = x[m * dim:]
        if s.clip_negative_pressure:
            np.maximum(pr, 0.0, out=pr)
        return u, pos, pr, nd, surface
