"""Ground-surface measures of a lateral-spreading run (the reference paper's Fig. 3).

Coordinates: x along the tank; the sand flows along ``flow_direction`` (-1:
towards -x, boundary B at x = 0 in hamada1998); "behind A" means upstream of
boundary A; the distance from the upstream end is ``|x0 - upstream_end|``.

* Surface displacement: the sand particles of the initial top row are tracked;
  their horizontal displacement (m, positive in the flow direction) is given
  against their initial distance from the upstream end.
* Displacement at boundary A: the median displacement of the tracked particles
  initially within the A window behind A (default 0 to 0.03 m: the three top-row
  particles nearest A at the paper's l0 = 0.01 m, six at 0.005 m; a fixed
  stretch of ground, so the same ground is measured at every spacing; the
  corner particle alone is dragged about by the water flowing over it, so one
  particle is not a robust measure). A spacing coarser than the window (no
  particle in it) takes the tracked particle nearest A.
* Plateau displacement: the mean displacement of the tracked particles whose
  initial distance behind A lies in the plateau window (default 0.4 m behind A
  to 0.2 m short of the upstream end: the flat part behind the slope, clear of
  the end wall).
* Surface profile: bins of a fixed width (default 0.02 m, never less than
  2 l0) on a fixed grid over the tank; in each the highest sand particle that
  has at least two other sand particles within 1.5 l0 (lone particles thrown
  up into the water are ignored); then a three-bin running mean (over the
  non-empty bins). Elevation is the particle centre (m). The bins are metres,
  not particles, so the profile and the slope fitted to it are smoothed over
  the same length at every spacing.
* Slope behind A: the angle (degrees, positive when the surface falls in the
  flow direction) of the least-squares line through the profile bins whose
  centres lie in the slope window (default 0 to 0.3 m behind A, the
  experiment's slope length).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

A_WINDOW = (0.0, 0.03)  # m behind A: the displacement at A
# m behind A: the displacement near A, off the sand's top corner. The corner's few particles (2-6) are carried by the
# water or not: in hamada1998 at l0 = 0.005 m a change of the solver tolerance from 1e-6 to 1e-7 moves the figure at
# A by 10 cm at 1 s (0.197 to 0.093 m) and this one by 0.7 cm (docs/validation/hamada1998.md, "The figure at A").
NEAR_A_WINDOW = (0.03, 0.10)
PROFILE_BIN = 0.02  # m, width of the profile bins (at least 2 l0)
SLOPE_WINDOW = (0.0, 0.3)  # m behind A
PLATEAU_START = 0.4  # m behind A
PLATEAU_END_MARGIN = 0.2  # m short of the upstream end


def top_row(position0: np.ndarray, mask: np.ndarray, l0: float) -> np.ndarray:
    """Indices of the particles of `mask` in the highest initial row, sorted by x."""
    y = position0[:, -1]
    top = mask & (y > y[mask].max() - 0.5 * l0)
    idx = np.nonzero(top)[0]
    return idx[np.argsort(position0[idx, 0])]


def surface_displacement(position0, position, idx, flow_direction: float = -1.0) -> np.ndarray:
    """Horizontal displacement (m, positive along flow_direction) of the tracked particles `idx`."""
    return flow_direction * (position[idx, 0] - position0[idx, 0])


def behind(x, x_a: float, flow_direction: float = -1.0):
    """Distance (m) of x behind (upstream of) boundary A."""
    return -flow_direction * (np.asarray(x) - x_a)


def displacement_at(position0, position, idx, x_a: float, window=A_WINDOW, flow_direction: float = -1.0) -> float:
    """Median displacement (m) of the tracked particles initially `window` = (d0, d1) m behind A; the tracked
    particle nearest A when none lies in the window (a spacing coarser than the window)."""
    d = surface_displacement(position0, position, idx, flow_direction)
    b = behind(position0[idx, 0], x_a, flow_direction)
    sel = (b >= window[0]) & (b <= window[1])
    if not sel.any():
        return float(d[np.argmin(np.abs(b))])
    return float(np.median(d[sel]))


def plateau_displacement(position0, position, idx, x_a: float, window, flow_direction: float = -1.0) -> float:
    """Mean displacement (m) of the tracked particles initially `window` = (d0, d1) m behind A."""
    d = surface_displacement(position0, position, idx, flow_direction)
    b = behind(position0[idx, 0], x_a, flow_direction)
    sel = (b >= window[0]) & (b <= window[1])
    return float(d[sel].mean()) if sel.any() else float("nan")


def attached(points: np.ndarray, l0: float, radius: float = 1.5, min_neighbours: int = 2) -> np.ndarray:
    """Mask of points with at least `min_neighbours` others within `radius` l0."""
    if len(points) == 0:
        return np.zeros(0, dtype=bool)
    counts = np.array([len(n) for n in cKDTree(points).query_ball_point(points, radius * l0)]) - 1
    return counts >= min_neighbours


def bin_maxima(x: np.ndarray, y: np.ndarray, width: float, lo: float, hi: float):
    """(bin centres, highest y per bin, NaN where empty) on bins `width` wide over [lo, hi] (m)."""
    nb = max(1, int(math.ceil((hi - lo) / width - 1e-9)))
    b = np.floor((x - lo) / width).astype(int)
    ok = (b >= 0) & (b < nb)
    h = np.full(nb, np.nan)
    np.fmax.at(h, b[ok], y[ok])
    return lo + (np.arange(nb) + 0.5) * width, h


def profile_bin_width(l0: float, width: float | None = PROFILE_BIN) -> float:
    """Width (m) of the profile bins: `width`, but at least 2 l0 (None: 2 l0)."""
    return 2.0 * l0 if width is None else max(float(width), 2.0 * l0)


def surface_profile(x: np.ndarray, y: np.ndarray, l0: float, lo: float, hi: float, keep_empty: bool = False,
                    width: float | None = None):
    """(bin centres, surface elevation) (m) of the particles (x, y) over [lo, hi]; see the module docstring.

    Bins `width` m wide, at least 2 l0 (None: 2 l0, the particle-scale profile). With keep_empty the grid is
    fixed (every bin of [lo, hi], NaN where empty), else empty bins are dropped.
    """
    keep = attached(np.column_stack([x, y]), l0)
    centres, h = bin_maxima(x[keep], y[keep], profile_bin_width(l0, width), lo, hi)
    good = ~np.isnan(h)
    hg = h[good]
    if len(hg) >= 3:
        hs = hg.copy()
        hs[1:-1] = (hg[:-2] + hg[1:-1] + hg[2:]) / 3.0
        h[good] = hs
    return (centres, h) if keep_empty else (centres[good], h[good])


def slope_angle(centres: np.ndarray, height: np.ndarray, x_a: float, window=SLOPE_WINDOW, flow_direction: float = -1.0) -> float:
    """Angle (degrees, positive when the surface falls along the flow) of the least-squares line
    through the profile bins whose centres lie `window` = (d0, d1) m behind A."""
    b = behind(centres, x_a, flow_direction)
    sel = (b >= window[0]) & (b <= window[1]) & ~np.isnan(height)
    if sel.sum() < 2:
        return float("nan")
    k = np.polyfit(centres[sel], height[sel], 1)[0]
    return float(math.degrees(math.atan(-flow_direction * k)))


def surface_height(x: np.ndarray, y: np.ndarray, l0: float, statistic=np.median) -> float:
    """Free-surface elevation (m) of a roughly flat fluid: `statistic` over bins 2 l0 wide of the
    highest particle per bin (the median is blind to lone splashes)."""
    w = 2.0 * l0
    lo = math.floor(float(x.min()) / w) * w  # bins on a grid anchored at x = 0
    _, h = bin_maxima(x, y, w, lo, float(x.max()) + 1e-12)
    return float(statistic(h[~np.isnan(h)]))
