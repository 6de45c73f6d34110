"""The checks of a case's geometry: fluid blocks inside the tank and not overlapping, bodies (shape, motion,
wall rows, inside the tank over the whole motion) and probes."""

from __future__ import annotations

import dataclasses
import math

from .keys import (
    BODY_KEYS, BODY_MOTION_KEYS, BODY_SHAPE_KEYS, MIN_CYLINDER_RADIUS, PROBE_HEIGHT_RADIUS, PROBE_KEYS,
    PROBE_PRESSURE_RADIUS,
)
from .model import Body, Probe, Tank
from .tables import _array_of_tables, _Ctx, _fmt_vec, _table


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
            t_hit = _first_overlap(body, o, end_time, eps)
            if t_hit is not None:
                mover = path if body.motion == "prescribed" else f"body[{j}]"
                ctx.fail(f"{mover}.motion_velocity", f"the motion brings {path} ({body.name!r}) into body[{j}] "
                         f"({o.name!r}) at t = {t_hit:.4g} s; allowed: motions that keep the bodies apart up to "
                         "time.end_time (they may touch)")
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


MOTION_SAMPLES = 2000  # times between 0 and time.end_time at which moving bodies are checked for overlap


def _moved(body: Body, t: float) -> Body:
    """The body's outline displaced to time t (s)."""
    d = body.displacement(t)
    if body.shape == "box":
        return dataclasses.replace(body, min=tuple(a + s for a, s in zip(body.min, d)),
                                   max=tuple(b + s for b, s in zip(body.max, d)))
    return dataclasses.replace(body, centre=tuple(c + s for c, s in zip(body.centre, d)))


def _first_overlap(a: Body, b: Body, end_time: float, eps: float) -> float | None:
    """The first time in (0, end_time] at which two bodies, one of them moving, overlap, or None. Checked at
    both motion tables' times and at MOTION_SAMPLES times between (the positions are piecewise quadratic, so a
    crossing shorter than end_time / MOTION_SAMPLES could pass unseen)."""
    if a.motion != "prescribed" and b.motion != "prescribed":
        return None
    times = {end_time * k / MOTION_SAMPLES for k in range(1, MOTION_SAMPLES + 1)}
    for body in (a, b):
        times |= {t for t in body.motion_time if 0.0 < t < end_time}
    for t in sorted(times):
        if _outlines_overlap(_moved(a, t), _moved(b, t), eps):
            return t
    return None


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
