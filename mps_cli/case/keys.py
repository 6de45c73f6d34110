"""The case format: every table's keys (:class:`Key`: kind, default, allowed values, unit, doc) and the
allowed choices. The parser (parse.py), the case reference (mps_cli/casedoc.py) and the JSON Schema
(mps_cli/schema.py) all read these tables, so they cannot disagree."""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Callable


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
        "neighbor_skin": Key("float", 0.3, in_range(0.0, 2.0), unit="l0",
                             doc="margin of the neighbour lists: they are rebuilt when a particle has moved half of "
                                 "it; a larger skin rebuilds less often and lengthens every neighbour loop"),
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
        "wall_viscosity": Key("choice", "neighbours", choices=("neighbours", "particle"),
                              doc="yield-stress and granular materials: the viscosity a wall particle pairs with in "
                                  "the viscous solve: the harmonic mean of its fluid neighbours' (a plug above a "
                                  "sheared layer is not glued to the wall through it) or the fluid particle's own, "
                                  "as for a Newtonian fluid (the plug caps a towed pile drags along; "
                                  "docs/validation/spheric-test6.md, \"A pile in a Bingham fluid\")"),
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
    "initial_stress": Key("choice", "k0", choices=("k0", "slope", "isotropic"),
                          doc="elastoplastic: the stress at t = 0, the geostatic K0 = nu / (1 - nu) state of a "
                              "deposit (the K0 procedure; on a tilted floor with the shear that gravity's "
                              "down-slope part calls for), slope (an infinite layer's least-mobilised state: "
                              "K = 1 + 2 tan^2 theta along the floor, sqrt(J2) / p' = sin theta; it holds every "
                              "theta below phi) or isotropic (s = 0)"),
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
