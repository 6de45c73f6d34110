"""Rigid bodies in the flow (``[[body]]``): their prescribed motion, and the force and moment the fluid exerts on them.

A body is a set of wall particles inside its outline (``particles.body_positions``; kind WALL for its first
``pressure_rows`` rows, which take part in the pressure equation like the tank's, DUMMY for the rest) with a
per-particle index ``Particles.body``. Everywhere in the step they are wall particles like the tank's (number
density, Dirichlet / pressure rows, collisions, the no-slip viscous partner at their own velocity).

Motion (``motion = "prescribed"``): the body translates rigidly, x_i(t) = x_i(0) + X(t), with X(t) the exact
integral of the piecewise-linear velocity table (``case.Body.displacement``), a pure function of time: nothing of
it is state, so ``--resume`` continues it exactly. During the step from t to t' = t + dt its particles carry the
step's mean velocity (X(t') - X(t)) / dt (what the viscous term, the collision and the divergence of the mixed
pressure source see) and move from X(t) to X(t') in the prediction; after the step they carry v(t'), the table's
velocity (written to the snapshots and to the force file).

Force on body b, pressure and viscous parts apart, N/m in 2D (m_i = rho_i l0^d, fluid particles i, j in b):

viscous: minus the momentum per unit time that the body's particles give the fluid through the pair terms of the
step's own viscous operator, F_v,b = -sum_i m_i (2d/(n0 lambda)) sum_{j in b} nu_ij (u_j - u_i) w_ij
(``operators.viscous_acceleration``: the reference paper's eq. 2, a wall partner's nu_ij = nu_i; with the implicit
scheme the same Laplacian with the solved u* and the pair viscosity of ``viscous.py``), at x^n. These pair terms
are what the fluid receives from the body, so this is Newton's third law on the discrete operator.

pressure: the step's gradient (``operators.pressure_acceleration``) is not antisymmetric: its pair term has
P_j - P^_i with P^_i the minimum around i (Koshizuka & Oka 1996, eq. 11), and with the corrective matrix of
Khayyer & Gotoh (2011) the fluid-fluid terms do not cancel either, so the part of a fluid particle's acceleration
that comes from the body's particles is not the force on the body (it gave -27 N/m for the 196 N/m buoyancy of a
submerged box: tests/test_bodies.py). The force is taken instead from the antisymmetric, momentum-conserving pair
form of the gradient (the conservative MPS gradient of Khayyer & Gotoh 2008, Coastal Eng. 55:236, eq. 11; the
symmetric pressure term of SPH, Monaghan 1992),

    F_p,b = sum_i sum_{j in b} l0^d (d/n0) (P_i + P_j - 2 P_ref,b) w_ij r_ij / |r_ij|^2,     r_ij = x_j - x_i,

at the predicted positions and the pressure of the correction step. On the l0 lattice the sum over the pairs across
a flat face is exactly the pressure at the face times its area for a uniform or linear pressure (the lattice sum
(d/n0) sum_{r_z > 0} w r_z^2 / r^2 = 1/2); the dummy rows take the pressure of their nearest pressure-row particle
so that every pair within re counts. A uniform pressure exerts no force on a closed body, but the discrete sum over
the outline of a moving body among disordered fluid particles does not vanish exactly; P_ref,b, the mean pressure
of the body's particles, takes that level out (under a free surface the hydrostatic pressure at the body's depth,
often far above the dynamic pressure; in a closed box the stepper holds the level at a zero mean, _zero_level).
That holds for a body the fluid surrounds; for one that touches the tank at t = 0 (a box standing on the floor,
SPHERIC Test 2's obstacle) the faces against the tank are never wetted, a uniform pressure on the others is a real
force (the weight of the water on the box's top), and P_ref = 0 (:func:`touches_tank`).

Moment: the z component of sum (x - c_b) x f about the body's current centre c_b, each pair force applied at the
pair's midpoint (on the lattice the midpoints of the pairs across a face average to the face); N m per m in 2D. The
collision impulses of the step are not counted.

Output: ``forces_<name>.csv`` in the run directory, one row per step (:class:`ForceLog`), and the values at each
snapshot in ``particles.h5`` under ``/bodies/<name>`` (``output/hdf5.py``).

Piles (a vertical cylinder in 3D, ``Body.is_pile``): the force per unit length along the pile (N/m), pressure and
viscous parts apart, in bins of one spacing l0 along its axis from its lower end: each fluid particle's pair forces
on the pile go to the bin of that particle's height, so the profile is the pair forces smoothed over the kernel's
reach (re = 2.1-3.1 l0) and sums, over the bins, to the total force exactly. The profile kept at a snapshot is its
time mean over the steps since the previous snapshot (one step's profile is the noise of a few particles per bin):
``/bodies/<name>/line_force_pressure`` and ``line_force_viscous`` (S, bins, 3), the bins' centres ``line_z`` (m, at
t = 0). The mean starts afresh at each snapshot, so ``--resume`` from a snapshot continues it exactly.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from numba import njit, prange

from .case import Case
from .jit import PRANGE
from .operators import DUMMY, FLUID, distance2, pair_viscosity, weight
from .output.steplog import read_columns, rows_until

CSV_COLUMNS = ("t", "fx_p", "fy_p", "fx_v", "fy_v", "moment", "x", "y", "u", "v")  # 2D
CSV_COLUMNS_3D = ("t", "fx_p", "fy_p", "fz_p", "fx_v", "fy_v", "fz_v", "mx", "my", "mz", "x", "y", "z", "u", "v", "w")
CSV_UNITS = ("s, N/m in 2D and N in 3D (forces), N m/m in 2D and N m in 3D (moment about the current centre), "
             "m (centre), m/s (velocity)")


def csv_columns(dim: int) -> tuple[str, ...]:
    """The columns of forces_<name>.csv in `dim` dimensions."""
    return CSV_COLUMNS if dim == 2 else CSV_COLUMNS_3D


# --------------------------------------------------------------------------- kernels
@njit(cache=True, parallel=PRANGE)
def near_bodies(kind, body, start, index):
    """(n,) int8: 1 for fluid particles with a body particle in their neighbour list (the rows of the force kernels)."""
    n = kind.shape[0]
    out = np.zeros(n, dtype=np.int8)
    for i in prange(n):
        if kind[i] != FLUID:
            continue
        for q in range(start[i], start[i + 1]):
            if body[index[q]] >= 0:
                out[i] = 1
                break
    return out


@njit(cache=True, inline="always")
def _add_pair(out, r, b, s, pos, vec, i, j, centres):
    """out[r, b, :3] += the pair force f = s vec[j] - s vec[i] (N/m in 2D, N in 3D; z = 0 in 2D) and out[r, b, 3:]
    its moment (x - c) x f about centres[b], applied at the pair's midpoint x (one code path: in 2D only the z
    moment is non-zero)."""
    fx = s * (vec[j, 0] - vec[i, 0])
    fy = s * (vec[j, 1] - vec[i, 1])
    xm = 0.5 * (pos[i, 0] + pos[j, 0]) - centres[b, 0]
    ym = 0.5 * (pos[i, 1] + pos[j, 1]) - centres[b, 1]
    fz = zm = 0.0
    if pos.shape[1] == 3:
        fz = s * (vec[j, 2] - vec[i, 2])
        zm = 0.5 * (pos[i, 2] + pos[j, 2]) - centres[b, 2]
    out[r, b, 0] += fx
    out[r, b, 1] += fy
    out[r, b, 2] += fz
    out[r, b, 3] += ym * fz - zm * fy
    out[r, b, 4] += zm * fx - xm * fz
    out[r, b, 5] += xm * fy - ym * fx


@njit(cache=True, parallel=PRANGE)
def pressure_forces(rows, pos, pressure, kind, body, start, index, re, n0, n_bodies, mass_scale, p_ref, centres):
    """(len(rows), n_bodies, 6): per fluid particle i = rows[r], the pressure force (x, y, z; N/m in 2D, N in 3D) and
    its moment (x, y, z components, about `centres`, (n_bodies, dim) m) on each body, from the antisymmetric pair form (module docstring)

        f_ij = l0^d (d/n0) (P_i + P_j - 2 P_ref,b) w_ij r_ij / |r_ij|^2,   j in body b,

    applied at the pair's midpoint. `pressure` (Pa) of the body particles: that of the step's pressure rows, carried
    into the dummy rows (:class:`Bodies`); `p_ref` (n_bodies,) Pa, `mass_scale` = l0^d (m^d)."""
    m = rows.shape[0]
    dim = pos.shape[1]
    out = np.zeros((m, n_bodies, 6))
    for r in prange(m):
        i = rows[r]
        for q in range(start[i], start[i + 1]):
            j = index[q]
            b = body[j]
            if b < 0:
                continue
            r2 = distance2(pos, i, j)
            rr = math.sqrt(r2)
            if rr >= re or r2 == 0.0:
                continue
            f = mass_scale * dim / n0 * (pressure[i] + pressure[j] - 2.0 * p_ref[b]) * weight(rr, re) / r2
            _add_pair(out, r, b, f, pos, pos, i, j, centres)
    return out


@njit(cache=True, parallel=PRANGE)
def viscous_forces(rows, pos, vel, kind, nu, rho, body, start, index, re, n0, lam, mode, implicit, n_bodies,
                   mass_scale, centres):
    """(len(rows), n_bodies, 6): per fluid particle i = rows[r], the force and moment (as pressure_forces) on each body from
    -m_i times its pair terms of the viscous acceleration (module docstring): nu_ij = nu_i for a wall partner
    (``operators.viscous_acceleration``), or with `implicit` the pair viscosity of a wall with a viscosity of its own
    (``viscous.py``); `vel` the velocities the step's viscous term used (the solved u* when implicit)."""
    m = rows.shape[0]
    dim = pos.shape[1]
    coef = 2.0 * dim / (n0 * lam)
    out = np.zeros((m, n_bodies, 6))
    for r in prange(m):
        i = rows[r]
        mass = rho[i] * mass_scale
        for q in range(start[i], start[i + 1]):
            j = index[q]
            b = body[j]
            if b < 0 or j == i:
                continue
            r2 = distance2(pos, i, j)
            rr = math.sqrt(r2)
            if rr >= re or r2 <= 0.0:
                continue
            nij = pair_viscosity(nu[i], nu[j], rho[i], rho[j], mode) if implicit and nu[j] > 0.0 else nu[i]
            s = -mass * coef * nij * weight(rr, re)
            _add_pair(out, r, b, s, pos, vel, i, j, centres)
    return out


# --------------------------------------------------------------------------- the bodies of a run
class Bodies:
    """The bodies of a case during a run: their motion applied to the particles, and the last step's forces."""

    def __init__(self, case: Case, particles):
        self.defs = case.bodies
        self.names = [b.name for b in self.defs]
        self.dim, self.l0 = case.dimension, case.spacing
        self.mass_scale = case.spacing ** case.dimension  # m^d: m_i = rho_i l0^d
        self.body = np.ascontiguousarray(particles.body, dtype=np.int32)  # per particle, -1 off the bodies
        body = self.body
        self.index = np.flatnonzero(body >= 0)  # the body particles, in the order of particles.body_origin
        self.of = body[self.index]
        self.origin = np.asarray(particles.body_origin, dtype=np.float64)  # their positions at t = 0, m
        moving = np.array([b.motion == "prescribed" for b in self.defs], dtype=bool)
        self.moving = moving[self.of]  # per body particle
        self.moving_index = self.index[self.moving]
        self.centre0 = np.array([b.initial_centre for b in self.defs], dtype=np.float64)
        # the fastest a body moves (m/s): a Courant speed for the time step (simulation.py)
        speeds = [math.sqrt(sum(x * x for x in v)) for b in self.defs for v in b.motion_velocity]
        self.max_speed = max(speeds, default=0.0)
        n = len(self.defs)
        self.force_pressure = np.zeros((n, self.dim))  # N/m in 2D, of the last step
        self.force_viscous = np.zeros((n, self.dim))
        # about the current centre, pressure + viscous: (n,) z moment N m/m in 2D, (n, 3) N m in 3D
        self.moment = np.zeros(n) if self.dim == 2 else np.zeros((n, 3))
        self._moment_viscous = self.moment.copy()
        self._d_new = None
        self.counts = np.bincount(self.of, minlength=n).astype(np.float64)
        # P_ref is taken out only for a body the fluid can surround: one that touches the tank (a box on the floor)
        # has faces no fluid reaches, and a uniform pressure on its wetted faces is a real force (module docstring)
        self.surrounded = np.array([not touches_tank(b, case.tank, case.spacing) for b in self.defs], dtype=np.float64)
        self.dummy_of, self.dummy_src, self.dummy_share = _nearest_pressure_rows(self.index, self.of, particles.kind,
                                                                                 self.origin)
        self._t = self._t_new = 0.0
        # piles: the force per unit length along the axis, summed over the steps since the last snapshot (dt-weighted)
        self.piles = [k for k, b in enumerate(self.defs) if b.is_pile]
        self.line_z0 = {k: self.defs[k].bounds()[0][2] for k in self.piles}  # m, lower end at t = 0
        self.line_bins = {k: len(self.defs[k].axis_layers(self.l0)) for k in self.piles}
        self._line_sum = {k: np.zeros((2, self.line_bins[k], 3)) for k in self.piles}  # [pressure, viscous], N s/m
        self._line_time = 0.0
        self._dt = 0.0

    # ---------------------------------------------------------------- motion
    def displacement(self, t: float) -> np.ndarray:
        """(n_bodies, dim) m: X(t), exact (case.Body.displacement)."""
        return np.array([b.displacement(t) for b in self.defs], dtype=np.float64)

    def velocity(self, t: float) -> np.ndarray:
        """(n_bodies, dim) m/s: the table's velocity at t."""
        return np.array([b.velocity(t) for b in self.defs], dtype=np.float64)

    def centres(self, t: float) -> np.ndarray:
        """(n_bodies, dim) m: the bodies' centres at t."""
        return self.centre0 + self.displacement(t)

    def start_step(self, p, t: float, t_new: float, dt: float) -> None:
        """Before the step from t to t_new: moving body particles at x(0) + X(t), with the step's mean velocity."""
        self._t, self._t_new, self._dt = t, t_new, dt
        if not self.moving_index.size:
            return
        d0, d1 = self.displacement(t), self.displacement(t_new)
        of = self.of[self.moving]
        p.position[self.moving_index] = self.origin[self.moving] + d0[of]
        p.velocity[self.moving_index] = ((d1 - d0) / dt)[of]
        self._d_new = d1

    def move(self, x_star: np.ndarray) -> None:
        """The prediction of the moving body particles: x(0) + X(t_new)."""
        if self.moving_index.size:
            x_star[self.moving_index] = self.origin[self.moving] + self._d_new[self.of[self.moving]]

    def end_step(self, p) -> None:
        """After the step: moving body particles carry the table's velocity v(t_new)."""
        if self.moving_index.size:
            p.velocity[self.moving_index] = self.velocity(self._t_new)[self.of[self.moving]]

    # ---------------------------------------------------------------- forces
    def viscous_force(self, pos, vel, kind, nu, rho, start, index, re, n0, lam, mode, implicit) -> None:
        """The step's viscous force and its moment on each body (module docstring), at x^n (centres at t)."""
        rows = np.flatnonzero(near_bodies(kind, self.body, start, index))
        out = viscous_forces(rows, pos, vel, kind, nu, rho, self.body, start, index, re, n0, lam, mode,
                             implicit, len(self.defs), self.mass_scale, self.centres(self._t))
        tot = out.sum(axis=0)
        self.force_viscous = tot[:, : self.dim].copy()
        self._moment_viscous = self._moment(tot)
        self._add_line(1, out, pos[rows], self._t)

    def pressure_force(self, pos, pressure, kind, start, index, re, n0) -> None:
        """The step's pressure force and its moment on each body (module docstring), at x* (centres at t_new)."""
        rows = np.flatnonzero(near_bodies(kind, self.body, start, index))
        p = pressure.copy()  # the dummy rows carry the pressure of their nearest pressure-row particles
        p[self.dummy_of] = 0.0
        np.add.at(p, self.dummy_of, self.dummy_share * pressure[self.dummy_src])
        p_ref = self.surrounded * np.bincount(self.of, p[self.index], minlength=len(self.defs)) / self.counts
        out = pressure_forces(rows, pos, p, kind, self.body, start, index, re, n0, len(self.defs), self.mass_scale,
                              p_ref, self.centres(self._t_new))
        tot = out.sum(axis=0)
        self.force_pressure = tot[:, : self.dim].copy()
        self.moment = self._moment(tot) + self._moment_viscous
        self._add_line(0, out, pos[rows], self._t_new)
        if self.piles:
            self._line_time += self._dt

    def _add_line(self, part: int, out: np.ndarray, pos_rows: np.ndarray, t: float) -> None:
        """Add dt times the step's force per unit length (N/m) on each pile to its sum: the rows' pair forces
        (`out`, per fluid row) binned by the row particle's height above the pile's lower end at time t."""
        if not self.piles:
            return
        dz = self.displacement(t)[:, 2]
        for k in self.piles:
            z0 = self.line_z0[k] + dz[k]
            nb = self.line_bins[k]
            b = np.clip(np.floor((pos_rows[:, 2] - z0) / self.l0).astype(np.int64), 0, nb - 1)
            for c in range(3):
                self._line_sum[k][part, :, c] += self._dt * np.bincount(b, out[:, k, c], minlength=nb) / self.l0

    def line_forces(self) -> dict:
        """{name: {"line_force_pressure": (bins, 3), "line_force_viscous": (bins, 3)}} N/m: each pile's force per
        unit length, the time mean over the steps since the last call (zero before the first step), which starts
        the next mean (module docstring)."""
        out = {}
        for k in self.piles:
            mean = self._line_sum[k] / self._line_time if self._line_time > 0.0 else np.zeros_like(self._line_sum[k])
            out[self.names[k]] = {"line_force_pressure": mean[0], "line_force_viscous": mean[1]}
            self._line_sum[k] = np.zeros_like(self._line_sum[k])
        self._line_time = 0.0
        return out

    def snapshot_state(self, t: float) -> dict:
        """What a snapshot keeps of each body at time t (s): :meth:`state`, and for piles :meth:`line_forces`."""
        st = self.state(t)
        for name, v in self.line_forces().items():
            st[name].update(v)
        return st

    def _moment(self, tot: np.ndarray) -> np.ndarray:
        """The moment columns of the kernels' totals: (n_bodies,) the z moment in 2D, (n_bodies, 3) in 3D."""
        return tot[:, 5].copy() if self.dim == 2 else tot[:, 3:6].copy()

    def state(self, t: float) -> dict:
        """{name: {field: value}} at time t (s), the last step's forces: what the snapshots and the force file keep."""
        c, v = self.centres(t), self.velocity(t)
        return {name: {"force_pressure": self.force_pressure[k].copy(), "force_viscous": self.force_viscous[k].copy(),
                       "moment": self.moment[k].copy() if self.dim == 3 else float(self.moment[k]), "centre": c[k],
                       "velocity": v[k]}
                for k, name in enumerate(self.names)}


def touches_tank(body, tank, l0: float) -> bool:
    """Does the body's outline at t = 0 come within l0/2 of a face of the tank (a box standing on the floor)?"""
    lo, hi = body.bounds()
    return any(a - t0 < 0.5 * l0 or t1 - b < 0.5 * l0 for a, b, t0, t1 in zip(lo, hi, tank.min, tank.max))


def _nearest_pressure_rows(index, of, kind, origin) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(dummy, source, share): each body dummy particle (`dummy`, particle indices) takes the mean pressure of the
    pressure-row particles of its body nearest to it (ties shared: a symmetric body stays symmetric), from the
    positions at t = 0 (the body is rigid); `source` are those particles' indices, `share` their weights 1/ties."""
    from scipy.spatial import cKDTree

    dummies, sources, shares = [], [], []
    for b in np.unique(of):
        sel = np.flatnonzero(of == b)
        wall = sel[kind[index[sel]] != DUMMY]
        dummy = sel[kind[index[sel]] == DUMMY]
        if not dummy.size or not wall.size:
            continue
        tree = cKDTree(origin[wall])
        d, _ = tree.query(origin[dummy])
        for k, near in enumerate(tree.query_ball_point(origin[dummy], d * (1 + 1e-6) + 1e-12)):
            dummies += [index[dummy[k]]] * len(near)
            sources += [index[wall[x]] for x in near]
            shares += [1.0 / len(near)] * len(near)
    return (np.array(dummies, dtype=np.int64), np.array(sources, dtype=np.int64), np.array(shares, dtype=np.float64))


# --------------------------------------------------------------------------- forces_<name>.csv
def force_file(run_dir: Path, name: str) -> Path:
    return Path(run_dir) / f"forces_{name}.csv"


class ForceLog:
    """``forces_<name>.csv`` per body in the run directory: a header line, then one row per step (CSV_COLUMNS).

    Rows are appended as the steps go and flushed at every snapshot, so after a kill the file holds at least every
    row up to the last snapshot; a resumed run (`resume_time`, the snapshot's time in s) first drops the rows after
    it (and a row cut off mid-line), so the file continues without a duplicated or a missing row. The time is
    written with 17 significant digits (it reads back to the same float), the rest with 12.
    """

    def __init__(self, run_dir: Path, names: list[str], dim: int, resume_time: float | None = None):
        self.paths = [force_file(run_dir, n) for n in names]
        self.columns = csv_columns(dim)
        self.files = []
        for path in self.paths:
            if resume_time is None or not path.is_file():
                path.write_text(",".join(self.columns) + "\n")
            else:
                path.write_text("".join(rows_until(path, resume_time, self.columns)))
            self.files.append(open(path, "a"))

    def append(self, t: float, bodies: Bodies) -> None:
        """One row per body: the last step's forces at time t (s)."""
        st = bodies.state(t)
        for fh, name in zip(self.files, bodies.names):
            s = st[name]
            vals = [*s["force_pressure"], *s["force_viscous"], *np.atleast_1d(s["moment"]), *s["centre"], *s["velocity"]]
            fh.write(f"{t:.17g}," + ",".join(f"{float(v):.12g}" for v in vals) + "\n")

    def flush(self) -> None:
        for fh in self.files:
            fh.flush()

    def close(self) -> None:
        for fh in self.files:
            fh.close()


def read_forces(path: Path) -> dict[str, np.ndarray]:
    """A force file as {column: (rows,) array}; a row cut off mid-line (a killed run) is left out."""
    text = Path(path).read_text().splitlines()
    head = text[0].split(",") if text else []
    cols = next((c for c in (CSV_COLUMNS, CSV_COLUMNS_3D) if head == list(c)), None)
    if cols is None:
        raise ValueError(f"{path}: not a force file (expected the header {','.join(CSV_COLUMNS)} in 2D, "
                         f"{','.join(CSV_COLUMNS_3D)} in 3D)")
    return read_columns(text[1:], list(cols))
