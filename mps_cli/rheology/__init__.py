"""The stress models of the materials (``[materials.<name>.rheology] model``), behind the calls of one time step.

| model | what the deviatoric stress is | module |
|---|---|---|
| newtonian | 2 rho nu D, nu constant | (viscous.py only) |
| bingham | regularised Bingham: nu follows the shear rate | viscoplastic.py |
| liquefied | nu of the liquefied sand; with a friction angle the Mohr-Coulomb yield stress of the effective stress recovered as u_e consolidates (consolidation.py) | viscoplastic.py |
| granular | mu(I) friction in effective stress with dilatancy | granular.py |
| elastoplastic | a state: hypoelastic, returned to Mohr-Coulomb | elastoplastic.py |

The rate laws (bingham, liquefied with a friction angle, granular) are one object for all their materials
(rate.py: per-particle arrays of per-material parameters, so the kernels run once per step whatever the mix);
the elasto-plastic sand is another (elastoplastic.py). :class:`StressModels` holds both and answers the time
step's few calls in the order of the step (stepper.py), so the step lists the method's phases, not the models:

1. :meth:`StressModels.before_viscous` (phase 2, at x^n): the rate laws' effective viscosity from the strain rate;
   the elasto-plastic sand's elastic viscosity r G dt / rho and its stress force div(r s) / rho. Returns the
   velocity the viscous solve starts from and the marker of the central pair form (viscous.py).
2. :meth:`StressModels.after_correction` (after the pressure correction, at x^{n+1}): the elasto-plastic stress
   update with the viscous solve's velocity (:attr:`needs_solved_velocity`), its dilatancy source in u_e.
3. :meth:`StressModels.drained` and :meth:`StressModels.pore_pressure_source` (the consolidation of u_e,
   consolidation.py): the particles held drained (dilatant solidification), the granular dilatancy's local part.
4. :meth:`StressModels.after_consolidation`: the granular volume fraction.

Every call does nothing (and costs nothing) for a case without the model it serves.
"""

from __future__ import annotations

import numpy as np

from ..case import Case
from . import elastoplastic, granular, rate
from .kinematics import filter_velocity

__all__ = ["StressModels", "active", "granular_active", "elastoplastic_active", "initial_volume_fraction"]

active = rate.active  # some material's viscosity follows the flow (bingham, liquefied with a friction angle, granular)
granular_active = granular.granular_active
elastoplastic_active = elastoplastic.active
initial_volume_fraction = granular.initial_volume_fraction


class StressModels:
    """The stress models of a case (module docstring); `re`, `n0` the gradient radius (m) and its full-lattice
    number density, `re_lap` the Laplacian radius (m)."""

    def __init__(self, case: Case, re: float, n0: float, re_lap: float):
        self.rate = rate.Rheology(case, re, n0, re_lap) if rate.active(case) else None
        self.elastoplastic = elastoplastic.ElastoPlastic(case, re, n0) if elastoplastic.active(case) else None
        self.shear_rate_filter = case.solver.shear_rate_filter  # s, T_f (0: off)
        self.case = case

    @property
    def central_pairs(self) -> bool:
        """True when some particle's viscous stress takes the central pair form (granular, elasto-plastic)."""
        return granular_active(self.case) or self.elastoplastic is not None

    @property
    def needs_solved_velocity(self) -> bool:
        """True when :meth:`after_correction` needs the viscous solve's velocity (the elasto-plastic stress update)."""
        return self.elastoplastic is not None

    def initial_state(self, p) -> None:
        """The models' per-particle state where `p` was not made by build_particles (zeros, the K0 stress)."""
        if self.rate is not None and p.shear_strain is None:
            p.shear_strain = np.zeros(p.n)
        if self.rate is not None and self.shear_rate_filter > 0 and p.filtered_velocity is None:
            p.filtered_velocity = p.velocity.copy()
        if self.elastoplastic is not None and p.stress is None:
            p.stress, p.yield_ratio, p.effective_pressure = self.elastoplastic.initial_state(
                p.position, p.material, p.kind, p.pore_pressure)
            p.plastic_strain = np.zeros(p.n)

    def before_viscous(self, p, dt: float, near_s, near_i, start, index):
        """Phase 2 at x^n (module docstring, 1.): sets p.viscosity (and the rate laws' strain, p', flow number);
        returns (u, marker): the velocity the viscous solve starts from (m/s; u^n plus the elasto-plastic stress
        force's dt div(r s)/rho) and the central-pair marker (None where no particle uses it). (near_s, near_i) a
        neighbour list at the gradient radius, (start, index) one at the Laplacian radius."""
        r = self.rate
        if r is not None:  # effective viscosity from the strain rate at x^n, u^n (rate.py)
            u_rate = p.velocity
            if p.filtered_velocity is not None:  # solver.shear_rate_filter: from the filtered velocity (kinematics.py)
                p.filtered_velocity = filter_velocity(p.filtered_velocity, p.velocity, dt, self.shear_rate_filter)
                u_rate = p.filtered_velocity
            p.viscosity = r.viscosity(p.position, u_rate, p.kind, p.material, p.viscosity, near_s, near_i, start,
                                      index, p.pore_pressure, p.effective_stress0, p.shear_strain, p.pressure,
                                      p.volume_fraction, p.free_surface)
            p.shear_strain = r.strain(p.shear_strain, p.material, p.kind, dt)
            if r.granular:  # granular: p' and I of this viscosity, written with the snapshots
                p.effective_pressure, p.flow_number = r.effective_pressure, r.number
        vel_n, marker = p.velocity, p.effective_pressure
        e = self.elastoplastic
        if e is not None:  # u^n + dt div(r s^n)/rho, and nu + r G dt/rho (elastoplastic.py)
            nu_ep, marker_ep = e.viscosity(p.material, p.kind, p.yield_ratio, dt)
            plastic = marker_ep > 0.0
            p.viscosity = np.where(plastic, nu_ep, p.viscosity)
            marker = marker_ep if marker is None else np.where(plastic, 1.0, marker)
            vel_n = p.velocity + dt * e.acceleration(p.position, p.stress, p.yield_ratio, p.kind, p.material,
                                                     p.free_surface, near_s, near_i)
        return vel_n, marker

    def after_correction(self, p, dt: float, near_s, near_i, u_solved) -> bool:
        """After the correction, at x^{n+1} (module docstring, 2.): the elasto-plastic stress s, return ratio, plastic
        strain and p', and (wet sand) the dilatancy's local source in u_e, with the viscous solve's velocity
        `u_solved` (m/s). Returns whether there was anything to do."""
        e = self.elastoplastic
        if e is None:
            return False
        p.stress, p.yield_ratio, dgam, deps, p_eff = e.update(p.position, u_solved, p.pressure, p.kind, p.material,
                                                              p.stress, near_s, near_i, p.pore_pressure, dt,
                                                              p.effective_pressure)
        p.plastic_strain = p.plastic_strain + dgam
        # p.effective_pressure is set from the initial state on (build_particles, or initial_state)
        p.effective_pressure = np.where(e.selected(p.material, p.kind), p_eff, p.effective_pressure)
        if p.pore_pressure is not None and deps.any():
            p.pore_pressure = e.dilatancy(p.pore_pressure, deps, p.material)
        return True

    def drained(self, p, surface: np.ndarray) -> np.ndarray:
        """The particles the consolidation holds at u_e = 0: the free surface, and the particles of a dilatant
        material past their critical shear strain (viscoplastic solidification)."""
        dilated = None if self.rate is None else self.rate.dilated(p.shear_strain, p.material, p.kind)
        return surface if dilated is None else surface | dilated

    def pore_pressure_source(self, p, dt: float) -> np.ndarray:
        """u_e (Pa) after the local part of the granular dilatancy's source (granular.py); p.pore_pressure unchanged
        without it."""
        if self.rate is None:
            return p.pore_pressure
        return self.rate.dilatancy(p.pore_pressure, p.volume_fraction, p.material, p.kind, dt)

    def after_consolidation(self, p, dt: float) -> bool:
        """The granular solid volume fraction after the step (granular.py); returns whether there was any."""
        if self.rate is None or not self.rate.granular:
            return False
        p.volume_fraction = self.rate.volume_fraction(p.volume_fraction, p.pore_pressure, p.material, p.kind, dt)
        return True
