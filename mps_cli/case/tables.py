"""Reading one TOML table against its keys: unknown keys (with a suggestion), kinds, units and ranges;
each error one line naming the file and key path."""

from __future__ import annotations

import difflib
import math

from .keys import Key, REQUIRED
from .model import CaseError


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


def _given(ctx: _Ctx, path: str, raw, keys: dict[str, Key], dim: int) -> dict:
    """A table of optional keys: the keys given, each checked against `keys` (unknown keys refused)."""
    if not isinstance(raw, dict):
        ctx.fail(path, "expected a table")
    for name in raw:
        if name not in keys:
            ctx.fail(f"{path}.{name}", _suggest(name, keys))
    return {name: _coerce(ctx, f"{path}.{name}", keys[name], raw[name], dim) for name in keys if name in raw}


def _fmt_vec(v) -> str:
    return "[" + ", ".join(f"{x:g}" for x in v) + "]"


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
