"""Derived facts about a case before it runs: counts, MPS constants, stability limits, memory."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from .case import Case, CaseError
from .rheology import rate as rheology_rate
from .rheology.elastoplastic import coefficient_at_rest
from .operators import DUMMY, FLUID, WALL
from .particles import build_particles, reference_speed
from .stepper import Constants

# Measured peak resident memory per particle (bytes), neighbour list, matrix and work arrays included, plus the
# interpreter and numba. 3D has 3 to 4 times the neighbours of 2D (32 vs 12 within 2.1 l0, 122 vs 28 within
# 3.1 l0): longer neighbour lists and Laplacian rows (the 3D figure: scripts/bench.py, docs/performance.md).
BYTES_PER_PARTICLE = {2: 2500, 3: 5000}  # 3D measured: 3.9 kB (SPHERIC Test 2, 104k), 4.7 kB (1M dam break)
BASE_BYTES = 250e6


def _sigma(r) -> str:
    """The effective stress of a liquefied material's yield stress, in words."""
    if r.effective_stress == "pressure":
        return f"P - rho_w g ({r.water_level:g} m - z)"
    return "sigma'_v0"


def stability_report(case: Case) -> dict:
    c = Constants.from_case(case)
    u = reference_speed(case)
    nu_max = max(m.kinematic_viscosity for m in case.materials)
    implicit = case.solver.viscosity_scheme == "implicit"
    dt_c = c.courant_dt_limit(u, case.time.courant)
    dt_v = math.inf if implicit else c.viscous_dt_limit(nu_max, case.time.diffusion_number)
    viol = []
    if not case.time.adaptive:
        if case.time.step > dt_c * (1 + 1e-9):
            viol.append(f"the Courant limit {dt_c:.3g} s (courant {case.time.courant} x l0 / {u:.3g} m/s)")
        if case.time.step > dt_v * (1 + 1e-9):
            viol.append(f"the viscous limit {dt_v:.3g} s (diffusion_number {case.time.diffusion_number} x lambda / (2 d nu_max))")
    mode = "adaptive, max" if case.time.adaptive else "fixed"
    summary = (
        f"time step {mode} {case.time.step:.3g} s; limits: Courant {dt_c:.3g} s (u_ref = {u:.3g} m/s), "
        + ("viscous none (implicit viscous solve)" if implicit else f"viscous {dt_v:.3g} s (nu_max = {nu_max:.3g} m^2/s)")
    )
    return {"courant": dt_c, "viscous": dt_v, "reference_speed": u, "violations": viol, "summary": summary}


def memory_estimate(n_particles: float, dim: int = 2) -> float:
    """Peak resident memory (bytes) of a run with `n_particles` particles in `dim` dimensions."""
    return BASE_BYTES + BYTES_PER_PARTICLE[dim] * n_particles


def _cells(lo, hi, l0: float) -> float:
    """Lattice cells in the box [lo, hi] as `_lattice` fills it (float: may be inf for absurd boxes)."""
    n = 1.0
    for a, b in zip(lo, hi):
        with np.errstate(over="ignore", invalid="ignore"):
            m = (b - a) / l0
        n *= max(0.0, float(np.round(m))) if np.isfinite(m) else math.inf
    return n


def estimate_particle_count(case: Case) -> float:
    """Particle count (fluid + wall + dummy) from the geometry alone, without building the particles."""
    l0, tk, top = case.spacing, case.tank, case.dimension - 1
    fluid = sum(_cells(b.min, b.max, l0) for b in case.blocks)
    lo = [a - tk.wall_rows * l0 for a in tk.min]
    hi = [b + tk.wall_rows * l0 for b in tk.max]
    if tk.open_top:
        hi[top] = tk.max[top]
    outer = _cells(lo, hi, l0)
    walls = outer - _cells(tk.min, tk.max, l0) if math.isfinite(outer) else math.inf
    return fluid + max(walls, 0.0)


def memory_limit() -> tuple[float, str]:
    """(bytes, where from): the machine's physical memory, or a smaller cgroup limit."""
    limit, source = math.inf, "unknown"
    try:
        limit, source = float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")), "physical memory"
    except (ValueError, OSError, AttributeError):
        try:
            for line in Path("/proc/meminfo").read_text().splitlines():
                if line.startswith("MemTotal:"):
                    limit, source = float(line.split()[1]) * 1024.0, "MemTotal in /proc/meminfo"
        except OSError:
            pass
    try:
        text = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        if text.isdigit() and float(text) < limit:
            limit, source = float(text), "cgroup memory.max"
    except OSError:
        pass
    return limit, source


def check_memory(case: Case) -> tuple[float, float]:
    """(particle count, estimated bytes); CaseError if the estimate exceeds the machine's memory."""
    n = estimate_particle_count(case)
    need = memory_estimate(n, case.dimension)
    limit, source = memory_limit()
    if need > limit:
        raise CaseError(
            f"{case.source}: particles.spacing: {case.spacing:g} m gives about {n:.3g} particles; memory estimate "
            f"{need / 1e9:.3g} GB exceeds the limit {limit / 1e9:.3g} GB ({source}); allowed: a larger spacing or "
            "smaller tank and fluid blocks"
        )
    return n, need


def case_info(case: Case) -> str:
    """The text of `mps info` (CaseError if the case would not fit in memory)."""
    check_memory(case)
    p = build_particles(case)
    c = Constants.from_case(case)
    lines = [f"case {case.name!r} ({case.dimension}D), l0 = {case.spacing:g} m" + (f": {case.description}" if case.description else "")]
    lines.append(f"particles: {p.n} total")
    for i, m in enumerate(case.materials):
        k = int(np.count_nonzero((p.material == i) & (p.kind == FLUID)))
        lines.append(f"  fluid {m.name:<12} {k:8d}  (rho = {m.density:g} kg/m^3, nu = {m.kinematic_viscosity:g} m^2/s)")
        r = m.rheology
        if r.liquefied:
            lines.append(f"    liquefied: c_v = {r.consolidation_coefficient:g} m^2/s, initial pore pressure "
                         f"{r.initial_pore_pressure} x {r.initial_pore_pressure_ratio:g}"
                         + (" (consolidation only; viscosity not coupled)" if r.friction_angle is None else
                            f"; yield stress max({_sigma(r)} - u_e, 0) tan({r.friction_angle:g} deg), m = "
                            f"{r.regularization:g} s, nu_eff <= {r.max_viscosity:g} m^2/s (implicit viscous solve)"))
        if r.granular:
            number = (f"I = gamma_dot {r.grain_diameter:g} m sqrt({r.grain_density:g} kg/m^3 / p')"
                      if r.flow_number == "inertial" else f"J = {r.fluid_viscosity:g} Pa s gamma_dot / p'")
            law = "mu(I)" if r.flow_number == "inertial" else "mu(J)"
            lines.append(f"    granular: {law} from tan({r.friction_angle:g}) to tan({r.limit_friction_angle:g} deg), "
                         f"{r.flow_number} number {number}, reference {r.reference_number:g}; phi0 = "
                         f"{r.volume_fraction:g}, phi_c = {r.critical_volume_fraction:g}, dilatancy K = {r.dilatancy:g}; "
                         f"m = {r.regularization:g} s, nu_eff <= {r.max_viscosity:g} m^2/s")
            overburden = r.effective_pressure == "overburden"
            if not r.pore_pressure:
                line = "dry grains: p' = rho g z_c (overburden)" if overburden else "dry grains: p' = P"
            else:
                line = (("p' = (rho - rho_w) g z_c - u_e (overburden)" if overburden else
                         f"pore water below {r.water_level:g} m")
                        + f": c_v = {r.consolidation_coefficient:g} m^2/s, initial pore pressure "
                        f"{r.initial_pore_pressure} x {r.initial_pore_pressure_ratio:g}"
                        + (f", E_oed = {r.constrained_modulus:g} Pa" if r.constrained_modulus else "")
                        + (", u_e follows the overburden (undrained)" if r.overburden_response == "undrained" else ""))
            lines.append("    " + line)
        if r.elastoplastic:
            k0 = coefficient_at_rest(r.poisson_ratio)
            lines.append(f"    elastoplastic: G = {r.shear_modulus:g} Pa, nu = {r.poisson_ratio:g}; Mohr-Coulomb phi = "
                         f"{r.friction_angle:g} deg, c = {r.cohesion:g} Pa, psi = {r.dilatancy_angle:g} deg, tension "
                         f"cut-off {r.tension_cutoff:g} Pa; p' filtered over {r.pressure_filter:g} s; initial stress "
                         + {"k0": f"K0 = {k0:.3g}", "slope": "the infinite slope's least-mobilised state"}.get(
                             r.initial_stress, "isotropic")
                         + " (elastic increment in the implicit viscous solve)")
            if r.pore_pressure:
                lines.append(f"    pore water below {r.water_level:g} m: c_v = {r.consolidation_coefficient:g} m^2/s, "
                             f"initial pore pressure {r.initial_pore_pressure} x {r.initial_pore_pressure_ratio:g}"
                             + (", u_e follows the overburden (undrained)" if r.overburden_response == "undrained"
                                else ""))
            else:
                lines.append("    dry: p' = P")
        if r.model == "bingham":
            lines.append(f"    bingham: tau_y = {r.yield_stress:g} Pa, nu_p = {r.plastic_viscosity:g} m^2/s, m = "
                         f"{r.regularization:g} s, nu_eff <= {min(r.max_viscosity, r.plastic_viscosity + r.yield_stress * r.regularization / m.density):.3g} "
                         f"m^2/s (implicit viscous solve)")
    if case.solver.wall_viscosity == "particle" and rheology_rate.active(case):  # the rule's only reader: rate.py
        lines.append("  walls pair with each particle's own viscosity (solver.wall_viscosity = \"particle\")")
    tank = p.body < 0
    lines.append(f"  wall (pressure) {int(np.count_nonzero((p.kind == WALL) & tank)):8d}  ({case.tank.pressure_rows} row(s))")
    lines.append(f"  wall (dummy)    {int(np.count_nonzero((p.kind == DUMMY) & tank)):8d}  ({case.tank.wall_rows - case.tank.pressure_rows} row(s))")
    for k, b in enumerate(case.bodies):
        mine = p.body == k
        shape = f"pile D = {2 * b.radius:g} m, {b.length:g} m long" if b.is_pile else b.shape
        lines.append(f"  body {b.name:<13} {int(np.count_nonzero(mine)):8d}  ({shape}, {b.motion}; "
                     f"{int(np.count_nonzero(mine & (p.kind == WALL)))} in {b.pressure_rows} pressure row(s), "
                     f"{int(np.count_nonzero(mine & (p.kind == DUMMY)))} dummy)")
    if case.probes:
        kinds = [pr.kind for pr in case.probes]
        lines.append(f"probes: {len(kinds)} ({kinds.count('height')} height, {kinds.count('pressure')} pressure), "
                     "every step to probes.csv")
    s = case.solver
    lines.append(f"number density / gradient: re = {s.re_number_density} l0 = {c.re_n:.4g} m, n0 = {c.n0:.6g}, N0 = {c.count0}")
    lines.append(f"Laplacian: re = {s.re_laplacian} l0 = {c.re_lap:.4g} m, n0 = {c.n0_lap:.6g}, lambda = {c.lam:.6g} m^2 ({c.lam / case.spacing**2:.5g} l0^2)")
    lines.append(stability_report(case)["summary"])
    steps = case.time.end_time / case.time.step
    lines.append(f"end time {case.time.end_time:g} s: at least {steps:.0f} steps; output every {case.time.output_interval:g} s")
    limit, source = memory_limit()
    lines.append(f"memory estimate: {memory_estimate(p.n, case.dimension) / 1e6:.0f} MB (limit {limit / 1e6:.0f} MB, {source})")
    return "\n".join(lines)
