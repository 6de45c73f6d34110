"""Pressure against hydrostatic, snapshot by snapshot, in a window of a run: how steady the MPS pressure is.

    python scripts/pressure_noise.py RUN_DIR [--material water] [--x 0.05 0.15] [--below 0.1]

For the fluid particles of MATERIAL with x in [X0, X1] and height below BELOW (m), prints per snapshot the
mean of P - rho_w |g| (s - y), s the highest such particle of the window's column plus l0/2 (the local water
surface, mass-based as in the hydrostatic tests), then the mean and standard deviation over the snapshots.
Written for the water in front of boundary A in the hamada1998 cases (the defaults), where the pressure the
liquefied sand's strength is made from comes from (README, Known limitations).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mps_cli.case import load_case  # noqa: E402
from mps_cli.output.hdf5 import read_snapshots  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--material", default="water")
    ap.add_argument("--x", nargs=2, type=float, default=(0.05, 0.15), metavar=("X0", "X1"), help="m")
    ap.add_argument("--below", type=float, default=0.1, help="m: particles below this height")
    a = ap.parse_args(argv)
    case = load_case(a.run_dir / "case.toml")
    names = [m.name for m in case.materials]
    if a.material not in names:
        print(f"error: --material: {a.material!r} is not a material of {a.run_dir / 'case.toml'} ({', '.join(names)})",
              file=sys.stderr)
        return 2
    k = names.index(a.material)
    rho_g = case.materials[k].density * abs(case.gravity[-1])
    static, snaps = read_snapshots(a.run_dir / "particles.h5", fields=("position", "pressure"))
    fluid = (static["kind"] == 0) & (static["material"] == k)
    dev = []
    for t, _, s in snaps:
        if t <= 0.0:
            continue
        x = s["position"]
        col = fluid & (x[:, 0] >= a.x[0]) & (x[:, 0] <= a.x[1])
        low = col & (x[:, 1] < a.below)
        if not low.any():
            continue
        surface = x[col, 1].max() + 0.5 * case.spacing
        d = float((s["pressure"][low] - rho_g * (surface - x[low, 1])).mean())
        dev.append(d)
        print(f"t = {t:7.3f} s   P - rho g (s - y) = {d:+8.0f} Pa   ({low.sum()} particles, surface {surface:.3f} m)")
    if not dev:
        print("error: no particle in the window", file=sys.stderr)
        return 1
    dev = np.array(dev)
    print(f"over {len(dev)} snapshots: mean {dev.mean():+.0f} Pa, standard deviation {dev.std():.0f} Pa, "
          f"range {dev.min():+.0f} to {dev.max():+.0f} Pa (hydrostatic at the floor {rho_g * (surface):.0f} Pa)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
