"""The strain rate of the rate-law sand models: velocity gradient, shear rate and its low-pass filter.

Shear rate gamma_dot (1/s): the second invariant of the strain-rate tensor,
gamma_dot = sqrt(2 D:D), D = (G + G^T)/2 (simple shear u = (s y, 0) gives
gamma_dot = s), with the velocity gradient G written with the MPS gradient
operator (Koshizuka & Oka 1996, Nucl. Sci. Eng. 123:421, eq. 11) at the
number-density/gradient radius re:

    G_i[a, b] = (d / n0) sum_j (u_j,a - u_i,a) (x_j,b - x_i,b) w_ij / |r_ij|^2

summed over every neighbour, fluid and wall (walls with their own velocity,
zero for the fixed walls: no slip). On a full, regular lattice the sum
(d/n0) sum_j w r (x) r / r^2 is the identity, so G is exact for any linear
velocity field; at the free surface, where the lattice is half empty, it
underestimates gamma_dot (a higher viscosity there: the surface of a Bingham
flow is a plug anyway).

Filtered shear rate (``solver.shear_rate_filter`` T_f > 0, s). MPS particle
velocities carry a fluctuation from the pressure noise: at rest each particle
jiggles about its place (cases/liquefied_still_bed.toml). Taken into
gamma_dot, that jiggle keeps a yield-stress material yielded everywhere, at
nu_eff ~ tau_y / (rho gamma_dot_noise), and a yielded material flows under any
stress, however far below tau_y its mean is. With T_f > 0 the law takes its
shear rate from the velocity low-pass filtered along each particle's path,

    ubar_i^n = ubar_i^(n-1) + (1 - exp(-dt / T_f)) (u_i^n - ubar_i^(n-1)),   ubar^0 = u^0

(an exponential moving average over the last ~T_f seconds, exact for any dt
sequence): a steady flow keeps its shear rate after ~T_f, a zero-mean
oscillation of period P << T_f is cut by about P / (2 pi T_f). (Taking the
smaller of the filtered and the instantaneous rate instead, so that a
decelerating flow would not remember its faster past, stops a Bingham slump
short and thick, 12-14% above Liu & Mei's profile: docs/method.md.) The shear
strain of solidification accumulates the filtered rate too. ubar is state,
written to the snapshots (``filtered_velocity``) and restored by ``--resume``.


Kernels take arrays and scalars only (per-material parameters as arrays indexed by the particle's material), and
write only their own particle.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..jit import PRANGE
from ..operators import FLUID, distance2, weight

# corrected velocity gradient where the smallest eigenvalue of M_i is at least this (1 on a full lattice)
CORRECTION_MIN_EIGEN = 0.3


@njit(cache=True, parallel=PRANGE)
def velocity_gradient(pos, vel, kind, start, index, re, n0, min_eigen):
    """G_i[a, b] = du_a/dx_b (1/s) by the MPS gradient (module docstring), (n, d, d); zero for non-fluid particles.

    With min_eigen > 0, each particle's sum is multiplied by the inverse of
    M_i = (d/n0) sum_j w_ij r_ij (x) r_ij / |r_ij|^2 where the smallest eigenvalue of M_i is at least
    min_eigen (``CORRECTION_MIN_EIGEN``; the identity on a full lattice), which makes G exact for a linear
    velocity field on any particle arrangement (the corrective matrix of Khayyer & Gotoh 2011, Appl. Ocean
    Res. 33:84, after Randles & Libersky 1996); 2D only (3D keeps the plain sum).
    """
    n, dim = pos.shape
    out = np.zeros((n, dim, dim))
    c = dim / n0
    for i in prange(n):
        if kind[i] != FLUID:
            continue
        m00 = m01 = m11 = 0.0
        for q in range(start[i], start[i + 1]):
            j = index[q]
            r2 = distance2(pos, i, j)
            if r2 == 0.0:
                continue
            r = math.sqrt(r2)
            if r >= re:
                continue
            f = c * weight(r, re) / r2
            for a in range(dim):
                du = vel[j, a] - vel[i, a]
                for b in range(dim):
                    out[i, a, b] += f * du * (pos[j, b] - pos[i, b])
            if dim == 2:
                dx = pos[j, 0] - pos[i, 0]
                dy = pos[j, 1] - pos[i, 1]
                m00 += f * dx * dx
                m01 += f * dx * dy
                m11 += f * dy * dy
        if dim == 2 and min_eigen > 0.0:
            tr, det = m00 + m11, m00 * m11 - m01 * m01
            lam_min = 0.5 * tr - math.sqrt(max(0.25 * tr * tr - det, 0.0))
            if lam_min < min_eigen:
                continue
            i00, i01, i11 = m11 / det, -m01 / det, m00 / det  # M^-1 (symmetric)
            for a in range(dim):
                g0, g1 = out[i, a, 0], out[i, a, 1]
                out[i, a, 0] = g0 * i00 + g1 * i01  # G M^-1: (sum du r^T / r^2) M^-1
                out[i, a, 1] = g0 * i01 + g1 * i11
    return out


@njit(cache=True, parallel=PRANGE)
def shear_rate(pos, vel, kind, start, index, re, n0, min_eigen):
    """gamma_dot_i = sqrt(2 D_i : D_i) (1/s), D = (G + G^T)/2 with G the MPS velocity gradient; 0 for non-fluid."""
    n, dim = pos.shape
    g = velocity_gradient(pos, vel, kind, start, index, re, n0, min_eigen)
    out = np.zeros(n)
    for i in prange(n):
        s = 0.0
        for a in range(dim):
            for b in range(dim):
                dab = 0.5 * (g[i, a, b] + g[i, b, a])
                s += dab * dab
        out[i] = math.sqrt(2.0 * s)
    return out


def filter_velocity(filtered: np.ndarray, velocity: np.ndarray, dt: float, t_f: float) -> np.ndarray:
    """The low-pass filtered velocity after a step of dt (s): ubar + (1 - exp(-dt/t_f)) (u - ubar), (N, dim) m/s
    (module docstring, "Filtered shear rate"); t_f > 0 s."""
    return filtered + (-math.expm1(-dt / t_f)) * (velocity - filtered)
