#!/usr/bin/env python
"""The final deposit of a Bingham slump run against Liu & Mei (1989, J. Fluid Mech. 207:505).

    mps run cases/bingham_slump.toml [--set KEY=VALUE ...] --out runs/slump
    python scripts/bingham_check.py runs/slump [runs/other ...]

For each run directory (its case.toml: one bingham material, the block against the wall at x = 0,
gravity along -y): the surface h(x) of the last snapshot (top particle centre + l0/2 per l0-wide column,
averaged over bins of 5 columns), the front x_N (right edge of the last column of the deposit attached to
the wall), and the relative error against h(x) = sqrt(2 tau_y (x_N - x) / (rho g)) over the middle of the
deposit, [0.25, 0.75] x_N; then the largest particle speed over the last 0.5 s and how far the front
particle moved in the last second. The same measurement as tests/test_bingham.py.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mps_cli.case import load_case  # noqa: E402
from mps_cli.output.hdf5 import read_snapshots  # noqa: E402

BIN, MIDDLE = 5, (0.25, 0.75)


def deposit(position, l0):
    col = np.floor(position[:, 0] / l0 + 1e-9).astype(int)
    top = np.full(col.max() + 1, -np.inf)
    np.maximum.at(top, col, position[:, 1])
    empty = ~np.isfinite(top)
    k = int(np.argmax(empty)) if empty.any() else len(top)
    x_n = k * l0
    return (np.arange(k) + 0.5) * l0, top[:k] + 0.5 * l0, x_n, float(position[position[:, 0] < x_n, 0].max())


def check(run: Path) -> dict:
    case = load_case(run / "case.toml")
    mat = next(m for m in case.materials if m.rheology.model == "bingham")
    tau, rho, g, l0 = mat.rheology.yield_stress, mat.density, abs(case.gravity[-1]), case.spacing
    static, snaps = read_snapshots(run / "particles.h5", fields=("position", "velocity"))
    fluid = static["kind"] == 0
    t_end, _, last = snaps[-1]
    xc, h, x_n, tip = deposit(last["position"][fluid], l0)
    nb = len(xc) // BIN
    xb = xc[: nb * BIN].reshape(nb, BIN).mean(axis=1)
    hb = h[: nb * BIN].reshape(nb, BIN).mean(axis=1)
    theory = np.sqrt(np.maximum(2 * tau * (x_n - xc[: nb * BIN]) / (rho * g), 0.0)).reshape(nb, BIN).mean(axis=1)
    err = (hb - theory) / theory
    mid = (xb > MIDDLE[0] * x_n) & (xb < MIDDLE[1] * x_n)
    speed = max(np.linalg.norm(s["velocity"][fluid], axis=1).max() for t, _, s in snaps if t >= t_end - 0.5 - 1e-9)
    before = [deposit(s["position"][fluid], l0)[3] for t, _, s in snaps if abs(t - (t_end - 1.0)) < 1e-9]
    b = case.blocks[0]
    x_mass = (3 * (b.max[0] - b.min[0]) * (b.max[1] - b.min[1]) / (2 * math.sqrt(2 * tau / (rho * g)))) ** (2 / 3)
    return {"run": str(run), "t": t_end, "x_N": x_n, "x_N_mass": x_mass, "max_err": float(np.abs(err[mid]).max()),
            "mean_err": float(err[mid].mean()), "max_speed": float(speed),
            "front_moved": tip - before[0] if before else float("nan"), "bins": list(zip(xb, err))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path)
    args = ap.parse_args()
    for run in args.runs:
        r = check(run)
        print(f"{r['run']}: t = {r['t']:g} s, x_N = {r['x_N']:.3f} m (mass-conserving theory {r['x_N_mass']:.3f} m); "
              f"h - Liu & Mei over [{MIDDLE[0]}, {MIDDLE[1]}] x_N: max {r['max_err']:.1%}, mean {r['mean_err']:+.1%}; "
              f"max speed over the last 0.5 s {r['max_speed']:.4f} m/s; front moved {r['front_moved'] * 1e3:.1f} mm "
              "in the last 1 s")
        print("  bins (x m: error): " + " ".join(f"{x:.3f}:{e:+.3f}" for x, e in r["bins"]))


if __name__ == "__main__":
    main()
