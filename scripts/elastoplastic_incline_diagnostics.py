"""Diagnostics of the elasto-plastic incline (docs/validation/elastoplastic.md, "Incline"), a one-off study.

    python scripts/elastoplastic_incline_diagnostics.py divergence 17.9
        div(s) / rho by row at t = 0 in the slope state: its down-slope part over -g_x (1 = the row's weight carried)
    python scripts/elastoplastic_incline_diagnostics.py state 17.9 [--set KEY=VALUE ...]
        P / sigma'_n, p' / p'_0, sqrt(J2) / p' and the yielded fraction by row, every 2 ms to 16 ms (x in 0.02-0.1 m)
    python scripts/elastoplastic_incline_diagnostics.py speeds 17.9 [--end 1.0] [--set KEY=VALUE ...]
        mean down-slope speed by row and by x bin, and the yielded fraction by row, every 0.1 s

The layer: granular_incline.make_case at l0 = 5 mm, 6 rows, 0.4 m long, the beads of elastoplastic_collapse.toml,
initial_stress = "slope"; "--set tank.max=[0.4,0.06]" holds the toe with a wall, "--set time.step=0.0001" a tenth of
the step.
"""
import argparse
import math

import numpy as np

from mps_cli.neighbors import neighbor_lists
from mps_cli.operators import FLUID
from mps_cli.particles import build_particles
from mps_cli.simulation import Simulation
from mps_cli.stepper import Stepper
from mps_cli.validation.granular_incline import make_case

L0, ROWS = 0.005, 6


def layer(angle, end, extra, interval=None):
    ov = ['materials.beads.rheology.initial_stress="slope"'] + extra
    if interval:
        ov.append(f"time.output_interval={interval}")
    case = make_case(angle, L0, ROWS, 0.4, end, ov, case_file="elastoplastic_collapse.toml")
    p = build_particles(case)
    g = np.flatnonzero(p.kind == FLUID)
    return case, p, g, np.floor(p.position[g, 1] / L0).astype(int)


def by_row(a, sel, row):
    return " ".join(f"{np.mean(a[sel & (row == k)]):6.3f}" for k in range(ROWS))


def divergence(angle, extra):
    case, p, g, row = layer(angle, 0.1, extra)
    st = Stepper(case, p)
    e = st.stress.elastoplastic
    start, index, *_ = neighbor_lists(p.position, st.c.re_lap, 0.0)
    surf = np.zeros(p.n, dtype=np.bool_)
    surf[g[p.position[g, 1] > p.position[g, 1].max() - 0.5 * L0]] = True
    a = e.acceleration(p.position, p.stress, p.yield_ratio, p.kind, p.material, surf, start, index)[g]
    mid = (p.position[g, 0] > 0.1) & (p.position[g, 0] < 0.3)
    print("div(s)_x / rho / (-g_x) by row, bottom first:", by_row(a[:, 0] / -case.gravity[0], mid, row))


def state(angle, extra):
    case, p, g, row = layer(angle, 0.016, extra, interval=0.002)
    x0 = p.position[g]
    sel = (x0[:, 0] > 0.02) & (x0[:, 0] < 0.1)
    sn = case.materials[0].density * 9.81 * math.cos(math.radians(angle)) * (ROWS * L0 - x0[:, 1])
    pe0 = p.effective_pressure[g].copy()

    def cb(parts, t, step):
        s, pe = parts.stress[g], parts.effective_pressure[g]
        q = np.sqrt(0.5 * np.einsum("nij,nij->n", s, s))
        print(f"t={t:.3f} P/sn {by_row(parts.pressure[g] / sn, sel, row)} | p'/p'0 {by_row(pe / pe0, sel, row)} | "
              f"q/p' {by_row(q / np.maximum(pe, 1e-9), sel, row)} | "
              f"yielded {by_row((parts.yield_ratio[g] < 1).astype(float), sel, row)}", flush=True)
    Simulation(case, p, on_output=cb).run()


def speeds(angle, end, extra):
    case, p, g, row = layer(angle, end, extra)
    xb = np.digitize(p.position[g, 0], [0.05, 0.1, 0.2, 0.3, 0.35, 0.38])
    every = np.ones(g.size, dtype=bool)

    def cb(parts, t, step):
        u = 1e3 * parts.velocity[g, 0]
        bins = " ".join(f"{u[xb == k].mean():7.2f}" for k in range(7))
        print(f"t={t:.2f} u_x by row (mm/s) {by_row(u, every, row)} | by x bin {bins} | "
              f"yielded by row {by_row((parts.yield_ratio[g] < 1).astype(float), every, row)}", flush=True)
    Simulation(case, p, on_output=cb).run()


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=("divergence", "state", "speeds"))
    ap.add_argument("angle", type=float)
    ap.add_argument("--end", type=float, default=0.6)
    ap.add_argument("--set", action="append", default=[])
    a = ap.parse_args()
    {"divergence": lambda: divergence(a.angle, a.set), "state": lambda: state(a.angle, a.set),
     "speeds": lambda: speeds(a.angle, a.end, a.set)}[a.what]()
