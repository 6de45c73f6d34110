"""Case files: TOML -> one validated, frozen :class:`Case`.

The case is parsed once. Every key is checked against the format in keys.py (unknown keys, wrong types and
non-physical values are errors naming the key path), defaults are filled in, and :func:`case_to_dict` writes the
fully resolved case back so a run can be repeated exactly. Units are SI throughout (m, s, kg, Pa).

The package, in the order a case passes through it:

- ``model.py``: the frozen :class:`Case` and its parts;
- ``keys.py``: the case format, every table's keys (read by the parser, the case reference and the JSON Schema);
- ``tables.py``: one table read against its keys;
- ``parse.py``: :func:`parse_case`, the checks across tables;
- ``geometry.py``: fluid blocks, bodies and probes checked against the tank;
- ``io.py``: :func:`load_case`, ``--set`` overrides, :func:`case_to_dict`.
"""

from .model import (
    CaseError, Rheology, Material, FluidBlock, Tank, Probe, Body, TimeConfig, SolverConfig, OutputConfig, Case,
)
from .keys import (
    REQUIRED, Key, rule, positive, non_negative, at_least_one, in_range, LINEAR_SOLVERS, COURANT_SPEEDS,
    PRESSURE_SOURCES, VISCOSITY_AVERAGES, DENSITY_AVERAGES, VISCOSITY_SCHEMES, VISCOUS_PRESSURES,
    DEFAULT_RELAXATION, SCHEMA, MATERIAL_KEYS, RHEOLOGY_MODELS, FLOW_NUMBERS, PORE_FLUIDS, PORE_PRESSURE_PROFILES,
    OVERBURDEN_RESPONSES, EFFECTIVE_STRESSES, EFFECTIVE_PRESSURES, SOLIDIFICATIONS, DEFAULT_REGULARIZATION,
    DEFAULT_MAX_VISCOSITY, RHEOLOGY_KEYS, LIQUEFIED_ONLY, BINGHAM_ONLY, LIQUEFIED_YIELD, GRANULAR_KEYS,
    GRANULAR_WET_ONLY, ELASTOPLASTIC_KEYS, ELASTOPLASTIC_WET_ONLY, MODEL_KEYS, PORE_WATER_DENSITY, BLOCK_KEYS,
    BODY_SHAPES, BODY_MOTIONS, MIN_CYLINDER_RADIUS, BODY_KEYS, BODY_SHAPE_KEYS, PROBE_KINDS, PROBE_HEIGHT_RADIUS,
    PROBE_PRESSURE_RADIUS, PROBE_KEYS, BODY_MOTION_KEYS, POSTPROCESS_KEYS, LATERAL_ONLY, DEFAULT_REST_WINDOW,
    REFERENCE_KEYS, EXPERIMENT_KEYS, PAPER_MPS_QUANTITIES, PAPER_MPS_KEYS, SCHEMA_TABLES, TOP_LEVEL,
)
from .geometry import (
    required_wall_rows,
)
from .parse import (
    parse_case, flow_direction,
)
from .io import (
    ARRAY_TABLES, apply_overrides, load_raw, load_case, case_to_dict,
)

__all__ = [
    "CaseError", "Rheology", "Material", "FluidBlock", "Tank", "Probe", "Body", "TimeConfig", "SolverConfig",
    "OutputConfig", "Case", "REQUIRED", "Key", "rule", "positive", "non_negative", "at_least_one", "in_range",
    "LINEAR_SOLVERS", "COURANT_SPEEDS", "PRESSURE_SOURCES", "VISCOSITY_AVERAGES", "DENSITY_AVERAGES",
    "VISCOSITY_SCHEMES", "VISCOUS_PRESSURES", "DEFAULT_RELAXATION", "SCHEMA", "MATERIAL_KEYS", "RHEOLOGY_MODELS",
    "FLOW_NUMBERS", "PORE_FLUIDS", "PORE_PRESSURE_PROFILES", "OVERBURDEN_RESPONSES", "EFFECTIVE_STRESSES",
    "EFFECTIVE_PRESSURES", "SOLIDIFICATIONS", "DEFAULT_REGULARIZATION", "DEFAULT_MAX_VISCOSITY", "RHEOLOGY_KEYS",
    "LIQUEFIED_ONLY", "BINGHAM_ONLY", "LIQUEFIED_YIELD", "GRANULAR_KEYS", "GRANULAR_WET_ONLY", "ELASTOPLASTIC_KEYS",
    "ELASTOPLASTIC_WET_ONLY", "MODEL_KEYS", "PORE_WATER_DENSITY", "BLOCK_KEYS", "BODY_SHAPES", "BODY_MOTIONS",
    "MIN_CYLINDER_RADIUS", "BODY_KEYS", "BODY_SHAPE_KEYS", "PROBE_KINDS", "PROBE_HEIGHT_RADIUS",
    "PROBE_PRESSURE_RADIUS", "PROBE_KEYS", "BODY_MOTION_KEYS", "POSTPROCESS_KEYS", "LATERAL_ONLY",
    "DEFAULT_REST_WINDOW", "REFERENCE_KEYS", "EXPERIMENT_KEYS", "PAPER_MPS_QUANTITIES", "PAPER_MPS_KEYS",
    "SCHEMA_TABLES", "TOP_LEVEL", "required_wall_rows", "parse_case", "flow_direction", "ARRAY_TABLES",
    "apply_overrides", "load_raw", "load_case", "case_to_dict",
]
