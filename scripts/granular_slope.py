#!/usr/bin/env python
"""The slope a granular deposit stands at, from a run directory: per snapshot, the mean slope of the material's
surface where it lies between 10% and 90% of its initial height (a least-squares line through the tops of the
l0-wide columns there), the steepest local slope (over 10 l0 of the surface at the instant, mps_cli/postprocess/deposit.py) and the 99th
percentile of the grains' mean speed over the last 1 s.

    mps run cases/granular_drained_slope.toml --out runs/slope
    python scripts/granular_slope.py runs/slope               # material from [postprocess], else the first
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import h5py
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from mps_cli.postprocess.deposit import max_slope, p99_mean_speed, surface_profile  # noqa: E402


def face_slope(x: np.ndarray, y: np.ndarray, l0: float, h0: float) -> float:
    """Mean slope (deg, positive falling with x) of the surface tops between 0.1 h0 and 0.9 h0 (NaN: too few)."""
    xc, top = surface_profile(x, y, l0)
    sel = ~np.isnan(top) & (top > 0.1 * h0) & (top < 0.9 * h0)
    if sel.sum() < 3:
        return float("nan")
    return math.degrees(math.atan(-np.polyfit(xc[sel], top[sel], 1)[0]))


def read(run_dir: Path, material: str | None):
    """(l0, times, positions of the material's fluid particles per snapshot)."""
    with h5py.File(run_dir / "particles.h5", "r", locking=False) as f:
        names = list(f["particles"].attrs["material_names"])
        names = [n.decode() if isinstance(n, bytes) else n for n in names]
        k = names.index(material) if material else 0
        sel = (f["particles/kind"][()] == 0) & (f["particles/material"][()] == k)
        snaps = sorted(f["snapshots"])
        times = np.array([f["snapshots"][s].attrs["time"] for s in snaps])
        pos = [f["snapshots"][s]["position"][()][sel] for s in snaps]
        return float(f.attrs["spacing"]), times, pos


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--material", default=None, help="default: [postprocess] material of the run's case, else the first")
    ap.add_argument("--every", type=float, default=0.5, help="print every this many seconds (default 0.5)")
    a = ap.parse_args(argv)
    material = a.material
    if material is None:
        from mps_cli.case import load_case
        material = load_case(a.run_dir / "case.toml").postprocess.get("material")
    l0, times, pos = read(a.run_dir, material)
    h0 = float(pos[0][:, 1].max() + 0.5 * l0)
    v99 = p99_mean_speed(times, pos)
    print(f"material {material!r}, l0 = {l0:g} m, initial height {h0:.3f} m")
    print("| t (s) | face slope (deg) | steepest local (deg) | p99 mean speed over the last 1 s (mm/s) |")
    print("|---|---|---|---|")
    last = -1e9
    for i, t in enumerate(times):
        if t - last < a.every - 1e-9 and i != len(times) - 1:
            continue
        last = t
        x, y = pos[i][:, 0], pos[i][:, 1]
        speed = "" if np.isnan(v99[i]) else f"{1e3 * v99[i]:.2f}"
        print(f"| {t:.2f} | {face_slope(x, y, l0, h0):.1f} | {max_slope(x, y, l0)[0]:.1f} | {speed} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
