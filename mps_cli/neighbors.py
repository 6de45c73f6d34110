"""Neighbour search: a cell-linked list giving, for every particle, the
particles closer than a search radius (numba).

The list is stored in CSR form: the neighbours of particle i are
``index[start[i]:start[i+1]]`` (i itself excluded). It is built with a
radius ``re_max + skin`` so that it stays valid while no particle has moved by
more than ``skin / 2`` since the build (checked by the stepper), which lets
one search serve every phase of a time step. 2D and 3D share one code path:
a 2D case is a 3D grid one cell thick.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(cache=True)
def _cell_coords(pos, lo, cell, ncell):
    n, dim = pos.shape
    cc = np.zeros((n, 3), dtype=np.int64)
    for i in range(n):
        for d in range(dim):
            c = int((pos[i, d] - lo[d]) / cell)
            if c < 0:
                c = 0
            if c >= ncell[d]:
                c = ncell[d] - 1
            cc[i, d] = c
    return cc


@njit(cache=True)
def _bin_particles(cc, ncell):
    """Counting sort of particles by flat cell id -> (cell_start, order)."""
    n = cc.shape[0]
    total = ncell[0] * ncell[1] * ncell[2]
    count = np.zeros(total + 1, dtype=np.int64)
    flat = np.empty(n, dtype=np.int64)
    for i in range(n):
        f = (cc[i, 2] * ncell[1] + cc[i, 1]) * ncell[0] + cc[i, 0]
        flat[i] = f
        count[f + 1] += 1
    for c in range(total):
        count[c + 1] += count[c]
    fill = count[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        f = flat[i]
        order[fill[f]] = i
        fill[f] += 1
    return count, order


@njit(cache=True, parallel=True)
def _scan(pos, cc, cell_start, order, ncell, radius2, start, index, fill_pass):
    n, dim = pos.shape
    for i in prange(n):
        k = 0
        if fill_pass:
            k = start[i]
        z0 = max(cc[i, 2] - 1, 0)
        z1 = min(cc[i, 2] + 1, ncell[2] - 1)
        y0 = max(cc[i, 1] - 1, 0)
        y1 = min(cc[i, 1] + 1, ncell[1] - 1)
        x0 = max(cc[i, 0] - 1, 0)
        x1 = min(cc[i, 0] + 1, ncell[0] - 1)
        for cz in range(z0, z1 + 1):
            for cy in range(y0, y1 + 1):
                for cx in range(x0, x1 + 1):
                    f = (cz * ncell[1] + cy) * ncell[0] + cx
                    for q in range(cell_start[f], cell_start[f + 1]):
                        j = order[q]
                        if j == i:
                            continue
                        r2 = 0.0
                        for d in range(dim):
                            dx = pos[j, d] - pos[i, d]
                            r2 += dx * dx
                        if r2 < radius2:
                            if fill_pass:
                                index[k] = j
                            k += 1
        if not fill_pass:
            start[i + 1] = k


@njit(cache=True)
def neighbor_list(pos, radius):
    """CSR neighbour list of all pairs closer than `radius` (m).

    Returns ``(start, index)`` with uint64 ``start`` of length N+1 and uint32
    ``index``; neighbours of i are ``index[start[i]:start[i+1]]``. Unsigned
    types spare the kernels numba's negative-index test on every neighbour
    access (about 1.5-2x on the particle loops).
    """
    n, dim = pos.shape
    lo = np.empty(dim)
    hi = np.empty(dim)
    for d in range(dim):
        lo[d] = pos[:, d].min()
        hi[d] = pos[:, d].max()
    ncell = np.ones(3, dtype=np.int64)
    for d in range(dim):
        ncell[d] = max(1, int((hi[d] - lo[d]) / radius) + 1)
    cc = _cell_coords(pos, lo, radius, ncell)
    cell_start, order = _bin_particles(cc, ncell)
    start = np.zeros(n + 1, dtype=np.int64)
    dummy = np.empty(0, dtype=np.uint32)
    _scan(pos, cc, cell_start, order, ncell, radius * radius, start, dummy, False)
    for i in range(n):
        start[i + 1] += start[i]
    index = np.empty(start[n], dtype=np.uint32)
    _scan(pos, cc, cell_start, order, ncell, radius * radius, start, index, True)
    return start.astype(np.uint64), index


@njit(cache=True, parallel=True)
def _count_near(pos, start, index, radius2, count):
    for i in prange(pos.shape[0]):
        c = 0
        for q in range(start[i], start[i + 1]):
            j = index[q]
            r2 = 0.0
            for d in range(pos.shape[1]):
                dx = pos[j, d] - pos[i, d]
                r2 += dx * dx
            if r2 < radius2:
                c += 1
        count[i + 1] = c


@njit(cache=True, parallel=True)
def _fill_near(pos, start, index, radius2, near_start, near_index):
    for i in prange(pos.shape[0]):
        k = near_start[i]
        for q in range(start[i], start[i + 1]):
            j = index[q]
            r2 = 0.0
            for d in range(pos.shape[1]):
                dx = pos[j, d] - pos[i, d]
                r2 += dx * dx
            if r2 < radius2:
                near_index[k] = j
                k += 1


def sublist(pos, start, index, radius):
    """The pairs of a CSR neighbour list closer than a smaller `radius` (m), as a CSR list of its own.

    The stepper keeps one list at the Laplacian radius and this one at the
    number-density radius (about 15 instead of 36 neighbours in 2D), so the
    kernels of the small radius do not walk the large list.
    """
    n = pos.shape[0]
    count = np.zeros(n + 1, dtype=np.int64)
    _count_near(pos, start, index, radius * radius, count)
    near_start = np.cumsum(count)
    near_index = np.empty(int(near_start[-1]), dtype=np.uint32)
    _fill_near(pos, start, index, radius * radius, near_start, near_index)
    return near_start.astype(np.uint64), near_index


def brute_force_neighbors(pos: np.ndarray, radius: float) -> list[set[int]]:
    """Reference O(N^2) search, for tests."""
    d2 = ((pos[:, None, :] - pos[None, :, :]) ** 2).sum(-1)
    out = []
    for i in range(len(pos)):
        js = np.nonzero(d2[i] < radius * radius)[0]
        out.append(set(int(j) for j in js if j != i))
    return out
