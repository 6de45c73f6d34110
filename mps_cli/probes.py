"""Probes (``[[probe]]``): points where a run samples the water height or the pressure every step, into probes.csv.

The gauges of an experiment are points, and the particles never sit on them; each probe reads a smooth,
radius-limited average of the particles around its point, the same in 2D and 3D (vertical axis: the last one).

height (m): the depth of fluid above the probe's base elevation z_p (its vertical coordinate) in a vertical column of
horizontal radius R (default 2 l0), counted as volume per plan area,

    h = l0^d / A_R  sum_{fluid j} f_j W(s_j),    W(s) = (1 - s^2 / R^2)^2 for s < R, else 0,

f_j = min(1, max(0, (z_j - z_p) / l0 + 1/2)) the part of particle j's height l0 above the base, s_j its horizontal
distance from the probe, A_R = int W = 16 R / 15 in 2D (one horizontal axis) and
pi R^2 / 3 in 3D. Each particle carries l0^d of fluid, so h is the depth of a uniform layer whatever the particles'
packing, and the smooth weight makes it insensitive to where the probe lies on the lattice (a plain count in a
circle jumps by a column). Spray and drops above the sheet count as the water they are (a wave gauge reads the
wetted length of its wire; under splashing the two differ).

pressure (Pa): the weighted mean, weights W(r) as above with r the distance in d dimensions, of the pressure of
the fluid particles and the pressure-row wall particles (the particles of the pressure equation, tank and bodies;
dummy rows have none) within R of the point, 0 where none are within R (dry). The default R = 1.5 l0 keeps it
local and, for a sensor on a wall face, takes the wall's first row (l0 / 2 behind the face) and the fluid's first
row (l0 / 2 in front) with the same horizontal offsets, so a pressure that varies linearly across the face is read
at the face itself; a wider radius reads it at the neighbours' centroid (R = 2.1 l0: 1.3% low on the floor of a
hydrostatic tank, where the fluid rows reach further than the single wall row). A first-order (moving least
squares) fit over 2.1 l0 removes that bias too, but fits a line across the kink of the pressure at a wall during an
impact: on SPHERIC Test 2 at l0 = 0.05 m it read P1's peak 45% below the 2.1 l0 mean (the 1.5 l0 mean: 35% below;
at that spacing the peak is not resolved, mps validate spheric_test2).

Output: ``probes.csv`` in the run directory, a header ``t,<name>,...`` then one row per step, flushed at every
snapshot; a resumed run continues it without a duplicated or missing row (:class:`ProbeLog`).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from numba import njit, prange

from .case import Case
from .jit import PRANGE
from .operators import DUMMY, FLUID
from .output.steplog import read_columns, rows_until

FILE = "probes.csv"
HEIGHT, PRESSURE = 0, 1


@njit(cache=True, parallel=PRANGE)
def probe_values(points, kinds, radii, pos, pressure, kind, l0):
    """(n_probes,) the value of each probe (module docstring): `points` (n_probes, dim) m, `kinds` HEIGHT or
    PRESSURE, `radii` m; particle positions `pos` (N, dim) m, `pressure` (N,) Pa, `kind` (N,)."""
    m = points.shape[0]
    n, dim = pos.shape
    v = dim - 1  # the vertical axis
    out = np.zeros(m)
    for k in prange(m):
        r2max = radii[k] * radii[k]
        if kinds[k] == HEIGHT:
            acc = 0.0
            for j in range(n):
                # the part of the particle's height l0 above the base (a particle centred on it: half)
                frac = min(1.0, (pos[j, v] - points[k, v]) / l0 + 0.5)
                if kind[j] != FLUID or frac <= 0.0:
                    continue
                s2 = 0.0
                for d in range(v):
                    s2 += (pos[j, d] - points[k, d]) ** 2
                if s2 < r2max:
                    acc += frac * (1.0 - s2 / r2max) ** 2
            area = 16.0 * radii[k] / 15.0 if v == 1 else math.pi * r2max / 3.0
            out[k] = acc * l0**dim / area
            continue
        # pressure: the weighted mean over the particles of the pressure equation within the radius
        acc = 0.0
        wsum = 0.0
        for j in range(n):
            if kind[j] == DUMMY:
                continue
            s2 = 0.0
            for d in range(dim):
                s2 += (pos[j, d] - points[k, d]) ** 2
            if s2 < r2max:
                w = (1.0 - s2 / r2max) ** 2
                acc += w * pressure[j]
                wsum += w
        out[k] = acc / wsum if wsum > 0.0 else 0.0
    return out


class Probes:
    """The probes of a case as arrays for :func:`probe_values`."""

    def __init__(self, case: Case):
        self.names = [p.name for p in case.probes]
        self.points = np.array([p.position for p in case.probes], dtype=np.float64).reshape(-1, case.dimension)
        self.kinds = np.array([HEIGHT if p.kind == "height" else PRESSURE for p in case.probes], dtype=np.int64)
        self.radii = np.array([p.radius for p in case.probes], dtype=np.float64)
        self.l0 = case.spacing

    def sample(self, particles) -> np.ndarray:
        """(n_probes,) the probes' values now: m (height), Pa (pressure)."""
        return probe_values(self.points, self.kinds, self.radii, particles.position, particles.pressure,
                            particles.kind, self.l0)


class ProbeLog:
    """``probes.csv`` in the run directory: a header ``t,<names>`` then one row per step (the values after it).

    Rows are appended as the steps go and flushed at every snapshot; a resumed run (`resume_time`, the snapshot's
    time in s) first drops the rows after it, as the force files do (bodies.ForceLog)."""

    def __init__(self, run_dir: Path, case: Case, resume_time: float | None = None):
        self.probes = Probes(case)
        self.path = Path(run_dir) / FILE
        columns = ("t", *self.probes.names)
        if resume_time is None or not self.path.is_file():
            self.path.write_text(",".join(columns) + "\n")
        else:
            self.path.write_text("".join(rows_until(self.path, resume_time, columns)))
        self.file = open(self.path, "a")

    def append(self, t: float, particles) -> None:
        vals = self.probes.sample(particles)
        self.file.write(f"{t:.17g}," + ",".join(f"{float(v):.9g}" for v in vals) + "\n")

    def flush(self) -> None:
        self.file.flush()

    def close(self) -> None:
        self.file.close()


def read_probes(path: Path) -> dict[str, np.ndarray]:
    """probes.csv as {column: (rows,) array}; a row cut off mid-line (a killed run) is left out."""
    text = Path(path).read_text().splitlines()
    if not text or text[0].split(",")[0] != "t":
        raise ValueError(f"{path}: not a probe file (expected a header t,<probe names>)")
    return read_columns(text[1:], text[0].split(","))
