"""Measures of a granular deposit in 2D: its surface profile, the edge of the deposit, its steepest local slope and
when it stopped (the benchmarks mps_cli/validation/granular_*.py, immersed_collapse.py and elastoplastic_*.py; the
measures are defined in docs/validation/granular-collapse.md).

"Stopped" is the project's measure (issue 19): the 99th percentile of the grains' mean speed over the last
`window` seconds (:func:`mps_cli.postprocess.front.window_rates`) below 1 mm/s, and the deposit's edge moving less
than 2 mm over that window. The fastest particle at an instant is not the measure: it is particle noise.
"""

from __future__ import annotations

import math

import numpy as np

from .front import window_back, window_rates

STOP_SPEED = 1e-3  # m/s, 99th percentile of the mean speed over the window
STOP_WINDOW = 1.0  # s
STOP_FRONT = 2e-3  # m, motion of the deposit's edge over the window
SLOPE_WINDOW = 10  # spacings of the local-slope fit (over 5 l0 one particle l0/2 out of place moves it by 6 deg)


def surface_profile(x: np.ndarray, y: np.ndarray, l0: float) -> tuple[np.ndarray, np.ndarray]:
    """(column centres, top heights) in l0-wide columns from x = 0, m: the top grain's centre + l0/2 (NaN: empty)."""
    cols = np.floor(x / l0).astype(int)
    top = np.full(cols.max() + 1, np.nan)
    for c in np.unique(cols):
        top[c] = y[cols == c].max() + 0.5 * l0
    return (np.arange(top.size) + 0.5) * l0, top


def deposit_front(x: np.ndarray, l0: float) -> float:
    """x (m) of the outer edge of the deposit: the end of the unbroken run of occupied l0-wide columns from x = 0
    (gaps of one empty column bridged), so that single grains carried off ahead (in suspension, or bouncing) do not
    count."""
    occupied = np.zeros(int(np.floor(x.max() / l0)) + 2, dtype=bool)
    occupied[np.floor(x / l0).astype(int)] = True
    c = 0
    while c + 1 < occupied.size and (occupied[c + 1] or (c + 2 < occupied.size and occupied[c + 2])):
        c += 1
    return (c + 1) * l0


def max_slope(x: np.ndarray, y: np.ndarray, l0: float, top=None, window: int = SLOPE_WINDOW) -> tuple[float, float]:
    """(steepest local slope in degrees, falling with x; where, m) of the surface: a least-squares line through
    `window` + 1 occupied columns; `top`: a surface profile of the columns from x = 0 to use instead of that of
    (x, y)."""
    if top is None:
        top = surface_profile(x, y, l0)[1]
    xc = (np.arange(len(top)) + 0.5) * l0
    best, at = 0.0, float("nan")
    for i in range(top.size - window):
        seg = slice(i, i + window + 1)
        if np.isnan(top[seg]).any():
            continue
        ang = math.degrees(math.atan(-np.polyfit(xc[seg], top[seg], 1)[0]))
        if ang > best:
            best, at = ang, float(xc[i + window // 2])
    return best, at


def p99_mean_speed(times: np.ndarray, positions: list[np.ndarray], window: float = STOP_WINDOW) -> np.ndarray:
    """(n_snapshots,) m/s: the 99th percentile over the grains of their mean speed over the `window` seconds before
    each snapshot (NaN where no snapshot lies that far back). `positions`: the grains' (n, dim) positions per
    snapshot."""
    pos = np.asarray(positions)
    frozen = np.zeros(pos.shape[:2], dtype=bool)
    return window_rates(np.asarray(times), pos, np.ones(pos.shape[1], dtype=bool), frozen, window)[1]


def value_at(times: np.ndarray, values: np.ndarray, t: float):
    """values[i] (a float) at the snapshot of time t, or None where no snapshot lies at t or the value is NaN."""
    i = int(np.argmin(abs(np.asarray(times) - t)))
    return None if abs(times[i] - t) > 1e-6 or np.isnan(values[i]) else float(values[i])


def stop_time(times: np.ndarray, positions: list[np.ndarray], front: np.ndarray, speed: float = STOP_SPEED):
    """(t_stop or None, p99 mean speed (m/s) over the last full window): the earliest snapshot time t such that over
    [t, t + STOP_WINDOW] the 99th percentile of the grains' mean speed is below `speed` (m/s; STOP_SPEED, or the
    elasto-plastic sand's "stopped dead", postprocess.stress.STOPPED_DEAD) and the deposit's edge `front` (m, per
    snapshot) moves less than STOP_FRONT."""
    times = np.asarray(times)
    v99 = p99_mean_speed(times, positions)
    full = np.flatnonzero(~np.isnan(v99))
    if full.size == 0:
        return None, None
    back = window_back(times, STOP_WINDOW)
    for j in full:  # j: the window's end, i = back[j] its start
        i = int(back[j])
        if v99[j] < speed and abs(front[j] - front[i]) < STOP_FRONT:
            return float(times[i]), float(v99[full[-1]])
    return None, float(v99[full[-1]])
