"""The pressure Poisson equation (PPE): free surface, source term, sparse assembly.

Everything about the pressure equation lives in this file. The discrete
equation for a fluid or wall particle i (kind 0 or 1) not on the free surface is

    sum_j c_ij (P_i - P_j) + (alpha / dt^2) P_i = b_i,
    c_ij = (2d / (n0_lap lambda)) w_lap(r_ij) * 2 / (rho_i + rho_j),

i.e. ``-(1/rho) <lap P>_i + alpha P_i / dt^2 = b_i`` with the MPS Laplacian
(Koshizuka & Oka 1996, eq. 13) and a pairwise density (docs/method.md, "Two
materials"). With ``density_average = "particle"`` the factor is 1/rho_i; the
row is then multiplied by rho_i (``c_ij`` without density, ``rho_i b_i`` on
the right, see :func:`scale_source`) so that the matrix stays symmetric. The
source b_i is

* ``number_density`` (the reference paper; Koshizuka & Oka 1996, eq. 15):
  ``b_i = (gamma / dt^2) (n*_i - n0) / n0``
* ``mixed`` (Tanaka & Masunaga 2010, JCP 229:4279; Lee et al. 2011, CMAME 200:1113):
  ``b_i = -(1 - gamma) <div u*>_i / dt + (gamma / dt^2) (n*_i - n0) / n0``

alpha (1/Pa) is a small quasi-compressibility (Tanaka & Masunaga 2010) that
also keeps the matrix regular where a fluid region touches no free surface.

Free-surface particles (``n*_i < beta n0``, optionally also ``N_i < theta N0``)
and isolated particles get the Dirichlet condition P = 0. The matrix has one
row per non-dummy particle (the first ``n_rows`` particles; dummies are last),
a Dirichlet row is the identity row and its column is eliminated, so the
matrix is symmetric positive definite and keeps the same size every step
(which lets an iterative solver reuse its preconditioner).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
from numba import njit, prange

from .jit import PRANGE
from .operators import DUMMY, distance2, weight


@njit(cache=True)  # serial: a cheap kernel; parallel=True would add ~0.5 s of compilation (docs/performance.md)
def free_surface(kind, n_star, count, n0, beta, n_count0, theta):
    """True for particles that get P = 0: n* < beta n0 (and N < theta N0 if theta > 0)."""
    n = kind.shape[0]
    out = np.zeros(n, dtype=np.bool_)
    for i in prange(n):
        if kind[i] == DUMMY:
            continue
        surf = n_star[i] < beta * n0
        if surf and theta > 0.0:
            surf = count[i] < theta * n_count0
        if count[i] == 0:
            surf = True
        out[i] = surf
    return out


@njit(cache=True)  # serial: a cheap kernel; parallel=True would add ~0.5 s of compilation (docs/performance.md)
def source_term(kind, n_star, div_u, n0, dt, gamma, mixed):
    """Right-hand side b_i (1/s^2) of the pressure equation; see the module docstring."""
    n = kind.shape[0]
    b = np.zeros(n)
    for i in prange(n):
        if kind[i] == DUMMY:
            continue
        dens = gamma / (dt * dt) * (n_star[i] - n0) / n0
        if mixed:
            b[i] = dens - (1.0 - gamma) * div_u[i] / dt
        else:
            b[i] = dens
    return b


@njit(cache=True, parallel=PRANGE)
def _fill_rows(pos, kind, rho, dirichlet, start, index, re, coef, diag_extra, pairwise, n_rows, cols, vals, length):
    """Row i of the matrix into cols/vals from offset start[i] - start[0] + i (its neighbour-list entries and the
    diagonal always fit there): the diagonal first, then one entry per non-Dirichlet neighbour row within re;
    its entry count in length[i + 1]."""
    for i in prange(n_rows):
        k0 = start[i] - start[0] + i
        k = k0
        cols[k] = i
        if dirichlet[i]:
            vals[k] = 1.0
            length[i + 1] = 1
            continue
        diag = diag_extra if pairwise else diag_extra * rho[i]
        inv_rho = 1.0 / rho[i]  # 2 / (rho_i + rho_j) where rho_j = rho_i: the same double, without a division a pair
        k += 1
        for q in range(start[i], start[i + 1]):
            j = index[q]
            if j >= n_rows:
                continue
            r2 = distance2(pos, i, j)
            r = math.sqrt(r2)
            if r >= re:
                continue
            c = coef * weight(r, re)
            if pairwise:
                c *= inv_rho if rho[j] == rho[i] else 2.0 / (rho[i] + rho[j])
            diag += c
            if not dirichlet[j]:
                cols[k] = j
                vals[k] = -c
                k += 1
        vals[k0] = diag
        length[i + 1] = k - k0


@njit(cache=True, parallel=PRANGE)
def _compact_rows(start, n_rows, indptr, cols_in, vals_in, cols, vals):
    """The rows written by :func:`_fill_rows` packed into CSR arrays with row pointers `indptr`."""
    for i in prange(n_rows):
        src = start[i] - start[0] + i
        dst = indptr[i]
        for k in range(indptr[i + 1] - dst):
            cols[dst + k] = cols_in[src + k]
            vals[dst + k] = vals_in[src + k]


def assemble(pos, kind, rho, dirichlet, start, index, re, n0, lam, alpha, dt, pairwise, n_rows):
    """PPE matrix (scipy CSR, n_rows x n_rows) assembled straight into CSR arrays, in one pass over the
    neighbour lists (each row into the room its list gives it, then packed).

    Dummy particles (index >= n_rows) are excluded: they carry no pressure.
    """
    room = int(start[n_rows] - start[0]) + n_rows
    cols_in = np.empty(room, dtype=np.int32)
    vals_in = np.empty(room)
    indptr = np.zeros(n_rows + 1, dtype=np.int64)
    dim = pos.shape[1]
    coef = 2.0 * dim / (n0 * lam)
    _fill_rows(pos, kind, rho, dirichlet, start, index, re, coef, alpha / (dt * dt), pairwise, n_rows, cols_in, vals_in,
               indptr)
    np.cumsum(indptr, out=indptr)
    nnz = int(indptr[-1])
    cols = np.empty(nnz, dtype=np.int32)
    vals = np.empty(nnz)
    _compact_rows(start, n_rows, indptr, cols_in, vals_in, cols, vals)
    return sp.csr_matrix((vals, cols, indptr), shape=(n_rows, n_rows))


def scale_source(b, rho, pairwise):
    """Right-hand side for the assembled matrix: b itself (pairwise), or rho_i b_i (particle density)."""
    return b if pairwise else b * rho[: b.shape[0]]
