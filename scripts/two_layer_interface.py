#!/usr/bin/env python
"""The two-layer still tank (0.1 m of sand under 0.1 m of water, tests/test_two_materials.py) under several schemes:
bottom pressure against the weight above, and the excess pressure over hydrostatic in the two rows on each side of
the sand-water interface (where the pressure-gradient schemes differ), averaged over the snapshots of 0.4-1.2 s.

    python scripts/two_layer_interface.py                      # the default scheme and the three other combinations
    python scripts/two_layer_interface.py --set density_average=particle --set gradient_correction=false

Excess = P - (rho_w g (H - max(y, H_s)) + rho_s g max(H_s - y, 0)) with H = 0.2 m the nominal water surface: the
top row's centres lie l0/2 below it with P = 0 there, so the water rows read about -rho_w g l0 / 2 = -49 Pa at
l0 = 0.01 m even for an exact hydrostatic field; the jump across the interface is what matters (issue target: at
most 15 Pa across the interface rows, bottom pressure within 1% of the weight).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mps_cli.case import parse_case  # noqa: E402
from mps_cli.operators import FLUID  # noqa: E402
from mps_cli.particles import build_particles  # noqa: E402
from mps_cli.simulation import Simulation  # noqa: E402

HS, HW, W, L0 = 0.1, 0.1, 0.3, 0.01  # sand layer, water layer, tank width, spacing (m): tests/test_two_materials.py
RHO_S, RHO_W, G = 1900.0, 1000.0, 9.8


def case(solver: dict):
    raw = {
        "case": {"name": "two_layer"}, "particles": {"spacing": L0}, "physics": {"gravity": [0.0, -G]},
        "materials": {"sand": {"density": RHO_S, "kinematic_viscosity": 1e-2},
                      "water": {"density": RHO_W, "kinematic_viscosity": 1e-6}},
        "fluid": [{"material": "sand", "min": [0, 0], "max": [W, HS]}, {"material": "water", "min": [0, HS], "max": [W, HS + HW]}],
        "tank": {"min": [0.0, 0.0], "max": [W, 0.3]},
        "time": {"end_time": 1.2, "step": 2e-3, "adaptive": True, "output_interval": 0.01},
        "solver": {"linear_solver": "cg", **solver},
    }
    return parse_case(raw, "two_layer")


def measure(solver: dict) -> dict:
    c = case(solver)
    p = build_particles(c)
    rec = []

    def cb(parts, t, step):
        if t < 0.4 - 1e-9:
            return
        x, y, P = parts.position[:, 0], parts.position[:, 1], parts.pressure
        inner = (parts.kind == FLUID) & (x > 3 * L0) & (x < W - 3 * L0)
        bottom = inner & (y < 1.5 * L0)
        weight = RHO_W * G * HW + RHO_S * G * (HS - y[bottom]).mean()
        excess = P - (RHO_W * G * (HS + HW - np.maximum(y, HS)) + RHO_S * G * np.maximum(HS - y, 0.0))
        rows = [float(excess[inner & (abs(y - (HS + k * L0)) < 0.5 * L0)].mean()) for k in (-1.5, -0.5, 0.5, 1.5)]
        rec.append((float(P[bottom].mean() / weight), rows))

    Simulation(c, p, on_output=cb).run()
    rows = np.mean([r[1] for r in rec], axis=0)
    return {"bottom_over_weight": float(np.mean([r[0] for r in rec])), "excess_rows_pa": rows.tolist(),
            "jump_pa": float(rows[1] - rows[2]), "jump_two_rows_pa": float(rows[0] - rows[3])}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--set", dest="sets", action="append", default=None, metavar="KEY=VALUE",
                    help="a [solver] key for one variant (repeat); default: four combinations of the two scheme keys")
    a = ap.parse_args(argv)
    if a.sets:
        from mps_cli.case import apply_overrides

        variants = [apply_overrides({}, [f"solver.{s}" for s in a.sets]).get("solver", {})]
    else:
        variants = [{}, {"density_average": "particle"}, {"gradient_correction": False},
                    {"density_average": "particle", "gradient_correction": False}]
    print("| solver | bottom / weight | excess at -1.5, -0.5, +0.5, +1.5 l0 from the interface (Pa) | "
          "jump across the two interface rows (Pa) |")
    print("|---|---|---|---|")
    for v in variants:
        m = measure(v)
        print(f"| {v or 'default'} | {m['bottom_over_weight']:.4f} | "
              + ", ".join(f"{e:.1f}" for e in m["excess_rows_pa"]) + f" | {m['jump_pa']:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
