"""The case format as JSON Schema (draft 2020-12), generated from the key tables of :mod:`mps_cli.case`, the same
tables the parser checks against and docs/case-reference.md is generated from.

    mps schema > mps-case.schema.json

Editors that validate TOML against JSON Schema (VS Code's Even Better TOML / taplo, JetBrains IDEs) then flag a
misspelt key, a string where a number belongs, a value outside its range or a key of another sand model while the
case is typed, and complete key names with their descriptions. The parser stays the authority: a few checks need
the whole case (a block inside the tank, a window within the ground behind A, a vector's length equal to
`case.dimension`) and are only made by `mps run` / `mps info`.
"""

from __future__ import annotations

import json
import re

from . import case as c

SCHEMA_ID = "https://mps-cli.readthedocs.io/case.schema.json"
_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_CMP = re.compile(rf"^(>=|>|<=|<) ({_NUM})$")
_RANGE = re.compile(rf"^([\[(])({_NUM}), ({_NUM})([\])])$")


def _bounds(key: c.Key) -> dict:
    """Numeric bounds from the key's check ("> 0", ">= 1", "[0, 1]", "[0, 90)"); other checks stay the parser's."""
    allowed = getattr(key.check, "allowed", "") if key.check is not None else ""
    m = _CMP.match(allowed)
    if m:
        op, v = m.group(1), float(m.group(2))
        return {{">": "exclusiveMinimum", ">=": "minimum", "<": "exclusiveMaximum", "<=": "maximum"}[op]: v}
    m = _RANGE.match(allowed)
    if m:
        lo, hi = float(m.group(2)), float(m.group(3))
        return {("minimum" if m.group(1) == "[" else "exclusiveMinimum"): lo,
                ("maximum" if m.group(4) == "]" else "exclusiveMaximum"): hi}
    if key.kind == "int" and allowed == "2 or 3":
        return {"enum": [2, 3]}
    return {}


_VECTOR = {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 3,
           "description": "a list of `case.dimension` numbers"}


def _value(key: c.Key) -> dict:
    """The JSON Schema of one key's value (without its sub-table, which the caller fills in)."""
    k = key.kind
    if k == "float":
        s = {"type": "number", **_bounds(key)}
    elif k == "int":
        s = {"type": "integer", **_bounds(key)}
    elif k == "bool":
        s = {"type": "boolean"}
    elif k == "str":
        s = {"type": "string", "minLength": 1}
    elif k == "choice":
        s = {"type": "string", "enum": list(key.choices)}
    elif k == "sign":
        s = {"type": "integer", "enum": [1, -1]}
    elif k == "vector":
        s = dict(_VECTOR)
    elif k == "vectors":
        s = {"type": "array", "items": dict(_VECTOR), "minItems": 1}
    elif k == "floats":
        s = {"type": "array", "items": {"type": "number"}, "minItems": key.length or 1}
        if key.length:
            s["maxItems"] = key.length
    elif k == "table":
        s = {"type": "object"}
    else:  # a new kind in case/keys.py must be taught here
        raise ValueError(f"schema: unknown key kind {k!r}")
    doc = key.doc + (f" ({key.unit})" if key.unit else "")
    if doc:
        s["description"] = doc
    if key.default is not c.REQUIRED and key.default is not None and k not in ("table", "vector", "vectors"):
        s["default"] = list(key.default) if isinstance(key.default, tuple) else key.default
    return s


def _table(keys: dict, sub: dict | None = None, extra: dict | None = None) -> dict:
    """A closed table of `keys`; `sub` gives the schema of its "table" keys."""
    props = {}
    for name, key in keys.items():
        props[name] = {**_value(key), **(sub or {}).get(name, {})}
    out = {"type": "object", "properties": props, "additionalProperties": False}
    req = [n for n, k in keys.items() if k.default is c.REQUIRED]
    if req:
        out["required"] = req
    out.update(extra or {})
    return out


def _rheology() -> dict:
    """[materials.<name>.rheology]: every key, and for each model only its own keys (MODEL_KEYS)."""
    t = _table(c.RHEOLOGY_KEYS)
    t["allOf"] = [{"if": {"properties": {"model": {"const": m}}, "required": ["model"]},
                   "then": {"propertyNames": {"enum": ["model", *keys]}}}
                  for m, keys in c.MODEL_KEYS.items()]
    # without `model` the material is Newtonian, so no other key is allowed
    t["allOf"].append({"if": {"not": {"required": ["model"]}}, "then": {"propertyNames": {"enum": ["model"]}}})
    return t


def _paper_mps() -> dict:
    t = _table(c.PAPER_MPS_KEYS)
    t.pop("additionalProperties")
    one = {"anyOf": [{"type": "number"}, {"type": "array", "items": {"type": "number"}}]}
    for q in c.PAPER_MPS_QUANTITIES:
        t["properties"][q] = {**one, "description": t["properties"][q].get("description", "")}
    alt = "|".join(c.PAPER_MPS_QUANTITIES)
    t["patternProperties"] = {rf"^({alt})_at_[0-9]+(\.[0-9]*)?s$": {"type": "number"}}
    t["additionalProperties"] = False
    return t


def json_schema() -> dict:
    """The whole case format as a JSON Schema document."""
    top = {name: _table(keys) for name, keys in c.SCHEMA.items()}
    material = _table(c.MATERIAL_KEYS, {"rheology": _rheology()})
    props = {
        **top,
        "materials": {"type": "object", "minProperties": 1, "description": "one table per material; the name is "
                      "yours", "propertyNames": {"pattern": r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$"},
                      "additionalProperties": material},
        "fluid": {"type": "array", "minItems": 1, "items": _table(c.BLOCK_KEYS),
                  "description": "[[fluid]] blocks: boxes filled with one material's particles"},
        "body": {"type": "array", "items": _table(c.BODY_KEYS), "description": "[[body]]: rigid bodies"},
        "probe": {"type": "array", "items": _table(c.PROBE_KEYS), "description": "[[probe]]: gauges and sensors"},
        "postprocess": _table(c.POSTPROCESS_KEYS),
        "reference": _table(c.REFERENCE_KEYS, {"experiment": _table(c.EXPERIMENT_KEYS), "paper_mps": _paper_mps()}),
    }
    missing = set(c.TOP_LEVEL) - set(props)
    if missing:  # a new top-level table in case/keys.py must be taught here
        raise ValueError(f"schema: tables {sorted(missing)} not described")
    required = [n for n, keys in c.SCHEMA.items() if any(k.default is c.REQUIRED for k in keys.values())]
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": SCHEMA_ID,
        "title": "mps-cli case file",
        "description": "A case file of mps-cli (TOML, SI units); docs/case-reference.md describes every key.",
        "type": "object",
        "properties": props,
        "required": sorted(set(required) | {"materials", "fluid"}),
        "additionalProperties": False,
    }


def render() -> str:
    return json.dumps(json_schema(), indent=2) + "\n"


def validate_files(paths) -> list[str]:
    """One line per problem of the TOML case files `paths` against the schema (empty: all valid)."""
    import tomllib

    try:
        import jsonschema
    except ImportError:
        return ["error: mps schema --validate needs the jsonschema package (pip install jsonschema)"]
    v = jsonschema.Draft202012Validator(json_schema())
    out = []
    for p in paths:
        try:
            with open(p, "rb") as fh:
                raw = tomllib.load(fh)
        except (OSError, tomllib.TOMLDecodeError) as exc:
            out.append(f"{p}: {exc}")
            continue
        for e in sorted(v.iter_errors(raw), key=lambda e: list(map(str, e.path))):
            where = ".".join(str(x) for x in e.path) or "(top level)"
            out.append(f"{p}: {where}: {e.message}")
    return out
