"""The rate-law sand models of a case together (bingham, liquefied with a friction angle, granular): the
per-material parameters and the per-step effective viscosity (kinematic, m^2/s) of their particles.

viscoplastic.py holds the Bingham and Mohr-Coulomb laws, granular.py the mu(I) law with dilatancy,
kinematics.py the shear rate they share.
"""

from __future__ import annotations

import math

import numpy as np

from ..case import PORE_WATER_DENSITY, Case
from ..consolidation import overburden_stress
from ..operators import FLUID
from .granular import GRANULAR, dilatancy_pore_pressure, dilate, granular_viscosity
from .kinematics import CORRECTION_MIN_EIGEN, shear_rate
from .stress import current_effective_stress, pressure_effective_stress, wall_viscosity
from .viscoplastic import BINGHAM, accumulate_strain, bingham_materials, effective_viscosity


def active(case: Case) -> bool:
    """True when some material's viscosity depends on the flow (its effective viscosity is computed and written)."""
    return bool(bingham_materials(case).any())



class Rheology:
    """Per-step effective viscosity of the flow-dependent materials of a case (None of this runs without one)."""

    def __init__(self, case: Case, re: float, n0: float, re_lap: float):
        mats = case.materials
        self.l0 = case.spacing  # m
        self.re, self.n0 = re, n0  # gradient radius (m) and its full-lattice number density
        self.re_lap = re_lap  # Laplacian radius (m): the walls' viscosity
        self.walls_own = case.solver.wall_viscosity == "particle"  # walls pair with the fluid particle's own nu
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
        if self.walls_own:  # a wall with no viscosity of its own pairs with nu_i (viscous.py)
            return np.where(kind == FLUID, nu, 0.0)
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
