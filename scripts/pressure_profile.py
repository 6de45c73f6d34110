#!/usr/bin/env python
"""Row-averaged pressure of a still tank: where the bottom pressure departs from rho g h.

    python scripts/pressure_profile.py                    # 0.1 m sand under 0.1 m water (the two-layer test)
    python scripts/pressure_profile.py --water            # 0.2 m of water in the same tank
    python scripts/pressure_profile.py --set solver.gradient_correction=false --set solver.collision_distance=0.5

The tank of tests/test_two_materials.py (0.3 m wide, l0 = 0.01 m) is run to 1.2 s and sampled every 5 ms
after 0.4 s. For each particle row (by height) away from the side walls it prints the mean height, the mean
pressure, the expected weight of the layers above the row's centre (each particle carries l0^2; the water
surface at the top of the initial blocks) and the pressure drop to the row above in units of rho g l0 of that
row's material (1.000 in a hydrostatic interior), then the bottom row's pressure against the expectation.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from mps_cli.case import apply_overrides, parse_case
from mps_cli.operators import FLUID
from mps_cli.particles import build_particles
from mps_cli.simulation import Simulation

L0, W, HS, HW, G = 0.01, 0.3, 0.1, 0.1, 9.8  # spacing, tank width, sand and water layers (m), gravity (m/s^2)
RHO = {"sand": 1900.0, "water": 1000.0}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--water", action="store_true", help="water only (0.2 m) instead of sand under water")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                    help="case override as for mps run --set, repeatable (e.g. solver.gradient_correction=false)")
    a = ap.parse_args(argv)
    lower = "water" if a.water else "sand"
    raw = {
        "case": {"name": "pressure_profile"},
        "particles": {"spacing": L0},
        "physics": {"gravity": [0.0, -G]},
        "materials": {"sand": {"density": RHO["sand"], "kinematic_viscosity": 1e-2},
                      "water": {"density": RHO["water"], "kinematic_viscosity": 1e-6}},
        "fluid": [{"material": lower, "min": [0.0, 0.0], "max": [W, HS]},
                  {"material": "water", "min": [0.0, HS], "max": [W, HS + HW]}],
        "tank": {"min": [0.0, 0.0], "max": [W, 0.3]},
        "time": {"end_time": 1.2, "step": 2e-3, "adaptive": True, "output_interval": 0.005},
        "solver": {"linear_solver": "cg"},
    }
    case = parse_case(apply_overrides(raw, a.overrides), "pressure_profile")
    case = dataclasses.replace(case, time=dataclasses.replace(case.time, output_interval=0.005))
    names = [m.name for m in case.materials]
    samples = []

    def record(parts, t, step):
        if t < 0.4 - 1e-9:
            return
        f = parts.kind == FLUID
        x, y = parts.position[f, 0], parts.position[f, 1]
        keep = (x > 3 * L0) & (x < W - 3 * L0)
        samples.append((y[keep], parts.pressure[f][keep], parts.material[f][keep]))

    Simulation(case, build_particles(case), on_output=record).run()
    y, p, m = (np.concatenate([s[k] for s in samples]) for k in range(3))
    rows = np.round((y - 0.5 * L0) / L0).astype(int)
    rho_lower = RHO[lower]

    def expected(yc):  # weight of the layers above height yc per unit width (Pa)
        return G * (RHO["water"] * (HS + HW - max(yc, HS)) + rho_lower * max(HS - yc, 0.0))

    print(f"{lower} under water, overrides {a.overrides or 'none'}; {len(samples)} samples over 0.4-1.2 s")
    print(" row   y (m)   P (Pa)  expected  drop to next row / (rho g l0)")
    prev = None
    for r in range(rows.min(), rows.max() + 1):
        k = rows == r
        if not k.any():
            continue
        yc, pc = float(y[k].mean()), float(p[k].mean())
        rho = RHO[names[int(np.round(m[k].mean()))]]
        drop = "" if prev is None else f"{(prev - pc) / (rho * G * L0):.3f}"
        print(f"{r:4d} {yc:7.4f} {pc:8.1f} {expected(yc):8.1f}  {drop}")
        prev = pc
    b = rows == 0
    print(f"bottom row: P / expected = {p[b].mean() / expected(float(y[b].mean())):.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
