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

Granular sand (``rheology.model = "granular"``): the mu(I) friction law of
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

Kernels take arrays and scalars only (per-material parameters as arrays
indexed by the particle's material), and write only their own particle.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .case import PORE_WATER_DENSITY, Case
from .consolidation import overburden_stress
from .jit import PRANGE
from .operators import DUMMY, FLUID, distance2, weight

# corrected velocity gradient where the smallest eigenvalue of M_i is at least this (1 on a full lattice)
CORRECTION_MIN_EIGEN = 0.3
BINGHAM = 1  # model code in the per-material array `model` of the kernels (0: viscosity left as it is)
GRANULAR = 2
NUMBER_AT_ZERO_PRESSURE = 1e6  # the flow number written where p' = 0 (I or J infinite)


def bingham_materials(case: Case) -> np.ndarray:
    """(n_materials,) bool: which materials have a yield stress (bingham, or liquefied with a friction angle)."""
    return np.array([m.rheology.yields for m in case.materials], dtype=np.bool_)


def active(case: Case) -> bool:
    """True when some material's viscosity depends on the flow (its effective viscosity is computed and written)."""
    return bool(bingham_materials(case).any())


def granular_active(case: Case) -> bool:
    """True when some material is granular (its volume fraction, p' and flow number are carried and written)."""
    return any(m.rheology.granular for m in case.materials)


def initial_volume_fraction(case: Case, material: np.ndarray, kind: np.ndarray) -> np.ndarray | None:
    """(N,) phi0 of each granular fluid particle, 0 elsewhere; None without a granular material."""
    if not granular_active(case):
        return None
    phi0 = np.array([m.rheology.volume_fraction if m.rheology.granular else 0.0 for m in case.materials])
    return np.where((material >= 0) & (kind == FLUID), phi0[np.maximum(material, 0)], 0.0)


# ------------------------------------------------------------------ kernels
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


# ------------------------------------------------------------------ granular kernels (module docstring)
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


class Rheology:
    """Per-step effective viscosity of the flow-dependent materials of a case (None of this runs without one)."""

    def __init__(self, case: Case, re: float, n0: float, re_lap: float):
        mats = case.materials
        self.l0 = case.spacing  # m
        self.re, self.n0 = re, n0  # gradient radius (m) and its full-lattice number density
        self.re_lap = re_lap  # Laplacian radius (m): the walls' viscosity
        self.model = np.array([GRANULAR if m.rheology.granular else BINGHAM if m.rheology.yields else 0 for m in mats],
                              dtype=np.int64)
        r = [m.rheology for m in mats]
        # plastic viscosity: bingham's, or a liquefied material's kinematic_viscosity (m^2/s)
        self.nu_p = np.array([x.plastic_viscosity if x.model == "bingham" else m.kinematic_viscosity
                              for x, m in zip(r, mats)])
        # liquefied with a friction angle: tau_y = max(sigma'_v0 - u_e, 0) tan(phi), per particle
        self.tan_phi = np.array([math.tan(math.radians(x.friction_angle)) if x.liquefied and x.friction_angle is not None
                                 else 0.0 for x in r])
        self.mohr_coulomb = bool(np.any(self.tan_phi > 0.0))
        self.tau_over_rho = np.array([(x.yield_stress or 0.0) / m.density for x, m in zip(r, mats)])  # m^2/s^2
        self.rho = np.array([m.density for m in mats])  # kg/m^3
        self.m = np.array([x.regularization or 0.0 for x in r])  # s
        self.nu_max = np.array([x.max_viscosity or np.inf for x in r])  # m^2/s
        # critical shear strain of solidification (liquefied with a friction angle), inf for none: rigid
        # (max_viscosity) in gamma_c, dilatant (drained, u_e = 0) in gamma_dilatant
        self.gamma_c = np.array([x.critical_shear_strain if x.critical_shear_strain and x.solidification == "rigid"
                                 else np.inf for x in r])
        self.gamma_dilatant = np.array([x.critical_shear_strain if x.critical_shear_strain and x.solidification == "dilatant"
                                        else np.inf for x in r])
        self.dilatant = bool(np.isfinite(self.gamma_dilatant).any())
        # effective_stress = "pressure": the current effective stress below the water level (m) of each material
        self.current = np.array([x.liquefied and x.effective_stress == "pressure" for x in r])
        self.level = np.array([x.water_level if x.water_level is not None else 0.0 for x in r])
        self.rho_w_g = PORE_WATER_DENSITY * math.sqrt(sum(g * g for g in case.gravity))  # Pa/m
        self.gamma = None  # shear rate (1/s) of the last call, for diagnostics
        # granular (module docstring, "Granular sand"): per-material parameters of mu(I) and the dilatancy
        self.granular = bool((self.model == GRANULAR).any())
        gr = [x if x.granular else None for x in r]

        def per(fn, default=0.0):
            return np.array([fn(x) if x is not None else default for x in gr], dtype=np.float64)
        self.mu_s = per(lambda x: math.tan(math.radians(x.friction_angle)))
        self.dmu = per(lambda x: math.tan(math.radians(x.limit_friction_angle)) - math.tan(math.radians(x.friction_angle)))
        self.x0 = per(lambda x: x.reference_number, 1.0)
        self.inertial = np.array([x is not None and x.flow_number == "inertial" for x in gr])
        self.d = per(lambda x: x.grain_diameter or 0.0)
        self.rho_s = per(lambda x: x.grain_density or 0.0)
        self.eta_f = per(lambda x: x.fluid_viscosity or 0.0)
        self.big_k = per(lambda x: x.dilatancy)
        self.phi_c = per(lambda x: x.critical_volume_fraction)
        self.modulus = per(lambda x: x.constrained_modulus or 0.0)  # Pa
        self.wet = np.array([x is not None and x.pore_pressure for x in gr])
        self.granular_level = per(lambda x: x.water_level if x.water_level is not None else 0.0)  # m
        # effective_pressure = "overburden": p' + u_e is the (buoyant) weight of the grains above, per material
        self.overburden = np.array([x is not None and x.effective_pressure == "overburden" for x in gr])
        self.overburden_weight = (self.rho - np.where(self.wet, PORE_WATER_DENSITY, 0.0)) * (
            self.rho_w_g / PORE_WATER_DENSITY)  # N/m^3: (rho - rho_w if wet) |g|
        # p' from the pressure for some granular material (else the pressure part is not computed)
        self.from_pressure = bool(((self.model == GRANULAR) & ~self.overburden).any())
        self.stress = None  # (n,) Pa: p' + u_e of the last call (granular), for the dilatancy's local solve
        self.tan_psi = None  # (n,) tan psi of the last call (granular)

    def yield_stress(self, material, kind, pore_pressure, stress0, current=None) -> np.ndarray:
        """(n,) Pa: the Mohr-Coulomb yield stress max(sigma' - u_e, 0) tan(phi) of the particles of liquefied
        materials with a friction angle (sigma'_v0, u_e: consolidation.py), 0 elsewhere (bingham: per material).
        sigma' is `stress0` (sigma'_v0), or for materials with effective_stress = "pressure" `current`
        (:func:`current_effective_stress`)."""
        n = material.shape[0]
        if not self.mohr_coulomb or pore_pressure is None:
            return np.zeros(n)
        k = np.maximum(material, 0)
        tan_phi = np.where((material >= 0) & (kind == FLUID), self.tan_phi[k], 0.0)
        sigma = stress0 if current is None else np.where(self.current[k], current, stress0)
        return np.maximum(sigma - pore_pressure, 0.0) * tan_phi

    def viscosity(self, pos, vel, kind, material, nu, start, index, lap_start, lap_index, pore_pressure=None,
                  stress0=None, strain=None, pressure=None, volume_fraction=None, surface=None) -> np.ndarray:
        """New per-particle kinematic viscosity (m^2/s) from the velocity `vel` at `pos` (neighbour list (start,
        index) at the gradient radius or beyond, (lap_start, lap_index) at the Laplacian radius or beyond):
        the Bingham law for bingham particles and for liquefied ones with a friction angle (yield stress from
        `pore_pressure` u_e and `stress0` sigma'_v0, Pa, or the last step's `pressure` (Pa) where the effective stress
        is the current one, :meth:`yield_stress`), `nu` for other fluid particles, and :func:`wall_viscosity` for
        walls. `vel` is the low-pass filtered velocity with solver.shear_rate_filter (module docstring)."""
        self.gamma = shear_rate(pos, vel, kind, start, index, self.re, self.n0, CORRECTION_MIN_EIGEN)
        current = None
        if pressure is not None and self.current.any():
            levels = self.level[np.maximum(material, 0)]  # m, per particle
            current = current_effective_stress(pos, pressure, kind, start, index, self.re, levels, self.rho_w_g)
        tau_p = self.yield_stress(material, kind, pore_pressure, stress0, current)
        k = np.maximum(material, 0)
        if strain is None:
            strain = np.zeros(material.shape[0])
        nu = effective_viscosity(self.gamma, material, kind, nu, self.model, self.nu_p, self.tau_over_rho,
                                 self.m, self.nu_max, tau_p / self.rho[k], strain, self.gamma_c)
        if self.granular:
            nu = self._granular(pos, kind, material, nu, start, index, pressure, pore_pressure, volume_fraction, surface)
        return wall_viscosity(pos, kind, nu, lap_start, lap_index, self.re_lap)

    def granular_stress(self, pos, kind, material, start, index, pressure) -> np.ndarray:
        """(n,) Pa: p' + u_e of granular particles (0 elsewhere): Pbar_i + rho_top |g| l0 / 2, less (wet) the
        hydrostatic pore pressure rho_w |g| max(water_level - z_i, 0); Pbar_i the neighbour-averaged pressure
        (:func:`current_effective_stress`). The pressure equation puts P = 0 at the centres of the free-surface
        particles, half a spacing below the surface they stand for; rho_top |g| l0 / 2 restores the weight of that
        half spacing: rho_top is the grains' density for dry grains (their own surface) and the water's for wet ones
        (the free surface is the water's). Materials with effective_pressure = "overburden" take instead the weight
        of their grains above, (rho - rho_w if wet) |g| times the depth below the material's surface in the
        particle's l0-wide column (consolidation.overburden_stress; the top particle at l0 / 2)."""
        n = pos.shape[0]
        zero = np.zeros(n)
        k = np.maximum(material, 0)
        if pressure is None or not self.from_pressure:
            out = zero
        else:
            out = pressure_effective_stress(pos, pressure, kind, material, start, index, self.re, self.l0,
                                            self.rho_w_g / PORE_WATER_DENSITY, self.rho_w_g, self.wet, self.rho,
                                            self.granular_level)
        if self.overburden.any():  # effective_pressure = "overburden": the weight above instead of the pressure
            ov = overburden_stress(pos, material, kind, self.overburden, self.overburden_weight, self.l0)
            out = np.where(self.overburden[k] & (material >= 0), ov, out)
        gran = (self.model[k] == GRANULAR) & (material >= 0) & (kind == FLUID)
        return np.where(gran, out, 0.0)

    def _granular(self, pos, kind, material, nu, start, index, pressure, pore_pressure, phi, surface) -> np.ndarray:
        """nu with the granular particles' mu(I) viscosity (:func:`granular_viscosity`); keeps p', the flow number
        and tan psi of the call (``effective_pressure``, ``number``, ``tan_psi``)."""
        self.stress = self.granular_stress(pos, kind, material, start, index, pressure)
        u = np.zeros_like(self.stress) if pore_pressure is None else pore_pressure
        k = np.maximum(material, 0)
        gran = (self.model[k] == GRANULAR) & (material >= 0) & (kind == FLUID)
        self.effective_pressure = np.where(gran, np.maximum(self.stress - np.where(self.wet[k], u, 0.0), 0.0), 0.0)
        nu, self.number, self.tan_psi = granular_viscosity(
            self.gamma, self.effective_pressure, phi, material, kind, nu, self.model, self.nu_p, self.mu_s, self.dmu,
            self.x0, self.inertial, self.d, self.rho_s, self.eta_f, self.big_k, self.phi_c, self.m, self.nu_max,
            self.rho)
        return nu

    def dilatancy(self, u, phi, material, kind, dt) -> np.ndarray:
        """u_e (Pa) after the local dilatancy part of a step of dt (s) (:func:`dilatancy_pore_pressure`), with the
        shear rate and stress of the last :meth:`viscosity`; `u` unchanged without wet granular dilatancy."""
        if not self.granular or not (self.wet & (self.big_k > 0)).any():
            return u
        return dilatancy_pore_pressure(u, self.stress, self.gamma, phi, material, kind, self.wet, self.big_k,
                                       self.modulus, self.phi_c, self.inertial, self.d, self.rho_s, self.eta_f, dt)

    def volume_fraction(self, phi, u, material, kind, dt) -> np.ndarray:
        """phi after a step of dt (s): the dilation rate gamma_dot tan psi with tan psi at the step's final u_e
        (dry: that of the last :meth:`viscosity`)."""
        if self.stress is None:
            return phi
        tan_psi = self.tan_psi
        if u is not None and self.wet.any():
            k = np.maximum(material, 0)
            p = np.maximum(self.stress - np.where(self.wet[k], u, 0.0), 0.0)
            _, _, tan_psi = granular_viscosity(
                self.gamma, p, phi, material, kind, np.zeros_like(phi), self.model, self.nu_p, self.mu_s, self.dmu,
                self.x0, self.inertial, self.d, self.rho_s, self.eta_f, self.big_k, self.phi_c, self.m, self.nu_max,
                self.rho)
        return dilate(phi, self.gamma, tan_psi, material, kind, self.model, dt)

    def dilated(self, strain, material, kind) -> np.ndarray | None:
        """(n,) bool: fluid particles of a material with solidification = "dilatant" whose accumulated shear strain
        has reached its gamma_c (drained from then on, consolidation.py); None when no material is dilatant."""
        if not self.dilatant:
            return None
        k = np.maximum(material, 0)
        return (kind == FLUID) & (material >= 0) & (strain >= self.gamma_dilatant[k])

    def strain(self, strain, material, kind, dt) -> np.ndarray:
        """Accumulated shear strain after a step of dt (s), with the shear rate of the last :meth:`viscosity`."""
        return accumulate_strain(strain, self.gamma, material, kind, self.model, dt)
