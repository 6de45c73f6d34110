"""Lateral spreading (the reference paper's Fig. 3): displacement curves, surface profiles, derived numbers.

Applies to a case whose ``[postprocess]`` table names the ``material`` (the
sand) and ``boundary_a`` (m, x of the removed partition). Optional keys:
``flow_direction`` (+1 / -1, default -1), ``upstream_end`` (m, default the tank
wall behind the sand), ``a_window``, ``slope_window`` and ``plateau_window``
([d0, d1], m behind A) and ``profile_bin`` (m); defaults in :mod:`.surface`.
Every measure is over a fixed stretch of ground in metres, so the same ground is
measured at every particle spacing. Definitions: :mod:`.surface`.

Reference values come from the case's ``[reference]`` table:
``paper_mps.<base>`` (a list aligned with ``paper_mps.times``) or
``paper_mps.<base>_at_<t>s`` (one time), and the experiment's final values
``experiment.<key>``, for

=================  ==============================  ==============================
quantity           paper_mps base                  experiment key
=================  ==============================  ==============================
displacement at A  displacement_at_boundary_a      displacement_at_boundary_a
plateau            displacement_far_field          displacement_far_field
slope behind A     slope_deg                       residual_slope_deg
=================  ==============================  ==============================
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import surface as sf
from ..case import flow_direction
from .rundir import Run

QUANTITIES = {  # name: (paper_mps base, experiment key, unit)
    "disp_a": ("displacement_at_boundary_a", "displacement_at_boundary_a", "m"),
    "plateau": ("displacement_far_field", "displacement_far_field", "m"),
    "slope": ("slope_deg", "residual_slope_deg", "deg"),
}
LABELS = {"disp_a": "displacement at A", "plateau": "plateau displacement", "slope": "slope behind A",
          "disp_near_a": "displacement near A"}


@dataclass(frozen=True)
class LateralConfig:
    material: str
    x_a: float  # m
    upstream_end: float  # m
    flow_direction: float  # +1 or -1
    slope_window: tuple[float, float]  # m behind A
    plateau_window: tuple[float, float]  # m behind A
    a_window: tuple[float, float] = sf.A_WINDOW  # m behind A
    near_a_window: tuple[float, float] = sf.NEAR_A_WINDOW  # m behind A
    profile_bin: float = sf.PROFILE_BIN  # m, requested width of the profile bins (at least 2 l0 is used)

    def as_dict(self) -> dict:
        return {"material": self.material, "boundary_a_m": self.x_a, "upstream_end_m": self.upstream_end,
                "flow_direction": self.flow_direction, "a_window_m_behind_a": list(self.a_window),
                "near_a_window_m_behind_a": list(self.near_a_window),
                "slope_window_m_behind_a": list(self.slope_window),
                "plateau_window_m_behind_a": list(self.plateau_window), "profile_bin_m": self.profile_bin,
                "definitions": DEFINITIONS}


# The definitions as summary.json states them (mps_cli/postprocess/surface.py has the details)
DEFINITIONS = {
    "displacement": "horizontal displacement (m, positive in the flow direction) of the sand particles of the initial "
                    "top row, against their initial distance from the upstream end",
    "disp_a": "median displacement of the top-row particles initially within a_window behind A (the one nearest A "
              "when none is)",
    "disp_near_a": "median displacement of the top-row particles initially within near_a_window behind A: the figure "
                   "at A off the sand's top corner, whose few particles the water carries or not",
    "plateau": "mean displacement of the top-row particles initially within plateau_window behind A",
    "profile": "highest attached sand particle per bin of max(profile_bin, 2 l0) m, then a three-bin running mean",
    "slope": "angle (deg, positive falling in the flow direction) of the least-squares line through the profile bins "
             "whose centres lie within slope_window behind A",
}


def lateral_config(run: Run) -> LateralConfig | None:
    """The lateral-spreading settings of the run's case, or None when its [postprocess] has no material/boundary_a."""
    pp = run.case.postprocess
    if "material" not in pp or "boundary_a" not in pp:
        return None
    fd = float(flow_direction(pp))
    tank = run.case.tank
    up = float(pp.get("upstream_end", tank.max[0] if fd < 0 else tank.min[0]))
    xa = float(pp["boundary_a"])
    extent = abs(up - xa)
    aw = tuple(float(v) for v in pp.get("a_window", sf.A_WINDOW))
    nw = tuple(float(v) for v in pp.get("near_a_window", sf.NEAR_A_WINDOW))
    sw = tuple(float(v) for v in pp.get("slope_window", sf.SLOPE_WINDOW))
    pw = tuple(float(v) for v in pp.get("plateau_window", (sf.PLATEAU_START, extent - sf.PLATEAU_END_MARGIN)))
    run.material_mask(pp["material"])  # checks the material exists
    return LateralConfig(str(pp["material"]), xa, up, fd, sw, pw, aw, nw, float(pp.get("profile_bin", sf.PROFILE_BIN)))


def reference_value(reference: dict, quantity: str, t: float) -> tuple[float | None, float | None]:
    """(paper's MPS value at time t, experiment's final value) of `quantity`, None where the case has none."""
    base, exp_key, _ = QUANTITIES[quantity]
    paper = reference.get("paper_mps", {}) or {}
    exp = reference.get("experiment", {}) or {}
    pv = None
    times, vals = paper.get("times"), paper.get(base)
    if isinstance(vals, list) and isinstance(times, list) and len(vals) == len(times):
        for tt, v in zip(times, vals):
            if abs(float(tt) - t) < 1e-6:
                pv = float(v)
    elif isinstance(vals, (int, float)):
        pv = float(vals)
    key = f"{base}_at_{t:g}s"
    if pv is None and isinstance(paper.get(key), (int, float)):
        pv = float(paper[key])
    ev = exp.get(exp_key)
    return pv, (float(ev) if isinstance(ev, (int, float)) else None)


def centre_slice(run: Run, p: np.ndarray, half: float) -> np.ndarray:
    """(...) bool of positions p (..., dim) m: in 3D the particles within `half` (m) of the tank's mid-plane across
    the flow (y); in 2D all."""
    if run.case.dimension == 2:
        return np.ones(p.shape[:-1], dtype=bool)
    tk = run.case.tank
    return np.abs(p[..., 1] - 0.5 * (tk.min[1] + tk.max[1])) <= half + 1e-9 * run.l0


def analyse(run: Run, cfg: LateralConfig, indices: list[int]) -> dict:
    """Displacement curves, profiles and derived numbers at the snapshots `indices`; in 3D on the centre slice
    (the top-row particles within l0/2 of the mid-plane at t = 0, the profile of the sand within l0 of it).

    Returns {"distance" (M,) m from the upstream end of the tracked particles, "x0" (M,) m,
    "displacement" [(M,) m per time], "profile_x" (B,) m, "profile" [(B,) m: initial, then per time],
    "metrics" [per time: {time, disp_a, plateau, slope (+ _paper, _experiment, _diff_paper, _diff_experiment),
    disp_near_a}]}.
    """
    l0 = run.l0
    sand = run.material_mask(cfg.material)
    p0 = run.position[0]
    idx = sf.top_row(p0, sand & centre_slice(run, p0, 0.5 * l0), l0)
    lo, hi = run.case.tank.min[0], run.case.tank.max[0]

    def profile(i):
        p = run.position[i]
        s = sand & ~run.frozen[i] & centre_slice(run, p, l0)
        return sf.surface_profile(p[s, 0], p[s, -1], l0, lo, hi, keep_empty=True, width=cfg.profile_bin)

    px, h0 = profile(0)
    out = {"distance": np.abs(p0[idx, 0] - cfg.upstream_end), "x0": p0[idx, 0], "displacement": [],
           "profile_x": px, "profile": [h0], "metrics": []}
    for i in indices:
        p = run.position[i]
        t = float(run.times[i])
        out["displacement"].append(sf.surface_displacement(p0, p, idx, cfg.flow_direction))
        _, h = profile(i)
        out["profile"].append(h)
        m = {"time": t,
             "disp_a": sf.displacement_at(p0, p, idx, cfg.x_a, cfg.a_window, cfg.flow_direction),
             "plateau": sf.plateau_displacement(p0, p, idx, cfg.x_a, cfg.plateau_window, cfg.flow_direction),
             "slope": sf.slope_angle(px, h, cfg.x_a, cfg.slope_window, cfg.flow_direction),
             "disp_near_a": sf.displacement_at(p0, p, idx, cfg.x_a, cfg.near_a_window, cfg.flow_direction)}
        for q in QUANTITIES:
            pv, ev = reference_value(run.case.reference, q, t)
            m[f"{q}_paper"], m[f"{q}_experiment"] = pv, ev
            m[f"{q}_diff_paper"] = None if pv is None else m[q] - pv
            m[f"{q}_diff_experiment"] = None if ev is None else m[q] - ev
        out["metrics"].append(m)
    return out


def experiment_curve(reference: dict, cfg: LateralConfig):
    """The experiment's displacement against distance from the upstream end as the paper states it
    (value at A, linear drop over slope_length, constant far-field value behind), or None."""
    exp = reference.get("experiment", {}) or {}
    try:
        da, dff, ls = (float(exp[k]) for k in ("displacement_at_boundary_a", "displacement_far_field", "slope_length"))
    except (KeyError, TypeError, ValueError):
        return None
    a = abs(cfg.x_a - cfg.upstream_end)  # distance of A from the upstream end
    return np.array([0.0, a - ls, a]), np.array([dff, dff, da])
