#!/usr/bin/env python
"""Immersed granular columns, loose against dense (the set-up of Rondon, Pouliquen & Aussillous 2011), with the
mu(J) rheology and dilatancy: run-out, basal excess pore pressure while flowing, and when each stops.

cases/immersed_collapse.toml is the loose column (phi0 = 0.55, H0 = 4.8 cm); the dense one has phi0 = 0.60 and
H0 = 4.2 cm (the same grain volume) and the mixture density 0.60 x 2500 + 0.40 x 1000 = 1900 kg/m^3. Each is run
with the case's dilatancy and with K = 0. Reported against the experiment's findings (tests/data/granular_collapse.md):
the basal excess pore pressure is positive for the loose column and negative for the dense one while they flow; the
dense run-out is 0.5 +- 0.15 of the loose one; the loose column stops within about 5 s while the dense one still moves
at 10 s; with K = 0 the two run-outs are within 20% of each other.

    python scripts/immersed_collapse.py                    # the four runs, 10 s each (a few minutes each)
    python scripts/immersed_collapse.py --end-time 4 --only loose
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from mps_cli.case import CaseError, apply_overrides, load_raw, parse_case  # noqa: E402
from mps_cli.operators import FLUID  # noqa: E402
from mps_cli.particles import build_particles  # noqa: E402
from mps_cli.postprocess.deposit import deposit_front, p99_mean_speed, value_at  # noqa: E402
from mps_cli.simulation import Simulation  # noqa: E402

CASE = ROOT / "cases" / "immersed_collapse.toml"
COLUMNS = {"loose": {"phi": 0.55, "height": 0.048}, "dense": {"phi": 0.60, "height": 0.042}}
RHO_P, RHO_F = 2500.0, 1000.0  # kg/m^3, beads and fluid (Rondon et al. 2011)


def make_case(column: str, dilatancy: float | None = None, end_time: float | None = None,
              overrides: list[str] | None = None):
    """The case file with the `column`'s volume fraction, height and mixture density; `dilatancy` K (None: the
    case's)."""
    raw = load_raw(CASE)
    c = COLUMNS[column]
    beads = raw["materials"]["beads"]
    beads["density"] = c["phi"] * RHO_P + (1.0 - c["phi"]) * RHO_F
    beads["rheology"]["volume_fraction"] = c["phi"]
    if dilatancy is not None:
        beads["rheology"]["dilatancy"] = dilatancy
    raw["fluid"][0]["max"][1] = c["height"]
    raw["fluid"][1]["min"][1] = c["height"]
    if end_time is not None:
        raw["time"]["end_time"] = end_time
    raw["case"]["name"] = f"immersed_collapse_{column}"
    return parse_case(apply_overrides(raw, overrides or []), str(CASE))


FLOW_WINDOW = (0.1, 1.0)  # s: the first second of the collapse, while both columns flow


def basal_mean(times: np.ndarray, basal: np.ndarray, window=FLOW_WINDOW) -> tuple[float, float]:
    """(mean, two standard errors) of the basal u_e (Pa) over the snapshots in `window` (s). The snapshot values
    scatter by about +-100 Pa (the particles' pressure noise), so the sign is read from the mean and its error, not
    from one snapshot."""
    sel = (times >= window[0] - 1e-9) & (times <= window[1] + 1e-9)
    v = basal[sel]
    return float(v.mean()), float(2.0 * v.std(ddof=1) / np.sqrt(v.size)) if v.size > 1 else float("nan")


def measure(column: str, dilatancy: float | None = None, end_time: float | None = None,
            overrides: list[str] | None = None) -> dict:
    """Run one column in memory; front (m: the deposit's edge, mps_cli.postprocess.deposit) and mean basal
    u_e (Pa, the bottom row under the initial column) per snapshot, and the measures of the module docstring."""
    case = make_case(column, dilatancy, end_time, overrides)
    p = build_particles(case)
    l0 = case.spacing
    length = case.postprocess["boundary_a"]
    grains = np.flatnonzero((p.kind == FLUID) & (p.material == case.material_index("beads")))
    times, front, basal, positions = [], [], [], []

    def cb(parts, t, step):
        x = parts.position[grains]
        times.append(t)
        front.append(deposit_front(x[:, 0], l0))  # the deposit's edge (grains carried off in suspension not counted)
        base = (x[:, 1] < 1.5 * l0) & (x[:, 0] < length)
        basal.append(float(parts.pore_pressure[grains][base].mean()) if base.any() else 0.0)
        positions.append(x.copy())

    Simulation(case, p, on_output=cb).run()
    times, front, basal = np.array(times), np.array(front), np.array(basal)

    v99 = p99_mean_speed(times, positions)  # 99th percentile of the mean speed over the last 1 s, m/s
    stop = None  # the first time after which the front moves less than 1 mm in 1 s
    for i, t in enumerate(times):
        later = (times >= t) & (times <= t + 1.0 + 1e-9)
        if times[later][-1] >= t + 1.0 - 1e-9 and front[later].max() - front[i] < 1e-3:
            stop = float(t)
            break
    return {"column": column, "K": case.materials[0].rheology.dilatancy, "runout": float(front[-1] - length),
            "runout_rel": float((front[-1] - length) / length), "times": times, "front": front, "basal": basal,
            "basal_mean": basal_mean(times, basal),
            "front_stop": stop, "p99_at_5": value_at(times, v99, 5.0),
            "p99_end": value_at(times, v99, float(times[-1])),
            "end_time": float(times[-1])}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", choices=list(COLUMNS), default=None, help="one column (default both)")
    ap.add_argument("--end-time", type=float, default=None, help="s (default the case's 10 s)")
    ap.add_argument("--no-zero", action="store_true", help="skip the K = 0 runs")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE", help="a case key (repeat)")
    ap.add_argument("--save", type=Path, default=None, help="write each run's front and basal u_e against time "
                    "(CSV) into this folder")
    a = ap.parse_args(argv)
    cols = [a.only] if a.only else list(COLUMNS)
    variants = [(c, None) for c in cols] + ([] if a.no_zero else [(c, 0.0) for c in cols])
    try:
        for c, k in variants:
            make_case(c, k, a.end_time, a.sets)
    except CaseError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print("| column | K | run-out (L_inf - L0) / L0 | basal u_e over 0.1-1 s, mean +- 2 s.e. (Pa) | front stopped at (s) "
          "| p99 mean speed over 1 s at 5 s / at the end (mm/s) |")
    print("|---|---|---|---|---|---|")
    res = {}
    for c, k in variants:
        m = measure(c, k, a.end_time, a.sets)
        res[(c, m["K"])] = m
        if a.save is not None:
            a.save.mkdir(parents=True, exist_ok=True)
            np.savetxt(a.save / f"{c}_K{m['K']:g}.csv", np.column_stack([m["times"], m["front"], m["basal"]]),
                       delimiter=",", header="time_s,front_m,basal_excess_pore_pressure_Pa", comments="")
        fmt = (lambda v: "-" if v is None else f"{1e3 * v:.2f}")
        stop = "moving" if m["front_stop"] is None else f"{m['front_stop']:.1f}"
        print(f"| {c} | {m['K']:g} | {m['runout_rel']:.3f} | {m['basal_mean'][0]:.0f} +- {m['basal_mean'][1]:.0f} | "
              f"{stop} | {fmt(m['p99_at_5'])} / {fmt(m['p99_end'])} at {m['end_time']:g} s |", flush=True)
    ks = sorted({k for (_, k) in res})
    for k in ks:
        if ("loose", k) in res and ("dense", k) in res:
            print(f"K = {k:g}: dense / loose run-out = {res[('dense', k)]['runout'] / res[('loose', k)]['runout']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
