"""What the sand models share: the walls' viscosity, and the effective stress p' from the pressure of the
pressure equation (the liquefied model's current effective stress, the granular and elasto-plastic models' p').

Kernels take arrays and scalars only (per-material parameters as arrays indexed by the particle's material), and
write only their own particle.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..case import PORE_WATER_DENSITY
from ..jit import PRANGE
from ..operators import DUMMY, FLUID, distance2, weight


@njit(cache=True, parallel=PRANGE)
def wall_viscosity(pos, kind, nu, start, index, re):
    """Kinematic viscosity (m^2/s) given to wall and dummy particles: the w-weighted harmonic mean of the
    viscosities of their fluid neighbours within re (0 with none, or with a zero-viscosity neighbour).

    In the implicit viscous solve a wall partner j of fluid particle i then acts with the pair viscosity of
    nu_i and this value (``viscous.py``), i.e. with the viscosity of the fluid next to the wall: an unyielded
    (plug) particle a few rows above a sheared, yielded layer is not glued to the wall through the layer.
    Fluid particles keep `nu`.
    """
    n = pos.shape[0]
    out = nu.copy()
    for i in prange(n):
        if kind[i] == FLUID:
            continue
        sw = 0.0
        sinv = 0.0
        zero = False
        for q in range(start[i], start[i + 1]):
            j = index[q]
            if kind[j] != FLUID:
                continue
            w = weight(math.sqrt(distance2(pos, i, j)), re)
            if w <= 0.0:
                continue
            if nu[j] <= 0.0:
                zero = True
                break
            sw += w
            sinv += w / nu[j]
        out[i] = 0.0 if zero or sw == 0.0 else sw / sinv
    return out


@njit(cache=True, parallel=PRANGE)
def current_effective_stress(pos, pressure, kind, start, index, re, level, rho_w_g):
    """Pbar_i - rho_w |g| (level_i - z_i) (Pa) for fluid particles, 0 elsewhere: Pbar_i the w-weighted mean pressure
    of i (weight 1) and its fluid and wall neighbours within re, z the last coordinate (gravity along it), level (m)
    per particle."""
    n, dim = pos.shape
    out = np.zeros(n)
    for i in prange(n):
        if kind[i] != FLUID:
            continue
        sw = 1.0
        sp = pressure[i]
        for q in range(start[i], start[i + 1]):
            j = index[q]
            if kind[j] == DUMMY:
                continue
            r2 = distance2(pos, i, j)
            if r2 >= re * re or r2 == 0.0:
                continue
            w = weight(math.sqrt(r2), re)
            sw += w
            sp += w * pressure[j]
        out[i] = sp / sw - rho_w_g * (level[i] - pos[i, dim - 1])
    return out


def pressure_effective_stress(pos, pressure, kind, material, start, index, re, l0, g, rho_w_g, wet, rho, level):
    """(n,) Pa: p' + u_e from the pressure, Pbar_i + rho_top g l0 / 2 less (wet) rho_w g max(level - z_i, 0), for
    every particle (the caller keeps its materials'): Pbar_i the neighbour-averaged pressure
    (:func:`current_effective_stress`); rho_top g l0 / 2 the weight of the half spacing over the free-surface
    particles' centres, where the pressure equation puts P = 0 (rho_top the water's for wet materials, the
    material's own for dry ones). Per material: `wet` (bool), `rho` (kg/m^3), `level` (m, the water level); g = |g|
    (m/s^2), rho_w_g = rho_w |g| (Pa/m). The granular model's and the elasto-plastic sand's p'."""
    n, dim = pos.shape
    k = np.maximum(material, 0)
    pbar = current_effective_stress(pos, pressure, kind, start, index, re, np.zeros(n), 0.0)
    rho_top = np.where(wet[k], PORE_WATER_DENSITY, rho[k])
    depth = np.maximum(level[k] - pos[:, dim - 1], 0.0)
    return pbar + 0.5 * l0 * g * rho_top - np.where(wet[k], rho_w_g * depth, 0.0)


