"""Granular sand (``rheology.model = "granular"``): the mu(I) friction law of
dense granular flow (Jop, Forterre & Pouliquen 2006, Nature 441:727) in
effective stress, with dilatancy (Roux & Radjai 1998; Pailha & Pouliquen
2009, J. Fluid Mech. 633:115):

    tau = (mu(I) + tan psi) p',    mu(I) = mu_s + (mu_2 - mu_s) I / (I0 + I)

    p'     the effective pressure: p' = max(Pbar_i, 0) for dry grains (``pore_fluid = "none"``), and
           p' = max(Pbar_i - rho_w |g| max(water_level - z_i, 0) - u_e,i, 0) for saturated sand
           (``pore_fluid = "water"``): total pressure (the neighbour-averaged MPS pressure of the last step)
           less the hydrostatic pore water pressure and the excess pore pressure u_e (consolidation.py);
           with ``effective_pressure = "overburden"`` the weight of the grains above instead of the pressure:
           p' = max((rho - rho_w) |g| z_c - u_e, 0) (dry: rho |g| z_c), z_c the depth below the material's
           surface in the particle's l0-wide column (the lithostatic normal stress of depth-averaged models,
           Savage & Hutter 1989, Iverson & George 2014; docs/rheology.md);
    I      the inertial number gamma_dot d sqrt(rho_s / p') (dry grains, ``flow_number = "inertial"``), or the
           viscous number J = eta_f gamma_dot / p' of immersed grains (``"viscous"``; Boyer, Guazzelli &
           Pouliquen 2011, Phys. Rev. Lett. 107:188301), with I0 (or J0) the ``reference_number``;
    psi    the dilatancy angle, tan psi = K (phi - phi_eq), phi the particle's solid volume fraction and
           phi_eq = phi_c / (1 + sqrt(J)) (Boyer et al. 2011) or phi_c / (1 + I) (dry; the same form with
           sqrt(J) ~ I); K the ``dilatancy`` (0: off).

As a viscosity (kinematic, m^2/s), with the static part regularised like the
Bingham law above (exponent m) and the rate part finite as gamma_dot -> 0:

    nu_i = nu + [ max(mu_s + tan psi, 0) p' (1 - exp(-m gamma_dot)) / gamma_dot
                  + (mu_2 - mu_s) p' c / (I0 + c gamma_dot) ] / rho,   capped at max_viscosity,

with c = I / gamma_dot (d sqrt(rho_s/p'), or eta_f / p') and nu the material's
kinematic_viscosity. The volume fraction follows the dilation rate
D = gamma_dot tan psi (1/s): dphi/dt = -phi D (exact exponential update). In
saturated sand the dilation draws pore water in and the contraction expels it:
the excess pore pressure has the source -E_oed D (E_oed = 1/m_v, the
``constrained_modulus``) in Terzaghi's equation,

    du_e/dt = c_v lap u_e - E_oed gamma_dot tan psi(u_e),

split per step into this local part, solved backward Euler per particle
(:func:`dilatancy_pore_pressure`: the source falls monotonically as u_e
rises, so the root is bracketed and found by bisection, stable at any
E_oed dt), and the diffusion of consolidation.py. A dilating (dense) sand thus
sucks, its effective pressure and strength rise; a contracting (loose) one
gains pore pressure and loses strength (the mechanism of Pailha & Pouliquen
2009 and Iverson & George 2014, Proc. R. Soc. A 470:20130819).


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

GRANULAR = 2  # model code in the per-material array `model` of the kernels
NUMBER_AT_ZERO_PRESSURE = 1e6  # the flow number written where p' = 0 (I or J infinite)


def granular_active(case: Case) -> bool:
    """True when some material is granular (its volume fraction, p' and flow number are carried and written)."""
    return any(m.rheology.granular for m in case.materials)


def initial_volume_fraction(case: Case, material: np.ndarray, kind: np.ndarray) -> np.ndarray | None:
    """(N,) phi0 of each granular fluid particle, 0 elsewhere; None without a granular material."""
    if not granular_active(case):
        return None
    phi0 = np.array([m.rheology.volume_fraction if m.rheology.granular else 0.0 for m in case.materials])
    return np.where((material >= 0) & (kind == FLUID), phi0[np.maximum(material, 0)], 0.0)



@njit(cache=True, inline="always")
def _number_coefficient(p, inertial, d, rho_s, eta_f):
    """c (s) with I = c gamma_dot (inertial: d sqrt(rho_s / p')) or J = c gamma_dot (viscous: eta_f / p'); inf for
    p' <= 0."""
    if p <= 0.0:
        return math.inf
    if inertial:
        return d * math.sqrt(rho_s / p)
    return eta_f / p


@njit(cache=True, inline="always")
def _phi_eq(c, gamma, inertial, phi_c):
    """phi_eq = phi_c / (1 + I), or phi_c / (1 + sqrt(J)); 0 where the number is infinite (p' = 0, gamma > 0)."""
    if gamma <= 0.0:
        return phi_c
    if c == math.inf:
        return 0.0
    x = c * gamma
    return phi_c / (1.0 + (x if inertial else math.sqrt(x)))


@njit(cache=True, parallel=PRANGE)
def granular_viscosity(gamma, p_eff, phi, material, kind, nu, model, nu_base, mu_s, dmu, x0, inertial, d, rho_s,
                       eta_f, big_k, phi_c, m, nu_max, rho):
    """(nu_eff (m^2/s), flow number I or J, tan psi) per particle: the regularised mu(I) law with dilatancy (module
    docstring) for fluid particles of materials with model[k] == GRANULAR; `nu` and zeros elsewhere.

    gamma (1/s), p_eff (Pa) and phi per particle; per material mu_s, dmu = mu_2 - mu_s, x0 (I0 or J0), inertial
    (bool), d (m), rho_s (kg/m^3), eta_f (Pa s), big_k (K), phi_c, m (s), nu_max (m^2/s), rho (kg/m^3); nu_base
    (m^2/s) the material's kinematic_viscosity, the whole viscosity where p' = 0."""
    n = gamma.shape[0]
    out = nu.copy()
    number = np.zeros(n)
    tan_psi = np.zeros(n)
    for i in prange(n):
        k = material[i]
        if kind[i] != FLUID or k < 0 or model[k] != GRANULAR:
            continue
        p = p_eff[i]
        g = gamma[i]
        c = _number_coefficient(p, inertial[k], d[k], rho_s[k], eta_f[k])
        number[i] = NUMBER_AT_ZERO_PRESSURE if c == math.inf else c * g
        t = big_k[k] * (phi[i] - _phi_eq(c, g, inertial[k], phi_c[k]))
        tan_psi[i] = t
        if p <= 0.0:
            out[i] = nu_base[k]  # no contact stress: the material's own viscosity
            continue
        friction = max(mu_s[k] + t, 0.0)
        x = m[k] * g
        reg = m[k] * (1.0 - 0.5 * x) if x < 1e-8 else -math.expm1(-x) / g  # (1 - e^-mg)/g, s
        v = nu_base[k] + p * (friction * reg + dmu[k] * c / (x0[k] + c * g)) / rho[k]
        out[i] = v if v < nu_max[k] else nu_max[k]
    return out, number, tan_psi


@njit(cache=True, parallel=PRANGE)
def dilatancy_pore_pressure(u, stress, gamma, phi, material, kind, wet, big_k, modulus, phi_c, inertial, d, rho_s,
                            eta_f, dt):
    """u_e (Pa) after the local part of a step dt (s) of du_e/dt = -E_oed gamma_dot tan psi(u_e), backward Euler per
    particle, for fluid particles of wet granular materials with K > 0 (others unchanged).

    `stress` (Pa): p' + u_e, the effective pressure before the excess pore pressure (so p' = max(stress - u_e, 0)).
    f(x) = x - u + A (phi - phi_eq(stress - x)), A = dt E_oed gamma K, increases with x; its root lies in
    [u - A phi, u - A (phi - phi_c)] (f <= 0 and >= 0 there, as 0 <= phi_eq <= phi_c) and is found by bisection."""
    n = u.shape[0]
    out = u.copy()
    for i in prange(n):
        k = material[i]
        if kind[i] != FLUID or k < 0 or not wet[k] or big_k[k] <= 0.0 or gamma[i] <= 0.0:
            continue
        g = gamma[i]
        a = dt * modulus[k] * g * big_k[k]
        lo = u[i] - a * phi[i]
        hi = u[i] - a * (phi[i] - phi_c[k])
        for _ in range(60):
            x = 0.5 * (lo + hi)
            c = _number_coefficient(stress[i] - x, inertial[k], d[k], rho_s[k], eta_f[k])
            if x - u[i] + a * (phi[i] - _phi_eq(c, g, inertial[k], phi_c[k])) > 0.0:
                hi = x
            else:
                lo = x
        out[i] = 0.5 * (lo + hi)
    return out


@njit(cache=True, parallel=PRANGE)
def dilate(phi, gamma, tan_psi, material, kind, model, dt):
    """phi exp(-dt gamma_dot tan psi): the solid volume fraction after a step of dt (s) of dilation rate
    gamma_dot tan psi (1/s), for fluid particles of granular materials; others unchanged."""
    out = phi.copy()
    for i in prange(phi.shape[0]):
        k = material[i]
        if kind[i] == FLUID and k >= 0 and model[k] == GRANULAR:
            out[i] = phi[i] * math.exp(-dt * gamma[i] * tan_psi[i])
    return out

