"""Case files in and out: reading TOML (one-line syntax errors), ``--set`` overrides, and the fully
resolved case written back as a dictionary so a run can be repeated exactly."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path
from typing import Any

from .keys import BODY_SHAPE_KEYS, GRANULAR_WET_ONLY, MODEL_KEYS
from .model import Body, Case, CaseError, Material, Rheology
from .parse import parse_case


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
