"""Viscoplastic rheology: the regularised Bingham model (``rheology.model = "bingham"``).

A Bingham material flows only where its shear stress exceeds the yield stress
tau_y (Pa); above it, the extra stress grows with the plastic viscosity. The
discontinuous law is regularised after Papanastasiou (1987, J. Rheol. 31:385),
which gives one smooth effective kinematic viscosity (m^2/s) per particle:

    nu_eff = nu_p + tau_y / (rho gamma_dot) (1 - exp(-m gamma_dot)),   capped at nu_max

nu_p      plastic (kinematic) viscosity, m^2/s     (``plastic_viscosity``)
tau_y     yield stress, Pa                         (``yield_stress``)
rho       the material's density, kg/m^3
m         regularisation exponent, s               (``regularization``)
nu_max    cap on nu_eff, m^2/s                     (``max_viscosity``)

Liquefied sand (``rheology.model = "liquefied"`` with a ``friction_angle``
phi): the same law with nu_p the material's ``kinematic_viscosity`` and a
per-particle yield stress, the Mohr-Coulomb strength (cohesionless) of the
effective stress recovered as the excess pore pressure dissipates
(consolidation.py):

    tau_y,i = max(sigma'_v0,i - u_e,i, 0) tan(phi)

with sigma'_v0 the initial vertical effective stress of the particle (from
the initial geometry, not updated as the sand moves) and u_e its excess pore
pressure at the end of the last step. A fully liquefied particle (u_e =
sigma'_v0) has no strength and flows with its kinematic viscosity; a drained
one has regained the full tan(phi) sigma'_v0.

With ``effective_stress = "pressure"`` the effective stress is the current one
instead: the (total) pressure of the mixture minus the pore water pressure,
hydrostatic below the free water surface ``water_level`` plus the excess u_e,

    tau_y,i = max(Pbar_i - rho_w |g| (water_level - z_i) - u_e,i, 0) tan(phi)

with Pbar_i the pressure of the last step averaged over i and its neighbours
within re (weights 1 for i, w_ij for j: the particle pressure is noisy). In
the initial geostatic state this equals the geostatic form, but where the sand
is unloaded, at a face or on a slope, its strength falls with the stress, so a
cohesionless slope stands only up to about phi (a geostatic sigma'_v0 acts as
a cohesion there: a vertical face of height H stands while 4 tau_y > rho' g H).

Solidification (``critical_shear_strain`` gamma_c, liquefied with a friction
angle): each particle of a yield-stress material accumulates its shear strain
gamma = sum over steps of gamma_dot dt (dimensionless, written to the
snapshots as ``shear_strain``); once gamma >= gamma_c the particle is taken as
solidified (the dilatancy of loose sand stops the flow after a limited strain,
as in the critical-strain models of liquefied flow, e.g. Uzuoka et al. 1998)
and keeps the capped viscosity ``max_viscosity`` from then on
(``solidification = "rigid"``, the default). With ``solidification =
"dilatant"`` the particle instead regains its full frictional strength: its
excess pore pressure is held at zero from then on (it joins the drained
particles of the consolidation, consolidation.py), the reading of the
critical strain as the strain at which loose sand dilates and its liquefied
state ends (the phase transformation of cyclic mobility; Ishihara 1993,
Geotechnique 43:351), while its viscosity keeps following the Mohr-Coulomb
law.

As gamma_dot -> 0 the law tends to nu_p + tau_y m / rho (finite: the
"unyielded" material creeps at a shear rate of order 1/m), so the cap only
matters when tau_y m / rho would exceed it. Such viscosities are far beyond
the explicit viscous limit; a Bingham material needs the implicit viscous
solve (``solver.viscosity_scheme = "implicit"``, ``viscous.py``).


Kernels take arrays and scalars only (per-material parameters as arrays indexed by the particle's material), and
write only their own particle.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..case import Case
from ..jit import PRANGE
from ..operators import FLUID

BINGHAM = 1  # model code in the per-material array `model` of the kernels (0: viscosity left as it is)


def bingham_materials(case: Case) -> np.ndarray:
    """(n_materials,) bool: which materials have a yield stress (bingham, or liquefied with a friction angle)."""
    return np.array([m.rheology.yields for m in case.materials], dtype=np.bool_)



@njit(cache=True, inline="always")
def papanastasiou(gamma, nu_p, tau_over_rho, m, nu_max):
    """nu_p + (tau_y/rho) (1 - exp(-m gamma)) / gamma, capped at nu_max (m^2/s); the gamma -> 0 limit is
    nu_p + (tau_y/rho) m."""
    x = m * gamma
    if x < 1e-8:
        f = m * (1.0 - 0.5 * x)  # (1 - e^-x)/gamma to O(x^2)
    else:
        f = -math.expm1(-x) / gamma
    nu = nu_p + tau_over_rho * f
    return nu if nu < nu_max else nu_max


@njit(cache=True, parallel=PRANGE)
def effective_viscosity(gamma, material, kind, nu, model, nu_p, tau_over_rho, m, nu_max, tau_over_rho_particle,
                        strain, gamma_c):
    """Per-particle kinematic viscosity (m^2/s): the regularised Bingham law for fluid particles of a material
    with model[material] == BINGHAM, `nu` (as it is) for every other particle.

    Per-material arrays: model (int), nu_p (m^2/s), tau_over_rho = tau_y / rho (m^2/s^2), m (s), nu_max (m^2/s),
    gamma_c (critical shear strain, inf for none); `tau_over_rho_particle` (n,), m^2/s^2: a per-particle yield
    stress / rho added to the material's (the Mohr-Coulomb strength of a liquefied material; zeros for bingham);
    `strain` (n,): accumulated shear strain. A particle whose strain has reached gamma_c is solidified: nu_max.
    """
    n = gamma.shape[0]
    out = nu.copy()
    for i in prange(n):
        k = material[i]
        if kind[i] != FLUID or k < 0 or model[k] != BINGHAM:
            continue
        if strain[i] >= gamma_c[k]:
            out[i] = nu_max[k]
        else:
            out[i] = papanastasiou(gamma[i], nu_p[k], tau_over_rho[k] + tau_over_rho_particle[i], m[k], nu_max[k])
    return out


@njit(cache=True, parallel=PRANGE)
def accumulate_strain(strain, gamma, material, kind, model, dt):
    """strain_i + gamma_dot_i dt for fluid particles of yield-stress and granular materials (the accumulated shear strain,
    dimensionless, integrated with the shear rate of the step's viscosity); others unchanged."""
    out = strain.copy()
    for i in prange(strain.shape[0]):
        k = material[i]
        if kind[i] == FLUID and k >= 0 and model[k] != 0:
            out[i] = strain[i] + gamma[i] * dt
    return out

