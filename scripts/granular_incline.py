#!/usr/bin/env python
"""A layer of dry beads on a bed tilted by theta, with a free toe: does the layer stand below its repose angle?

The layer (cases/granular_collapse.toml's glass beads: mu_s = tan 20.9 deg) lies on the floor of a tank tilted by
theta (gravity rotated: g = 9.81 (sin theta, -cos theta)), from the up-slope wall at x = 0 to x = L; beyond it
the floor is bare, so the toe is a free vertical face. A Coulomb layer collapses at its toe and, below the repose
angle, nowhere else: the mid part (x in L/4 .. 3L/4) is an infinite slope whose stress ratio tan theta is below
mu_s, so it stays at rest; above the repose angle the whole layer flows. Reported per snapshot: the 99th
percentile of the mean speed over the last 1 s of the mid part's grains (mps_cli.postprocess.deposit, the
project's "stopped" measure), at the end the mid part's mean down-slope speed by row, and the pressure of the
lower half of the mid part against the overburden rho g cos(theta) (top - y): its smallest, mean and largest over
the snapshots after 0.1 s (the friction the law gives is mu p', so a pressure 10% short is a friction 10% short).

    python scripts/granular_incline.py --angle 15 --angle 19 --angle 25
    python scripts/granular_incline.py --angle 15 --set solver.shear_rate_filter=0.05
    python scripts/granular_incline.py --angle 0 --newtonian 50 --end-time 1 --series   # the layer's pressure
    python scripts/granular_incline.py --case cases/elastoplastic_collapse.toml --angle 17.9 --angle 23.9
                                                     # the elasto-plastic beads at phi -+ 3 deg
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from mps_cli.case import CaseError, apply_overrides, load_raw, parse_case  # noqa: E402
from mps_cli.operators import FLUID  # noqa: E402
from mps_cli.particles import build_particles  # noqa: E402
from mps_cli.postprocess.deposit import p99_mean_speed, value_at  # noqa: E402
from mps_cli.postprocess.front import window_back  # noqa: E402
from mps_cli.simulation import Simulation  # noqa: E402

CASE = ROOT / "cases" / "granular_collapse.toml"


def make_case(angle: float, l0: float = 0.0025, rows: int = 12, length: float = 0.4, end_time: float = 2.5,
              overrides: list[str] | None = None, newtonian: float | None = None, case_file: Path = CASE):
    """The bead layer `rows` spacings deep and `length` m long on a floor tilted by `angle` (deg), in a tank 1.75
    `length` long (the toe free), to `end_time` s; `newtonian` (m^2/s): a Newtonian layer of that viscosity
    instead of the beads' mu(I) (the same density and implicit viscous solve)."""
    raw = load_raw(case_file)
    if newtonian is not None:
        raw["materials"]["beads"].pop("rheology")
        raw["materials"]["beads"]["kinematic_viscosity"] = newtonian
    th = math.radians(angle)
    raw["physics"]["gravity"] = [9.81 * math.sin(th), -9.81 * math.cos(th)]
    raw["particles"]["spacing"] = l0
    raw["fluid"][0]["max"] = [length, rows * l0]
    raw["tank"]["max"] = [1.75 * length, 2 * rows * l0]
    raw["time"]["end_time"] = end_time
    raw["time"]["output_interval"] = 0.1
    raw["postprocess"]["boundary_a"] = length
    raw["case"]["name"] = "granular_incline"
    raw["case"]["description"] = f"dry glass-bead layer on a {angle:g} deg incline, free toe"
    return parse_case(apply_overrides(raw, overrides or []), str(case_file))


def measure(angle: float, overrides: list[str] | None = None, end_time: float = 2.5, l0: float = 0.0025,
            rows: int = 12, length: float = 0.4, newtonian: float | None = None, case_file: Path = CASE) -> dict:
    """Run one layer in memory: times, the mid part's p99 mean speed over 1 s (m/s) per snapshot, and its mean
    down-slope speed over the last 1 s by row (m/s, bottom row first)."""
    case = make_case(angle, l0, rows, length, end_time, overrides, newtonian, case_file)
    p = build_particles(case)
    grains = np.flatnonzero(p.kind == FLUID)
    x0 = p.position[grains].copy()
    mid = (x0[:, 0] > 0.25 * length) & (x0[:, 0] < 0.75 * length)
    times, positions, ratio = [], [], []
    rho_g = case.materials[0].density * 9.81 * math.cos(math.radians(angle))  # Pa/m, the weight normal to the bed

    def cb(parts, t, step):
        x = parts.position[grains[mid]]
        times.append(t)
        positions.append(x.copy())
        # the lower half of the mid part: its pressure against the overburden rho g cos(theta) (top - y)
        top = float(np.percentile(x[:, 1], 99.5)) + 0.5 * l0
        low = x[:, 1] < 0.5 * rows * l0
        ratio.append(float(parts.pressure[grains[mid]][low].mean() / (rho_g * (top - x[low, 1])).mean()))

    Simulation(case, p, on_output=cb).run()
    times = np.array(times)
    v99 = p99_mean_speed(times, positions)
    j = int(window_back(times, 1.0)[-1])  # the snapshot 1 s before the last
    ux = (positions[-1][:, 0] - positions[j][:, 0]) / (times[-1] - times[j])
    row = np.floor(x0[mid, 1] / l0).astype(int)
    by_row = np.array([ux[row == r].mean() for r in range(rows)])
    return {"angle": angle, "times": times, "p99": v99, "by_row": by_row, "pressure_ratio": np.array(ratio),
            "repose": None if newtonian is not None else case.materials[0].rheology.friction_angle}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--angle", type=float, action="append", default=None, help="deg, repeatable (default 15 19 25)")
    ap.add_argument("--end-time", type=float, default=2.5, help="s (default 2.5)")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE", help="a case key (repeat)")
    ap.add_argument("--newtonian", type=float, default=None, metavar="NU",
                    help="a Newtonian layer of kinematic viscosity NU (m^2/s) instead of the beads")
    ap.add_argument("--case", type=Path, default=CASE, help="the case file of the beads (default "
                    "cases/granular_collapse.toml)")
    ap.add_argument("--series", action="store_true", help="also print the pressure / overburden of every snapshot")
    a = ap.parse_args(argv)
    angles = a.angle or [15.0, 19.0, 25.0]
    try:
        for ang in angles:
            make_case(ang, end_time=a.end_time, overrides=a.sets, newtonian=a.newtonian, case_file=a.case)
    except CaseError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print("| theta (deg) | mid part: p99 mean speed over 1 s at 1 / 1.5 / 2 / 2.5 s (mm/s) | mean down-slope speed by row, "
          "bottom to top, last 1 s (mm/s) | pressure / overburden, lower half, min / mean / max after 0.1 s |")
    print("|---|---|---|---|")
    for ang in angles:
        m = measure(ang, a.sets, a.end_time, newtonian=a.newtonian, case_file=a.case)
        at = [value_at(m["times"], m["p99"], t) for t in (1.0, 1.5, 2.0, 2.5)]
        at = ["-" if v is None else f"{1e3 * v:.2f}" for v in at]
        r = m["pressure_ratio"][m["times"] > 0.1 - 1e-9]
        print(f"| {ang:g} | {' / '.join(at)} | {' '.join(f'{1e3 * v:.2f}' for v in m['by_row'])} "
              f"| {r.min():.2f} / {r.mean():.2f} / {r.max():.2f} |", flush=True)
        if a.series:
            print("  pressure / overburden: " + " ".join(f"{t:.1f}:{v:.2f}" for t, v in zip(m["times"], m["pressure_ratio"])))
    return 0


if __name__ == "__main__":
    sys.exit(main())
