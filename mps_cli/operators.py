"""MPS operators (Koshizuka & Oka 1996), as numba kernels over a CSR neighbour list.

Glossary
--------
l0      initial particle spacing (m)
re      effective radius (m) of the weight function
w(r)    weight, ``re/r - 1`` for ``0 < r < re`` (the reference paper's weight)
n_i     particle number density, ``sum_j w(r_ij)``
n0      number density of a full, undisturbed lattice (one value per radius)
lambda  ``sum r^2 w / sum w`` over the full lattice (m^2), Laplacian radius
d       spatial dimension (taken from the array shape)

Sign convention: ``r_ij = r_j - r_i``. Particle kinds: 0 fluid, 1 wall (in the
pressure equation), 2 dummy wall (number density only). Kernels take only
arrays and scalars; each writes only the entries of its own particle, so the
``prange`` loops are race-free.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .jit import PRANGE

FLUID, WALL, DUMMY = 0, 1, 2
# gradient correction only where M_i is well conditioned: smallest eigenvalue at least this (1 on a full lattice)
CORRECTION_MIN_EIGEN = 0.5


@njit(cache=True, inline="always")
def weight(r, re):
    """MPS weight function w(r) = re/r - 1 for 0 < r < re, else 0 (dimensionless)."""
    if r <= 0.0 or r >= re:
        return 0.0
    return re / r - 1.0


@njit(cache=True, inline="always")
def distance2(pos, i, j):
    """Squared distance |r_j - r_i|^2 (m^2)."""
    r2 = 0.0
    for d in range(pos.shape[1]):
        dx = pos[j, d] - pos[i, d]
        r2 += dx * dx
    return r2


def lattice_constants(re: float, l0: float, dim: int) -> tuple[float, float, int]:
    """n0, lambda (m^2) and neighbour count N0 of a full square/cubic lattice of spacing l0.

    Computed for each radius separately (docs/method.md: normalising the
    Laplacian with the number-density n0 gives wrong pressures).
    """
    k = int(math.ceil(re / l0)) + 1
    rng = np.arange(-k, k + 1)
    grids = np.meshgrid(*([rng] * dim), indexing="ij")
    off = np.stack([g.ravel() for g in grids], axis=1) * l0
    r = np.sqrt((off**2).sum(axis=1))
    mask = (r > 0) & (r < re)
    w = re / r[mask] - 1.0
    n0 = float(w.sum())
    lam = float((r[mask] ** 2 * w).sum() / n0)
    return n0, lam, int(np.count_nonzero(w > 1e-9))


@njit(cache=True, parallel=PRANGE)
def number_density(pos, start, index, re):
    """n_i = sum_j w(|r_ij|) for every particle (Koshizuka & Oka 1996, eq. 5)."""
    n = pos.shape[0]
    out = np.zeros(n)
    count = np.zeros(n, dtype=np.int32)
    for i in prange(n):
        s = 0.0
        c = 0
        for q in range(start[i], start[i + 1]):
            j = index[q]
            r2 = distance2(pos, i, j)
            r = math.sqrt(r2)
            w = weight(r, re)
            s += w
            if w > 1e-9:  # neighbours at r = re (w = 0) are not counted, whatever the round-off
                c += 1
        out[i] = s
        count[i] = c
    return out, count


@njit(cache=True, inline="always")
def pair_viscosity(nu_i, nu_j, rho_i, rho_j, mode):
    """Kinematic viscosity (m^2/s) acting between i and j, felt by i.

    mode 0 'particle'  : nu_i (the reference paper's eq. 2)
    mode 1 'arithmetic': (mu_i + mu_j) / 2 / rho_i
    mode 2 'harmonic'  : 2 mu_i mu_j / (mu_i + mu_j) / rho_i

    The means make mu_ij symmetric, so the pair exchanges equal and opposite momentum and the shear stress is
    continuous across a viscosity jump (tests/test_interface_viscosity.py, two-layer Couette flow); 'particle' does
    neither. Where mu_i = mu_j every mode is nu_i, returned as it is (one fluid: bit for bit the same in every mode).
    """
    if mode == 0:
        return nu_i
    mu_i = nu_i * rho_i
    mu_j = nu_j * rho_j
    if mu_i == mu_j:
        return nu_i
    if mode == 1:
        return 0.5 * (mu_i + mu_j) / rho_i
    if mu_i + mu_j <= 0.0:
        return 0.0
    return 2.0 * mu_i * mu_j / (mu_i + mu_j) / rho_i


@njit(cache=True, inline="always")
def granular_pair_viscosity(nu_i, nu_j, rho_i, rho_j, s_i, s_j):
    """Kinematic viscosity (m^2/s) between two granular particles with effective pressures s_i, s_j > 0 (Pa), felt
    by i: ((s_i + s_j) / 2) H(mu_i / s_i, mu_j / s_j) / rho_i, H the harmonic mean, mu = nu rho.

    A granular particle's viscosity is its effective pressure times a factor of its shear rate (rheology/,
    "Granular sand"): the pair takes the mean pressure, which is the pressure half-way between them where it varies
    linearly (the stress the pair carries across the plane between them), and the harmonic mean of the rate factors,
    so that a yielded particle next to a plug still shears (as the harmonic mode does for the Bingham law). The
    plain harmonic mean of the viscosities would take the harmonic mean of the pressures too, 25% below the pressure
    between the free-surface row (l0/2 deep) and the one under it (3 l0 / 2), and a dry surface layer would slide
    off any slope steeper than about 17 deg for mu_s = tan 20.9 deg. Where s_i = s_j it is the harmonic mode's."""
    a = nu_i * rho_i / s_i
    b = nu_j * rho_j / s_j
    if a + b <= 0.0:
        return 0.0
    return 0.5 * (s_i + s_j) * 2.0 * a * b / (a + b) / rho_i


@njit(cache=True, parallel=PRANGE)
def viscous_acceleration(pos, vel, kind, nu, rho, start, index, re, n0, lam, mode):
    """a_i = <nu lap u>_i = (2d / (n0 lambda)) sum_j nu_ij (u_j - u_i) w_ij (m/s^2).

    The reference paper's eq. 2 with a pairwise viscosity `mode` (see
    `pair_viscosity`). Wall and dummy particles have u = 0 (no slip); a wall
    partner takes the fluid particle's own viscosity.
    """
    n, dim = pos.shape
    out = np.zeros((n, dim))
    coef = 2.0 * dim / (n0 * lam)
    for i in prange(n):
        if kind[i] != FLUID:
            continue
        a0 = a1 = a2 = 0.0  # the sums in registers (the same order, so the same figures as summing into out)
        for q in range(start[i], start[i + 1]):
            j = index[q]
            r2 = distance2(pos, i, j)
            r = math.sqrt(r2)
            if r >= re:
                continue
            w = weight(r, re)
            if kind[j] == FLUID:
                nij = pair_viscosity(nu[i], nu[j], rho[i], rho[j], mode)
            else:
                nij = nu[i]
            a0 += coef * nij * (vel[j, 0] - vel[i, 0]) * w
            a1 += coef * nij * (vel[j, 1] - vel[i, 1]) * w
            if dim == 3:
                a2 += coef * nij * (vel[j, 2] - vel[i, 2]) * w
        out[i, 0] = a0
        out[i, 1] = a1
        if dim == 3:
            out[i, 2] = a2
    return out


@njit(cache=True, parallel=PRANGE)
def density_and_divergence(pos, vel, kind, start, index, re, n0):
    """(n_i, neighbour count, <div u>_i) in one neighbour loop: the number density of :func:`number_density`
    (every particle) and <div u>_i = (d/n0) sum_j (u_j - u_i) . r_ij w_ij / |r_ij|^2 (1/s; fluid and wall
    particles, 0 for dummies), the two quantities of the mixed source term (pressure.py) at x*.

    The same sums, term by term, as the two loops taken apart, so the figures are theirs bit for bit.
    """
    n, dim = pos.shape
    nd = np.zeros(n)
    count = np.zeros(n, dtype=np.int32)
    div = np.zeros(n)
    for i in prange(n):
        s = 0.0
        c = 0
        sd = 0.0
        for q in range(start[i], start[i + 1]):
            j = index[q]
            r2 = 0.0
            dot = 0.0
            for d in range(dim):
                dx = pos[j, d] - pos[i, d]
                r2 += dx * dx
                dot += (vel[j, d] - vel[i, d]) * dx
            r = math.sqrt(r2)
            w = weight(r, re)
            s += w
            if w > 1e-9:  # neighbours at r = re (w = 0) are not counted, whatever the round-off
                c += 1
            if r < re and r2 != 0.0:
                sd += dot / r2 * w
        nd[i] = s
        count[i] = c
        if kind[i] != DUMMY:
            div[i] = dim / n0 * sd
    return nd, count, div


@njit(cache=True, inline="always")
def _moment_add(m00, m01, m02, m11, m12, m22, c, dx, dy, dz):
    """The moment matrix M (its six entries) plus c r (x) r, r = (dx, dy, dz)."""
    return (m00 + c * dx * dx, m01 + c * dx * dy, m02 + c * dx * dz,
            m11 + c * dy * dy, m12 + c * dy * dz, m22 + c * dz * dz)


@njit(cache=True, inline="always")
def _moment_inverse(m00, m01, m02, m11, m12, m22, dim, min_eigen):
    """(ok, a00, a01, a02, a11, a12, a22): the inverse of the symmetric moment matrix M (itself symmetric), with
    ok False when the smallest eigenvalue of M is below `min_eigen` (in 3D a lower bound of it: det / (Gershgorin
    bound)^2); the caller then keeps the identity."""
    if dim == 2:
        tr, det = m00 + m11, m00 * m11 - m01 * m01
        lam_min = 0.5 * tr - math.sqrt(max(0.25 * tr * tr - det, 0.0))
        if lam_min < min_eigen:
            return False, 1.0, 0.0, 0.0, 1.0, 0.0, 1.0
        return True, m11 / det, -m01 / det, 0.0, m00 / det, 0.0, 1.0
    c00, c01, c02 = m11 * m22 - m12 * m12, m02 * m12 - m01 * m22, m01 * m12 - m02 * m11
    det = m00 * c00 + m01 * c01 + m02 * c02
    g = max(abs(m00) + abs(m01) + abs(m02), abs(m01) + abs(m11) + abs(m12), abs(m02) + abs(m12) + abs(m22))
    if det <= 0.0 or det / (g * g) < min_eigen:
        return False, 1.0, 0.0, 0.0, 1.0, 0.0, 1.0
    c11, c12, c22 = m00 * m22 - m02 * m02, m01 * m02 - m00 * m12, m00 * m11 - m01 * m01
    return True, c00 / det, c01 / det, c02 / det, c11 / det, c12 / det, c22 / det


@njit(cache=True, parallel=PRANGE)
def gradient_correction(pos, kind, surface, start, index, re, n0, min_eigen):
    """Inverse of M_i = (d/n0) sum_j w_ij r_ij (x) r_ij / |r_ij|^2 for fluid particles (dim x dim per particle).

    The MPS gradient of a linear field P = g . r is M_i g, exact only where
    M_i = I (a full, regular lattice); multiplying the gradient by M_i^-1 makes
    it exact for any arrangement (the corrective matrix of Khayyer & Gotoh
    2011, after Randles & Libersky 1996). Dummy particles are left out, as in
    the gradient itself. Free-surface particles, and particles whose M_i has an
    eigenvalue below `min_eigen` (half-empty neighbourhoods), keep the identity:
    the inverse would amplify their one-sided sums. (:func:`pressure_acceleration`
    builds the same matrices inside its own neighbour loop.)
    """
    n, dim = pos.shape
    out = np.zeros((n, dim, dim))
    for i in prange(n):
        for d in range(dim):
            out[i, d, d] = 1.0
        if kind[i] != FLUID or surface[i]:
            continue
        m00 = m01 = m02 = m11 = m12 = m22 = 0.0
        for q in range(start[i], start[i + 1]):
            j = index[q]
            if kind[j] == DUMMY:
                continue
            r2 = distance2(pos, i, j)
            r = math.sqrt(r2)
            if r >= re or r2 == 0.0:
                continue
            c = dim / n0 * weight(r, re) / r2
            dx = pos[j, 0] - pos[i, 0]
            dy = pos[j, 1] - pos[i, 1]
            dz = pos[j, 2] - pos[i, 2] if dim == 3 else 0.0
            m00, m01, m02, m11, m12, m22 = _moment_add(m00, m01, m02, m11, m12, m22, c, dx, dy, dz)
        ok, a00, a01, a02, a11, a12, a22 = _moment_inverse(m00, m01, m02, m11, m12, m22, dim, min_eigen)
        if ok:
            out[i, 0, 0], out[i, 0, 1], out[i, 1, 0], out[i, 1, 1] = a00, a01, a01, a11
            if dim == 3:
                out[i, 0, 2], out[i, 2, 0], out[i, 1, 2], out[i, 2, 1], out[i, 2, 2] = a02, a02, a12, a12, a22
    return out


@njit(cache=True, parallel=PRANGE)
def pressure_acceleration(pos, pressure, kind, rho, start, index, re, n0, pairwise, correct, surface, min_eigen):
    """a_i = -(1/rho) <grad P>_i (m/s^2) for fluid particles.

    <grad P>_i = (d/n0) sum_j (P_j - P^_i) r_ij w_ij / |r_ij|^2 with P^_i the
    minimum pressure of i and its non-dummy neighbours within re (Koshizuka & Oka 1996, eq. 11 with
    the usual repulsive-force modification; the reference paper's eq. 1).
    Dummy particles carry no pressure and are skipped. With `pairwise`, 1/rho is
    2/(rho_i + rho_j) inside the sum (the same factor as in the pressure
    equation, so the correction is consistent across a density interface).
    The sum is split as (P_j - P_i)/rho_ij + (P_i - P^_i)/rho_i: the first part
    is the pairwise gradient, the second the repulsive shift, which carries the
    particle's own density. Weighting the whole (P_j - P^_i) with 1/rho_ij
    leaves a P^_i-proportional net force at a density jump, because the sum of
    1/rho_ij over a particle's neighbours then differs on the two sides; in the
    two-layer still tank that gave 35-60 Pa of spurious pressure across the
    interface rows (mps validate two_layer).
    With `correct`, each particle's sum is multiplied by the inverse of its
    corrective matrix M_i (:func:`gradient_correction`, Khayyer & Gotoh 2011),
    accumulated in the same neighbour loop; `surface` particles and those whose
    M_i has an eigenvalue below `min_eigen` keep the standard gradient.
    """
    n, dim = pos.shape
    out = np.zeros((n, dim))
    for i in prange(n):
        if kind[i] != FLUID:
            continue
        pmin = pressure[i]  # P^_i: the minimum of i and its non-dummy neighbours within re (the row is in cache)
        for q in range(start[i], start[i + 1]):
            j = index[q]
            if kind[j] != DUMMY and pressure[j] < pmin and distance2(pos, i, j) < re * re:
                pmin = pressure[j]
        g0 = g1 = g2 = 0.0
        m00 = m01 = m02 = m11 = m12 = m22 = 0.0
        inv_rho_i = 1.0 / rho[i]  # also 2 / (rho_i + rho_j) where rho_j = rho_i, exactly: no division a pair there
        shift = (pressure[i] - pmin) / rho[i]  # the repulsive shift's (P_i - P^_i) / rho_i, the same for every pair
        for q in range(start[i], start[i + 1]):
            j = index[q]
            if kind[j] == DUMMY:
                continue
            r2 = distance2(pos, i, j)
            r = math.sqrt(r2)
            if r >= re or r2 == 0.0:
                continue
            inv_rho = 2.0 / (rho[i] + rho[j]) if pairwise and rho[j] != rho[i] else inv_rho_i
            # (P_j - P_i)/rho_ij + (P_i - P^_i)/rho_i: see the docstring
            f = dim / n0 * (((pressure[j] - pressure[i]) * inv_rho + shift) / r2 * weight(r, re))
            dx = pos[j, 0] - pos[i, 0]
            dy = pos[j, 1] - pos[i, 1]
            dz = pos[j, 2] - pos[i, 2] if dim == 3 else 0.0
            g0 -= f * dx
            g1 -= f * dy
            g2 -= f * dz
            if correct:
                c = dim / n0 * weight(r, re) / r2
                m00, m01, m02, m11, m12, m22 = _moment_add(m00, m01, m02, m11, m12, m22, c, dx, dy, dz)
        if correct and not surface[i]:
            ok, a00, a01, a02, a11, a12, a22 = _moment_inverse(m00, m01, m02, m11, m12, m22, dim, min_eigen)
            if ok:  # g2 = 0 and a02 = a12 = 0 in 2D
                g0, g1, g2 = a00 * g0 + a01 * g1 + a02 * g2, a01 * g0 + a11 * g1 + a12 * g2, a02 * g0 + a12 * g1 + a22 * g2
        out[i, 0] = g0
        out[i, 1] = g1
        if dim == 3:
            out[i, 2] = g2
    return out


@njit(cache=True, parallel=PRANGE)
def collision_velocity_change(pos, vel, kind, rho, start, index, distance, restitution):
    """Velocity change (m/s) from pairwise collisions of particles closer than `distance`.

    Pairs that approach each other exchange normal momentum with coefficient of
    restitution e, mass-weighted (fluid mass proportional to density; walls
    infinitely heavy), as in Koshizuka's MPS codes. Computed Jacobi-style from
    the velocities before any collision so the result does not depend on the
    particle order.
    """
    n, dim = pos.shape
    dv = np.zeros((n, dim))
    d2 = distance * distance
    for i in prange(n):
        if kind[i] != FLUID:
            continue
        for q in range(start[i], start[i + 1]):
            j = index[q]
            r2 = distance2(pos, i, j)
            if r2 >= d2 or r2 == 0.0:
                continue
            r = math.sqrt(r2)
            approach = 0.0  # (u_i - u_j) . e_ij, > 0 when approaching
            for d in range(dim):
                approach += (vel[i, d] - vel[j, d]) * (pos[j, d] - pos[i, d]) / r
            if approach <= 0.0:
                continue
            if kind[j] == FLUID:
                share = rho[j] / (rho[i] + rho[j])
            else:
                share = 1.0
            impulse = (1.0 + restitution) * share * approach
            for d in range(dim):
                dv[i, d] -= impulse * (pos[j, d] - pos[i, d]) / r
    return dv


@njit(cache=True)  # serial: a cheap kernel; parallel=True would add ~0.5 s of compilation (docs/performance.md)
def wall_density(pos, kind, rho, start, index, re):
    """Density (kg/m^3) given to wall particles: the w-weighted mean of their fluid neighbours.

    Wall particles have no material of their own; in the pairwise factor
    2/(rho_i + rho_j) of the pressure equation they stand for the fluid they
    touch. Walls with no fluid neighbour keep their previous value.
    """
    n = pos.shape[0]
    out = rho.copy()
    for i in prange(n):
        if kind[i] == FLUID:
            continue
        sw = 0.0
        sr = 0.0
        for q in range(start[i], start[i + 1]):
            j = index[q]
            if kind[j] != FLUID:
                continue
            r2 = distance2(pos, i, j)
            w = weight(math.sqrt(r2), re)
            sw += w
            sr += w * rho[j]
        if sw > 0.0:
            out[i] = sr / sw
    return out


@njit(cache=True, parallel=PRANGE)
def scalar_laplacian(pos, phi, start, index, re, n0, lam):
    """<lap phi>_i = (2d/(n0 lambda)) sum_j (phi_j - phi_i) w_ij (for tests and diagnostics)."""
    n, dim = pos.shape
    out = np.zeros(n)
    coef = 2.0 * dim / (n0 * lam)
    for i in prange(n):
        s = 0.0
        for q in range(start[i], start[i + 1]):
            j = index[q]
            r2 = distance2(pos, i, j)
            s += (phi[j] - phi[i]) * weight(math.sqrt(r2), re)
        out[i] = coef * s
    return out


@njit(cache=True, parallel=PRANGE)
def scalar_gradient(pos, phi, start, index, re, n0):
    """<grad phi>_i = (d/n0) sum_j (phi_j - phi_i) r_ij w_ij / |r_ij|^2 (for tests and diagnostics)."""
    n, dim = pos.shape
    out = np.zeros((n, dim))
    for i in prange(n):
        for q in range(start[i], start[i + 1]):
            j = index[q]
            r2 = distance2(pos, i, j)
            r = math.sqrt(r2)
            if r >= re or r2 == 0.0:
                continue
            f = (phi[j] - phi[i]) / r2 * weight(r, re)
            for d in range(dim):
                out[i, d] += dim / n0 * f * (pos[j, d] - pos[i, d])
    return out

