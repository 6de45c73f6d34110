"""Elasto-plastic effective-stress sand (``rheology.model = "elastoplastic"``; docs/rheology.md#elasto-plastic-sand).

The rate laws (rate.py) tie the deviatoric stress to the strain rate, so a deposit at rest is held only by
its particles' jiggle and creeps. Here the deviatoric effective stress s (Pa, symmetric and traceless in the
``dimension`` directions; in 2D plane strain s_zz = 0) is state, carried per particle and written to the snapshots.
The total stress of a sand particle is

    sigma = -P I + s,        p' = Pbar - p_w - u_e          (Pa; tension positive in sigma, p' > 0 in compression)

with P the pressure of the pressure equation (the mean stress), Pbar its neighbour average (stress.py), p_w the
hydrostatic pore water pressure below ``water_level`` (wet sand only) and u_e the excess pore pressure of
consolidation.py (wet sand only). Per step of dt:

1. **Explicit stress force** (before the viscous solve, at x^n): a_s = div(r s^n) / rho, by the MPS gradient
   (Koshizuka & Oka 1996, eq. 11) with the corrective matrix of Khayyer & Gotoh (2011), the neighbours and the
   correction policy of the pressure gradient, the walls holding the stress of the sand next to them
   (:func:`stress_divergence`, :func:`wall_stress`). r is the particle's return ratio of the last step (1 inside
   the yield surface), and u^n + dt a_s replaces u^n in the viscous solve.
2. **Implicit elastic increment**: the increment 2 G dt D(u) of the solved velocity u is taken in the existing backward-Euler viscous
   solve (viscous.py) as a kinematic viscosity r G dt / rho added to the material's, with the central pair form of
   the granular path (its stress is 2 nu D for a divergence-free field). Backward Euler of the elastic wave equation
   is unconditionally stable, so the explicit limit dt < l0 / sqrt(G / rho) does not apply (an elastic wave is not
   resolved, it is damped: the quasi-static response is what a sand deposit needs). Inside the yield surface
   (r = 1) this is the elastic step exactly; on it, r G is the secant modulus of the last radial return, so a steady
   plastic flow sees the viscosity R / (2 |D|) of a von Mises-type viscoplastic fluid, not the elastic one.
3. **Stress update** (after the correction, at x^{n+1}; :func:`trial_increment`, :func:`return_map`): the
   hypoelastic law with the Jaumann rate (objective: a rigid rotation turns s and does not change it; Bui et al. 2008, Int. J.
   Numer. Anal. Meth. Geomech. 32:1537, eq. 12),

       s_trial = s + dt (2 G dev D + W s - s W),      D = (L + L^T)/2,  W = (L - L^T)/2,  L = grad u,

   with u the velocity of the viscous solve of 2 (the one its elastic increment was taken with; with
   solver.viscous_pressure = "previous" the solved velocity before the last step's pressure gradient is taken off
   again), not u^{n+1}: the two differ by the projection's correction dt grad(P^{n+1} - P^n) / rho, the particle-scale
   pressure noise. Integrated into s, that noise is rectified (the velocity gradient of jiggling particles has a
   mean): on cases/elastoplastic_at_rest.toml the block's K went from 0.43 to 0.75 in 2 s with u^{n+1} and stays
   within 4% of K0 with the solve's velocity (docs/validation/elastoplastic.md). With solver.viscous_pressure =
   "coupled" the solve's velocity is u^{n+1} itself (velocity and pressure in one system, coupled.py),

   then returned radially to the yield surface

       sqrt(J2) <= R = sin(phi) p' + c cos(phi),      J2 = s:s / 2,

   which is Mohr-Coulomb exactly in 2D plane strain with s_zz = 0 (sqrt(J2) is then the radius of Mohr's circle,
   p' its centre), and in 3D the Drucker-Prager cone matched to Mohr-Coulomb in plane strain for isochoric plastic
   flow (the match of Bui et al. 2008 with their dilatancy term set to zero: alpha = sin(phi) / 3, k = c cos(phi)).
   Tension cut-off: where p' < -``tension_cutoff`` the skeleton carries nothing (s = 0), and so does a cohesionless
   sand at p' <= 0 (liquefied): only the material's ``kinematic_viscosity`` (the pore water's) remains. The return
   ratio r = R / sqrt(J2_trial) < 1 marks a yielded particle; the accumulated plastic shear strain grows by
   (sqrt(J2_trial) - R) / G (in simple shear, the plastic part of the engineering shear strain).
4. **Dilatancy** (wet sand with a ``dilatancy_angle`` psi): the mixture is incompressible in the pressure equation,
   so the plastic volume change d eps_v = sin(psi) d gamma_p (plane-strain Mohr-Coulomb with the potential
   t - p' sin psi; dilation positive) enters the excess pore pressure as the local source du_e = -E_oed d eps_v,
   E_oed = 2 G (1 - nu) / (1 - 2 nu) the constrained modulus (dilation sucks, contraction pressurises), before the
   consolidation's diffusion of the same step (consolidation.py), as the granular model's dilatancy does.

Filtered p' (``pressure_filter`` T_p > 0, s): the yield radius takes p' low-pass filtered along each particle's
path, p'_f += (1 - exp(-dt / T_p)) (p' - p'_f), starting from the initial state's p'. p' of wet sand is the small
difference of the total pressure and the pore water's, and the MPS pressure level jumps from step to step: in the
drained slope (cases/elastoplastic_drained_slope.toml at l0 = 1 cm) the deep water's pressure read 0.77-1.44 of
hydrostatic at single snapshots and the sand's median p' went negative at some, so a particle's strength
flickered to zero and the deposit crept (docs/validation/elastoplastic.md). Filtered, a step's spike moves p'_f by
dt / T_p of itself; a deposit's effective stress, which changes over the time of its flow, follows within T_p.

Initial state (``initial_stress``): "k0" (default) is the geostatic state of a deposit compressed one-dimensionally
under its own weight before t = 0, sigma'_h = K0 sigma'_v with K0 = nu / (1 - nu) (linear elasticity under lateral
confinement), sigma'_v the buoyant (wet) or full (dry) overburden less u_e0 (consolidation.overburden_stress);
"isotropic" starts from s = 0. On a tilted floor (gravity with a component g_a along the floor, the lattice's
first axes; the incline of docs/validation/elastoplastic.md) sigma'_n takes the normal weight |g_n| and the state
carries the shear sigma_an = tan(theta_a) sigma'_n that the equilibrium of an infinite layer calls for
(d sigma_an / dn + rho' g_a = 0, tan(theta_a) = g_a / |g_n|). "slope" is that layer's least-mobilised state: the
floor-parallel normal stress K sigma'_n with K = 1 + 2 tan^2(theta) (in 2D the K that minimises Mohr's circle's
radius over its centre, which is then sin(theta)), so the layer starts inside the yield for every theta < phi and on
it above: the classical infinite-slope limit theta = phi. On a level floor it is isotropic. A K0 state on an incline
lies outside the yield already at phi - 3 deg (the beads: K0 = 0.43, sqrt(J2) / p' = 0.60 at 17.9 deg against
sin(phi) = 0.36), so such a layer must flow to a state it can hold before it can stand. The incompressible mixture
cannot build the K0 state itself: with no volume change, gravity loading leaves s = 0, the K0 of an incompressible
solid (nu = 1/2, K0 = 1). This is the "K0 procedure" of geotechnical finite-element codes. The pressure at t = 0 is
the initial state's mean total stress (:meth:`ElastoPlastic.initial_pressure`), so that the first step starts in
equilibrium.

Kernels take arrays and scalars only (per-material parameters as arrays indexed by the particle's material) and
write only their own particle; one code path for 2D and 3D (tensors of dimension x dimension).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..case import PORE_WATER_DENSITY, Case
from ..consolidation import overburden_stress
from ..jit import PRANGE
from ..operators import DUMMY, FLUID, distance2, gradient_correction, weight
from .kinematics import CORRECTION_MIN_EIGEN, velocity_gradient
from .stress import pressure_effective_stress


def materials(case: Case) -> np.ndarray:
    """(n_materials,) bool: which materials are elasto-plastic."""
    return np.array([m.rheology.model == "elastoplastic" for m in case.materials], dtype=np.bool_)


def active(case: Case) -> bool:
    """True when some material is elasto-plastic (its stress state is carried, updated and written)."""
    return bool(materials(case).any())


def coefficient_at_rest(poisson_ratio: float) -> float:
    """K0 = nu / (1 - nu): sigma'_h / sigma'_v of a linear elastic layer loaded by its weight under lateral
    confinement (zero lateral strain)."""
    return poisson_ratio / (1.0 - poisson_ratio)


# ------------------------------------------------------------------ kernels
@njit(cache=True, parallel=PRANGE)
def stress_divergence(pos, t, minv, kind, ep, material, rho, start, index, re, n0):
    """(n, dim) m/s^2: div(t) / rho at the fluid particles of elasto-plastic materials (ep[material]), zero elsewhere;
    t (n, dim, dim) Pa the carried stress r s (:func:`wall_stress`: walls hold that of the sand next to them, other
    materials zero, as water takes no deviatoric stress). Per component, the MPS gradient
    (d/n0) sum_j (t_j - t_i)_ab (M_i^-1 r_ij)_b w_ij / |r_ij|^2 over the fluid and wall neighbours (dummies left out),
    `minv` (n, dim, dim) the inverse moment matrices of operators.gradient_correction: the identity where the
    smallest eigenvalue is too small and at the free-surface particles. These are the neighbours and the correction
    policy of the pressure gradient (operators.pressure_acceleration), so that the total stress -P I + s is
    differentiated by one operator, and a deposit at rest balances its weight with the same total stress as a
    liquid. Measured on cases/elastoplastic_at_rest.toml (docs/validation/elastoplastic.md): with the walls left
    out, the ring of particles 2-3 l0 from the walls left the K0 state within 0.1 s (the wall pressure then
    carries -s_n at the wall, a kink the pressure gradient reads as a force), and the block's K went from 0.43 to 1
    in 1 s."""
    n, dim = pos.shape
    out = np.zeros((n, dim))
    c = dim / n0
    for i in prange(n):
        k = material[i]
        if kind[i] != FLUID or k < 0 or not ep[k]:
            continue
        div = np.zeros(dim)
        mr = np.zeros(dim)
        for q in range(start[i], start[i + 1]):
            j = index[q]
            if kind[j] == DUMMY:
                continue
            r2 = distance2(pos, i, j)
            if r2 == 0.0 or r2 >= re * re:
                continue
            f = c * weight(math.sqrt(r2), re) / r2
            for b in range(dim):  # M^-1 r
                mr[b] = 0.0
                for e in range(dim):
                    mr[b] += minv[i, b, e] * (pos[j, e] - pos[i, e])
            for a in range(dim):  # (div t)_a = sum_b d t_ab / d x_b
                tmp = 0.0
                for b in range(dim):
                    tmp += (t[j, a, b] - t[i, a, b]) * mr[b]
                div[a] += f * tmp
        for a in range(dim):
            out[i, a] = div[a] / rho[k]
    return out


@njit(cache=True, inline="always")
def _mean_diagonal(m, i):
    """tr(m[i]) / dim of a per-particle dim x dim tensor: the part that dev takes off the diagonal."""
    dim = m.shape[1]
    tr = 0.0
    for a in range(dim):
        tr += m[i, a, a]
    return tr / dim


@njit(cache=True, parallel=PRANGE)
def trial_increment(stress, grad, kind, material, ep, shear_modulus, dt):
    """(n, dim, dim) Pa: the hypoelastic trial increment dt (2 G dev D + W s - s W) (module docstring, 3.) of the fluid
    particles of elasto-plastic materials from the velocity gradient `grad` (grad[i, a, b] = du_a/dx_b), zero
    elsewhere; D = (L + L^T)/2, W = (L - L^T)/2, dev over the `dimension` directions."""
    n, dim = grad.shape[0], grad.shape[1]
    out = np.zeros((n, dim, dim))
    for i in prange(n):
        k = material[i]
        if kind[i] != FLUID or k < 0 or not ep[k]:
            continue
        tr = _mean_diagonal(grad, i)
        for a in range(dim):
            for b in range(dim):
                d_ab = 0.5 * (grad[i, a, b] + grad[i, b, a]) - (tr if a == b else 0.0)
                rot = 0.0  # (W s - s W)_ab
                for c in range(dim):
                    w_ac = 0.5 * (grad[i, a, c] - grad[i, c, a])
                    w_cb = 0.5 * (grad[i, c, b] - grad[i, b, c])
                    rot += w_ac * stress[i, c, b] - stress[i, a, c] * w_cb
                out[i, a, b] = dt * (2.0 * shear_modulus[k] * d_ab + rot)
    return out


@njit(cache=True, parallel=PRANGE)
def return_map(trial, p_eff, kind, material, ep, shear_modulus, sin_phi, cohesion_term, tension, sin_psi):
    """(s, ratio, d_gamma_p, d_eps_v): the trial deviatoric stress (n, dim, dim) Pa made symmetric and traceless and
    returned radially to sqrt(J2) <= sin(phi) p' + c cos(phi) (`cohesion_term` = c cos(phi), Pa), s = 0 where
    p' < -tension (module docstring, 3.), for the fluid particles of elasto-plastic materials. Returns the new s,
    the return ratio r (n,) (1 inside the surface, R / sqrt(J2_trial) on it, 0 where the skeleton carries nothing),
    the plastic shear strain increment (sqrt(J2_trial) - R) / G (n,) and the plastic volume increment sin(psi) times
    it (n,; dilation positive). Other particles: s = 0, r = 0, increments 0."""
    n, dim = trial.shape[0], trial.shape[1]
    out = np.zeros((n, dim, dim))
    ratio = np.zeros(n)
    dgam = np.zeros(n)
    deps = np.zeros(n)
    for i in prange(n):
        k = material[i]
        if kind[i] != FLUID or k < 0 or not ep[k]:
            continue
        t = np.zeros((dim, dim))
        tt = _mean_diagonal(trial, i)
        for a in range(dim):
            for b in range(dim):
                t[a, b] = 0.5 * (trial[i, a, b] + trial[i, b, a]) - (tt if a == b else 0.0)
        j2 = 0.0
        for a in range(dim):
            for b in range(dim):
                j2 += 0.5 * t[a, b] * t[a, b]
        q = math.sqrt(j2)
        p = p_eff[i]
        radius = 0.0 if p < -tension[k] else max(sin_phi[k] * p + cohesion_term[k], 0.0)
        if q <= radius:
            f = 1.0 if radius > 0.0 else 0.0
        else:
            f = radius / q
            dgam[i] = (q - radius) / shear_modulus[k]
            deps[i] = sin_psi[k] * dgam[i]
        ratio[i] = f
        for a in range(dim):
            for b in range(dim):
                out[i, a, b] = f * t[a, b]
    return out, ratio, dgam, deps


@njit(cache=True, parallel=PRANGE)
def wall_stress(pos, stress, ratio, kind, material, ep, start, index, re):
    """(n, dim, dim) Pa: the deviatoric stress r s carried by the elasto-plastic fluid particles, and for wall
    (pressure-row) particles the w-weighted mean of r s over their elasto-plastic fluid neighbours within re (zero
    with none), which the stress divergence reads like the wall pressure of the pressure equation, so that the total
    stress -P I + s runs on into the walls instead of jumping by s at them."""
    n, dim = pos.shape
    out = np.zeros((n, dim, dim))
    for i in prange(n):
        k = material[i]
        if kind[i] == FLUID:
            if k >= 0 and ep[k]:
                for a in range(dim):
                    for b in range(dim):
                        out[i, a, b] = ratio[i] * stress[i, a, b]
            continue
        if kind[i] == DUMMY:
            continue
        sw = 0.0
        for q in range(start[i], start[i + 1]):
            j = index[q]
            kj = material[j]
            if kind[j] != FLUID or kj < 0 or not ep[kj]:
                continue
            r2 = distance2(pos, i, j)
            if r2 == 0.0 or r2 >= re * re:
                continue
            w = weight(math.sqrt(r2), re)
            sw += w
            for a in range(dim):
                for b in range(dim):
                    out[i, a, b] += w * ratio[j] * stress[j, a, b]
        if sw > 0.0:
            for a in range(dim):
                for b in range(dim):
                    out[i, a, b] /= sw
    return out


# ------------------------------------------------------------------ the model
class ElastoPlastic:
    """The elasto-plastic materials of a case: their per-material parameters and the three calls of a step
    (:meth:`viscosity` and :meth:`acceleration` before the viscous solve, :meth:`update` after the correction)."""

    def __init__(self, case: Case, re: float, n0: float):
        mats = case.materials
        self.ep = materials(case)
        self.dim = case.dimension
        self.l0 = case.spacing
        self.re, self.n0 = re, n0
        g = math.sqrt(sum(x * x for x in case.gravity))
        self.g = g
        r = [m.rheology if m.rheology.model == "elastoplastic" else None for m in mats]

        def per(fn, default=0.0):
            return np.array([fn(x) if x is not None else default for x in r], dtype=np.float64)
        self.shear_modulus = per(lambda x: x.shear_modulus, 1.0)  # G, Pa
        self.poisson = per(lambda x: x.poisson_ratio)
        self.sin_phi = per(lambda x: math.sin(math.radians(x.friction_angle)))
        self.cohesion_term = per(lambda x: x.cohesion * math.cos(math.radians(x.friction_angle)))  # c cos(phi), Pa
        self.tension = per(lambda x: x.tension_cutoff)  # Pa
        self.sin_psi = per(lambda x: math.sin(math.radians(x.dilatancy_angle)))
        self.wet = np.array([x is not None and x.pore_fluid == "water" for x in r])
        self.level = per(lambda x: x.water_level if x.water_level is not None else 0.0)  # m
        self.rho = np.array([m.density for m in mats])
        self.nu = np.array([m.kinematic_viscosity for m in mats])
        self.k0 = np.array([coefficient_at_rest(p) for p in self.poisson])
        nu_p = self.poisson
        self.constrained_modulus = 2.0 * self.shear_modulus * (1.0 - nu_p) / (1.0 - 2.0 * nu_p)  # E_oed, Pa
        self.pressure_filter = per(lambda x: x.pressure_filter)  # s, T_p (0: off)
        self.isotropic = np.array([x is not None and x.initial_stress == "isotropic" for x in r])
        self.slope = np.array([x is not None and x.initial_stress == "slope" for x in r])
        self.gravity = np.array(case.gravity, dtype=np.float64)  # m/s^2

    def selected(self, material, kind) -> np.ndarray:
        """(n,) bool: the fluid particles of the elasto-plastic materials."""
        return (material >= 0) & (kind == FLUID) & self.ep[np.maximum(material, 0)]

    # ---------------------------------------------------------------- state at t = 0
    def initial_state(self, pos, material, kind, pore_pressure=None):
        """(s (n, dim, dim) Pa, ratio (n,), p' (n,) Pa) at t = 0: the state of ``initial_stress`` (module docstring,
        "Initial state"), returned to the yield surface where it lies outside it."""
        n, dim = pos.shape
        wet_w = np.where(self.wet, PORE_WATER_DENSITY, 0.0)
        g_n = abs(self.gravity[dim - 1])  # the weight normal to the floor (the lattice's last axis), m/s^2
        tan = self.gravity[: dim - 1] / max(g_n, 1e-300)  # (dim - 1,) g_a / |g_n|: tan(theta) of a tilted floor
        weight_ = (self.rho - wet_w) * g_n  # N/m^3
        sv = overburden_stress(pos, material, kind, self.ep, weight_, self.l0)  # sigma'_n, Pa
        if pore_pressure is not None:
            k = np.maximum(material, 0)
            sv = np.where(self.wet[k], np.maximum(sv - pore_pressure, 0.0), sv)
        k = np.maximum(material, 0)
        sel = (material >= 0) & (kind == FLUID) & self.ep[k]
        sv = np.where(sel, sv, 0.0)
        # the effective stress (compression positive): sigma'_nn = sigma'_n; the shear on the floor-parallel plane
        # that gravity's tangential part calls for (equilibrium of an infinite layer, d sigma_an / dn = rho' g_a);
        # the floor-parallel normal stresses K sigma'_n
        sig = np.zeros((n, dim, dim))
        sig[:, dim - 1, dim - 1] = sv
        for a in range(dim - 1):
            sig[:, a, dim - 1] = sig[:, dim - 1, a] = -tan[a] * sv
            for b in range(dim - 1):
                lateral = np.where(self.slope[k], (1.0 if a == b else 0.0) + 2.0 * tan[a] * tan[b],
                                   self.k0[k] if a == b else 0.0)
                sig[:, a, b] = lateral * sv
        p_eff = np.where(sel, np.trace(sig, axis1=1, axis2=2) / dim, 0.0)
        s = -(sig - p_eff[:, None, None] * np.eye(dim)[None])  # the deviatoric part of sigma = -sigma'
        s[self.isotropic[k] | ~sel] = 0.0
        s, ratio, _, _ = return_map(s, p_eff, kind, material, self.ep, self.shear_modulus, self.sin_phi,
                                    self.cohesion_term, self.tension, self.sin_psi)
        return s, ratio, p_eff

    def initial_pressure(self, pos, material, kind, p_eff, pore_pressure=None) -> np.ndarray:
        """(n,) Pa: the pressure at t = 0 that holds the initial state in equilibrium, P = p' - rho |g_n| l0 / 2
        + p_w + u_e at the elasto-plastic particles (nearly the inverse of :meth:`effective_pressure`, which adds back
        the top particle's rho_top |g| l0 / 2: rho here is the sand's own, (rho - rho_w) |g| l0 / 2 = 44 Pa more for
        sand under water at l0 = 1 cm; p_w and u_e for wet sand), rho |g_n| d at the other fluid particles (d the
        depth below the surface of their material in their column, the pressure equation's P = 0 at the surface
        particles' centres), 0 elsewhere; at least 0.

        Why: with P = 0 at t = 0 the first steps' viscous solve (solver.viscous_pressure = "previous" takes the last
        step's pressure gradient) meets the whole weight with the elastic increment alone, while the pressure
        builds up over some ten steps. On the incline in its infinite-slope state (17.9 deg, inside the yield at 86%
        of it) p' fell by 5-12% and s grew until every grain was on the yield surface within two steps, and the
        layer flowed (docs/validation/elastoplastic.md, "Incline")."""
        n, dim = pos.shape
        g_n = abs(self.gravity[dim - 1])
        k = np.maximum(material, 0)
        fluid = (material >= 0) & (kind == FLUID)
        sel = fluid & self.ep[k]
        # rho g (depth + l0 / 2) of overburden_stress less the half spacing: P = 0 at the surface particles' centres
        d_other = (overburden_stress(pos, material, kind, ~self.ep, self.rho * g_n, self.l0)
                   - 0.5 * self.l0 * self.rho[k] * g_n)
        p_w = np.where(self.wet[k], PORE_WATER_DENSITY * g_n * np.maximum(self.level[k] - pos[:, dim - 1], 0.0), 0.0)
        u_e = pore_pressure if pore_pressure is not None else np.zeros(n)
        ep_p = p_eff - 0.5 * self.rho[k] * g_n * self.l0 + p_w + np.where(self.wet[k], u_e, 0.0)
        out = np.where(sel, ep_p, np.where(fluid, d_other, 0.0))
        return np.maximum(out, 0.0)

    # ---------------------------------------------------------------- the step
    def viscosity(self, material, kind, ratio, dt) -> tuple[np.ndarray, np.ndarray]:
        """(nu, marker): the kinematic viscosity (m^2/s) of the viscous solve for the elasto-plastic particles,
        nu + r G dt / rho (module docstring, 2.), and (n,) 1.0 at those particles (0 elsewhere) that selects the
        central pair form (viscous._pair). The caller keeps every other particle's viscosity."""
        k = np.maximum(material, 0)
        sel = (material >= 0) & (kind == FLUID) & self.ep[k]
        nu = np.where(sel, self.nu[k] + ratio * self.shear_modulus[k] * dt / self.rho[k], 0.0)
        return nu, sel.astype(np.float64)

    def acceleration(self, pos, stress, ratio, kind, material, surface, start, index) -> np.ndarray:
        """(n, dim) m/s^2: div(r s) / rho (:func:`stress_divergence`) at x^n, `surface` the free-surface flags."""
        t = wall_stress(pos, stress, ratio, kind, material, self.ep, start, index, self.re)
        minv = gradient_correction(pos, kind, surface, start, index, self.re, self.n0, CORRECTION_MIN_EIGEN)
        return stress_divergence(pos, t, minv, kind, self.ep, material, self.rho, start, index, self.re, self.n0)

    def effective_pressure(self, pos, pressure, kind, material, start, index, pore_pressure) -> np.ndarray:
        """(n,) Pa: p' = Pbar + rho_top |g| l0 / 2 - p_w - u_e for elasto-plastic particles, 0 elsewhere
        (rheology.pressure_effective_stress, the granular model's; u_e for wet sand only)."""
        k = np.maximum(material, 0)
        out = pressure_effective_stress(pos, pressure, kind, material, start, index, self.re, self.l0, self.g,
                                        PORE_WATER_DENSITY * self.g, self.wet, self.rho, self.level)
        if pore_pressure is not None:
            out = out - np.where(self.wet[k], pore_pressure, 0.0)
        sel = (material >= 0) & (kind == FLUID) & self.ep[k]
        return np.where(sel, out, 0.0)

    def update(self, pos, vel, pressure, kind, material, stress, start, index, pore_pressure, dt, p_prev):
        """(s, ratio, d_gamma_p, d_eps_v, p'): the stress update of the module docstring (3.) with the velocity `vel`
        at x^{n+1} and the step's pressure; `start`, `index` a neighbour list at the gradient radius or beyond; p' the
        low-pass filtered :meth:`effective_pressure` (module docstring, "Filtered p'"), from `p_prev` (the last
        step's, Pa)."""
        p_now = self.effective_pressure(pos, pressure, kind, material, start, index, pore_pressure)
        k = np.maximum(material, 0)
        gain = np.where(self.pressure_filter[k] > 0.0, -np.expm1(-dt / np.maximum(self.pressure_filter[k], 1e-300)),
                        1.0)
        p_eff = np.where(self.selected(material, kind), p_prev + gain * (p_now - p_prev), 0.0)
        grad = velocity_gradient(pos, vel, kind, start, index, self.re, self.n0, CORRECTION_MIN_EIGEN)
        ds = trial_increment(stress, grad, kind, material, self.ep, self.shear_modulus, dt)
        s, ratio, dgam, deps = return_map(stress + ds, p_eff, kind, material, self.ep, self.shear_modulus,
                                          self.sin_phi, self.cohesion_term, self.tension, self.sin_psi)
        return s, ratio, dgam, deps, p_eff

    def dilatancy(self, u, deps, material) -> np.ndarray:
        """u_e - E_oed d_eps_v (Pa) at the wet elasto-plastic particles (module docstring, 4.); `u` elsewhere."""
        k = np.maximum(material, 0)
        sel = (material >= 0) & self.ep[k] & self.wet[k]
        return np.where(sel, u - self.constrained_modulus[k] * deps, u)
