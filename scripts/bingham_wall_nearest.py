"""One-off experiment (docs/validation/spheric-test6.md, "The walls' viscosity"): the walls of a yield-stress case
take the viscosity of their nearest fluid particle (the mirror image's) instead of rheology.wall_viscosity's harmonic
mean, for one run.

    python scripts/bingham_wall_nearest.py OUT --set particles.spacing=0.01 --set time.step=0.0025 --set output.vtu=false
    python -c "from mps_cli.validation import bingham_pile as b; print(b.report(['OUT']))"
"""
import argparse
from pathlib import Path

import numpy as np
from numba import njit

import mps_cli.rheology.rate as rate
from mps_cli.case import load_case
from mps_cli.operators import FLUID
from mps_cli.run import run_case


@njit(cache=False)
def nearest(pos, kind, nu, start, index, re):
    out = nu.copy()
    for i in range(pos.shape[0]):
        if kind[i] == FLUID:
            continue
        best, v = re * re, 0.0
        for q in range(start[i], start[i + 1]):
            j = index[q]
            if kind[j] != FLUID:
                continue
            d2 = np.sum((pos[i] - pos[j]) ** 2)
            if d2 < best:
                best, v = d2, nu[j]
        out[i] = v
    return out


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--case", default="cases/bingham_pile.toml")
    ap.add_argument("--set", action="append", default=[])
    a = ap.parse_args()
    rate.wall_viscosity = nearest  # rate.Rheology.viscosity looks it up at call time
    overrides = a.set + ['solver.wall_viscosity="neighbours"']
    run_case(load_case(Path(a.case), overrides), Path(a.out), overwrite=True, quiet=True, overrides=overrides)
