"""The frozen configuration a case file parses into: :class:`Case` and its parts (units SI: m, s, kg, Pa)."""

from __future__ import annotations

import bisect
import dataclasses
from dataclasses import dataclass, field


class CaseError(ValueError):
    """A problem with a case file; the message names the file and key path."""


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
    # yield-stress materials: the walls' viscosity in the viscous pairs, "neighbours" (rheology.wall_viscosity) or
    # "particle" (the fluid particle's own)
    wall_viscosity: str = "neighbours"
    neighbor_skin: float = 0.3  # x l0, margin of the neighbour lists (rebuilt when a particle moved half of it)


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
