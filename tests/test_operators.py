"""Operator unit tests: MPS constants, gradient, Laplacian and neighbour search on lattices."""

import numpy as np
import pytest

from mps_cli import operators as op
from mps_cli.neighbors import brute_force_neighbors, neighbor_list


def lattice(nx, ny, l0=0.01):
    x, y = np.meshgrid(np.arange(nx) * l0, np.arange(ny) * l0, indexing="ij")
    return np.stack([x.ravel(), y.ravel()], axis=1)


def interior(pos, margin):
    lo, hi = pos.min(0), pos.max(0)
    return np.all((pos > lo + margin) & (pos < hi - margin), axis=1)


@pytest.mark.parametrize("re_factor", [2.1, 3.1, 4.0])
def test_number_density_of_full_lattice_is_n0(re_factor):
    l0 = 0.01
    pos = lattice(21, 21, l0)
    re = re_factor * l0
    n0, lam, count0 = op.lattice_constants(re, l0, 2)
    start, index = neighbor_list(pos, re)
    n, count = op.number_density(pos, start, index, re)
    inner = interior(pos, re)
    assert np.allclose(n[inner], n0, rtol=1e-12)
    assert np.all(count[inner] == count0)
    # lambda = sum r^2 w / sum w over the same lattice (Koshizuka & Oka 1996)
    assert 0 < lam < re * re


def test_lattice_constants_known_values():
    # re = 2.1 l0 in 2D: 4 neighbours at l0, 4 at sqrt(2) l0, 4 at 2 l0
    n0, lam, c = op.lattice_constants(2.1, 1.0, 2)
    expected = 4 * (2.1 - 1) + 4 * (2.1 / np.sqrt(2) - 1) + 4 * (2.1 / 2 - 1)
    assert c == 12
    assert n0 == pytest.approx(expected, rel=1e-12)


def test_gradient_of_linear_field_is_exact_in_interior():
    l0 = 0.01
    pos = lattice(25, 25, l0)
    re = 2.1 * l0
    n0, _, _ = op.lattice_constants(re, l0, 2)
    phi = 3.0 * pos[:, 0] - 2.0 * pos[:, 1] + 1.0
    start, index = neighbor_list(pos, re)
    g = op.scalar_gradient(pos, phi, start, index, re, n0)
    inner = interior(pos, re)
    # exact on a full lattice (symmetric sums); tolerance: round-off only
    assert np.allclose(g[inner], [3.0, -2.0], atol=1e-9)


@pytest.mark.parametrize("re_factor", [2.1, 3.1])
def test_laplacian_of_quadratic_field_is_exact_in_interior(re_factor):
    l0 = 0.01
    pos = lattice(25, 25, l0)
    re = re_factor * l0
    n0, lam, _ = op.lattice_constants(re, l0, 2)
    phi = pos[:, 0] ** 2 + 2.0 * pos[:, 1] ** 2  # lap = 2 + 4 = 6
    start, index = neighbor_list(pos, re)
    lap = op.scalar_laplacian(pos, phi, start, index, re, n0, lam)
    inner = interior(pos, re)
    assert np.allclose(lap[inner], 6.0, rtol=1e-9)


@pytest.mark.parametrize("dim", [2, 3])
def test_neighbor_search_matches_brute_force(dim):
    rng = np.random.default_rng(1)
    pos = rng.uniform(0.0, 1.0, size=(600, dim))
    pos[:5] = pos[5]  # coincident points must not break it
    radius = 0.09
    start, index = neighbor_list(pos, radius)
    ref = brute_force_neighbors(pos, radius)
    for i in range(len(pos)):
        got = set(index[start[i]:start[i + 1]].tolist())
        assert got == ref[i]


@pytest.mark.parametrize("dim", [2, 3])
def test_neighbor_lists_keep_the_cell_order(dim):
    """Each list holds its neighbours cell by cell (the flat cell id ascending, x fastest) and by particle index
    within a cell, whatever order the scan visits the particles in: the order every kernel sums in, so a change of
    the scan leaves the results bit for bit (mps_cli/neighbors.py)."""
    from mps_cli.neighbors import CELLS_PER_RADIUS

    rng = np.random.default_rng(2)
    pos = rng.uniform(0.0, 1.0, size=(800, dim))
    radius = 0.11
    start, index = neighbor_list(pos, radius)
    cell = radius / CELLS_PER_RADIUS
    c = np.floor((pos - pos.min(axis=0)) / cell).astype(np.int64)
    nc = c.max(axis=0) + 1
    flat = c[:, 0] + nc[0] * c[:, 1] + (nc[0] * nc[1] * c[:, 2] if dim == 3 else 0)
    for i in range(len(pos)):
        js = index[start[i]:start[i + 1]].astype(np.int64)
        key = flat[js] * len(pos) + js
        assert np.all(np.diff(key) > 0), i


def test_viscous_term_of_linear_velocity_vanishes():
    # nu lap u = 0 for u linear in space (interior of a full lattice)
    l0 = 0.01
    pos = lattice(21, 21, l0)
    re = 3.1 * l0
    n0, lam, _ = op.lattice_constants(re, l0, 2)
    vel = np.stack([pos[:, 1], -pos[:, 0]], axis=1).copy()
    kind = np.zeros(len(pos), dtype=np.int8)
    nu = np.full(len(pos), 1e-3)
    rho = np.full(len(pos), 1000.0)
    start, index = neighbor_list(pos, re)
    a = op.viscous_acceleration(pos, vel, kind, nu, rho, start, index, re, n0, lam, 0)
    assert np.abs(a[interior(pos, re)]).max() < 1e-12


def test_neighbor_search_with_far_outliers_stays_exact_and_small():
    """A few particles thrown far away (a splash, a blow-up) must not blow up the cell grid; lists stay exact."""
    rng = np.random.default_rng(3)
    pos = rng.random((2000, 2))
    pos[:3] = [[1e6, -5e5], [1e6 + 0.01, -5e5], [-3e7, 2.0]]  # two outliers close to each other, one alone
    radius = 0.05
    start, index = neighbor_list(pos, radius)
    ref = brute_force_neighbors(pos, radius)
    got = [set(int(j) for j in index[start[i]:start[i + 1]]) for i in range(len(pos))]
    assert got == ref
    assert got[0] == {1} and got[2] == set()


def disordered_lattice(k, dim, l0, rng):
    """k^dim particles of a square lattice of spacing l0 (m), each moved by up to 0.2 l0 in every direction."""
    grids = np.meshgrid(*([np.arange(k) * l0] * dim), indexing="ij")
    return np.stack([g.ravel() for g in grids], axis=1) + rng.uniform(-0.2, 0.2, (k**dim, dim)) * l0


@pytest.mark.parametrize("dim", [2, 3])
def test_pressure_acceleration_applies_the_corrective_matrix_in_its_own_loop(dim):
    """The corrected pressure acceleration (the matrices summed inside the gradient loop) is M_i^-1 times the standard
    one, with M_i^-1 from gradient_correction; free-surface particles keep the standard one."""
    l0 = 0.01
    rng = np.random.default_rng(11)
    pos = disordered_lattice(12 if dim == 2 else 6, dim, l0, rng)
    re = 2.1 * l0
    n0, _, _ = op.lattice_constants(re, l0, dim)
    start, index = neighbor_list(pos, re)
    kind = np.zeros(len(pos), dtype=np.int8)
    surface = rng.random(len(pos)) < 0.2
    pressure = rng.uniform(0.0, 1000.0, len(pos))
    rho = rng.uniform(1000.0, 1900.0, len(pos))
    for pairwise in (False, True):
        plain = op.pressure_acceleration(pos, pressure, kind, rho, start, index, re, n0, pairwise, False, surface, 0.5)
        fused = op.pressure_acceleration(pos, pressure, kind, rho, start, index, re, n0, pairwise, True, surface, 0.5)
        minv = op.gradient_correction(pos, kind, surface, start, index, re, n0, 0.5)
        assert np.allclose(fused, np.einsum("nij,nj->ni", minv, plain), rtol=1e-12, atol=1e-12)
        assert np.array_equal(fused[surface], plain[surface])
        assert not np.allclose(fused[~surface], plain[~surface])


@pytest.mark.parametrize("dim", [2, 3])
def test_corrected_gradient_of_linear_field_is_exact_on_disordered_particles(dim):
    """Khayyer & Gotoh (2011) corrective matrix: M_i^-1 <grad phi>_i is exact for a linear phi, any arrangement."""
    l0 = 0.01
    rng = np.random.default_rng(7)
    pos = disordered_lattice(14 if dim == 2 else 7, dim, l0, rng)
    re = 2.1 * l0
    n0, _, _ = op.lattice_constants(re, l0, dim)
    grad = np.array([3.0, -2.0, 0.5][:dim])
    phi = pos @ grad + 1.0
    start, index = neighbor_list(pos, re)
    kind = np.zeros(len(pos), dtype=np.int8)
    surface = np.zeros(len(pos), dtype=np.bool_)
    raw = op.scalar_gradient(pos, phi, start, index, re, n0)
    minv = op.gradient_correction(pos, kind, surface, start, index, re, n0, 0.5)
    corrected = np.einsum("nij,nj->ni", minv, raw)
    inner = interior(pos, re + 0.2 * l0)
    assert np.abs(raw[inner] - grad).max() > 1e-2  # the standard gradient is off on disordered particles
    assert np.allclose(corrected[inner], grad, atol=1e-9)  # round-off only


def test_density_and_divergence_matches_number_density_and_is_exact_for_a_linear_field():
    """The fused kernel of the mixed source: its n and count are number_density's bit for bit, and its MPS divergence
    of u = G r is trace(G) on a full lattice (the sum (d/n0) sum_j w_ij x_ij^2 / r_ij^2 is 1 by the lattice's
    symmetry; Koshizuka & Oka 1996's operators); dummies get 0."""
    l0 = 0.01
    pos = lattice(25, 25, l0)
    re = 2.1 * l0
    n0, _, _ = op.lattice_constants(re, l0, 2)
    G = np.array([[1.5, 0.3], [-0.7, -0.4]])
    vel = pos @ G.T
    kind = np.zeros(len(pos), dtype=np.int8)
    kind[:5] = op.DUMMY
    start, index = neighbor_list(pos, re)
    n, count, div = op.density_and_divergence(pos, vel, kind, start, index, re, n0)
    n_ref, count_ref = op.number_density(pos, start, index, re)
    assert np.array_equal(n, n_ref) and np.array_equal(count, count_ref)
    inner = interior(pos, re)
    assert np.allclose(div[inner], np.trace(G), atol=1e-9)  # round-off only
    assert np.all(div[:5] == 0.0)


@pytest.mark.parametrize("pairwise", [True, False])
def test_pressure_matrix_matches_a_brute_force_assembly(pairwise):
    """pressure.assemble (one pass over the lists, rows packed) against the module docstring's equation summed pair
    by pair in Python: Dirichlet rows the identity and their columns eliminated, dummies left out, the diagonal first
    in each row; symmetric for the pairwise density."""
    from mps_cli import pressure as ppe

    l0 = 0.01
    rng = np.random.default_rng(7)
    pos = lattice(12, 10, l0) + rng.normal(0.0, 0.1 * l0, (120, 2))
    n_rows = 110  # the last 10 particles stand for dummies
    kind = np.zeros(120, dtype=np.int8)
    kind[n_rows:] = op.DUMMY
    rho = np.where(rng.random(120) < 0.5, 1000.0, 1900.0)
    dirichlet = rng.random(n_rows) < 0.2
    re = 3.1 * l0
    n0, lam, _ = op.lattice_constants(re, l0, 2)
    alpha, dt = 1e-9, 1e-3
    start, index = neighbor_list(pos, re + 0.3 * l0)  # a list with a skin, as the stepper's
    A = ppe.assemble(pos, kind, rho, dirichlet, start, index, re, n0, lam, alpha, dt, pairwise, n_rows).toarray()
    ref = np.zeros((n_rows, n_rows))
    coef = 4.0 / (n0 * lam)
    for i in range(n_rows):
        if dirichlet[i]:
            ref[i, i] = 1.0
            continue
        ref[i, i] = alpha / dt**2 * (1.0 if pairwise else rho[i])
        for j in range(n_rows):
            r = np.linalg.norm(pos[j] - pos[i])
            if j == i or r >= re:
                continue
            c = coef * (re / r - 1.0) * (2.0 / (rho[i] + rho[j]) if pairwise else 1.0)
            ref[i, i] += c
            if not dirichlet[j]:
                ref[i, j] = -c
    assert np.allclose(A, ref, rtol=1e-12, atol=0.0)
    if pairwise:
        assert np.array_equal(A, A.T)
    M = ppe.assemble(pos, kind, rho, dirichlet, start, index, re, n0, lam, alpha, dt, pairwise, n_rows)
    assert all(M.indices[M.indptr[i]] == i for i in range(n_rows))  # the diagonal first (the AMG solve reads it so)
