#!/usr/bin/env python
"""Still-water diagnostics of cases/hydrostatic.toml: particle noise and bottom pressure over time windows.

    python scripts/hydrostatic_check.py                              # the shipped case, to 1.5 s
    python scripts/hydrostatic_check.py --end-time 4 --set solver.gradient_correction=false   # the paper's gradient
    python scripts/hydrostatic_check.py --set 'fluid[0].max=[0.3, 0.2]' --set 'tank.max=[0.3, 0.3]'   # another tank
    NUMBA_NUM_THREADS=1 python scripts/hydrostatic_check.py --set solver.tolerance=1e-6

Prints, every 0.1 s, the rms and maximum fluid speed and where the fastest
particle is, then after the start-up transient (t >= 0.5 s): the mean rms
speed, the largest particle speed, the highest particle, and the bottom
pressure against rho g h (h below the P = 0 surface row at H - l0/2, the
reference the validation test uses) averaged over 0.5-1.5 s and over the whole
run. Different solver settings or thread counts give different realisations
of the particle noise; compare several before drawing conclusions.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from mps_cli.case import load_case
from mps_cli.operators import FLUID
from mps_cli.particles import build_particles
from mps_cli.simulation import Simulation

CASE = Path(__file__).resolve().parent.parent / "cases" / "hydrostatic.toml"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--end-time", type=float, default=1.5, help="simulated seconds (default 1.5)")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE", help="case override, repeatable")
    a = ap.parse_args(argv)
    case = load_case(CASE, [f"time.end_time={a.end_time}", "time.output_interval=0.02", *a.overrides])
    l0 = case.spacing
    block = case.blocks[0]  # one block of water resting on the tank floor (overrides may resize it)
    RHO, G = case.materials[0].density, abs(case.gravity[-1])
    H, W = block.max[1] - case.tank.min[1], case.tank.max[0] - case.tank.min[0]
    print(f"water {H:g} m deep in a tank {W:g} m wide, l0 = {l0:g} m")
    p = build_particles(case)
    rows = []

    def record(parts, t, step):
        f = parts.kind == FLUID
        x, y = parts.position[f, 0], parts.position[f, 1]
        speed = np.sqrt((parts.velocity[f] ** 2).sum(axis=1))
        bottom = (y < 1.5 * l0) & (x > 3 * l0) & (x < W - 3 * l0)
        ratio = parts.pressure[f][bottom].mean() / (RHO * G * (H - 0.5 * l0 - y[bottom])).mean()
        k = int(np.argmax(speed))
        rows.append((t, float(np.sqrt((speed**2).mean())), float(speed[k]), x[k], y[k], float(y.max()), ratio))
        if abs(t / 0.1 - round(t / 0.1)) < 1e-6:
            print(f"t = {t:4.2f} s  rms {rows[-1][1]:.3f} m/s  max {speed[k]:.3f} m/s at ({x[k]:.3f}, {y[k]:.3f}) m  "
                  f"top {y.max():.3f} m  bottom p / rho g h {ratio:.4f}")

    Simulation(case, p, on_output=record).run()
    r = np.array(rows)
    late = r[:, 0] >= 0.5
    win = late & (r[:, 0] <= 1.5)
    print(f"after 0.5 s: mean rms speed {r[late, 1].mean():.4f} m/s, largest particle speed {r[late, 2].max():.3f} m/s, "
          f"highest particle {r[late, 5].max():.3f} m (surface row at {H - 0.5 * l0:.3f} m)")
    print(f"bottom pressure / rho g h: {r[win, 6].mean():.4f} over 0.5-1.5 s, {r[late, 6].mean():.4f} over 0.5-{a.end_time:g} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
