"""Case files: TOML -> one validated, frozen :class:`Case`.

The case is parsed once. Every key is checked against a schema (unknown keys,
wrong types and non-physical values are errors naming the key path), defaults
are filled in, and :func:`case_to_dict` writes the fully resolved case back so
a run can be repeated exactly. Units are SI throughout (m, s, kg, Pa).
"""

from __future__ import annotations

import bisect
import dataclasses
import difflib
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable


class CaseError(ValueError):
    """A problem with a case file; the message names the file and key path."""


# --------------------------------------------------------------------------
# Frozen configuration
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class Rheology:
    """``[materials.<name>.rheology]``: the material's model (docs/rheology.md).

    ``newtonian`` (default): the constant ``kinematic_viscosity``. ``liquefied``:
    the same viscosity (coupled to the pore pressure only with a friction angle) plus an excess
    pore pressure per particle that dissipates by consolidation (Terzaghi 1943,
    ``mps_cli/consolidation.py``); with a ``friction_angle`` its yield stress
    is the Mohr-Coulomb strength of the recovered effective stress, regularised
    like bingham (``mps_cli/rheology/``). ``bingham``: a yield stress and a
    plastic viscosity, regularised after Papanastasiou (1987); the keys of one
    model are refused for the others (``MODEL_KEYS``).
    """

    model: str = "newtonian"  # "newtonian" | "liquefied" | "bingham"
    consolidation_coefficient: float | None = None  # c_v, m^2/s (liquefied)
    initial_pore_pressure_ratio: float = 1.0  # u_e0 / sigma'_v0, 0..1 (liquefied)
    initial_pore_pressure: str = "geostatic"  # profile of u_e0: "geostatic" | "uniform" (liquefied)
    # change of u_e as the particle's overburden changes (liquefied): "none", or "undrained" (B = 1: u_e follows the
    # vertical stress of the current geometry, consolidation.py)
    overburden_response: str = "none"
    yield_stress: float | None = None  # tau_y, Pa (bingham)
    plastic_viscosity: float | None = None  # nu_p, kinematic, m^2/s (bingham; default the material's kinematic_viscosity)
    regularization: float | None = None  # Papanastasiou exponent m, s (bingham; liquefied with phi)
    max_viscosity: float | None = None  # cap on the effective kinematic viscosity, m^2/s (bingham; liquefied with phi)
    friction_angle: float | None = None  # phi, degrees: tau_y = max(sigma'_v0 - u_e, 0) tan(phi) (liquefied; None: no yield)
    critical_shear_strain: float | None = None  # gamma_c: solidified (nu = max_viscosity) beyond it (liquefied with phi)
    # what gamma_c does: "rigid" (nu = max_viscosity from then on) or "dilatant" (u_e = 0 from then on: drained)
    solidification: str | None = None  # set (default "rigid") only with a friction angle
    # sigma' of the yield stress (liquefied with phi): "geostatic" sigma'_v0 - u_e, or "pressure": the current
    # pressure minus the hydrostatic pore water pressure below water_level (m) and u_e
    effective_stress: str | None = None  # set (default "geostatic") only with a friction angle
    water_level: float | None = None
    # granular (mu(I) in effective stress with dilatancy; rheology/, docs/rheology.md#granular-sand)
    limit_friction_angle: float | None = None  # mu_2 = tan of it, degrees
    reference_number: float | None = None  # I0 (inertial) or J0 (viscous), dimensionless
    flow_number: str | None = None  # "inertial" (dry grains) | "viscous" (immersed grains)
    grain_diameter: float | None = None  # d, m (inertial number)
    grain_density: float | None = None  # rho_s, kg/m^3 (inertial number)
    fluid_viscosity: float | None = None  # eta_f, Pa s (viscous number)
    pore_fluid: str | None = None  # "none" (dry: p' = P) | "water" (p' = P - p_hydrostatic - u_e)
    # granular: p' from "pressure" (above) or "overburden" (the weight of the grains above in the column, less u_e)
    effective_pressure: str | None = None
    volume_fraction: float | None = None  # phi0, initial solid volume fraction
    critical_volume_fraction: float | None = None  # phi_c
    dilatancy: float | None = None  # K of tan(psi) = K (phi - phi_eq)
    constrained_modulus: float | None = None  # E_oed = 1/m_v, Pa: u_e source -E_oed gamma_dot tan(psi)
    # elastoplastic (a deviatoric effective stress as state, Mohr-Coulomb; rheology/elastoplastic.py, docs/rheology.md)
    shear_modulus: float | None = None  # G, Pa
    poisson_ratio: float | None = None  # nu of the skeleton: K0 = nu / (1 - nu), E_oed = 2 G (1 - nu) / (1 - 2 nu)
    cohesion: float | None = None  # c, Pa
    dilatancy_angle: float | None = None  # psi, degrees
    tension_cutoff: float | None = None  # Pa: s = 0 where p' < -tension_cutoff
    initial_stress: str | None = None  # "k0" | "isotropic"
    pressure_filter: float | None = None  # T_p, s: p' of the yield low-pass filtered over ~T_p (0: off)

    @property
    def liquefied(self) -> bool:
        return self.model == "liquefied"

    @property
    def granular(self) -> bool:
        return self.model == "granular"

    @property
    def elastoplastic(self) -> bool:
        return self.model == "elastoplastic"

    @property
    def pore_pressure(self) -> bool:
        """An excess pore pressure u_e per particle that consolidates (consolidation.py): liquefied, or granular
        with pore water."""
        return self.liquefied or ((self.granular or self.elastoplastic) and self.pore_fluid == "water")

    @property
    def yields(self) -> bool:
        """A yield stress (bingham, liquefied with a friction angle, granular): the effective viscosity of
        rheology/."""
        return self.model in ("bingham", "granular") or (self.liquefied and self.friction_angle is not None)


@dataclass(frozen=True)
class Material:
    name: str
    density: float  # kg/m^3 (liquefied: the saturated density rho_sat)
    kinematic_viscosity: float  # m^2/s
    rheology: Rheology = field(default_factory=Rheology)


@dataclass(frozen=True)
class FluidBlock:
    """An axis-aligned box [min, max] (m) filled with particles of `material`."""

    material: str
    min: tuple[float, ...]
    max: tuple[float, ...]


@dataclass(frozen=True)
class Tank:
    """Inner fluid domain [min, max] (m) surrounded by `wall_rows` rows of wall particles.

    The first `pressure_rows` rows (next to the fluid) take part in the pressure
    equation; the remaining rows are dummy particles that only complete the
    particle number density of the rows inside them.
    """

    min: tuple[float, ...]
    max: tuple[float, ...]
    wall_rows: int
    pressure_rows: int
    open_top: bool


@dataclass(frozen=True)
class Probe:
    """``[[probe]]``: a point where the run samples a quantity every step into probes.csv (mps_cli/probes.py).

    kind ``height``: the depth of fluid (m) above `position` (its vertical coordinate the base elevation) in a
    vertical column of horizontal radius `radius` m; kind ``pressure``: the pressure (Pa) around `position`
    within `radius` m."""

    name: str
    kind: str  # "height" | "pressure"
    position: tuple[float, ...]  # m
    radius: float  # m, resolved from the default


@dataclass(frozen=True)
class Body:
    """``[[body]]``: a rigid body in the flow, its outline filled inward with `wall_rows` rows of wall particles.

    Outline: a box [min, max] (m) or a cylinder (``shape = "cylinder"``, `centre` m, `radius` m): in 2D a circle, in
    3D a vertical cylinder (a pile: its axis along z, `length` m, `centre` the middle of the axis). The first
    `pressure_rows` rows inside the outline take part in the pressure equation, the rest are dummy rows, as for the
    tank (mps_cli/bodies.py). Motion: ``fixed``, or ``prescribed``: the velocity (m/s) interpolated linearly in the
    table (`motion_time` s, `motion_velocity` m/s), the position its exact integral from t = 0
    (:meth:`displacement`), so both are pure functions of time.
    """

    name: str
    shape: str  # "box" | "cylinder"
    wall_rows: int
    pressure_rows: int
    motion: str = "fixed"  # "fixed" | "prescribed"
    min: tuple[float, ...] | None = None  # box, m
    max: tuple[float, ...] | None = None  # box, m
    centre: tuple[float, ...] | None = None  # cylinder, m
    radius: float | None = None  # cylinder, m
    length: float | None = None  # cylinder in 3D: its extent along z, m
    motion_time: tuple[float, ...] = ()  # s, strictly increasing (prescribed)
    motion_velocity: tuple[tuple[float, ...], ...] = ()  # m/s, one vector per motion_time (prescribed)

    @property
    def initial_centre(self) -> tuple[float, ...]:
        """Centre (m) at t = 0: the box's middle or the circle's centre."""
        if self.shape == "box":
            return tuple(0.5 * (a + b) for a, b in zip(self.min, self.max))
        return tuple(self.centre)

    def bounds(self, shift=None) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """(lo, hi) of the outline's bounding box (m), displaced by `shift` (m)."""
        s = shift or (0.0,) * len(self.initial_centre)
        if self.shape == "box":
            return tuple(a + d for a, d in zip(self.min, s)), tuple(b + d for b, d in zip(self.max, s))
        c, r = self.initial_centre, self.radius
        half = [r] * len(c)
        if self.is_pile:
            half[2] = 0.5 * self.length
        return (tuple(x + d - h for x, d, h in zip(c, s, half)), tuple(x + d + h for x, d, h in zip(c, s, half)))

    @property
    def is_pile(self) -> bool:
        """A vertical cylinder in 3D (its axis along z): the force per unit length along it is kept (bodies.py)."""
        return self.shape == "cylinder" and len(self.centre) == 3

    def cross_section(self) -> "Body":
        """The horizontal (x, y) outline of a 3D body: a box's rectangle or a pile's circle, as a 2D Body."""
        if self.shape == "box":
            return dataclasses.replace(self, min=tuple(self.min[:2]), max=tuple(self.max[:2]))
        return dataclasses.replace(self, centre=tuple(self.centre[:2]), length=None)

    def axis_layers(self, l0: float) -> tuple[float, ...]:
        """Heights (m) of a pile's layers along its axis at t = 0, one spacing each from its lower end (their
        centres): its particle layers (particles.py) and the bins of its force per unit length (bodies.py)."""
        lo = self.bounds()[0][2]
        return tuple(lo + (j + 0.5) * l0 for j in range(int(round(self.length / l0))))

    def velocity(self, t: float) -> tuple[float, ...]:
        """Velocity (m/s) at time t (s): linear in the motion table, its end values outside it; zero when fixed."""
        dim = len(self.initial_centre)
        if self.motion != "prescribed":
            return (0.0,) * dim
        ts, vs = self.motion_time, self.motion_velocity
        k = _segment(ts, t)
        if k < 0:
            return tuple(vs[0]) if t < ts[0] else tuple(vs[-1])
        f = (t - ts[k]) / (ts[k + 1] - ts[k])
        return tuple(a + f * (b - a) for a, b in zip(vs[k], vs[k + 1]))

    def displacement(self, t: float) -> tuple[float, ...]:
        """Displacement (m) from t = 0 to t (s): the exact integral of the piecewise-linear velocity (trapezoids over
        whole segments, the quadratic within the last one); zero when fixed."""
        dim = len(self.initial_centre)
        if self.motion != "prescribed":
            return (0.0,) * dim
        return tuple(a - b for a, b in zip(self._integral(t), self._integral(0.0)))

    def _integral(self, t: float) -> list[float]:
        """int_{motion_time[0]}^t v dt' (m), v held at its end values outside the table."""
        ts, vs = self.motion_time, self.motion_velocity
        dim = len(vs[0])
        if t <= ts[0]:
            return [vs[0][d] * (t - ts[0]) for d in range(dim)]
        out = [0.0] * dim
        for k in range(len(ts) - 1):
            h = ts[k + 1] - ts[k]
            tau = min(t - ts[k], h)
            for d in range(dim):
                out[d] += vs[k][d] * tau + 0.5 * (vs[k + 1][d] - vs[k][d]) / h * tau * tau
            if t <= ts[k + 1]:
                return out
        return [out[d] + vs[-1][d] * (t - ts[-1]) for d in range(dim)]


def _segment(ts, t: float) -> int:
    """k with ts[k] <= t <= ts[k+1], or -1 outside the table."""
    if t < ts[0] or t > ts[-1]:
        return -1
    return min(max(bisect.bisect_right(ts, t) - 1, 0), len(ts) - 2)


@dataclass(frozen=True)
class TimeConfig:
    end_time: float  # s
    step: float  # s: the fixed time step, or the largest one when adaptive
    adaptive: bool
    courant: float  # dt <= courant * l0 / max|u|
    diffusion_number: float  # dt <= diffusion_number * lambda / (2 d nu_max)
    output_interval: float  # s
    courant_speed: str = "flow_and_wave"  # the speed of the Courant limit: max|u| + sqrt(g H), or max|u| ("flow")


@dataclass(frozen=True)
class SolverConfig:
    re_number_density: float  # x l0, number density and gradient radius
    re_laplacian: float  # x l0, Laplacian radius
    free_surface_threshold: float  # beta: n* < beta n0 marks the free surface
    neighbor_count_threshold: float  # surface also needs N_i < this * N0 (0 = off)
    pressure_source: str  # "number_density" | "mixed"
    relaxation: float  # gamma of the pressure source
    compressibility: float  # alpha, 1/Pa, diagonal term of the pressure equation
    clip_negative_pressure: bool
    gradient_correction: bool  # corrected pressure gradient (Khayyer & Gotoh 2011) away from the free surface
    linear_solver: str
    tolerance: float  # relative residual of the pressure solve
    max_iterations: int
    collision_distance: float  # x l0
    restitution: float
    viscosity_average: str  # "particle" | "arithmetic" | "harmonic"
    density_average: str  # "pairwise" | "particle"
    viscosity_scheme: str = "explicit"  # "explicit" (paper eq. 2) | "implicit" (backward Euler, viscous.py)
    # implicit: "previous" (last step's pressure gradient, neighbour-averaged, in the viscous solve), "incremental"
    # (the same, not averaged: the textbook incremental pressure correction) | "none"
    viscous_pressure: str = "previous"
    viscous_tolerance: float = 1.0e-10  # implicit: relative residual of each velocity component's solve
    coupled_stabilization: float = 1.0  # viscous_pressure = "coupled": beta of the pressure stabilisation (coupled.py)
    # yield-stress materials: time constant (s) of the Lagrangian low-pass filter of the velocity that the shear rate
    # of the yield-stress law is taken from (rheology/); 0: the instantaneous velocity
    shear_rate_filter: float = 0.0


@dataclass(frozen=True)
class OutputConfig:
    vtu: bool
    hdf5_compression: bool


@dataclass(frozen=True)
class Case:
    name: str
    dimension: int
    description: str
    spacing: float  # l0, m
    gravity: tuple[float, ...]  # m/s^2
    materials: tuple[Material, ...]
    blocks: tuple[FluidBlock, ...]
    tank: Tank
    time: TimeConfig
    solver: SolverConfig
    output: OutputConfig
    bodies: tuple[Body, ...] = ()  # [[body]] tables, in file order (mps_cli/bodies.py)
    probes: tuple[Probe, ...] = ()  # [[probe]] tables, in file order (mps_cli/probes.py)
    reference: dict = field(default_factory=dict, compare=False)  # checked published values (REFERENCE_KEYS)
    postprocess: dict = field(default_factory=dict, compare=False)  # checked keys given (POSTPROCESS_KEYS)
    source: str = field(default="", compare=False)  # file the case came from
    warnings: tuple[str, ...] = field(default=(), compare=False)  # one line each, printed by mps info / run

    def material_index(self, name: str) -> int:
        for i, m in enumerate(self.materials):
            if m.name == name:
                return i
        raise KeyError(name)

    @property
    def material_names(self) -> list[str]:
        return [m.name for m in self.materials]


# --------------------------------------------------------------------------
# Schema
# --------------------------------------------------------------------------
REQUIRED = object()
_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*")


@dataclass(frozen=True)
class Key:
    # "float" | "int" | "bool" | "str" | "vector" (dimension numbers) | "floats" (a list of numbers) | "sign" (+1 or -1)
    # | "vectors" (a list of vectors) | "choice" | "table" (a sub-table, parsed by its owner)
    kind: str
    default: Any = REQUIRED
    check: Callable[[Any], str | None] | None = None  # returns a message if bad
    choices: tuple[str, ...] = ()
    doc: str = ""
    unit: str = ""  # SI unit of the value, for the generated case-file reference (docs/case-reference.md)
    length: int | None = None  # "floats": the list's length (None: one or more numbers)
    default_doc: str = ""  # the default in words, where it is resolved from other keys (docs only)


def rule(allowed: str, fn: Callable[[Any], str | None]) -> Callable[[Any], str | None]:
    """A check that also says, for the generated reference (docs/case-reference.md), what it allows."""
    fn.allowed = allowed
    return fn


positive = rule("> 0", lambda v: None if v > 0 else "must be > 0")
non_negative = rule(">= 0", lambda v: None if v >= 0 else "must be >= 0")
at_least_one = rule(">= 1", lambda v: None if v >= 1 else "must be >= 1")


def in_range(lo, hi):
    return rule(f"[{lo:g}, {hi:g}]", lambda v: None if lo <= v <= hi else f"must lie in [{lo}, {hi}]")


LINEAR_SOLVERS = ("cg", "amg", "bicgstab", "direct")
COURANT_SPEEDS = ("flow_and_wave", "flow")
PRESSURE_SOURCES = ("number_density", "mixed")
VISCOSITY_AVERAGES = ("particle", "arithmetic", "harmonic")
DENSITY_AVERAGES = ("pairwise", "particle")
VISCOSITY_SCHEMES = ("explicit", "implicit")
VISCOUS_PRESSURES = ("previous", "incremental", "none", "coupled")  # viscous.py: smoothed / raw grad P^n, none; coupled.py

# default relaxation coefficient gamma per pressure source (Tanaka & Masunaga 2010; docs/method.md, the pressure equation)
DEFAULT_RELAXATION = {"number_density": 0.2, "mixed": 0.01}

# One source of truth for every key of a case file: kind, default, check, unit and a one-line description.
# docs/case-reference.md is generated from these tables (python -m mps_cli.casedoc; tests/test_casedoc.py).
SCHEMA: dict[str, dict[str, Key]] = {
    "case": {
        "name": Key("str", REQUIRED, rule("a file name: letters, digits, '_', '-', '.'", lambda v: None if
                    _NAME.fullmatch(v) else "must be a file name (letters, digits, '_', '-', '.'; it names the run "
                    "directory)"), doc="name of the case; the default run directory is runs/<name>/"),
        "dimension": Key("int", 2, rule("2 or 3", lambda v: None if v in (2, 3) else
                         "must be 2 or 3"), doc="number of space dimensions; vectors have this many numbers"),
        "description": Key("str", "", doc="free text, printed by mps info and kept in the run's case.toml"),
    },
    "particles": {"spacing": Key("float", REQUIRED, positive, unit="m",
                                 doc="l0, the initial particle spacing (a square lattice)")},
    "physics": {"gravity": Key("vector", REQUIRED, unit="m/s^2", doc="gravitational acceleration, e.g. [0, -9.81]")},
    "tank": {
        "min": Key("vector", unit="m", doc="lower corner of the fluid domain (inside the walls)"),
        "max": Key("vector", unit="m", doc="upper corner of the fluid domain; larger than min in every direction"),
        "wall_rows": Key("int", 3, at_least_one, doc="rows of wall particles around the domain (pressure rows plus "
                         "dummy rows); at least pressure_rows + floor(re_number_density)"),
        "pressure_rows": Key("int", 1, at_least_one, doc="wall rows next to the fluid that take part in the "
                             "pressure equation; <= wall_rows"),
        "open_top": Key("bool", True, doc="no wall row along the top"),
    },
    "time": {
        "end_time": Key("float", REQUIRED, positive, unit="s", doc="simulated time of the run"),
        "step": Key("float", REQUIRED, positive, unit="s", doc="the fixed time step, or the largest one when adaptive; "
                    "a fixed step beyond the Courant or viscous limit is refused (mps run --force runs anyway)"),
        "adaptive": Key("bool", False, doc="take the largest step <= time.step within the Courant and explicit-"
                        "viscosity limits"),
        "courant": Key("float", 0.2, in_range(1e-6, 1.0), doc="Courant number: dt <= courant l0 / max|u|"),
        "courant_speed": Key("choice", "flow_and_wave", choices=COURANT_SPEEDS,
                             doc="the speed of the adaptive Courant limit: flow_and_wave, max|u| + sqrt(g H) (the "
                                 "gravity-wave speed over the fluid height); flow, max|u| alone (the classic MPS "
                                 "limit; docs/performance.md)"),
        "diffusion_number": Key("float", 0.5, in_range(1e-6, 1.0),
                                doc="explicit viscosity limit: dt <= diffusion_number lambda / (2 d nu_max)"),
        "output_interval": Key("float", REQUIRED, positive, unit="s",
                               doc="time between HDF5 / VTU snapshots; >= time.step"),
    },
    "solver": {
        "re_number_density": Key("float", 2.1, in_range(1.0, 10.0), unit="l0",
                                 doc="kernel radius of the particle number density and the gradient"),
        "re_laplacian": Key("float", 3.1, in_range(1.0, 10.0), unit="l0",
                            doc="kernel radius of the Laplacian (pressure equation, viscosity); >= re_number_density"),
        "free_surface_threshold": Key("float", 0.97, in_range(0.0, 1.0),
                                      doc="beta: a particle with n* < beta n0 is on the free surface (P = 0)"),
        "neighbor_count_threshold": Key("float", 0.0, in_range(0.0, 1.0),
                                        doc="the surface also needs fewer than this x N0 neighbours (0: off)"),
        "pressure_source": Key("choice", "mixed", choices=PRESSURE_SOURCES,
                               doc="source of the pressure equation: number-density deviation, or mixed with the "
                                   "velocity divergence (Tanaka & Masunaga 2010)"),
        "relaxation": Key("float", None, in_range(0.0, 1.0), default_doc="0.2 (number_density), 0.01 (mixed)",
                          doc="gamma, weight of the number-density term of the source"),
        "compressibility": Key("float", 1.0e-9, non_negative, unit="1/Pa",
                               doc="alpha, diagonal term of the pressure equation"),
        "clip_negative_pressure": Key("bool", True, doc="set negative pressures to 0 after the solve"),
        "gradient_correction": Key("bool", True, doc="corrected pressure gradient (Khayyer & Gotoh 2011) away from "
                                   "the free surface; false: the standard MPS gradient"),
        "linear_solver": Key("choice", "amg", choices=LINEAR_SOLVERS,
                             doc="solver of the pressure equation (amg: pyamg-preconditioned CG)"),
        "tolerance": Key("float", 1.0e-6, in_range(1e-16, 0.1), doc="relative residual of the pressure solve"),
        "max_iterations": Key("int", 2000, at_least_one, doc="iterations of the pressure solve before the run stops "
                              "as failed"),
        "collision_distance": Key("float", 0.9, in_range(0.0, 1.0), unit="l0",
                                  doc="particles closer than this are pushed apart (0: off)"),
        "restitution": Key("float", 0.2, in_range(0.0, 1.0), doc="coefficient of restitution of that collision"),
        "viscosity_average": Key("choice", "harmonic", choices=VISCOSITY_AVERAGES,
                                 doc="viscosity of a pair of particles: the harmonic or arithmetic mean of the two "
                                     "dynamic viscosities (momentum-conserving), or each its own (the paper's eq. 2, "
                                     "which loses the shear stress at a viscosity jump)"),
        "density_average": Key("choice", "pairwise", choices=DENSITY_AVERAGES,
                               doc="density in the pressure gradient of a pair of particles of two materials"),
        "viscosity_scheme": Key("choice", None, choices=VISCOSITY_SCHEMES,
                                default_doc="implicit with a yield-stress material, else explicit",
                                doc="viscous term: explicit (the paper's eq. 2) or backward Euler (viscous.py)"),
        "viscous_pressure": Key("choice", "previous", choices=VISCOUS_PRESSURES,
                                doc="implicit: the last step's pressure gradient in the viscous solve, neighbour-"
                                    "averaged (previous), raw (incremental), or none; or coupled (experimental): "
                                    "velocity and pressure in one system (coupled.py; no bodies; a direct solve: "
                                    "small cases; docs/limitations.md)"),
        "coupled_stabilization": Key("float", 1.0, in_range(1e-3, 10.0),
                                     doc="viscous_pressure = coupled: beta of the Rhie-Chow pressure stabilisation, "
                                         "which scales the momentum matrix's mobilities dt / a; 1: the split step's "
                                         "pressure equation for an inviscid fluid (coupled.py)"),
        "viscous_tolerance": Key("float", 1.0e-10, in_range(1e-16, 0.1),
                                 doc="implicit: relative residual of each velocity component's solve"),
        "shear_rate_filter": Key("float", 0.0, non_negative, unit="s",
                                 doc="yield-stress and granular materials: time constant of the low-pass filter of the "
                                     "velocity whose shear rate the yield or friction law uses (0: off)"),
    },
    "output": {
        "vtu": Key("bool", True, doc="write a VTU file per snapshot and a PVD series (ParaView); false: HDF5 only "
                   "(mps export writes them later)"),
        "hdf5_compression": Key("bool", False, doc="gzip the HDF5 snapshots"),
    },
}
MATERIAL_KEYS = {
    "density": Key("float", REQUIRED, positive, unit="kg/m^3", doc="density (liquefied: the saturated density)"),
    "kinematic_viscosity": Key("float", REQUIRED, non_negative, unit="m^2/s",
                               doc="nu; the Newtonian viscosity, or the liquefied model's viscosity"),
    "rheology": Key("table", None, doc="[materials.<name>.rheology] (below); default newtonian"),
}
# [materials.<name>.rheology]; every key but `model` belongs to the models of MODEL_KEYS: "liquefied"
# (consolidation.py; with friction_angle also rheology/) or "bingham" (rheology/), and is refused for the others
RHEOLOGY_MODELS = ("newtonian", "liquefied", "bingham", "granular", "elastoplastic")
FLOW_NUMBERS = ("inertial", "viscous")  # granular: I = gamma_dot d sqrt(rho_s / p'), or J = eta_f gamma_dot / p'
PORE_FLUIDS = ("none", "water")  # granular: dry grains, or saturated with water (u_e, consolidation.py)
PORE_PRESSURE_PROFILES = ("geostatic", "uniform")
OVERBURDEN_RESPONSES = ("none", "undrained")  # consolidation.py: u_e kept, or changed with the overburden (B = 1)
EFFECTIVE_STRESSES = ("geostatic", "pressure")
# granular: p' of the friction law from the MPS pressure (the mean stress), or from the weight of the grains above
EFFECTIVE_PRESSURES = ("pressure", "overburden")
SOLIDIFICATIONS = ("rigid", "dilatant")  # critical_shear_strain: nu = max_viscosity, or u_e = 0 (drained)
DEFAULT_REGULARIZATION = 1000.0  # s, Papanastasiou exponent m: the unyielded material creeps at gamma_dot ~ 1/m
DEFAULT_MAX_VISCOSITY = 1000.0  # m^2/s, cap on the Bingham effective kinematic viscosity (1e9 x water's)
RHEOLOGY_KEYS = {
    "model": Key("choice", "newtonian", choices=RHEOLOGY_MODELS,
                 doc="newtonian (constant nu), liquefied (excess pore pressure that consolidates; consolidation.py), "
                     "bingham (yield stress; rheology/), granular (mu(I) friction in effective stress with "
                     "dilatancy; rheology/), or elastoplastic (a deviatoric effective stress as state, "
                     "Mohr-Coulomb; rheology/elastoplastic.py)"),
    "consolidation_coefficient": Key("float", None, positive, unit="m^2/s", default_doc="required (liquefied)",
                                     doc="c_v of Terzaghi's consolidation equation"),
    "initial_pore_pressure_ratio": Key("float", 1.0, in_range(0.0, 1.0),
                                       doc="u_e0 / sigma'_v0 at t = 0 (1: fully liquefied)"),
    "initial_pore_pressure": Key("choice", "geostatic", choices=PORE_PRESSURE_PROFILES,
                                 doc="profile of u_e0 with depth: the geostatic effective stress, or uniform"),
    "overburden_response": Key("choice", "none", choices=OVERBURDEN_RESPONSES,
                               doc="u_e as the particle's overburden changes: kept (none), or following the "
                                   "vertical stress (undrained, B = 1)"),
    "yield_stress": Key("float", None, non_negative, unit="Pa", default_doc="required (bingham)",
                        doc="tau_y of the Bingham model"),
    "plastic_viscosity": Key("float", None, non_negative, unit="m^2/s", default_doc="the material's "
                             "kinematic_viscosity", doc="nu_p, kinematic plastic viscosity of the Bingham model"),
    "regularization": Key("float", DEFAULT_REGULARIZATION, positive, unit="s",
                          doc="Papanastasiou (1987) exponent m of the regularised yield stress"),
    "max_viscosity": Key("float", DEFAULT_MAX_VISCOSITY, positive, unit="m^2/s",
                         doc="cap on the effective kinematic viscosity; >= the plastic / kinematic viscosity"),
    "friction_angle": Key("float", None, rule("[0, 90)", lambda v: None if 0.0 <= v < 90.0 else
                          "must lie in [0, 90) degrees"), unit="deg", default_doc="none: no yield stress",
                          doc="phi: yield stress tau_y = max(sigma' - u_e, 0) tan(phi) (Mohr-Coulomb)"),
    "critical_shear_strain": Key("float", None, positive, default_doc="none: never",
                                 doc="gamma_c: accumulated shear strain beyond which the sand solidifies"),
    "effective_stress": Key("choice", "geostatic", choices=EFFECTIVE_STRESSES,
                            doc="sigma' of the yield stress: the geostatic sigma'_v0 - u_e, or the current pressure "
                                "less the hydrostatic pore water pressure and u_e"),
    "solidification": Key("choice", "rigid", choices=SOLIDIFICATIONS,
                          doc="what gamma_c does: rigid (nu = max_viscosity from then on) or dilatant (u_e = 0: "
                              "drained)"),
    "water_level": Key("float", None, unit="m", default_doc="the top of the highest block of another material",
                       doc="height of the free water surface (effective_stress = \"pressure\"; granular with "
                           "pore water)"),
    "limit_friction_angle": Key("float", None, rule("(0, 90)", lambda v: None if 0.0 < v < 90.0 else
                                "must lie in (0, 90) degrees"), unit="deg", default_doc="required (granular)",
                                doc="mu_2 = tan of it: the friction coefficient at large I (or J); > friction_angle"),
    "reference_number": Key("float", None, positive, default_doc="required (granular)",
                            doc="I0 (flow_number = \"inertial\") or J0 (\"viscous\") of mu(I)"),
    "flow_number": Key("choice", "viscous", choices=FLOW_NUMBERS,
                       doc="granular: the inertial number I = gamma_dot d sqrt(rho_s/p') (dry grains, Jop et al. "
                           "2006) or the viscous number J = eta_f gamma_dot / p' (immersed, Boyer et al. 2011)"),
    "grain_diameter": Key("float", None, positive, unit="m", default_doc="required (flow_number = \"inertial\")",
                          doc="d of the inertial number"),
    "grain_density": Key("float", None, positive, unit="kg/m^3", default_doc="required (flow_number = "
                         "\"inertial\")", doc="rho_s of the inertial number"),
    "fluid_viscosity": Key("float", 1.0e-3, positive, unit="Pa s", doc="eta_f, dynamic viscosity of the pore fluid "
                           "in the viscous number (water: 1e-3)"),
    "effective_pressure": Key("choice", "pressure", choices=EFFECTIVE_PRESSURES,
                              doc="granular: p' of the friction law from the pressure (the mean stress: P, less the "
                                  "hydrostatic pore pressure and u_e with pore water) or from the overburden (the "
                                  "(buoyant) weight of the grains above in the particle's l0-wide column, less u_e: "
                                  "the lithostatic normal stress of depth-averaged models; docs/rheology.md)"),
    "pore_fluid": Key("choice", "water", choices=PORE_FLUIDS,
                      doc="granular: none (dry grains, p' = P) or water (saturated: p' = P - the hydrostatic pore "
                          "pressure below water_level - u_e, u_e by consolidation.py)"),
    "volume_fraction": Key("float", None, in_range(0.3, 0.74), default_doc="critical_volume_fraction",
                           doc="phi0, the initial solid volume fraction"),
    "critical_volume_fraction": Key("float", 0.585, in_range(0.3, 0.74),
                                    doc="phi_c; phi_eq = phi_c / (1 + sqrt(J)), or phi_c / (1 + I)"),
    "dilatancy": Key("float", 0.0, non_negative, doc="K of the dilatancy angle tan(psi) = K (phi - phi_eq) "
                     "(Pailha & Pouliquen 2009); 0: off"),
    "constrained_modulus": Key("float", None, positive, unit="Pa", default_doc="required (granular, pore water, "
                               "dilatancy > 0)", doc="E_oed = 1/m_v: the excess pore pressure changes by -E_oed "
                               "gamma_dot tan(psi) per second (consolidation with a volume-change source)"),
    # elastoplastic (rheology/elastoplastic.py)
    "shear_modulus": Key("float", None, positive, unit="Pa", default_doc="required (elastoplastic)",
                         doc="elastoplastic: G of the hypoelastic law (loose sand at the low stresses of a 1 g model: "
                             "about 1-20 MPa, Hardin & Drnevich 1972; the step is implicit, so any G is stable)"),
    "poisson_ratio": Key("float", 0.3, rule("[0, 0.5)", lambda v: None if 0.0 <= v < 0.5 else
                         "must lie in [0, 0.5)"), doc="elastoplastic: nu of the drained skeleton (sand 0.2-0.35): the "
                         "coefficient at rest K0 = nu / (1 - nu) of the initial state and E_oed = 2 G (1 - nu) / "
                         "(1 - 2 nu) of the dilatancy source"),
    "cohesion": Key("float", 0.0, non_negative, unit="Pa", doc="elastoplastic: c of the Mohr-Coulomb yield "
                    "sqrt(J2) <= sin(phi) p' + c cos(phi) (0 for sand)"),
    "dilatancy_angle": Key("float", 0.0, rule("[0, friction_angle]", lambda v: None if 0.0 <= v < 90.0 else
                           "must lie in [0, 90) degrees"), unit="deg", doc="elastoplastic: psi; the plastic volume "
                           "change sin(psi) d gamma_p (wet sand: the excess pore pressure source -E_oed sin(psi) "
                           "d gamma_p); 0: isochoric"),
    "tension_cutoff": Key("float", 0.0, non_negative, unit="Pa", doc="elastoplastic: the skeleton carries no "
                          "deviatoric stress where p' < -tension_cutoff"),
    "pressure_filter": Key("float", 0.03, non_negative, unit="s", doc="elastoplastic: T_p, the yield takes p' "
                           "low-pass filtered along the particle's path over ~T_p (the MPS pressure jumps from step to "
                           "step; rheology/elastoplastic.py); 0: the step's p'"),
    "initial_stress": Key("choice", "k0", choices=("k0", "isotropic"),
                          doc="elastoplastic: the stress at t = 0, the geostatic K0 = nu / (1 - nu) state of a "
                              "deposit (the K0 procedure) or isotropic (s = 0)"),
}
LIQUEFIED_ONLY = ("consolidation_coefficient", "initial_pore_pressure_ratio", "initial_pore_pressure",
                  "overburden_response")
BINGHAM_ONLY = ("yield_stress", "plastic_viscosity", "regularization", "max_viscosity")
LIQUEFIED_YIELD = ("friction_angle", "regularization", "max_viscosity", "critical_shear_strain", "effective_stress",
                   "water_level", "solidification")  # liquefied: the Mohr-Coulomb yield stress
GRANULAR_KEYS = ("friction_angle", "limit_friction_angle", "reference_number", "flow_number", "grain_diameter",
                 "grain_density", "fluid_viscosity", "pore_fluid", "water_level", "volume_fraction",
                 "critical_volume_fraction", "dilatancy", "constrained_modulus", "consolidation_coefficient",
                 "initial_pore_pressure_ratio", "initial_pore_pressure", "regularization", "max_viscosity",
                 "effective_pressure", "overburden_response")
GRANULAR_WET_ONLY = ("consolidation_coefficient", "initial_pore_pressure_ratio", "initial_pore_pressure", "water_level",
                     "constrained_modulus", "overburden_response")  # granular: only with pore_fluid = "water"
ELASTOPLASTIC_KEYS = ("shear_modulus", "poisson_ratio", "friction_angle", "cohesion", "dilatancy_angle",
                      "tension_cutoff", "initial_stress", "pressure_filter", "pore_fluid", "water_level",
                      "consolidation_coefficient", "initial_pore_pressure_ratio", "initial_pore_pressure",
                      "overburden_response")
ELASTOPLASTIC_WET_ONLY = tuple(k for k in GRANULAR_WET_ONLY if k in ELASTOPLASTIC_KEYS)  # only with pore water
MODEL_KEYS = {"newtonian": (), "liquefied": LIQUEFIED_ONLY + LIQUEFIED_YIELD, "bingham": BINGHAM_ONLY,
              "granular": GRANULAR_KEYS, "elastoplastic": ELASTOPLASTIC_KEYS}
PORE_WATER_DENSITY = 1000.0  # kg/m^3, rho_w of the effective stress (rho_sat - rho_w) g z
BLOCK_KEYS = {"material": Key("str", doc="a [materials.<name>] name"),
              "min": Key("vector", unit="m", doc="lower corner of the block"),
              "max": Key("vector", unit="m", doc="upper corner of the block, inside the tank; blocks must not overlap")}
# [[body]]: rigid bodies in the flow (mps_cli/bodies.py). The keys of one shape are refused for the other, the motion
# table for a fixed body (BODY_SHAPE_KEYS, BODY_MOTION_KEYS).
BODY_SHAPES = ("box", "cylinder")
BODY_MOTIONS = ("fixed", "prescribed")
MIN_CYLINDER_RADIUS = 2.0  # l0: a smaller circle is a few particles, not a round body
BODY_KEYS = {
    "name": Key("str", REQUIRED, rule("unique; a file name: letters, digits, '_', '-', '.'", lambda v: None if
                _NAME.fullmatch(v) else "must be a file name (letters, digits, '_', '-', '.'; it names "
                "forces_<name>.csv)"), doc="name of the body: the force file forces_<name>.csv and /bodies/<name> "
                "in particles.h5"),
    "shape": Key("choice", REQUIRED, choices=BODY_SHAPES, doc="box (min, max) or cylinder (centre, radius; a circle "
                 "in 2D, a vertical cylinder along z in 3D, with length)"),
    "min": Key("vector", None, unit="m", default_doc="required (box)", doc="box: lower corner of the outline at t = 0"),
    "max": Key("vector", None, unit="m", default_doc="required (box)",
               doc="box: upper corner of the outline; larger than min by at least particles.spacing"),
    "centre": Key("vector", None, unit="m", default_doc="required (cylinder)",
                  doc="cylinder: centre at t = 0 (in 3D the middle of its vertical axis)"),
    "radius": Key("float", None, positive, unit="m", default_doc="required (cylinder)",
                  doc="cylinder: radius; at least 2 particles.spacing"),
    "length": Key("float", None, positive, unit="m", default_doc="required (cylinder in 3D)",
                  doc="cylinder in 3D: its length along z (a vertical pile); at least particles.spacing; "
                      "not used in 2D"),
    "wall_rows": Key("int", None, at_least_one, default_doc="pressure_rows + floor(re_number_density)",
                     doc="rows of wall particles inside the outline (pressure rows plus dummy rows); at least "
                         "pressure_rows + floor(re_number_density)"),
    "pressure_rows": Key("int", 1, at_least_one, doc="rows next to the fluid in the pressure equation; <= wall_rows"),
    "motion": Key("choice", "fixed", choices=BODY_MOTIONS, doc="fixed, or prescribed: the velocity of the table, "
                  "linearly interpolated; the position its exact integral"),
    "motion_time": Key("floats", None, unit="s", default_doc="required (prescribed)",
                       doc="times of the velocity table, increasing; must cover [0, time.end_time]"),
    "motion_velocity": Key("vectors", None, unit="m/s", default_doc="required (prescribed)",
                           doc="velocity [vx, vy] at each motion_time"),
}
BODY_SHAPE_KEYS = {"box": ("min", "max"), "cylinder": ("centre", "radius", "length")}
# [[probe]]: points sampled every step into probes.csv (mps_cli/probes.py)
PROBE_KINDS = ("height", "pressure")
PROBE_HEIGHT_RADIUS = 2.0  # l0: the default column radius of a height probe
PROBE_PRESSURE_RADIUS = 1.5  # l0: the default neighbourhood radius of a pressure probe (probes.py says why)
PROBE_KEYS = {
    "name": Key("str", REQUIRED, rule("unique; letters, digits, '_', '-', '.'", lambda v: None if _NAME.fullmatch(v)
                else "must be letters, digits, '_', '-', '.' (it names a column of probes.csv)"),
                doc="name of the probe: its column in probes.csv"),
    "kind": Key("choice", REQUIRED, choices=PROBE_KINDS,
                doc="height: depth of fluid above the point (m); pressure: pressure around the point (Pa)"),
    "position": Key("vector", REQUIRED, unit="m", doc="the point, inside the tank; for a height probe its vertical "
                    "coordinate is the base the depth is measured from"),
    "radius": Key("float", None, positive, unit="m",
                  default_doc="2 particles.spacing (height), 1.5 particles.spacing (pressure)",
                  doc="height: horizontal radius of the column; pressure: radius of the neighbourhood averaged"),
}
BODY_MOTION_KEYS = ("motion_time", "motion_velocity")


_non_negative_times = rule("each >= 0", lambda v: None if all(t >= 0 for t in v) else "times must be >= 0 s")
_window = rule("[d0, d1], 0 <= d0 < d1 <= |upstream_end - boundary_a|",
               lambda v: None if 0 <= v[0] < v[1] else "must be [d0, d1] with 0 <= d0 < d1 (m behind boundary A)")


# [postprocess]: what `mps postprocess` measures (mps_cli/postprocess/). Every key is optional; the lateral-spreading
# measures (lateral.py) need `material` and `boundary_a`, and the keys after boundary_a are only used with it.
POSTPROCESS_KEYS = {
    "times": Key("floats", None, _non_negative_times, unit="s", default_doc="four evenly spaced snapshots",
                 doc="snapshot times of the displacement curves, profiles and pictures; times past the end of the "
                     "run are skipped with a warning"),
    "material": Key("str", None, doc="the material whose surface, front and speeds are measured (a "
                                     "[materials.<name>] table); default all fluid particles",
                    default_doc="all fluid"),
    "flow_direction": Key("sign", None, doc="direction of the flow along x: -1 towards -x (boundary B), +1 towards +x",
                          default_doc="-1 with boundary_a, else +1"),
    "rest_window": Key("float", None, positive, unit="s", default_doc="1.0",
                       doc="window of the mean velocity |x(t) - x(t - W)| / W of the material's particles"),
    "boundary_a": Key("float", None, unit="m", doc="x of boundary A (the removed partition); turns on the "
                                                    "lateral-spreading measures; must lie in the tank"),
    "upstream_end": Key("float", None, unit="m", default_doc="the tank wall behind the sand",
                        doc="x of the upstream end of the sand (the distance axis of the displacement curves); "
                            "inside the tank, upstream of boundary_a"),
    "a_window": Key("floats", None, _window, length=2, unit="m", default_doc="[0.0, 0.03]",
                    doc="[d0, d1] behind A of the initial top-row sand particles whose median displacement is the "
                        "displacement at A (the particle nearest A when none lies in it)"),
    "near_a_window": Key("floats", None, _window, length=2, unit="m", default_doc="[0.03, 0.1]",
                         doc="[d0, d1] behind A of the initial top-row sand particles whose median displacement is the "
                             "displacement near A, the figure at A off the sand's top corner"),
    "profile_bin": Key("float", None, positive, unit="m", default_doc="0.02",
                       doc="width of the bins of the surface profile (the slope is fitted to it); at least 2 l0 "
                           "is used"),
    "slope_window": Key("floats", None, _window, length=2, unit="m", default_doc="[0.0, 0.3]",
                        doc="[d0, d1] behind A over which the surface slope is fitted"),
    "plateau_window": Key("floats", None, _window, length=2, unit="m",
                          default_doc="[0.4, extent - 0.2], extent = |upstream_end - boundary_a|",
                          doc="[d0, d1] behind A over which the far-field (plateau) displacement is averaged"),
}
LATERAL_ONLY = ("upstream_end", "a_window", "near_a_window", "profile_bin", "slope_window", "plateau_window")  # only used with postprocess.boundary_a
DEFAULT_REST_WINDOW = 1.0  # s, postprocess.rest_window

# [reference]: published values the post-processing compares with. Closed like every other table (a misspelt key
# would silently drop a reference curve); `source` strings may carry the citation and are never read.
REFERENCE_KEYS = {
    "source": Key("str", None, doc="citation of the values (not read)"),
    "column_width": Key("float", None, positive, unit="m",
                        doc="dam-break column width L: front and height made dimensionless (Z = x/L, T = t sqrt(2g/L))"),
    "experiment": Key("table", None, doc="[reference.experiment], the experiment's final state (EXPERIMENT_KEYS)"),
    "paper_mps": Key("table", None, doc="[reference.paper_mps], the reference simulation's values (PAPER_MPS_KEYS)"),
}
EXPERIMENT_KEYS = {
    "source": Key("str", None, doc="citation (not read)"),
    "displacement_at_boundary_a": Key("float", None, unit="m", doc="final surface displacement at boundary A"),
    "displacement_far_field": Key("float", None, unit="m", doc="final far-field (plateau) displacement"),
    "slope_length": Key("float", None, positive, unit="m", doc="length behind A over which the displacement drops "
                                                               "from its value at A to the far field"),
    "residual_slope_deg": Key("float", None, lambda v: None if -90.0 < v < 90.0 else "must lie in (-90, 90) degrees",
                              unit="deg", doc="final surface slope behind A"),
}
# [reference.paper_mps]: each quantity is a number, a list aligned with `times`, or one value at time T as
# `<quantity>_at_<T>s` (e.g. slope_deg_at_1s); quantities of mps_cli/postprocess/lateral.py (QUANTITIES)
PAPER_MPS_QUANTITIES = {"displacement_at_boundary_a": "m", "displacement_far_field": "m", "slope_deg": "deg"}
PAPER_MPS_KEYS = {
    "source": Key("str", None, doc="citation (not read)"),
    "times": Key("floats", None, _non_negative_times, unit="s", doc="times of the list-valued quantities"),
    **{q: Key("float", None, unit=u, doc=f"{q.replace('_', ' ')}: a number, a list of one value per `times`, or "
                                          f"{q}_at_<T>s = value (one time T in s)")
       for q, u in PAPER_MPS_QUANTITIES.items()},
}
_AT_TIME = re.compile(r"(?P<q>[a-z_]+?)_at_(?P<t>[0-9]+(?:\.[0-9]*)?)s")

SCHEMA_TABLES = ("postprocess", "reference")
TOP_LEVEL = tuple(SCHEMA) + ("materials", "fluid", "body", "probe") + SCHEMA_TABLES


# --------------------------------------------------------------------------
# Parsing
# --------------------------------------------------------------------------
class _Ctx:
    def __init__(self, source: str):
        self.source = source

    def fail(self, path: str, msg: str):
        raise CaseError(f"{self.source}: {path}: {msg}")


def _suggest(name: str, valid) -> str:
    close = difflib.get_close_matches(name, list(valid), n=1, cutoff=0.6)
    hint = f" (did you mean '{close[0]}'?)" if close else ""
    return f"unknown key{hint}; valid keys: {', '.join(sorted(valid))}"


def _coerce(ctx: _Ctx, path: str, key: Key, value, dim: int):
    k = key.kind
    if k == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            ctx.fail(path, f"expected a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            ctx.fail(path, f"must be finite, got {value!r}")
    elif k == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            ctx.fail(path, f"expected an integer, got {value!r}")
    elif k == "bool":
        if not isinstance(value, bool):
            ctx.fail(path, f"expected true or false, got {value!r}")
    elif k == "str":
        if not isinstance(value, str) or not value:
            ctx.fail(path, f"expected a non-empty string, got {value!r}")
    elif k == "floats":
        n = key.length
        if (
            not isinstance(value, list)
            or (len(value) != n if n is not None else not value)
            or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in value)
        ):
            ctx.fail(path, f"expected a list of {n if n is not None else 'one or more'} numbers, got {value!r}")
        value = [float(x) for x in value]
        if not all(math.isfinite(x) for x in value):
            ctx.fail(path, f"must be finite, got {value!r}")
    elif k == "sign":
        if isinstance(value, bool) or not isinstance(value, (int, float)) or value not in (1, -1):
            ctx.fail(path, f"expected +1 or -1, got {value!r}")
        value = int(value)
    elif k == "choice":
        if isinstance(value, (list, dict)) or value not in key.choices:
            ctx.fail(path, f"got {value!r}; allowed: {', '.join(key.choices)}")
    elif k == "vectors":
        if not isinstance(value, list) or not value:
            ctx.fail(path, f"expected a list of vectors of {dim} numbers, got {value!r}")
        value = tuple(_coerce(ctx, f"{path}[{i}]", Key("vector"), v, dim) for i, v in enumerate(value))
    elif k == "vector":
        if (
            not isinstance(value, list)
            or len(value) != dim
            or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in value)
        ):
            ctx.fail(path, f"expected a list of {dim} numbers (the case dimension), got {value!r}")
        value = tuple(float(x) for x in value)
        if not all(math.isfinite(x) for x in value):
            ctx.fail(path, f"must be finite, got {value!r}")
    if key.check is not None and value is not None:
        msg = key.check(value)
        if msg:
            ctx.fail(path, f"{msg}, got {value!r}")
    return value


def _table(ctx: _Ctx, path: str, raw, keys: dict[str, Key], dim: int) -> dict:
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        ctx.fail(path, "expected a table")
    for name in raw:
        if name not in keys:
            ctx.fail(f"{path}.{name}", _suggest(name, keys))
    out = {}
    for name, key in keys.items():
        if name in raw:
            out[name] = _coerce(ctx, f"{path}.{name}", key, raw[name], dim)
        elif key.default is REQUIRED:
            ctx.fail(f"{path}.{name}", "missing required key")
        else:
            out[name] = key.default
    return out


def parse_case(raw: dict, source: str = "<case>") -> Case:
    """Validate a raw TOML dictionary and build the frozen :class:`Case`."""
    ctx = _Ctx(source)
    for name in raw:
        if name not in TOP_LEVEL:
            ctx.fail(name, _suggest(name, TOP_LEVEL))
    if "case" not in raw:
        ctx.fail("case", "missing required table [case]")
    dim = _table(ctx, "case", raw["case"], SCHEMA["case"], 2)["dimension"]
    t = {name: _table(ctx, name, raw.get(name), keys, dim) for name, keys in SCHEMA.items()}

    # materials
    mats_raw = raw.get("materials")
    if not isinstance(mats_raw, dict) or not mats_raw:
        ctx.fail("materials", "at least one [materials.<name>] table is required")
    materials = []
    for mname, mraw in mats_raw.items():
        m = _table(ctx, f"materials.{mname}", mraw, MATERIAL_KEYS, dim)
        rheology = _rheology(ctx, f"materials.{mname}", m["rheology"], m["density"], m["kinematic_viscosity"], dim)
        materials.append(Material(mname, m["density"], m["kinematic_viscosity"], rheology))
    names = [m.name for m in materials]

    # fluid blocks
    blocks_raw = raw.get("fluid")
    if not isinstance(blocks_raw, list) or not blocks_raw:
        ctx.fail("fluid", "at least one [[fluid]] block is required")
    blocks = []
    for i, braw in enumerate(blocks_raw):
        b = _table(ctx, f"fluid[{i}]", braw, BLOCK_KEYS, dim)
        if b["material"] not in names:
            ctx.fail(f"fluid[{i}].material", f"material {b['material']!r} is not defined; defined: {', '.join(names)}")
        if any(hi <= lo for lo, hi in zip(b["min"], b["max"])):
            ctx.fail(f"fluid[{i}].max", "must be larger than min in every direction")
        blocks.append(FluidBlock(b["material"], b["min"], b["max"]))

    tk = t["tank"]
    if any(hi <= lo for lo, hi in zip(tk["min"], tk["max"])):
        ctx.fail("tank.max", "must be larger than tank.min in every direction")
    _check_geometry(ctx, blocks, tk["min"], tk["max"], t["particles"]["spacing"])
    if tk["pressure_rows"] > tk["wall_rows"]:
        ctx.fail("tank.pressure_rows", f"must be <= tank.wall_rows ({tk['wall_rows']})")
    tank = Tank(tk["min"], tk["max"], tk["wall_rows"], tk["pressure_rows"], tk["open_top"])

    materials = [_resolve_water_level(ctx, m, blocks, dim) for m in materials]

    sv = dict(t["solver"])
    if sv["relaxation"] is None:  # coupled: its continuity row is the mixed source's (coupled.py)
        sv["relaxation"] = DEFAULT_RELAXATION["mixed" if sv["viscous_pressure"] == "coupled" else sv["pressure_source"]]
    yielding = [m.name for m in materials if m.rheology.yields or m.rheology.elastoplastic]
    plastic = [m.name for m in materials if m.rheology.elastoplastic]
    if plastic and sv["viscosity_average"] != "harmonic":
        ctx.fail("solver.viscosity_average", f"the elastoplastic material {plastic[0]!r} needs \"harmonic\" (its "
                 "elastic increment takes the central pair form of viscous.py)")
    if sv["viscosity_scheme"] is None:
        sv["viscosity_scheme"] = "implicit" if yielding else "explicit"
    elif yielding and sv["viscosity_scheme"] == "explicit":
        ctx.fail("solver.viscosity_scheme", f"\"explicit\" cannot carry the effective viscosity of the yield-stress "
                 f"material {yielding[0]!r} (far beyond the explicit limit); allowed with a yield stress: \"implicit\"")
    if sv["viscous_pressure"] == "coupled":
        if sv["viscosity_scheme"] != "implicit":
            ctx.fail("solver.viscous_pressure", "\"coupled\" needs solver.viscosity_scheme = \"implicit\"")
        if sv["viscosity_average"] == "particle":
            ctx.fail("solver.viscous_pressure", "\"coupled\" needs solver.viscosity_average = \"harmonic\" or "
                     "\"arithmetic\"")
        if raw.get("body"):
            ctx.fail("solver.viscous_pressure", "\"coupled\" does not support [[body]] yet; allowed with bodies: "
                     "\"previous\", \"incremental\", \"none\"")
    if sv["re_laplacian"] < sv["re_number_density"]:
        ctx.fail("solver.re_laplacian", "must be >= solver.re_number_density")
    # the dummy rows must complete the number density of the pressure rows
    need = required_wall_rows(tank.pressure_rows, sv["re_number_density"])
    if tank.wall_rows < need:
        ctx.fail(
            "tank.wall_rows",
            f"{tank.wall_rows} rows are too few: with {tank.pressure_rows} pressure row(s) and "
            f"re_number_density = {sv['re_number_density']} l0, at least {need} rows are needed",
        )

    tm = t["time"]
    if tm["output_interval"] < tm["step"]:
        ctx.fail("time.output_interval", f"must be >= time.step ({tm['step']} s)")

    warnings: list[str] = []
    for m in materials:  # an elasto-plastic K0 state outside the yield starts the deposit at failure
        r = m.rheology
        if r.elastoplastic and r.initial_stress == "k0" and r.cohesion == 0.0:
            nu_yield = _poisson_at_yield(math.sin(math.radians(r.friction_angle)), dim)
            if r.poisson_ratio < nu_yield:  # K0 = nu / (1 - nu) grows with nu, the K0 state's sqrt(J2) / p' falls
                warnings.append(f"materials.{m.name}.rheology.poisson_ratio: K0 = nu / (1 - nu) = "
                                f"{r.poisson_ratio / (1.0 - r.poisson_ratio):.3g} lies outside the yield of "
                                f"friction_angle = {r.friction_angle:g} deg (nu >= {nu_yield:.3g} keeps it inside); "
                                "the initial state is returned to the yield surface: the deposit starts at failure")
    bodies = _bodies(ctx, raw.get("body"), dim, t["particles"]["spacing"], tank, blocks, sv["re_number_density"],
                     tm["end_time"], warnings)
    probes = _probes(ctx, raw.get("probe"), dim, t["particles"]["spacing"], tank)
    postprocess = _postprocess(ctx, raw.get("postprocess"), names, tank, tm["end_time"], dim, warnings)
    reference = _reference(ctx, raw.get("reference"), dim)

    return Case(
        name=t["case"]["name"],
        dimension=dim,
        description=t["case"]["description"],
        spacing=t["particles"]["spacing"],
        gravity=t["physics"]["gravity"],
        materials=tuple(materials),
        blocks=tuple(blocks),
        tank=tank,
        time=TimeConfig(**tm),
        solver=SolverConfig(**sv),
        output=OutputConfig(**t["output"]),
        bodies=bodies,
        probes=probes,
        reference=reference,
        postprocess=postprocess,
        source=source,
        warnings=tuple(warnings),
    )


def _given(ctx: _Ctx, path: str, raw, keys: dict[str, Key], dim: int) -> dict:
    """A table of optional keys: the keys given, each checked against `keys` (unknown keys refused)."""
    if not isinstance(raw, dict):
        ctx.fail(path, "expected a table")
    for name in raw:
        if name not in keys:
            ctx.fail(f"{path}.{name}", _suggest(name, keys))
    return {name: _coerce(ctx, f"{path}.{name}", keys[name], raw[name], dim) for name in keys if name in raw}


def flow_direction(postprocess: dict) -> int:
    """postprocess.flow_direction, or its default: -1 with boundary_a (the sand flows towards boundary B), else +1."""
    return int(postprocess.get("flow_direction", -1 if "boundary_a" in postprocess else 1))


def _postprocess(ctx: _Ctx, raw, names: list[str], tank: Tank, end_time: float, dim: int, warnings: list) -> dict:
    """``[postprocess]`` (POSTPROCESS_KEYS): types, names that must exist, positions in the tank, windows behind A
    within the sand's extent; times past time.end_time are a warning."""
    if raw is None:
        return {}
    pp = _given(ctx, "postprocess", raw, POSTPROCESS_KEYS, dim)
    if "material" in pp and pp["material"] not in names:
        ctx.fail("postprocess.material", f"material {pp['material']!r} is not defined; defined: {', '.join(names)}")
    late = [t for t in pp.get("times", ()) if t > end_time * (1 + 1e-9)]
    if late:
        warnings.append(f"{ctx.source}: postprocess.times: {', '.join(f'{t:g}' for t in late)} s lie past "
                        f"time.end_time = {end_time:g} s; mps postprocess will skip them")
    if pp.get("rest_window", 0.0) >= end_time:
        warnings.append(f"{ctx.source}: postprocess.rest_window: {pp['rest_window']:g} s is not shorter than "
                        f"time.end_time = {end_time:g} s; the mean velocity over it will be empty")
    lo, hi = tank.min[0], tank.max[0]
    eps = 1e-9 * max(1.0, hi - lo)
    if "boundary_a" not in pp:
        for k in LATERAL_ONLY:
            if k in pp:
                ctx.fail(f"postprocess.{k}", "only used with postprocess.boundary_a (the lateral-spreading measures)")
        return pp
    xa = pp["boundary_a"]
    if "material" not in pp:
        ctx.fail("postprocess.boundary_a", "needs postprocess.material (the material whose surface is measured)")
    if not lo - eps <= xa <= hi + eps:
        ctx.fail("postprocess.boundary_a", f"{xa:g} m lies outside the tank; allowed: {lo:g} .. {hi:g} m (tank.min, tank.max)")
    fd = flow_direction(pp)
    up = pp.get("upstream_end", hi if fd < 0 else lo)
    if not lo - eps <= up <= hi + eps:
        ctx.fail("postprocess.upstream_end", f"{up:g} m lies outside the tank; allowed: {lo:g} .. {hi:g} m")
    if (up - xa) * fd >= 0:
        side = "above" if fd < 0 else "below"
        ctx.fail("postprocess.upstream_end", f"{up:g} m is not upstream of boundary_a = {xa:g} m for flow_direction = "
                 f"{fd:+d}; allowed: {side} {xa:g} m")
    extent = abs(up - xa)
    for k in ("a_window", "near_a_window", "slope_window", "plateau_window"):
        if k in pp and pp[k][1] > extent + eps:
            ctx.fail(f"postprocess.{k}", f"{_fmt_vec(pp[k])} m reaches past the upstream end; allowed: within "
                     f"0 .. {extent:g} m behind A (|upstream_end - boundary_a|)")
    return pp


def _reference(ctx: _Ctx, raw, dim: int) -> dict:
    """``[reference]`` (REFERENCE_KEYS, EXPERIMENT_KEYS, PAPER_MPS_KEYS): the published values post-processing reads."""
    if raw is None:
        return {}
    ref = _given(ctx, "reference", raw, REFERENCE_KEYS, dim)
    if "experiment" in raw:
        ref["experiment"] = _given(ctx, "reference.experiment", raw["experiment"], EXPERIMENT_KEYS, dim)
    if "paper_mps" in raw:
        ref["paper_mps"] = _paper_mps(ctx, raw["paper_mps"], dim)
    return ref


def _paper_mps(ctx: _Ctx, raw, dim: int) -> dict:
    path = "reference.paper_mps"
    if not isinstance(raw, dict):
        ctx.fail(path, "expected a table")
    out: dict[str, Any] = {}
    for name in raw:  # unknown keys first: a misspelt `times` must be named as such
        m = _AT_TIME.fullmatch(name)
        if name not in PAPER_MPS_KEYS and not (m and m.group("q") in PAPER_MPS_QUANTITIES):
            valid = list(PAPER_MPS_KEYS) + [f"{q}_at_<T>s" for q in PAPER_MPS_QUANTITIES]
            close = difflib.get_close_matches(name, list(PAPER_MPS_KEYS) + [f"{q}_at_1s" for q in PAPER_MPS_QUANTITIES],
                                              n=1, cutoff=0.6)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            ctx.fail(f"{path}.{name}", f"unknown key{hint}; valid keys: {', '.join(valid)}")
    if "times" in raw:
        out["times"] = _coerce(ctx, f"{path}.times", PAPER_MPS_KEYS["times"], raw["times"], dim)
    for name, value in raw.items():
        p = f"{path}.{name}"
        if name == "times":
            continue
        if name == "source":
            out[name] = _coerce(ctx, p, PAPER_MPS_KEYS["source"], value, dim)
            continue
        if name in PAPER_MPS_QUANTITIES and isinstance(value, list):
            if "times" not in out:
                ctx.fail(p, "a list needs reference.paper_mps.times (one value per time)")
            n = len(out["times"])
            value = _coerce(ctx, p, Key("floats", length=n), value, dim)
        else:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                ctx.fail(p, f"expected a number{' or a list of numbers' if name in PAPER_MPS_QUANTITIES else ''}, "
                         f"got {value!r}")
            value = _coerce(ctx, p, Key("float"), value, dim)
        out[name] = value
    return out


def _rheology(ctx: _Ctx, path: str, raw, density: float, kinematic_viscosity: float, dim: int) -> Rheology:
    """The ``[<path>.rheology]`` table; a key of one model (MODEL_KEYS) is refused for every other model."""
    if raw is None:
        return Rheology()
    r = _table(ctx, f"{path}.rheology", raw, RHEOLOGY_KEYS, dim)
    model = r["model"]
    for k in raw:
        if k != "model" and k not in MODEL_KEYS[model]:
            users = " or ".join(f"model = \"{o}\"" for o, keys in MODEL_KEYS.items() if k in keys)
            ctx.fail(f"{path}.rheology.{k}", f"only used with {users} (model is {model!r})")
    if model == "newtonian":
        return Rheology(model=model)
    if model == "bingham":
        if r["yield_stress"] is None:
            ctx.fail(f"{path}.rheology.yield_stress", "missing required key (model = \"bingham\" needs tau_y >= 0, Pa)")
        nu_p = kinematic_viscosity if r["plastic_viscosity"] is None else r["plastic_viscosity"]
        if r["max_viscosity"] < nu_p:
            ctx.fail(f"{path}.rheology.max_viscosity", f"must be >= the plastic viscosity {nu_p:g} m^2/s, "
                     f"got {r['max_viscosity']!r}")
        return Rheology(model=model, yield_stress=r["yield_stress"], plastic_viscosity=nu_p,
                        regularization=r["regularization"], max_viscosity=r["max_viscosity"])
    if model == "granular":
        return _granular(ctx, path, raw, r, density, kinematic_viscosity)
    if model == "elastoplastic":
        return _elastoplastic(ctx, path, raw, r, density)
    if r["consolidation_coefficient"] is None:
        ctx.fail(f"{path}.rheology.consolidation_coefficient",
                 "missing required key (model = \"liquefied\" needs c_v > 0, m^2/s)")
    if density <= PORE_WATER_DENSITY:
        ctx.fail(f"{path}.density", f"{density:g} kg/m^3: model = \"liquefied\" needs the saturated density above the "
                 f"pore water's {PORE_WATER_DENSITY:g} kg/m^3 (effective stress (rho_sat - rho_w) g z)")
    phi = r["friction_angle"]
    if phi is None:
        for k in ("regularization", "max_viscosity", "critical_shear_strain", "effective_stress", "water_level",
                  "solidification"):
            if k in raw:
                ctx.fail(f"{path}.rheology.{k}", "only used with a friction_angle (the yield stress of the liquefied model)")
        return Rheology(**{k: r[k] for k in ("model",) + LIQUEFIED_ONLY})
    if r["max_viscosity"] < kinematic_viscosity:
        ctx.fail(f"{path}.rheology.max_viscosity", f"must be >= the material's kinematic_viscosity "
                 f"{kinematic_viscosity:g} m^2/s, got {r['max_viscosity']!r}")
    if r["water_level"] is not None and r["effective_stress"] != "pressure":
        ctx.fail(f"{path}.rheology.water_level", "only used with effective_stress = \"pressure\"")
    if r["critical_shear_strain"] is None:
        if "solidification" in raw:
            ctx.fail(f"{path}.rheology.solidification", "only used with a critical_shear_strain")
        r = {**r, "solidification": None}  # set (default "rigid") only with a critical strain
    return Rheology(**{k: r[k] for k in ("model",) + LIQUEFIED_ONLY + LIQUEFIED_YIELD})


def _granular(ctx: _Ctx, path: str, raw, r: dict, density: float, kinematic_viscosity: float) -> Rheology:
    """The checked ``model = "granular"`` rheology (docs/rheology.md#granular-sand)."""
    p = f"{path}.rheology"
    for k, why in (("friction_angle", "mu_s = tan(phi_s), degrees"), ("limit_friction_angle", "mu_2, degrees"),
                   ("reference_number", "I0 or J0 > 0")):
        if r[k] is None:
            ctx.fail(f"{p}.{k}", f"missing required key (model = \"granular\" needs {why})")
    if r["limit_friction_angle"] <= r["friction_angle"]:
        ctx.fail(f"{p}.limit_friction_angle", f"must be > friction_angle ({r['friction_angle']:g} deg), "
                 f"got {r['limit_friction_angle']!r}")
    inertial = r["flow_number"] == "inertial"
    for k in ("grain_diameter", "grain_density"):
        if inertial and r[k] is None:
            ctx.fail(f"{p}.{k}", "missing required key (flow_number = \"inertial\" needs it)")
        if not inertial and k in raw:
            ctx.fail(f"{p}.{k}", "only used with flow_number = \"inertial\"")
    if inertial and "fluid_viscosity" in raw:
        ctx.fail(f"{p}.fluid_viscosity", "only used with flow_number = \"viscous\"")
    wet = r["pore_fluid"] == "water"
    if wet:
        _check_pore_water(ctx, path, r, density)
        if r["dilatancy"] > 0 and r["constrained_modulus"] is None:
            ctx.fail(f"{p}.constrained_modulus", "missing required key (dilatancy > 0 with pore water needs "
                     "E_oed > 0, Pa)")
    else:
        for k in GRANULAR_WET_ONLY:
            if k in raw:
                ctx.fail(f"{p}.{k}", "only used with pore_fluid = \"water\"")
    if r["max_viscosity"] < kinematic_viscosity:
        ctx.fail(f"{p}.max_viscosity", f"must be >= the material's kinematic_viscosity {kinematic_viscosity:g} "
                 f"m^2/s, got {r['max_viscosity']!r}")
    if r["effective_pressure"] == "overburden" and "water_level" in raw:
        ctx.fail(f"{p}.water_level", "only used with effective_pressure = \"pressure\" (the overburden needs no "
                 "water level)")
    keys = dict(r)
    if keys["volume_fraction"] is None:
        keys["volume_fraction"] = keys["critical_volume_fraction"]
    if not wet:
        keys["consolidation_coefficient"] = None
    if inertial:
        keys["fluid_viscosity"] = None
    # effective_stress = "pressure" resolves the water level of the hydrostatic pore pressure (_resolve_water_level),
    # which p' from the overburden does not use
    from_pressure = wet and r["effective_pressure"] == "pressure"
    return Rheology(model="granular", effective_stress="pressure" if from_pressure else None,
                    **{k: keys[k] for k in GRANULAR_KEYS})


def _check_pore_water(ctx: _Ctx, path: str, r: dict, density: float) -> None:
    """Saturated (pore_fluid = "water") granular or elasto-plastic sand: c_v given, density above the water's."""
    if r["consolidation_coefficient"] is None:
        ctx.fail(f"{path}.rheology.consolidation_coefficient", "missing required key (pore_fluid = \"water\" needs "
                 "c_v > 0, m^2/s)")
    if density <= PORE_WATER_DENSITY:
        ctx.fail(f"{path}.density", f"{density:g} kg/m^3: pore_fluid = \"water\" needs the saturated density "
                 f"above the pore water's {PORE_WATER_DENSITY:g} kg/m^3")


def _poisson_at_yield(sin_phi: float, dim: int) -> float:
    """The Poisson ratio whose K0 = nu / (1 - nu) state is on the cohesionless yield sqrt(J2) = sin(phi) p': the
    K0 state's sqrt(J2) / p' is (1 - K0) / (1 + K0) in 2D (s_zz = 0) and sqrt(3) (1 - K0) / (1 + 2 K0) in 3D."""
    r3 = math.sqrt(3.0)
    k0 = (1.0 - sin_phi) / (1.0 + sin_phi) if dim == 2 else (r3 - sin_phi) / (r3 + 2.0 * sin_phi)
    return k0 / (1.0 + k0)


def _elastoplastic(ctx: _Ctx, path: str, raw, r: dict, density: float) -> Rheology:
    """The checked ``model = "elastoplastic"`` rheology (rheology/elastoplastic.py, docs/rheology.md#elasto-plastic-sand)."""
    p = f"{path}.rheology"
    for k, why in (("shear_modulus", "G > 0, Pa"), ("friction_angle", "phi in [0, 90) degrees")):
        if r[k] is None:
            ctx.fail(f"{p}.{k}", f"missing required key (model = \"elastoplastic\" needs {why})")
    if r["dilatancy_angle"] > r["friction_angle"]:
        ctx.fail(f"{p}.dilatancy_angle", f"must be <= friction_angle ({r['friction_angle']:g} deg), got "
                 f"{r['dilatancy_angle']!r}")
    if r["friction_angle"] == 0.0 and r["cohesion"] == 0.0:
        ctx.fail(f"{p}.cohesion", "must be > 0 when friction_angle = 0 (the skeleton would have no strength)")
    wet = r["pore_fluid"] == "water"
    if wet:
        _check_pore_water(ctx, path, r, density)
    else:
        for k in ELASTOPLASTIC_WET_ONLY:
            if k in raw:
                ctx.fail(f"{p}.{k}", "only used with pore_fluid = \"water\"")
    keys = {k: None if not wet and k in ELASTOPLASTIC_WET_ONLY else r[k] for k in ELASTOPLASTIC_KEYS}
    # wet: p' = Pbar - the hydrostatic pore pressure below water_level - u_e; the level resolves like the
    # effective_stress = "pressure" of the other models (_resolve_water_level)
    return Rheology(model="elastoplastic", effective_stress="pressure" if wet else None, **keys)


def _resolve_water_level(ctx: _Ctx, m: "Material", blocks, dim: int) -> "Material":
    """effective_stress = "pressure" without a water_level: the top of the highest block of another material
    (the free water over the sand), else the top of the material's own blocks (saturated to its surface)."""
    r = m.rheology
    if r.effective_stress != "pressure" or r.water_level is not None:
        return m
    others = [b.max[dim - 1] for b in blocks if b.material != m.name]
    own = [b.max[dim - 1] for b in blocks if b.material == m.name]
    level = max(others) if others else max(own, default=None)
    if level is None:
        ctx.fail(f"materials.{m.name}.rheology.water_level", "missing and no fluid block to take it from (m)")
    return dataclasses.replace(m, rheology=dataclasses.replace(r, water_level=float(level)))


def _fmt_vec(v) -> str:
    return "[" + ", ".join(f"{x:g}" for x in v) + "]"


def _check_geometry(ctx: _Ctx, blocks, tmin, tmax, l0: float) -> None:
    """Every fluid block holds particles, lies inside the tank and overlaps no other block."""
    eps = 1e-6 * l0
    axes = "xyz"
    for i, b in enumerate(blocks):
        for d, (lo, hi) in enumerate(zip(b.min, b.max)):
            if round((hi - lo) / l0) < 1:
                ctx.fail(f"fluid[{i}].max", f"the block is {hi - lo:g} m thick in {axes[d]}, less than half "
                         f"particles.spacing = {l0:g} m, so it holds no particles")
        if any(lo < a - eps for lo, a in zip(b.min, tmin)):
            ctx.fail(f"fluid[{i}].min", f"{_fmt_vec(b.min)} lies outside the tank; allowed: >= tank.min = {_fmt_vec(tmin)}")
        if any(hi > a + eps for hi, a in zip(b.max, tmax)):
            ctx.fail(f"fluid[{i}].max", f"{_fmt_vec(b.max)} lies outside the tank; allowed: <= tank.max = {_fmt_vec(tmax)}")
        for j in range(i):
            o = blocks[j]
            lo = [max(x, y) for x, y in zip(b.min, o.min)]
            hi = [min(x, y) for x, y in zip(b.max, o.max)]
            if all(h - l > eps for l, h in zip(lo, hi)):
                ctx.fail(f"fluid[{i}]", f"overlaps fluid[{j}] in the box {_fmt_vec(lo)} .. {_fmt_vec(hi)}; "
                         "blocks must not overlap (they may touch)")


def _bodies(ctx: _Ctx, raw, dim: int, l0: float, tank: Tank, blocks, re_n: float, end_time: float,
            warnings: list) -> tuple[Body, ...]:
    """The ``[[body]]`` tables (BODY_KEYS): the keys of the body's shape and motion only, a unique name, at least one
    particle row (box) or 2 l0 (cylinder radius), enough wall rows, a motion table that covers [0, time.end_time];
    the body inside the tank over the whole motion, overlapping no other body at t = 0, and no fluid block lying
    wholly inside it (fluid particles inside a body's outline are not created: mps_cli/particles.py). An outline off
    the cell faces of the tank's l0 lattice is a warning."""
    eps = 1e-6 * l0
    out: list[Body] = []
    for i, braw in enumerate(_array_of_tables(ctx, "body", raw)):
        path = f"body[{i}]"
        b = _table(ctx, path, braw, BODY_KEYS, dim)
        shape = b["shape"]
        for other, keys in BODY_SHAPE_KEYS.items():
            for k in keys:
                if k == "length" and dim == 2:
                    if k in braw:
                        ctx.fail(f"{path}.{k}", "only used in 3D (a vertical cylinder); a 2D cylinder is a circle")
                    continue
                if other != shape and k in braw:
                    ctx.fail(f"{path}.{k}", f"only used with shape = \"{other}\" (shape is {shape!r})")
                if other == shape and b[k] is None:
                    ctx.fail(f"{path}.{k}", f"missing required key (shape = \"{shape}\" needs {' and '.join(keys)})")
        for j, o in enumerate(out):
            if o.name == b["name"]:
                ctx.fail(f"{path}.name", f"{b['name']!r} is already the name of body[{j}]; body names must be unique")
        if shape == "box":
            thin = [d for d in range(dim) if b["max"][d] - b["min"][d] < l0 - eps]
            if thin:
                ctx.fail(f"{path}.max", f"{_fmt_vec(b['max'])} m: the box is {b['max'][thin[0]] - b['min'][thin[0]]:g} m "
                         f"thick in {'xyz'[thin[0]]}; allowed: larger than min by at least particles.spacing = {l0:g} m")
        elif dim == 3 and b["length"] < l0 - eps:
            ctx.fail(f"{path}.length", f"{b['length']:g} m is below particles.spacing = {l0:g} m; allowed: >= {l0:g} m")
        elif b["radius"] < MIN_CYLINDER_RADIUS * l0 - eps:
            ctx.fail(f"{path}.radius", f"{b['radius']:g} m is below {MIN_CYLINDER_RADIUS:g} particles.spacing = "
                     f"{MIN_CYLINDER_RADIUS * l0:g} m; allowed: >= {MIN_CYLINDER_RADIUS * l0:g} m")
        need = required_wall_rows(b["pressure_rows"], re_n)
        rows = need if b["wall_rows"] is None else b["wall_rows"]
        if b["pressure_rows"] > rows:
            ctx.fail(f"{path}.pressure_rows", f"must be <= {path}.wall_rows ({rows})")
        if rows < need:
            ctx.fail(f"{path}.wall_rows", f"{rows} rows are too few: with {b['pressure_rows']} pressure row(s) and "
                     f"re_number_density = {re_n} l0, at least {need} rows are needed")
        motion = _body_motion(ctx, path, b, braw, end_time)
        body = Body(b["name"], shape, rows, b["pressure_rows"], b["motion"], b["min"], b["max"], b["centre"],
                    b["radius"], b["length"] if dim == 3 else None, *motion)
        _body_in_tank(ctx, path, body, tank, end_time, eps)
        for j, o in enumerate(out):
            if _outlines_overlap(body, o, eps):
                ctx.fail(path, f"overlaps body[{j}] ({o.name!r}) at t = 0; bodies must not overlap (they may touch)")
        if not _on_lattice(body, tank.min, l0) and any(_gap(blk, body) < re_n * l0 for blk in blocks):
            warnings.append(f"{ctx.source}: {path}: the outline is not on the cell faces of the l0 lattice from "
                            "tank.min (a cylinder: its centre not on a lattice node); its particles and the fluid's "
                            "may start closer than l0")
        out.append(body)
    for k, blk in enumerate(blocks):
        for j, body in enumerate(out):
            if _box_inside(blk.min, blk.max, body, eps):
                ctx.fail(f"fluid[{k}]", f"lies wholly inside body[{j}] ({body.name!r}), so it would hold no particles "
                         "(fluid inside a body's outline is not created)")
    return tuple(out)


def _array_of_tables(ctx: _Ctx, name: str, raw) -> list:
    """The tables of a [[name]] array, [] if absent; anything else than one or more tables is refused."""
    if raw is None:
        return []
    if not isinstance(raw, list) or not raw:
        ctx.fail(name, f"expected one or more [[{name}]] tables (an array of tables)")
    for i, t in enumerate(raw):
        if not isinstance(t, dict):
            ctx.fail(f"{name}[{i}]", f"expected a table (one [[{name}]] entry), got {type(t).__name__} {repr(t)[:60]}")
    return raw


def _probes(ctx: _Ctx, raw, dim: int, l0: float, tank: Tank) -> tuple[Probe, ...]:
    """The [[probe]] tables: names unique, points inside the tank (its walls' inner faces included)."""
    eps = 1e-6 * l0
    out: list[Probe] = []
    for i, praw in enumerate(_array_of_tables(ctx, "probe", raw)):
        path = f"probe[{i}]"
        p = _table(ctx, path, praw, PROBE_KEYS, dim)
        for j, o in enumerate(out):
            if o.name == p["name"]:
                ctx.fail(f"{path}.name", f"{p['name']!r} is already the name of probe[{j}]; probe names must be unique")
        if p["name"] == "t":
            ctx.fail(f"{path}.name", "'t' names the time column of probes.csv; allowed: any other name")
        outside = [d for d in range(dim) if not tank.min[d] - eps <= p["position"][d] <= tank.max[d] + eps]
        if outside:
            d = outside[0]
            ctx.fail(f"{path}.position", f"{_fmt_vec(p['position'])} m: {'xyz'[d]} = {p['position'][d]:g} m is outside "
                     f"the tank; allowed: {tank.min[d]:g} to {tank.max[d]:g} m")
        if p["radius"] is None:
            p["radius"] = (PROBE_HEIGHT_RADIUS if p["kind"] == "height" else PROBE_PRESSURE_RADIUS) * l0
        out.append(Probe(**p))
    return tuple(out)


def _body_motion(ctx: _Ctx, path: str, b: dict, braw: dict, end_time: float) -> tuple[tuple, tuple]:
    """(motion_time, motion_velocity) of a body: refused for a fixed one; for a prescribed one given, of equal
    length, at least two strictly increasing times that cover [0, end_time]."""
    if b["motion"] == "fixed":
        for k in BODY_MOTION_KEYS:
            if k in braw:
                ctx.fail(f"{path}.{k}", "only used with motion = \"prescribed\" (motion is 'fixed')")
        return (), ()
    for k in BODY_MOTION_KEYS:
        if b[k] is None:
            ctx.fail(f"{path}.{k}", "missing required key (motion = \"prescribed\" needs motion_time and "
                     "motion_velocity)")
    ts, vs = tuple(b["motion_time"]), tuple(tuple(v) for v in b["motion_velocity"])
    if len(vs) != len(ts):
        ctx.fail(f"{path}.motion_velocity", f"{len(vs)} velocities for {len(ts)} motion_time values; allowed: one "
                 "[vx, vy] per time")
    if len(ts) < 2:
        ctx.fail(f"{path}.motion_time", "needs at least two times (the table covers [0, time.end_time])")
    bad = [k for k in range(len(ts) - 1) if not ts[k + 1] > ts[k]]
    if bad:
        ctx.fail(f"{path}.motion_time", f"{ts[bad[0] + 1]:g} s follows {ts[bad[0]]:g} s; allowed: strictly "
                 "increasing times")
    if ts[0] > 0.0 or ts[-1] < end_time * (1 - 1e-12):
        ctx.fail(f"{path}.motion_time", f"[{ts[0]:g} .. {ts[-1]:g}] s does not cover [0, time.end_time = "
                 f"{end_time:g}] s; allowed: a first time <= 0 and a last time >= time.end_time")
    return ts, vs


def _body_in_tank(ctx: _Ctx, path: str, body: Body, tank: Tank, end_time: float, eps: float) -> None:
    """The outline lies inside [tank.min, tank.max] at t = 0 and at every extreme of its motion up to end_time
    (at the table's times and where a velocity component changes sign: the position is piecewise quadratic)."""
    times = [0.0, end_time]
    if body.motion == "prescribed":
        ts, vs = body.motion_time, body.motion_velocity
        times += [t for t in ts if 0.0 < t < end_time]
        for k in range(len(ts) - 1):
            for a, c in zip(vs[k], vs[k + 1]):
                if a * c < 0.0:
                    t = ts[k] + a / (a - c) * (ts[k + 1] - ts[k])
                    if 0.0 < t < end_time:
                        times.append(t)
    for t in sorted(times):
        lo, hi = body.bounds(body.displacement(t))
        for d in range(len(lo)):
            if lo[d] < tank.min[d] - eps or hi[d] > tank.max[d] + eps:
                what = ("min" if body.shape == "box" else "centre") if t == 0.0 else "motion_velocity"
                side = f"{lo[d]:g} < tank.min" if lo[d] < tank.min[d] - eps else f"{hi[d]:g} > tank.max"
                ctx.fail(f"{path}.{what}", f"the body {'lies' if t == 0.0 else 'moves'} outside the tank at "
                         f"t = {t:g} s ({'xyz'[d]} from {lo[d]:g} to {hi[d]:g} m, {side}); allowed: inside "
                         f"tank.min = {_fmt_vec(tank.min)} .. tank.max = {_fmt_vec(tank.max)} up to time.end_time")


def _outlines_overlap(a: Body, b: Body, eps: float) -> bool:
    """Do the interiors of two outlines intersect (at t = 0)? Touching is not overlapping."""
    if a.shape == "box" and b.shape == "box":
        return all(min(x1, y1) - max(x0, y0) > eps for x0, x1, y0, y1 in zip(a.min, a.max, b.min, b.max))
    if a.is_pile or b.is_pile:  # a vertical cylinder in 3D: its cross-section in x, y and its extent in z
        (alo, ahi), (blo, bhi) = a.bounds(), b.bounds()
        if min(ahi[2], bhi[2]) - max(alo[2], blo[2]) <= eps:
            return False
        return _outlines_overlap(a.cross_section(), b.cross_section(), eps)
    if a.shape == "cylinder" and b.shape == "cylinder":
        return math.dist(a.centre, b.centre) < a.radius + b.radius - eps
    box, circ = (a, b) if a.shape == "box" else (b, a)
    near = [min(max(c, lo), hi) for c, lo, hi in zip(circ.centre, box.min, box.max)]
    return math.dist(near, circ.centre) < circ.radius - eps


def _box_inside(lo, hi, body: Body, eps: float) -> bool:
    """Does the box [lo, hi] lie wholly inside the body's outline (at t = 0)?"""
    if body.shape == "box":
        return all(a >= b0 - eps and c <= b1 + eps for a, c, b0, b1 in zip(lo, hi, body.min, body.max))
    if body.is_pile:
        blo, bhi = body.bounds()
        if lo[2] < blo[2] - eps or hi[2] > bhi[2] + eps:
            return False
        return _box_inside(lo[:2], hi[:2], body.cross_section(), eps)
    far = [max(abs(a - x), abs(c - x)) for a, c, x in zip(lo, hi, body.centre)]
    return math.hypot(*far) <= body.radius + eps


def _gap(blk, body: Body) -> float:
    """Distance (m) between a fluid block and a body's outline at t = 0 (0 where they touch or overlap)."""
    if body.shape == "box":
        return math.sqrt(sum(max(0.0, b0 - c, a - b1) ** 2 for a, c, b0, b1 in zip(blk.min, blk.max, body.min, body.max)))
    if body.is_pile:
        blo, bhi = body.bounds()
        gz = max(0.0, blo[2] - blk.max[2], blk.min[2] - bhi[2])
        flat = dataclasses.replace(blk, min=tuple(blk.min[:2]), max=tuple(blk.max[:2]))
        return math.hypot(_gap(flat, body.cross_section()), gz)
    near = [min(max(x, a), c) for x, a, c in zip(body.centre, blk.min, blk.max)]
    return max(0.0, math.dist(near, body.centre) - body.radius)


def _on_lattice(body: Body, origin, l0: float) -> bool:
    """Does the outline lie on the cell faces of the l0 lattice from `origin` (a cylinder: its centre on a node)?"""
    if body.is_pile:  # the centre on a node in x, y and the ends on cell faces in z
        lo, hi = body.bounds()
        pairs = [(body.centre[0], origin[0]), (body.centre[1], origin[1]), (lo[2], origin[2]), (hi[2], origin[2])]
        return all(abs((x - o) / l0 - round((x - o) / l0)) < 1e-6 for x, o in pairs)
    pts = (body.min, body.max) if body.shape == "box" else (body.centre,)
    return all(abs((x - o) / l0 - round((x - o) / l0)) < 1e-6 for p in pts for x, o in zip(p, origin))


def required_wall_rows(pressure_rows: int, re_number_density: float) -> int:
    """Rows needed so the outermost pressure row sees a full lattice within re."""
    return pressure_rows + int(math.floor(re_number_density + 1e-9))


ARRAY_TABLES = {"fluid": "fluid block", "body": "body", "probe": "probe"}  # [[...]] tables an override addresses as name[i].key


def apply_overrides(raw: dict, overrides: list[str], source: str = "--set") -> dict:
    """Apply `dotted.key=value` overrides (value in TOML syntax, else a string)."""
    for item in overrides:
        if "=" not in item:
            raise CaseError(f"{source}: {item!r}: expected KEY=VALUE, e.g. time.end_time=0.5")
        path, text = item.split("=", 1)
        path = path.strip()
        try:
            value = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            value = text
        node = raw
        parts = path.split(".")
        for p in parts[:-1]:
            array = next((a for a in ARRAY_TABLES if p.startswith(f"{a}[") and p.endswith("]")), None)
            if array is not None:  # fluid[i], body[i]: an entry of an array of tables
                text_idx = p[len(array) + 1:-1]
                if not text_idx.isdigit():
                    raise CaseError(f"{source}: {path}: expected {array}[<index>] with an integer index, e.g. {array}[0]")
                idx = int(text_idx)
                node = node.setdefault(array, [])
                if not isinstance(node, list) or idx >= len(node):
                    raise CaseError(f"{source}: {path}: {ARRAY_TABLES[array]} {idx} does not exist")
                node = node[idx]
                if not isinstance(node, dict):
                    raise CaseError(f"{source}: {path}: {array}[{idx}] is not a table")
                continue
            nxt = node.setdefault(p, {})
            if not isinstance(nxt, dict):
                raise CaseError(f"{source}: {path}: {p} is not a table")
            node = nxt
        if not parts[-1]:
            raise CaseError(f"{source}: {item!r}: empty key; expected KEY=VALUE, e.g. time.end_time=0.5")
        node[parts[-1]] = value
    return raw


def load_raw(path: str | Path) -> dict:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise CaseError(f"{path}: cannot read case file ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise CaseError(f"{path}: not a UTF-8 text file (byte {exc.start}); a case file is TOML text") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CaseError(f"{path}: {_syntax_error(exc, text)}") from None


def _syntax_error(exc: tomllib.TOMLDecodeError, text: str) -> str:
    """'line L, column C: TOML syntax error: <what>' from tomllib's message."""
    msg = str(exc)
    m = re.search(r"\s*\(at line (\d+), column (\d+)\)\s*$", msg)
    if m:
        where, what = f"line {m.group(1)}, column {m.group(2)}", msg[: m.start()]
    elif msg.endswith("(at end of document)"):
        lines = text.splitlines() or [""]
        where, what = f"line {len(lines)}, column {len(lines[-1]) + 1} (end of file)", msg[: -len("(at end of document)")].strip()
    else:
        where, what = "", msg
    return f"{where}: TOML syntax error: {what}" if where else f"TOML syntax error: {what}"


def load_case(path: str | Path, overrides: list[str] | None = None) -> Case:
    raw = load_raw(path)
    if overrides:
        raw = apply_overrides(raw, overrides)
    return parse_case(raw, str(path))


def _material_dict(m: Material) -> dict:
    """A material as written to case.toml; the rheology table only when it is not the default (newtonian)."""
    d: dict[str, Any] = {"density": m.density, "kinematic_viscosity": m.kinematic_viscosity}
    if m.rheology != Rheology():
        r = m.rheology
        keys = [k for k in MODEL_KEYS[r.model] if getattr(r, k) is not None]
        if r.granular and not r.pore_pressure:  # dry grains: no pore-pressure keys (their defaults are refused)
            keys = [k for k in keys if k not in GRANULAR_WET_ONLY]
        d["rheology"] = {"model": r.model, **{k: getattr(r, k) for k in keys}}
    return d


def _body_dict(b: Body) -> dict:
    """A ``[[body]]`` table as written to case.toml: the keys of its shape and motion, every default written out."""
    d: dict[str, Any] = {"name": b.name, "shape": b.shape}
    for k in BODY_SHAPE_KEYS[b.shape]:
        v = getattr(b, k)
        if v is None:  # length: 3D only
            continue
        d[k] = float(v) if k in ("radius", "length") else [float(x) for x in v]
    d.update(wall_rows=b.wall_rows, pressure_rows=b.pressure_rows, motion=b.motion)
    if b.motion == "prescribed":
        d["motion_time"] = [float(t) for t in b.motion_time]
        d["motion_velocity"] = [[float(x) for x in v] for v in b.motion_velocity]
    return d


def case_to_dict(case: Case) -> dict:
    """The fully resolved case as a TOML-ready dictionary (every default written out)."""

    def vec(v):
        return [float(x) for x in v]

    d: dict[str, Any] = {
        "case": {"name": case.name, "dimension": case.dimension,
                 **({"description": case.description} if case.description else {})},  # "" would not read back
        "particles": {"spacing": case.spacing},
        "physics": {"gravity": vec(case.gravity)},
        "materials": {m.name: _material_dict(m) for m in case.materials},
        "fluid": [{"material": b.material, "min": vec(b.min), "max": vec(b.max)} for b in case.blocks],
        "tank": {
            "min": vec(case.tank.min),
            "max": vec(case.tank.max),
            "wall_rows": case.tank.wall_rows,
            "pressure_rows": case.tank.pressure_rows,
            "open_top": case.tank.open_top,
        },
        "time": dict(case.time.__dict__),
        "solver": dict(case.solver.__dict__),
        "output": dict(case.output.__dict__),
    }
    if case.bodies:
        d["body"] = [_body_dict(b) for b in case.bodies]
    if case.probes:
        d["probe"] = [{"name": p.name, "kind": p.kind, "position": list(p.position), "radius": p.radius}
                      for p in case.probes]
    if case.reference:
        d["reference"] = case.reference
    if case.postprocess:
        d["postprocess"] = case.postprocess
    return d
