"""TOML dictionary -> :class:`Case`: every table checked against keys.py, defaults filled in, and the
checks that span tables (materials, rheology models, postprocess windows)."""

from __future__ import annotations

import dataclasses
import difflib
import math
from typing import Any

from .geometry import _bodies, _check_geometry, _probes, required_wall_rows
from .keys import (
    _AT_TIME, BLOCK_KEYS, DEFAULT_RELAXATION, ELASTOPLASTIC_KEYS, ELASTOPLASTIC_WET_ONLY, EXPERIMENT_KEYS,
    GRANULAR_KEYS, GRANULAR_WET_ONLY, Key, LATERAL_ONLY, LIQUEFIED_ONLY, LIQUEFIED_YIELD, MATERIAL_KEYS, MODEL_KEYS,
    PAPER_MPS_KEYS, PAPER_MPS_QUANTITIES, PORE_WATER_DENSITY, POSTPROCESS_KEYS, REFERENCE_KEYS, RHEOLOGY_KEYS,
    SCHEMA, TOP_LEVEL,
)
from .model import Case, FluidBlock, Material, OutputConfig, Rheology, SolverConfig, Tank, TimeConfig
from .tables import _coerce, _Ctx, _fmt_vec, _given, _suggest, _table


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
