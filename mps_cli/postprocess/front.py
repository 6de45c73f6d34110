"""Front position and residual column height of a collapsing fluid (dam break), and generic curves.

Definitions (used by ``mps postprocess`` and by the dam-break validation test):

* front: the most advanced particle still attached to the bulk along the floor
  (:func:`front_position`), plus l0/2 because the fluid edge lies half a spacing
  beyond the last particle centre;
* residual column height: the highest particle within 2 l0 of the wall behind
  the column, plus l0/2, measured from the floor;
* dam break (a case whose ``[reference]`` carries ``column_width`` L):
  ``T = t sqrt(2 g / L)``, ``Z = (front - wall) / L``, ``H / L``; the error
  against a reference curve is the mean of ``|Z(T_ref) - Z_ref| / Z_ref`` over
  the reference points with T in [0.4, 2.5].
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from ..case import DEFAULT_REST_WINDOW, flow_direction

DATA = Path(__file__).resolve().parents[1] / "data"

# reference curves shipped in mps_cli/data: (file, set) -> label
DAMBREAK_REFERENCES = {
    "martin_moyce": ("martin_moyce_1952_n2_2.csv", "lethe", "Martin & Moyce (1952), experiment"),
    "koshizuka_oka": ("koshizuka_oka_1996_dambreak.csv", "mps", "Koshizuka & Oka (1996), MPS"),
}
ERROR_WINDOW = (0.4, 2.5)  # T range of the dam-break front error
GATE_SHIFT = 0.175  # T shift for the experiment's gate-lift delay (docs/validation/dam-break.md)
REST_WINDOW = DEFAULT_REST_WINDOW  # s, default window of the mean-velocity ("displacement rate") curves (case/keys.py)


def front_position(x: np.ndarray, y: np.ndarray, l0: float, floor: float = 0.0, band: float = 3.0, gap: float = 2.0) -> float:
    """Front x (m): the most advanced particle still attached to the bulk along the floor.

    Particles within `band` l0 of the floor are sorted by x; walking from the
    bulk (smallest x) the front is the last particle before a gap wider than
    `gap` l0, so a lone spray particle ahead of the surge is not the front.
    """
    sel = np.sort(x[y < floor + band * l0])
    if sel.size == 0:
        return float("nan")
    jumps = np.nonzero(np.diff(sel) > gap * l0)[0]
    return float(sel[jumps[0]] if jumps.size else sel[-1])


def fluid_edge(x: np.ndarray, y: np.ndarray, l0: float, floor: float = 0.0, direction: float = 1.0) -> float:
    """Front of the fluid edge (m): :func:`front_position` in the flow direction (+1: +x, -1: -x) plus l0/2."""
    s = 1.0 if direction >= 0 else -1.0
    return s * (front_position(s * x, y, l0, floor) + 0.5 * l0)


def column_height(x: np.ndarray, y: np.ndarray, l0: float, wall: float, floor: float = 0.0, direction: float = 1.0) -> float:
    """Residual column height (m above the floor): highest particle within 2 l0 of `wall`, plus l0/2 (0 if none)."""
    s = 1.0 if direction >= 0 else -1.0
    near = s * (x - wall) < 2.0 * l0
    return float(y[near].max() + 0.5 * l0 - floor) if near.any() else 0.0


def window_back(times: np.ndarray, window: float) -> np.ndarray:
    """(n,) int: for each snapshot, the latest snapshot at least `window` seconds before it (-1: none)."""
    return np.searchsorted(times, times - window * (1.0 - 1e-9), side="right") - 1


def window_rates(times: np.ndarray, position: np.ndarray, mask: np.ndarray, frozen: np.ndarray,
                 window: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean velocity of each particle over the last `window` seconds, |x(t) - x(t - W')| / W' (m/s), with W' the
    span back to the latest snapshot at least `window` before t: the max and the 99th percentile over the particles
    in `mask` (not frozen at either end) per snapshot, NaN where no snapshot lies `window` back; and W' (s).

    A particle that only oscillates about a fixed place (the particle-scale noise of MPS) has a small mean velocity
    however fast it moves at an instant, so this is how fast the material still moves, where the instantaneous
    speed is how fast its fastest particle jiggles."""
    n = len(times)
    vmax, v99, span = np.full(n, np.nan), np.full(n, np.nan), np.full(n, np.nan)
    back = window_back(times, window)
    for i, j in enumerate(back):
        if j < 0:
            continue
        m = mask & ~frozen[i] & ~frozen[j]
        if not m.any():
            continue
        dt = float(times[i] - times[j])
        r = np.sqrt(((position[i][m] - position[j][m]) ** 2).sum(axis=1)) / dt
        vmax[i], v99[i], span[i] = float(r.max()), float(np.percentile(r, 99.0)), dt
    return vmax, v99, span


def generic_curves(run, material: str | None = None, direction: float | None = None,
                   window: float | None = None) -> dict[str, np.ndarray]:
    """Curves against time for any run: front (m), column height (m), kinetic energy, max speed (m/s) of all fluid
    particles and of the [postprocess] material's (max_speed_material; all fluid without one), and that material's
    99th-percentile speed (p99_speed_material, m/s: MPS particle noise aside, how fast the bulk still moves).
    The same material's mean velocity over the last `window` s (default [postprocess] rest_window, else
    ``REST_WINDOW``): max_rate_material and p99_rate_material (m/s, :func:`window_rates`), NaN before t = window.

    Kinetic energy sum(rho l0^d |u|^2 / 2) of the fluid particles (J per metre of depth in 2D).
    Particles the run froze (left the domain) are left out.
    `material` and `direction` default to the case's [postprocess] material and flow_direction (case.flow_direction).
    """
    case = run.case
    pp = case.postprocess
    material = material if material is not None else pp.get("material")
    direction = float(direction if direction is not None else flow_direction(pp))
    mask = run.material_mask(material)
    fluid = run.fluid
    l0, d = run.l0, case.dimension
    floor = case.tank.min[-1]
    wall = case.tank.min[0] if direction >= 0 else case.tank.max[0]
    rho = np.array([m.density for m in case.materials])[np.where(fluid, run.material, 0)]
    mass = np.where(fluid, rho * l0**d, 0.0)
    front, height, ke, vmax, vmat, v99 = [], [], [], [], [], []
    for i in range(len(run.times)):
        p, u = run.position[i], run.velocity[i]
        live = ~run.frozen[i]
        m, f = mask & live, fluid & live
        front.append(fluid_edge(p[m, 0], p[m, -1], l0, floor, direction))
        height.append(column_height(p[m, 0], p[m, -1], l0, wall, floor, direction))
        u2 = (u[f] ** 2).sum(axis=1)
        ke.append(0.5 * float((mass[f] * u2).sum()))
        vmax.append(float(np.sqrt(u2.max())) if u2.size else 0.0)
        um = (u[m] ** 2).sum(axis=1)
        vmat.append(float(np.sqrt(um.max())) if um.size else 0.0)
        v99.append(float(np.sqrt(np.percentile(um, 99.0))) if um.size else 0.0)
    if window is None:  # the case's, checked (> 0 s) by the schema when the case was read
        window = pp.get("rest_window", REST_WINDOW)
    window = float(window)
    rmax, r99, _ = window_rates(run.times, run.position, mask & fluid, run.frozen, window)
    out = {"time": run.times.copy(), "front": np.array(front), "column_height": np.array(height),
           "kinetic_energy": np.array(ke), "max_speed": np.array(vmax), "max_speed_material": np.array(vmat),
           "p99_speed_material": np.array(v99), "max_rate_material": rmax, "p99_rate_material": r99,
           "rate_window": window}
    L = case.reference.get("column_width")
    if L:
        g = math.sqrt(sum(c * c for c in case.gravity))
        out["T"] = run.times * math.sqrt(2.0 * g / L)
        out["Z"] = direction * (out["front"] - wall) / L
        out["H_over_L"] = out["column_height"] / L
    return out


def reference_curve(name: str, set_name: str | None = None) -> np.ndarray:
    """(T, value) pairs from a CSV in mps_cli/data (lines starting with # are comments)."""
    with open(DATA / name) as fh:
        rows = list(csv.DictReader(line for line in fh if not line.startswith("#")))
    if set_name is not None:
        rows = [r for r in rows if r["set"] == set_name]
    return np.array([(float(r["T"]), float(r["Z"] if "Z" in r else r["H"])) for r in rows])


def front_error(T: np.ndarray, Z: np.ndarray, ref: np.ndarray, window=ERROR_WINDOW, shift: float = 0.0) -> float:
    """Mean |Z(T_ref - shift) - Z_ref| / Z_ref over the reference points with T_ref in `window`
    (and T_ref - shift within the simulated range; NaN if none)."""
    tr = ref[:, 0] - shift
    sel = (ref[:, 0] >= window[0]) & (ref[:, 0] <= window[1]) & (tr >= T.min() - 1e-9) & (tr <= T.max() + 1e-9)
    if not sel.any():
        return float("nan")
    return float(np.mean(np.abs(np.interp(tr[sel], T, Z) - ref[sel, 1]) / ref[sel, 1]))


def dambreak_errors(T: np.ndarray, Z: np.ndarray) -> dict[str, float]:
    """Front errors against Martin & Moyce (also with the +0.175 gate shift) and Koshizuka & Oka."""
    mm = reference_curve(*DAMBREAK_REFERENCES["martin_moyce"][:2])
    ko = reference_curve(*DAMBREAK_REFERENCES["koshizuka_oka"][:2])
    return {
        "error_martin_moyce": front_error(T, Z, mm),
        "error_martin_moyce_shifted": front_error(T, Z, mm, shift=GATE_SHIFT),
        "error_koshizuka_oka": front_error(T, Z, ko),
    }
