"""Excess pore-pressure consolidation of liquefied materials (``rheology.model = "liquefied"``).

Every particle of a liquefied material carries an excess pore pressure u_e (Pa)
that dissipates by Terzaghi's consolidation equation (Terzaghi 1943,
*Theoretical Soil Mechanics*, ch. XIII), here in d dimensions:

    du_e/dt = c_v lap u_e,        c_v: the material's consolidation_coefficient (m^2/s)

Space: the MPS Laplacian (Koshizuka & Oka 1996, Nucl. Sci. Eng. 123:421, eq. 13)
at the Laplacian radius ``re_laplacian``,

    <lap u>_i = (2d / (n0 lambda)) sum_j (u_j - u_i) w_ij,

summed over neighbours j of the *same material* only. Leaving out wall,
dummy and other-material neighbours is the impervious (Neumann, no-flux)
condition at walls. Drainage (Dirichlet, u_e = 0): a liquefied particle on
the free surface of the pressure equation (``n* < beta n0``) or with a fluid
particle of another material (e.g. water) closer than 1.5 l0 is drained: the
sand surface and the sand-water interface. The drained boundary therefore lies
at the centres of the drained particles. Particles of a material with
``solidification = "dilatant"`` whose shear strain has reached its critical
strain are drained too (rheology/; the stepper adds them to the free-surface
flags it passes in).

Time: backward Euler, so a large c_v never limits the step (the explicit limit
would be dt <= lambda / (4 d c_v)):

    u_i^{n+1} + dt c_v (2d/(n0 lambda)) sum_j w_ij (u_i^{n+1} - u_j^{n+1}) = u_i^n

over the undrained liquefied particles (drained ones eliminated, u_j = 0),
assembled straight into CSR like ``pressure.py``. The matrix is symmetric (one
c_v per material, w_ij = w_ji) and strictly diagonally dominant; Jacobi-CG
(``linsolve.make_solver("cg")``) solves it in a few iterations, warm-started
from u_e^n.

Initial state, computed from the initial geometry (:func:`initial_state`): the
initial vertical effective stress sigma'_v0 = (rho_sat - rho_w) |g| z with
rho_sat the material's density, rho_w = 1000 kg/m^3 (``case.PORE_WATER_DENSITY``)
and z the depth below the material's surface in the particle's column (the
particles of that material in the same l0-wide vertical column; the surface is
the highest one's centre plus l0/2, so the top particle has z = l0/2). Then
u_e0 = ratio sigma'_v0 (``initial_pore_pressure = "geostatic"``, the default) or
u_e0 = ratio max(sigma'_v0) for every particle of the material
(``"uniform"``: the one-dimensional Terzaghi problem, for validation). The
vertical is the last coordinate axis.

Undrained response to the overburden (``overburden_response = "undrained"``;
``"none"``, the default, leaves u_e to the consolidation alone): in a
saturated sand, a change of total stress applied faster than the water can
drain is carried by the pore water (Skempton 1954, Geotechnique 4:143, B = 1
for saturated soil), which is Terzaghi's equation under a time-varying load,

    du_e/dt = c_v lap u_e + d sigma_v/dt.

sigma_v here is the overburden of the current geometry (:func:`overburden_stress`:
(rho_sat - rho_w) |g| times the depth below the material's surface in the
particle's l0-wide column, columns from x = 0, the same rule as the initial
state), and each step adds its change from x^n to x^{n+1} to u_e before the
consolidation solve (:meth:`Consolidation.loading`). So sand that flows from
depth to a shallower place keeps its effective stress (zero if it was fully
liquefied) instead of carrying the excess pore pressure of its old depth,
which the effective stress sigma'_v0 - u_e or P - p_w - u_e would otherwise
have to dissipate before any strength returns; sand loaded by the material
flowing over it gains excess pore pressure, not strength, until it drains.
u_e may turn negative (undrained unloading of drained sand); drained
particles keep u_e = 0.

Coupling: without a ``friction_angle`` u_e is computed and written to the
snapshots but does not change the viscosity (the liquefied material flows with
its ``kinematic_viscosity`` like a newtonian one). With a ``friction_angle`` phi,
the recovered effective stress gives the yield stress
tau_y = max(sigma'_v0 - u_e, 0) tan(phi) of a regularised Bingham law
(``rheology/``), with the implicit viscous solve (``viscous.py``).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
from numba import njit, prange

from .case import PORE_WATER_DENSITY, Case
from .jit import PRANGE
from .linsolve import make_solver
from .operators import FLUID, distance2, weight

DRAIN_DISTANCE = 1.5  # x l0: a liquefied particle with another material's fluid particle this close is drained
TOLERANCE = 1e-10  # relative residual of the consolidation solve (it costs a few CG iterations)


def liquefied_materials(case: Case) -> np.ndarray:
    """(n_materials,) bool: which materials carry an excess pore pressure (liquefied, or granular with pore water)."""
    return np.array([m.rheology.pore_pressure for m in case.materials], dtype=np.bool_)


def active(case: Case) -> bool:
    """True when some material is liquefied (else no pore pressure is carried, computed or written)."""
    return bool(liquefied_materials(case).any())


def column_depth(vertical: np.ndarray, bins: np.ndarray) -> np.ndarray:
    """(m,) m: top - z, the height of the highest particle of each particle's column (the same row of the integer
    (m, d-1) `bins`) above the particle (0 for the top one)."""
    _, col = np.unique(bins, axis=0, return_inverse=True)
    col = col.ravel()
    top = np.full(col.max() + 1, -np.inf)
    np.maximum.at(top, col, vertical)
    return top[col] - vertical


def initial_state(case: Case, position: np.ndarray, material: np.ndarray, kind: np.ndarray):
    """(u_e0, sigma'_v0), each (N,) Pa, zero outside the liquefied materials; see the module docstring.
    sigma'_v0 is :func:`overburden_stress` of the initial geometry."""
    g = math.sqrt(sum(x * x for x in case.gravity))
    liquefied = liquefied_materials(case)
    weight = np.array([(m.density - PORE_WATER_DENSITY) * g for m in case.materials])  # N/m^3
    sigma0 = overburden_stress(position, material, kind, liquefied, weight, case.spacing)
    u0 = np.zeros_like(sigma0)
    for k in np.flatnonzero(liquefied):
        sel = np.flatnonzero((material == k) & (kind == FLUID))
        if sel.size == 0:
            continue
        r = case.materials[k].rheology
        s = sigma0[sel]
        u0[sel] = r.initial_pore_pressure_ratio * (s.max() if r.initial_pore_pressure == "uniform" else s)
    return u0, sigma0


def overburden_stress(position: np.ndarray, material: np.ndarray, kind: np.ndarray, select: np.ndarray,
                      buoyant_weight: np.ndarray, l0: float) -> np.ndarray:
    """(N,) Pa: the vertical effective overburden stress of the current geometry, (rho_sat - rho_w) |g| z with z
    the depth below the surface of the particle's material in its column (columns of width l0 from x = 0, the
    surface the highest particle's centre plus l0/2), for the fluid particles of the materials with `select`
    (bool per material; `buoyant_weight` (rho_sat - rho_w) |g| per material, N/m^3); zero elsewhere."""
    n, dim = position.shape
    out = np.zeros(n)
    for k in np.flatnonzero(select):
        sel = np.flatnonzero((material == k) & (kind == FLUID))
        if sel.size == 0:
            continue
        pos = position[sel]
        cols = np.floor(pos[:, : dim - 1] / l0).astype(np.int64)
        out[sel] = buoyant_weight[k] * (column_depth(pos[:, dim - 1], cols) + 0.5 * l0)
    return out


def pore_pressure_ratio(u: np.ndarray, sigma0: np.ndarray) -> np.ndarray:
    """u_e / sigma'_v0 per particle (1 = fully liquefied at the initial stress; 0 where sigma'_v0 = 0)."""
    out = np.zeros_like(u)
    np.divide(u, sigma0, out=out, where=sigma0 > 0.0)
    return out


# ------------------------------------------------------------------ kernels
@njit(cache=True, parallel=PRANGE)
def _drained(pos, material, kind, liquefied, surface, start, index, r_drain):
    """Per particle: 1 for a drained liquefied particle (free surface, or another material's fluid within r_drain),
    0 for an undrained one, -1 for every other particle."""
    n = pos.shape[0]
    out = np.full(n, -1, dtype=np.int8)
    r2max = r_drain * r_drain
    for i in prange(n):
        if kind[i] != FLUID or material[i] < 0 or not liquefied[material[i]]:
            continue
        d = 1 if surface[i] else 0
        if d == 0:
            for q in range(start[i], start[i + 1]):
                j = index[q]
                if kind[j] == FLUID and material[j] != material[i] and distance2(pos, i, j) < r2max:
                    d = 1
                    break
        out[i] = d
    return out


@njit(cache=True, parallel=PRANGE)
def _count_rows(pos, material, rows, row_of, start, index, re, nnz):
    """nnz[r + 1] = 1 + undrained same-material neighbours within re of the r-th unknown."""
    for r in prange(rows.shape[0]):
        i = rows[r]
        c = 1
        for q in range(start[i], start[i + 1]):
            j = index[q]
            if row_of[j] >= 0 and material[j] == material[i] and distance2(pos, i, j) < re * re:
                c += 1
        nnz[r + 1] = c


@njit(cache=True, parallel=PRANGE)
def _fill_rows(pos, material, kind, rows, row_of, start, index, re, coef, indptr, cols, vals):
    """Row r: 1 + sum_j coef_i w_ij on the diagonal, -coef_i w_ij for undrained j (coef_i = dt c_v 2d/(n0 lambda))."""
    for r in prange(rows.shape[0]):
        i = rows[r]
        k = indptr[r]
        cols[k] = r
        diag = 1.0
        k += 1
        ci = coef[material[i]]
        for q in range(start[i], start[i + 1]):
            j = index[q]
            if kind[j] != FLUID or material[j] != material[i]:
                continue
            d2 = distance2(pos, i, j)
            if d2 >= re * re:
                continue
            c = ci * weight(math.sqrt(d2), re)
            diag += c
            if row_of[j] >= 0:
                cols[k] = row_of[j]
                vals[k] = -c
                k += 1
        vals[indptr[r]] = diag


class Consolidation:
    """One backward-Euler consolidation step per time step for the liquefied materials (module docstring)."""

    def __init__(self, case: Case, n0_lap: float, lam: float, re_lap: float, max_iterations: int = 2000):
        self.liquefied = liquefied_materials(case)
        self.cv = np.array([m.rheology.consolidation_coefficient or 0.0 for m in case.materials])  # m^2/s
        # overburden_response = "undrained": u_e follows the overburden of the current geometry (B = 1)
        self.undrained = np.array([m.rheology.pore_pressure and m.rheology.overburden_response == "undrained"
                                   for m in case.materials])
        g = math.sqrt(sum(x * x for x in case.gravity))
        self.buoyant_weight = np.array([(m.density - PORE_WATER_DENSITY) * g for m in case.materials])  # N/m^3
        self.l0 = case.spacing  # m, column width of the overburden
        self._overburden = None  # (positions, overburden stress there) of the last loading()
        self.dim = case.dimension
        self.n0_lap, self.lam, self.re_lap = n0_lap, lam, re_lap  # -, m^2, m
        self.r_drain = DRAIN_DISTANCE * case.spacing  # m
        self.solver = make_solver("cg", TOLERANCE, max_iterations)
        self.iterations = 0  # of the last solve
        self.residual = 0.0
        self.n_drained = 0

    def matrix(self, pos, material, kind, surface, start, index, dt):
        """(A, rows, row_of): the CSR matrix over the undrained liquefied particles `rows`, and the row of
        every particle (-1: drained or not liquefied)."""
        state = _drained(pos, material, kind, self.liquefied, surface, start, index, self.r_drain)
        self.n_drained = int(np.count_nonzero(state == 1))
        rows = np.flatnonzero(state == 0)
        row_of = np.full(pos.shape[0], -1, dtype=np.int64)
        row_of[rows] = np.arange(rows.size)
        m = rows.size
        indptr = np.zeros(m + 1, dtype=np.int64)
        _count_rows(pos, material, rows, row_of, start, index, self.re_lap, indptr)
        np.cumsum(indptr, out=indptr)
        nnz = int(indptr[-1])
        cols, vals = np.empty(nnz, dtype=np.int32), np.empty(nnz)
        coef = dt * self.cv * 2.0 * self.dim / (self.n0_lap * self.lam)
        _fill_rows(pos, material, kind, rows, row_of, start, index, self.re_lap, coef, indptr, cols, vals)
        return sp.csr_matrix((vals, cols, indptr), shape=(m, m)), rows, row_of

    def loading(self, pos_old, pos_new, material, kind) -> np.ndarray:
        """(N,) Pa: the change of the overburden stress (:func:`overburden_stress`) from `pos_old` to `pos_new` of
        the particles of materials with overburden_response = "undrained", zero elsewhere (module docstring).
        The stress at `pos_new` is kept with a copy of `pos_new`: when the next step's `pos_old` equals it (the
        usual case) it is not computed again."""
        def stress(pos):
            return overburden_stress(pos, material, kind, self.undrained, self.buoyant_weight, self.l0)
        kept = self._overburden
        old = kept[1] if kept is not None and np.array_equal(kept[0], pos_old) else stress(pos_old)
        new = stress(pos_new)
        self._overburden = (pos_new.copy(), new)
        return new - old

    def step(self, pos, material, kind, u, surface, start, index, dt, pos_old=None, pos_new=None) -> np.ndarray:
        """u_e (Pa) after one step of dt (s) at positions `pos` with the free-surface flags `surface` and the
        neighbour list (start, index) at the Laplacian radius or beyond; drained particles get 0. With materials
        of overburden_response = "undrained", u_e first takes the change of overburden from `pos_old` (x^n) to
        `pos_new` (x^n+1) (:meth:`loading`)."""
        if self.undrained.any() and pos_old is not None:
            u = u + self.loading(pos_old, pos_new, material, kind)
        A, rows, _ = self.matrix(pos, material, kind, surface, start, index, dt)
        out = np.zeros_like(u)
        if rows.size:
            b = u[rows]
            x, self.iterations, self.residual = self.solver.solve(A, b, b.copy())
            out[rows] = x
        return out
