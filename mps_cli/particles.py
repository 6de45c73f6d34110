"""Particle state (structure of arrays) and the initial particle arrangement.

Particles are ordered fluid first, then wall (kind 1, in the pressure
equation), then dummy (kind 2): the pressure-equation rows are simply the
first ``n_rows`` particles. Fluid particles sit at the centres of the cells of
an l0 lattice filling each fluid block; wall rows continue the same lattice
outwards from the tank's inner boundary, so the first wall row is l0 from the
first fluid row. A rigid body (``[[body]]``) is the same rows turned inwards:
lattice points inside its outline, numbered by their depth (:func:`wall_rows`
builds both); the fluid particles inside the outline are not created. Within
the wall and the dummy particles the tank's come first, then each body's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import consolidation, rheology
from .rheology import elastoplastic
from .case import Case
from .operators import DUMMY, FLUID, WALL


@dataclass
class Particles:
    position: np.ndarray  # (N, dim) m
    velocity: np.ndarray  # (N, dim) m/s
    pressure: np.ndarray  # (N,) Pa
    number_density: np.ndarray  # (N,) dimensionless
    material: np.ndarray  # (N,) int32 index into the case's materials; -1 for walls
    kind: np.ndarray  # (N,) int8: 0 fluid, 1 wall, 2 dummy
    density: np.ndarray  # (N,) kg/m^3 (walls: that of the fluid they touch)
    viscosity: np.ndarray  # (N,) kinematic viscosity m^2/s (walls: 0, or that of the fluid they touch with a yield stress)
    free_surface: np.ndarray  # (N,) bool, from the last pressure solve
    # liquefied materials only (consolidation.py), else None: excess pore pressure u_e and the initial
    # vertical effective stress sigma'_v0, (N,) Pa each, 0 outside the liquefied materials
    pore_pressure: np.ndarray | None = None
    effective_stress0: np.ndarray | None = None
    # yield-stress materials only (rheology/), else None: accumulated shear strain (N,), dimensionless
    shear_strain: np.ndarray | None = None
    # yield-stress materials with solver.shear_rate_filter > 0 only, else None: the low-pass filtered velocity
    # (N, dim) m/s that the shear rate is taken from (rheology.filter_velocity)
    filtered_velocity: np.ndarray | None = None
    # granular materials only (rheology/, "Granular sand"), else None: the solid volume fraction phi (N,) (state),
    # and, from the last viscosity update, the effective pressure p' (N,) Pa and the flow number I or J (N,)
    volume_fraction: np.ndarray | None = None
    effective_pressure: np.ndarray | None = None
    flow_number: np.ndarray | None = None
    # elasto-plastic materials only (rheology/elastoplastic.py), else None: the deviatoric effective stress s (N, dim, dim) Pa
    # (state), the return ratio r of its last update (N,) (1 elastic, < 1 yielded, 0 no skeleton; state) and the
    # accumulated plastic shear strain (N,) (state); their p' is `effective_pressure`
    stress: np.ndarray | None = None
    yield_ratio: np.ndarray | None = None
    plastic_strain: np.ndarray | None = None
    # rigid bodies (bodies.py): body index of each particle (N,) int32, -1 for the fluid and the tank; and the
    # positions (m) at t = 0 of the body particles (body >= 0, in index order), which their motion displaces
    body: np.ndarray | None = None
    body_origin: np.ndarray | None = None

    @property
    def n(self) -> int:
        return self.position.shape[0]

    @property
    def dim(self) -> int:
        return self.position.shape[1]

    @property
    def n_rows(self) -> int:
        """Particles that carry a pressure (fluid + wall); they come first."""
        return int(np.count_nonzero(self.kind != DUMMY))

    def counts(self) -> dict[str, int]:
        return {
            "fluid": int(np.count_nonzero(self.kind == FLUID)),
            "wall": int(np.count_nonzero(self.kind == WALL)),
            "dummy": int(np.count_nonzero(self.kind == DUMMY)),
        }


def _lattice(lo, hi, l0):
    """Cell centres of an l0 lattice covering the box [lo, hi]."""
    axes = []
    for a, b in zip(lo, hi):
        m = int(round((b - a) / l0))
        axes.append(a + (np.arange(m) + 0.5) * l0)
    grids = np.meshgrid(*axes, indexing="ij")
    return np.stack([g.ravel() for g in grids], axis=1) if axes else np.zeros((0, len(lo)))


def block_positions(case: Case) -> list[np.ndarray]:
    """Fluid particle positions of each block; those inside a body's outline are not created (carved out)."""
    out = []
    for b in case.blocks:
        pts = _lattice(b.min, b.max, case.spacing)
        for body in case.bodies:
            pts = pts[outline_depth(pts, body) <= 0.0]
        out.append(pts)
    return out


def outline_depth(pts: np.ndarray, body) -> np.ndarray:
    """Depth (m) of each point inside a body's outline at t = 0 (> 0 inside, <= 0 outside): the distance to the
    nearest face of a box, radius minus distance to the centre of a cylinder."""
    if body.shape == "box":
        return np.minimum(pts - np.asarray(body.min), np.asarray(body.max) - pts).min(axis=1)
    if body.is_pile:  # a vertical cylinder in 3D: the nearer of its mantle and its end faces
        lo, hi = body.bounds()
        radial = body.radius - np.sqrt(((pts[:, :2] - np.asarray(body.centre[:2])) ** 2).sum(axis=1))
        return np.minimum(radial, np.minimum(pts[:, 2] - lo[2], hi[2] - pts[:, 2]))
    return body.radius - np.sqrt(((pts - np.asarray(body.centre)) ** 2).sum(axis=1))


def wall_rows(pts: np.ndarray, depth: np.ndarray, l0: float, rows: int) -> tuple[np.ndarray, np.ndarray]:
    """The points of an l0 lattice that lie in the first `rows` rows of a wall, and their row number (1 = next to
    the fluid): `depth` (m) is each point's distance into the wall from its fluid side (> 0 in the wall).

    Shared by the tank (rows outside its inner boundary) and the bodies (rows inside their outline)."""
    row = np.ceil(depth / l0 - 1e-9).astype(int)
    keep = (depth > 0) & (row <= rows)
    return pts[keep], row[keep]


def wall_positions(case: Case) -> tuple[np.ndarray, np.ndarray]:
    """Tank wall particle positions and their row number (1 = next to the fluid)."""
    tk, l0, dim = case.tank, case.spacing, case.dimension
    rows = tk.wall_rows
    lo = [a - rows * l0 for a in tk.min]
    hi = [b + rows * l0 for b in tk.max]
    if tk.open_top:
        hi[dim - 1] = tk.max[dim - 1]
    pts = _lattice(lo, hi, l0)
    outside = np.maximum(np.maximum(np.asarray(tk.min) - pts, pts - np.asarray(tk.max)), 0.0).max(axis=1)
    return wall_rows(pts, outside, l0, rows)


def body_positions(case: Case, body) -> tuple[np.ndarray, np.ndarray]:
    """A body's wall particle positions at t = 0 and their row number (1 = next to the fluid), inside its outline.

    A box's particles sit on the l0 lattice from its `min` (cell faces on its outline when the box is a whole
    number of spacings), a cylinder's on the lattice whose nodes include its centre (symmetric about it); with the
    outline on the tank's lattice (mps_cli/case/geometry.py warns otherwise) they continue the fluid's lattice."""
    l0 = case.spacing
    if body.shape == "box":
        pts = _lattice(body.min, body.max, l0)
        return wall_rows(pts, outline_depth(pts, body), l0, body.wall_rows)
    k = int(math.ceil(body.radius / l0))
    if body.is_pile:  # a vertical cylinder in 3D: the circle's rows in each horizontal layer, capped at its ends
        lo, hi = body.bounds()
        xy = body.centre[:2]
        disc = _lattice([c - k * l0 for c in xy], [c + k * l0 for c in xy], l0)
        radial = _chessboard_depth(disc, outline_depth(disc, body.cross_section()) > 0, 2 * k, l0)
        z = np.asarray(body.axis_layers(l0))
        pts = np.column_stack([np.repeat(disc, len(z), axis=0), np.tile(z, len(disc))])
        axial = np.minimum(pts[:, 2] - lo[2], hi[2] - pts[:, 2])  # (j + 1/2) l0: the row count of a flat face
        depth = np.where(np.repeat(radial, len(z)) > 0, np.minimum(np.repeat(radial, len(z)), axial), 0.0)
        return wall_rows(pts, depth, l0, body.wall_rows)
    pts = _lattice([c - k * l0 for c in body.centre], [c + k * l0 for c in body.centre], l0)
    return wall_rows(pts, _chessboard_depth(pts, outline_depth(pts, body) > 0, 2 * k, l0), l0, body.wall_rows)


def _chessboard_depth(pts: np.ndarray, inside: np.ndarray, m: int, l0: float) -> np.ndarray:
    """Depth (m) of the points of an m^d lattice (C order, as _lattice makes it) inside a curved outline, counted in
    lattice steps to the nearest point outside along any of the 3^d - 1 neighbour directions, (steps - 1/2) l0.

    For a box this is the distance to the nearest face, as the tank's rows count it; on a circle the rows then
    close up: every row is connected through edge neighbours, with no diagonal gap of sqrt(2) l0 that a fluid
    particle pressed against the body could slip through (the Euclidean depth leaves such gaps, and at D/l0 = 10
    fluid particles got into the hollow interior of a towed cylinder)."""
    from scipy.ndimage import distance_transform_cdt

    grid = np.zeros((m + 2,) * pts.shape[1], dtype=bool)
    grid[(slice(1, -1),) * pts.shape[1]] = inside.reshape((m,) * pts.shape[1])
    steps = distance_transform_cdt(grid, metric="chessboard")[(slice(1, -1),) * pts.shape[1]].ravel()
    return np.where(inside, (steps - 0.5) * l0, 0.0)


def build_particles(case: Case) -> Particles:
    """The initial particles of a case: fluid blocks at rest (less what lies inside a body), then the wall rows of
    the tank and of each body (in the pressure equation), then the dummy rows of the tank and of each body."""
    dim = case.dimension
    fluid_pos, fluid_mat = [], []
    for b, pts in zip(case.blocks, block_positions(case)):
        fluid_pos.append(pts)
        fluid_mat.append(np.full(len(pts), case.material_index(b.material), dtype=np.int32))
    walls = [(wall_positions(case), case.tank.pressure_rows, -1)]
    walls += [(body_positions(case, body), body.pressure_rows, k) for k, body in enumerate(case.bodies)]
    wall_p = [(wpos[wrow <= pr], k) for (wpos, wrow), pr, k in walls]
    wall_d = [(wpos[wrow > pr], k) for (wpos, wrow), pr, k in walls]
    pos = np.concatenate(fluid_pos + [w for w, _ in wall_p + wall_d])
    nf = sum(len(p) for p in fluid_pos)
    nw, nd = sum(len(w) for w, _ in wall_p), sum(len(w) for w, _ in wall_d)
    kind = np.concatenate([np.full(nf, FLUID), np.full(nw, WALL), np.full(nd, DUMMY)]).astype(np.int8)
    material = np.concatenate(fluid_mat + [np.full(nw + nd, -1, dtype=np.int32)])
    body = np.concatenate([np.full(nf, -1, dtype=np.int32)] + [np.full(len(w), k, dtype=np.int32)
                                                                for w, k in wall_p + wall_d])
    dens = np.array([m.density for m in case.materials])
    visc = np.array([m.kinematic_viscosity for m in case.materials])
    density = np.where(material >= 0, dens[np.maximum(material, 0)], dens.min() if len(dens) else 1000.0)
    viscosity = np.where(material >= 0, visc[np.maximum(material, 0)], 0.0)
    n = len(pos)
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    velocity = np.zeros((n, dim))
    for k, b in enumerate(case.bodies):  # a prescribed motion may start moving
        velocity[body == k] = b.velocity(0.0)
    u0 = sigma0 = None
    if consolidation.active(case):  # initial excess pore pressure from the initial geometry
        u0, sigma0 = consolidation.initial_state(case, pos, material, kind)
    s0 = r0 = p0 = None
    pressure0 = np.zeros(n)
    if elastoplastic.active(case):  # the geostatic (K0) stress state of the elasto-plastic materials
        # the initial state uses no neighbour radius: re and n0 (1.0 here) serve the step only
        model = elastoplastic.ElastoPlastic(case, 1.0, 1.0)
        s0, r0, p0 = model.initial_state(pos, material, kind, u0)
        pressure0 = model.initial_pressure(pos, material, kind, p0, u0)  # the state's mean total stress
    return Particles(
        position=pos,
        velocity=velocity,
        pressure=pressure0,
        number_density=np.zeros(n),
        material=material,
        kind=kind,
        density=density.astype(np.float64),
        viscosity=viscosity.astype(np.float64),
        free_surface=np.zeros(n, dtype=bool),
        pore_pressure=u0,
        effective_stress0=sigma0,
        shear_strain=np.zeros(n) if rheology.active(case) else None,
        filtered_velocity=(np.zeros((n, case.dimension)) if rheology.active(case) and case.solver.shear_rate_filter > 0
                           else None),
        body=body,
        body_origin=pos[body >= 0].copy(),
        volume_fraction=rheology.initial_volume_fraction(case, material, kind),
        effective_pressure=p0 if p0 is not None else np.zeros(n) if rheology.granular_active(case) else None,
        stress=s0,
        yield_ratio=r0,
        plastic_strain=None if s0 is None else np.zeros(n),
        flow_number=np.zeros(n) if rheology.granular_active(case) else None,
    )


def fluid_height(case: Case) -> float:
    """Height (m) of the fluid from the lowest block bottom to the highest block top."""
    d = case.dimension - 1
    return max(b.max[d] for b in case.blocks) - min(b.min[d] for b in case.blocks)


def gravity_magnitude(case: Case) -> float:
    """|g| (m/s^2)."""
    return math.sqrt(sum(x * x for x in case.gravity))


def wave_speed(case: Case) -> float:
    """Gravity-wave speed sqrt(g H) (m/s) over the fluid height."""
    return math.sqrt(gravity_magnitude(case) * fluid_height(case))


def reference_speed(case: Case) -> float:
    """A velocity scale (m/s) for stability limits: free-fall speed over the fluid height."""
    g = gravity_magnitude(case)
    return math.sqrt(2.0 * g * fluid_height(case)) if g > 0 else 1.0
