"""The canonical output: ``particles.h5``.

Layout (documented in docs/user-guide/outputs.md; fields may be added, never renamed)::

    /particles/material   (N,) int32   index into the attribute material_names (-1: wall)
    /particles/kind       (N,) int8    0 fluid, 1 wall (pressure equation), 2 dummy
    /snapshots/000000     group, attributes time (s), step, status ("ok" | "interrupted" | "failed"),
                          dt (s, the last step), max_speed (m/s), complete (1, written last)
        position          (N, dim) m
        velocity          (N, dim) m/s
        pressure          (N,) Pa
        number_density    (N,)
        free_surface      (N,) int8
        density           (N,) kg/m^3 (walls: that of the fluid they last touched)
        frozen            (N,) int8    1: left the domain, frozen
        neighbour_reference (N, dim) m positions of the last neighbour-list build (NaN before the first)
        pore_pressure     (N,) Pa      excess pore pressure u_e   } only when a material is liquefied
        pore_pressure_ratio (N,)       u_e / sigma'_v0            } (consolidation.py); 0 elsewhere
        effective_viscosity (N,) m^2/s kinematic viscosity of the step's viscous solve (the regularised
                                       Bingham value for yield-stress materials, the material's for other
                                       fluids, for walls that of the fluid next to them or 0); only when a
                                       material has a yield stress (bingham, liquefied with friction_angle;
                                       rheology/)
        shear_strain      (N,)         accumulated shear strain sum gamma_dot dt (solidification at
                                       critical_shear_strain); same condition as effective_viscosity
        filtered_velocity (N, dim)     m/s, the low-pass filtered velocity of the shear rate
                                       (solver.shear_rate_filter > 0 with a yield-stress material only)
        volume_fraction   (N,)         solid volume fraction phi      } only when a material is granular
        effective_pressure (N,) Pa     p' of the mu(I) law            } (rheology/); 0 outside the
        flow_number       (N,)         inertial number I or viscous   } granular materials
                                       number J (1e6 where p' = 0)
        deviatoric_stress (N, dim, dim) Pa  s, the deviatoric effective stress   } only when a material is
        yield_ratio       (N,)         r of the last return: 1 elastic, < 1    } elasto-plastic
                                       yielded, 0 no skeleton (p' <= 0)        } (rheology/elastoplastic.py); zero
        plastic_strain    (N,)         accumulated plastic shear strain        } outside those materials;
        yielded           (N,) int8    1 where r < 1                           } their p' is effective_pressure

With rigid bodies ([[body]], bodies.py) also::

    /particles/body       (N,) int32   body index of each particle (-1: fluid and tank); attribute body_names
    /bodies/<name>        group, attributes index, shape, motion; one row per snapshot (row k: snapshot k):
        particles         (M,) int64   indices of the body's particles
        time              (S,) s       the snapshot's time
        step              (S,) int64
        force_pressure    (S, dim) N/m force of the fluid on the body in the snapshot's last step, pressure part
        force_viscous     (S, dim) N/m viscous part (per metre in 2D; zero at t = 0)
        moment            (S,) N m/m   about the current centre, pressure + viscous ((S, 3) N m in 3D)
        centre            (S, dim) m   the body's centre
        velocity          (S, dim) m/s the body's velocity
      and for a pile (a vertical cylinder in 3D; bodies.py):
        line_z            (B,) m       centres of the bins along its axis at t = 0 (one spacing each)
        line_force_pressure (S, B, 3) N/m  force per unit length, pressure part, the mean over the steps
                                       since the previous snapshot (zero at t = 0)
        line_force_viscous  (S, B, 3) N/m  viscous part, the same mean

The file is opened for each snapshot and closed (flushed) right after it, so
between snapshots it is always complete on disk and a killed run leaves every
earlier snapshot readable. A snapshot interrupted while being written lacks
the ``complete`` attribute; readers skip it and a resumed run deletes it.
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np

from ..consolidation import pore_pressure_ratio
from ..particles import Particles

SNAPSHOT_FIELDS = ("position", "velocity", "pressure", "number_density", "free_surface")
BODY_SERIES = ("time", "step", "force_pressure", "force_viscous", "moment", "centre", "velocity")  # /bodies/<name>
PILE_SERIES = ("line_force_pressure", "line_force_viscous")  # /bodies/<name> of a pile (a vertical 3D cylinder)
STATE_FIELDS = ("density", "frozen", "neighbour_reference")
GRANULAR_FIELDS = ("volume_fraction", "effective_pressure", "flow_number")  # granular materials only


def elastoplastic_fields(particles: Particles) -> dict[str, np.ndarray]:
    """The elasto-plastic state of the snapshots (module docstring): s, r, the plastic strain and the yielded flag."""
    return {"deviatoric_stress": particles.stress, "yield_ratio": particles.yield_ratio,
            "plastic_strain": particles.plastic_strain, "yielded": (particles.yield_ratio < 1.0).astype(np.int8)}


def body_series(body) -> tuple[str, ...]:
    """The per-snapshot series of a body's /bodies/<name> group."""
    return BODY_SERIES + (PILE_SERIES if body.is_pile else ())


class HDF5Writer:
    """Appends snapshots to ``particles.h5``; `append=True` continues an existing file (resume)."""

    def __init__(self, path: Path, particles: Particles, material_names: list[str], compression: bool = False,
                 attrs=None, append: bool = False, effective_viscosity: bool = False, bodies=(), spacing: float = 0.0):
        self.path = Path(path)
        self.effective_viscosity = effective_viscosity  # write particles.viscosity as effective_viscosity
        self.opts = {"compression": "gzip", "compression_opts": 4} if compression else {}
        self.bodies = tuple(bodies)  # the case's [[body]] definitions (case.Body)
        self.spacing = spacing  # l0 (m): the bins of a pile's force per unit length
        if append:
            with h5py.File(self.path, "a") as f:
                self.count = len(f["snapshots"])
                for b in self.bodies:  # rows of snapshots a resumed run dropped (or one cut off while written)
                    for k in body_series(b):
                        f["bodies"][b.name][k].resize(self.count, axis=0)
            return
        with h5py.File(self.path, "w") as f:
            g = f.create_group("particles")
            g.create_dataset("material", data=particles.material.astype(np.int32))
            g.create_dataset("kind", data=particles.kind.astype(np.int8))
            g.attrs["material_names"] = np.array(material_names, dtype=h5py.string_dtype())
            for k, v in (attrs or {}).items():
                f.attrs[k] = v
            f.create_group("snapshots")
            if self.bodies:
                _body_groups(f, particles, self.bodies, self.spacing)
        self.count = 0

    def write(self, particles: Particles, time: float, step: int, status: str = "ok", state: dict | None = None,
              bodies: dict | None = None) -> str:
        """Append one snapshot; `state` as from Simulation.checkpoint_state (dt, max_speed, frozen, neighbour_reference),
        `bodies` as from bodies.Bodies.state (the /bodies/<name> rows)."""
        state = state or {}
        name = f"{self.count:06d}"
        n, dim = particles.position.shape
        ref = state.get("neighbour_reference")
        with h5py.File(self.path, "a") as f:
            for b in self.bodies:  # first, so that a row cut off is always the last and past the last snapshot
                row = {"time": float(time), "step": int(step), **(bodies or {}).get(b.name, {})}
                for k in body_series(b):
                    ds = f["bodies"][b.name][k]
                    ds.resize(self.count + 1, axis=0)
                    ds[self.count] = row.get(k, 0.0)
            g = f["snapshots"].create_group(name)
            g.attrs["time"] = float(time)
            g.attrs["step"] = int(step)
            g.attrs["status"] = status
            g.attrs["dt"] = float(state.get("dt", 0.0))
            g.attrs["max_speed"] = float(state.get("max_speed", 0.0))
            g.create_dataset("position", data=particles.position, **self.opts)
            g.create_dataset("velocity", data=particles.velocity, **self.opts)
            g.create_dataset("pressure", data=particles.pressure, **self.opts)
            g.create_dataset("number_density", data=particles.number_density, **self.opts)
            g.create_dataset("free_surface", data=particles.free_surface.astype(np.int8), **self.opts)
            g.create_dataset("density", data=particles.density, **self.opts)
            g.create_dataset("frozen", data=np.asarray(state.get("frozen", np.zeros(n, bool))).astype(np.int8), **self.opts)
            g.create_dataset("neighbour_reference", data=np.full((n, dim), np.nan) if ref is None else ref, **self.opts)
            if particles.pore_pressure is not None:  # liquefied materials (consolidation.py)
                g.create_dataset("pore_pressure", data=particles.pore_pressure, **self.opts)
                g.create_dataset("pore_pressure_ratio", data=pore_pressure_ratio(
                    particles.pore_pressure, particles.effective_stress0), **self.opts)
            if self.effective_viscosity:  # yield-stress materials (rheology/)
                g.create_dataset("effective_viscosity", data=particles.viscosity, **self.opts)
            if particles.shear_strain is not None:  # yield-stress materials: accumulated shear strain (rheology/)
                g.create_dataset("shear_strain", data=particles.shear_strain, **self.opts)
            if particles.filtered_velocity is not None:  # solver.shear_rate_filter > 0 (rheology/)
                g.create_dataset("filtered_velocity", data=particles.filtered_velocity, **self.opts)
            for k in GRANULAR_FIELDS:  # granular materials (rheology/)
                if getattr(particles, k) is not None:
                    g.create_dataset(k, data=getattr(particles, k), **self.opts)
            if particles.stress is not None:  # elasto-plastic materials (rheology/elastoplastic.py)
                for k, v in elastoplastic_fields(particles).items():
                    g.create_dataset(k, data=v, **self.opts)
            g.attrs["complete"] = 1
        self.count += 1
        return name

    def close(self):
        """Nothing stays open between snapshots; kept for symmetry."""


def _body_groups(f, particles: Particles, bodies, spacing: float) -> None:
    """/particles/body and the /bodies/<name> groups with empty, growing series (layout in the module docstring);
    `spacing` l0 (m), the bins of a pile."""
    dim = particles.position.shape[1]
    f["particles"].create_dataset("body", data=particles.body.astype(np.int32))
    f["particles"].attrs["body_names"] = np.array([b.name for b in bodies], dtype=h5py.string_dtype())
    g = f.create_group("bodies")
    for k, b in enumerate(bodies):
        bg = g.create_group(b.name)
        bg.attrs.update(index=k, shape=b.shape, motion=b.motion)
        bg.create_dataset("particles", data=np.flatnonzero(particles.body == k).astype(np.int64))
        if b.is_pile:
            line_z = np.asarray(b.axis_layers(spacing))  # the bins of bodies.Bodies
            nb = len(line_z)
            bg.create_dataset("line_z", data=line_z)
        for key in body_series(b):
            width = (dim,) if key in ("force_pressure", "force_viscous", "centre", "velocity") else ()
            if key == "moment" and dim == 3:
                width = (3,)
            if key in PILE_SERIES:
                width = (nb, 3)
            dtype = np.int64 if key == "step" else np.float64
            bg.create_dataset(key, shape=(0, *width), maxshape=(None, *width), dtype=dtype, chunks=(64, *width))


def read_bodies(path: Path) -> dict[str, dict[str, np.ndarray]]:
    """{name: {series: array}} from /bodies (module docstring), the rows of complete snapshots only; {} without
    bodies."""
    with h5py.File(path, "r") as f:
        if "bodies" not in f:
            return {}
        n = sum(1 for s in f["snapshots"] if is_complete(f["snapshots"][s]))
        out = {}
        for name, g in f["bodies"].items():
            out[name] = {k: g[k][:n] for k in BODY_SERIES + PILE_SERIES if k in g}
            if "line_z" in g:
                out[name]["line_z"] = g["line_z"][()]
        return out


def is_complete(g) -> bool:
    """A snapshot group written to the end (older files without the attribute: all base fields present)."""
    if "complete" in g.attrs:
        return int(g.attrs["complete"]) == 1
    return all(k in g for k in SNAPSHOT_FIELDS)


def read_snapshots(path: Path, fields=None):
    """(static, [(time, step, {field: array}), ...]) from a particles.h5 file, complete snapshots only.

    `fields` limits the arrays read (default: all but the resume-only neighbour_reference).
    """
    with h5py.File(path, "r") as f:
        static = {
            "material": f["particles/material"][()],
            "kind": f["particles/kind"][()],
            "material_names": [s.decode() if isinstance(s, bytes) else str(s) for s in f["particles"].attrs["material_names"]],
        }
        if "body" in f["particles"]:  # rigid bodies
            static["body"] = f["particles/body"][()]
        snaps = []
        for name in sorted(f["snapshots"]):
            g = f["snapshots"][name]
            if not is_complete(g):
                continue
            keys = [k for k in g if k != "neighbour_reference"] if fields is None else [k for k in fields if k in g]
            snaps.append((float(g.attrs["time"]), int(g.attrs["step"]), {k: g[k][()] for k in keys}))
    return static, snaps


def last_resumable(path: Path) -> tuple[list[str], str | None, list[str]]:
    """(names of complete snapshots, name of the last one with status ok/interrupted, names of the rest)."""
    with h5py.File(path, "r") as f:
        names = sorted(f["snapshots"])
        complete = [n for n in names if is_complete(f["snapshots"][n])]
        good = [n for n in complete if str(f["snapshots"][n].attrs.get("status", "ok")) in ("ok", "interrupted")]
    last = good[-1] if good else None
    drop = [n for n in names if last is None or n > last]
    return complete, last, drop


def read_state(path: Path, name: str) -> tuple[dict, dict]:
    """(attributes, arrays) of snapshot `name`, everything a resumed run needs."""
    with h5py.File(path, "r") as f:
        g = f["snapshots"][name]
        attrs = {k: (v.item() if hasattr(v, "item") else v) for k, v in g.attrs.items()}
        arrays = {k: g[k][()] for k in g}
        static = {"material": f["particles/material"][()], "kind": f["particles/kind"][()]}
        if "body" in f["particles"]:
            static["body"] = f["particles/body"][()]
    return attrs, {**arrays, **{"static_" + k: v for k, v in static.items()}}


def truncate(path: Path, names: list[str]) -> None:
    """Delete snapshot groups `names` (those after the snapshot a run resumes from)."""
    if not names:
        return
    with h5py.File(path, "a") as f:
        for n in names:
            del f["snapshots"][n]
