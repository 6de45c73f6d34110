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

from .jit import PRANGE


# cells of radius/2, 5^d of them searched: 25/4 = 6.25 radius^2 of candidates in 2D instead of 9
CELLS_PER_RADIUS = 2
MAX_CELLS_PER_PARTICLE = 8  # grid size bound (cells per particle) before outliers are clamped


@njit(cache=True, parallel=PRANGE)
def _cell_coords(pos, lo, cell, ncell):
    n, dim = pos.shape
    cc = np.zeros((n, 3), dtype=np.int64)
    for i in prange(n):
        for d in range(dim):
            x = (pos[i, d] - lo[d]) / cell  # clamped in floating point: monotonic even for huge values
            if x >= ncell[d]:
                c = ncell[d] - 1
            elif x >= 0.0:
                c = int(x)
            else:  # below the grid (or NaN)
                c = 0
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
    order = np.empty(n, dtype=np.uint32)
    for i in range(n):
        f = flat[i]
        order[fill[f]] = i
        fill[f] += 1
    return count, order


@njit(cache=True)
def _sorted_positions(pos, order):
    """The positions in cell order (row q is particle order[q]), so the scan reads each cell's candidates from
    contiguous memory."""
    n, dim = pos.shape
    spos = np.empty((n, dim))
    for q in range(n):
        for d in range(dim):
            spos[q, d] = pos[order[q], d]
    return spos


@njit(cache=True, parallel=PRANGE)
def _scan(spos, cc, cell_start, order, ncell, reach, r2_big, r2_small, buf, cnt, buf_s, cnt_s):
    """One pass over the (2 reach + 1)^d cells around each particle: neighbours within the big radius into
    buf[i, :], those within the small radius also into buf_s[i, :]; counts into cnt, cnt_s
    (counted past the buffer width, so an overflow is seen and the caller can retry).

    The particles are visited in cell order and read from `spos` (the positions in cell order), so the
    candidates of a row of cells along x are one contiguous range; the lists are those of a scan in particle
    order, entry for entry."""
    n, dim = spos.shape
    cap, cap_s = buf.shape[1], buf_s.shape[1]
    for qi in prange(n):
        i = order[qi]
        k = 0
        ks = 0
        z0 = max(cc[i, 2] - reach, 0)
        z1 = min(cc[i, 2] + reach, ncell[2] - 1)
        y0 = max(cc[i, 1] - reach, 0)
        y1 = min(cc[i, 1] + reach, ncell[1] - 1)
        x0 = max(cc[i, 0] - reach, 0)
        x1 = min(cc[i, 0] + reach, ncell[0] - 1)
        for cz in range(z0, z1 + 1):
            for cy in range(y0, y1 + 1):
                row = (cz * ncell[1] + cy) * ncell[0]
                for q in range(cell_start[row + x0], cell_start[row + x1 + 1]):  # cells x0..x1: one range
                    if q == qi:
                        continue
                    r2 = 0.0
                    for d in range(dim):
                        dx = spos[q, d] - spos[qi, d]
                        r2 += dx * dx
                    if r2 < r2_big:
                        j = order[q]
                        if k < cap:
                            buf[i, k] = j
                        k += 1
                        if r2 < r2_small:
                            if ks < cap_s:
                                buf_s[i, ks] = j
                            ks += 1
        cnt[i] = k
        cnt_s[i] = ks


@njit(cache=True, parallel=PRANGE)  # 23 ms serial at 104k particles in 3D (175 neighbours each)
def _compact(buf, cnt, start, index):
    for i in prange(cnt.shape[0]):
        s = start[i]
        for k in range(cnt[i]):
            index[s + k] = buf[i, k]


def _csr(buf, cnt):
    start = np.zeros(cnt.shape[0] + 1, dtype=np.int64)
    np.cumsum(cnt, out=start[1:])
    index = np.empty(int(start[-1]), dtype=np.uint32)
    _compact(buf, cnt, start, index)
    return start.astype(np.uint64), index


def neighbor_lists(pos: np.ndarray, radius: float, small_radius: float, capacity: tuple[int, int] = (0, 0)):
    """CSR neighbour lists of all pairs closer than `radius` and than `small_radius` (m), from one search.

    Returns ``(start, index, small_start, small_index, widths)``: uint64
    ``start`` of length N+1 and uint32 ``index`` (neighbours of i are
    ``index[start[i]:start[i+1]]``, i excluded; unsigned types spare the
    kernels numba's negative-index test), the same for the small radius, and
    the largest neighbour counts. `capacity` is the width of the per-particle
    buffers the search fills; pass the `widths` of the previous call (plus a
    margin) so that one pass suffices; a buffer too narrow costs a second pass.
    """
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    n, dim = pos.shape
    lo, hi = pos.min(axis=0), pos.max(axis=0)
    cell = radius / CELLS_PER_RADIUS
    if np.prod(np.maximum(1.0, (hi - lo) / cell + 1.0)) > MAX_CELLS_PER_PARTICLE * n + 4096:
        # a few particles far away (a blow-up, a splash) would make the grid huge: grid the bulk only.
        # Particles outside it are clamped into the edge cells, which keeps every pair within `radius`
        # in cells within reach of each other (clamping moves no pair apart), so the lists stay exact.
        lo, hi = np.quantile(pos, 0.001, axis=0), np.quantile(pos, 0.999, axis=0)
        span = np.minimum((hi - lo) / cell + 1.0, (MAX_CELLS_PER_PARTICLE * n + 4096) ** (1.0 / dim))
        hi = lo + (span - 1.0) * cell
    ncell = np.ones(3, dtype=np.int64)
    ncell[:dim] = np.maximum(1, ((hi - lo) / cell).astype(np.int64) + 1)
    cc = _cell_coords(pos, lo, cell, ncell)
    cell_start, order = _bin_particles(cc, ncell)
    cell_start = cell_start.astype(np.uint64)
    spos = _sorted_positions(pos, order)
    cap, cap_s = max(int(capacity[0]), 1), max(int(capacity[1]), 1)
    cnt = np.empty(n, dtype=np.int64)
    cnt_s = np.empty(n, dtype=np.int64)
    while True:
        buf = np.empty((n, cap), dtype=np.uint32)
        buf_s = np.empty((n, cap_s), dtype=np.uint32)
        _scan(spos, cc, cell_start, order, ncell, CELLS_PER_RADIUS, radius * radius, small_radius * small_radius, buf, cnt,
              buf_s, cnt_s)
        need, need_s = (int(cnt.max()), int(cnt_s.max())) if n else (0, 0)
        if need <= cap and need_s <= cap_s:
            break
        cap, cap_s = max(need, 1), max(need_s, 1)
    return (*_csr(buf, cnt), *_csr(buf_s, cnt_s), (need, need_s))


def neighbor_list(pos: np.ndarray, radius: float):
    """CSR neighbour list ``(start, index)`` of all pairs closer than `radius` (m); see :func:`neighbor_lists`."""
    start, index, _, _, _ = neighbor_lists(pos, radius, 0.0)
    return start, index


def brute_force_neighbors(pos: np.ndarray, radius: float) -> list[set[int]]:
    """Reference O(N^2) search, for tests."""
    d2 = ((pos[:, None, :] - pos[None, :, :]) ** 2).sum(-1)
    out = []
    for i in range(len(pos)):
        js = np.nonzero(d2[i] < radius * radius)[0]
        out.append(set(int(j) for j in js if j != i))
    return out
