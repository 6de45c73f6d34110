#!/usr/bin/env python
"""How the sand of a liquefied run creeps: shear rate and effective stress by region, from two snapshots.

    python scripts/creep_diagnostics.py RUN_DIR [--window 1.0] [--material sand] [--regions 0 0.3 0.6 1.0 1.7]
                                        [--profile DY]

For the fluid particles of MATERIAL more than 3 l0 above the floor, in x-regions between the --regions edges
(m), at the last snapshot of RUN_DIR and the one --window seconds before it:

* the median shear rate gamma_dot (1/s, rheology.shear_rate: the corrected MPS velocity gradient at the
  gradient radius) of the last snapshot's velocities, and of the mean velocity over the window
  (displacement / window): about equal means a persistent deformation, much lower a jitter that averages out;
* the median speed over the window (m/s);
* the median effective viscosity written in the snapshot (m^2/s);
* for a liquefied material with a friction angle and ``effective_stress = "pressure"``: the 5th and 50th
  percentiles of sigma' / sigma'_geo, sigma' = Pbar - rho_w |g| (water_level - z) - u_e as the yield stress
  takes it (rheology.current_effective_stress) and sigma'_geo the overburden of the current geometry
  (consolidation.overburden_stress).

With --profile DY (m), also each region's velocity profile: the mean horizontal velocity over the window
(mm/s) of the material's particles in bands DY high from the floor up, the bottom particle rows included
(where the flow slips over the floor, or shears through its depth).

docs/limitations.md ("Bingham deposits creep"), quotes it for the 20 s hamada1998_liquefied run.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mps_cli import consolidation as cons  # noqa: E402
from mps_cli import rheology as rheo  # noqa: E402
from mps_cli.case import PORE_WATER_DENSITY, load_case  # noqa: E402
from mps_cli.neighbors import neighbor_list  # noqa: E402
from mps_cli.output.hdf5 import read_snapshots  # noqa: E402
from mps_cli.stepper import Constants  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--window", type=float, default=1.0, help="s between the two snapshots (default 1.0)")
    ap.add_argument("--material", default="sand")
    ap.add_argument("--regions", nargs="+", type=float, default=[0.0, 0.3, 0.6, 1.0, 1.7], help="x edges (m)")
    ap.add_argument("--profile", type=float, default=None, metavar="DY",
                    help="also the mean horizontal velocity over the window in height bands DY (m) from the floor")
    a = ap.parse_args(argv)
    case = load_case(a.run_dir / "case.toml")
    names = [m.name for m in case.materials]
    if a.material not in names:
        print(f"error: --material: {a.material!r} is not a material of {a.run_dir / 'case.toml'} ({', '.join(names)})",
              file=sys.stderr)
        return 2
    k = names.index(a.material)
    if a.profile is not None and not a.profile > 0:
        print(f"error: --profile: the band height must be > 0 m, got {a.profile:g}", file=sys.stderr)
        return 2
    static, snaps = read_snapshots(a.run_dir / "particles.h5",
                                   fields=("position", "velocity", "pressure", "pore_pressure", "effective_viscosity"))
    if len(snaps) < 2:
        print(f"error: {a.run_dir / 'particles.h5'}: fewer than two snapshots", file=sys.stderr)
        return 1
    t1, _, s1 = snaps[-1]
    t0, _, s0 = min(snaps[:-1], key=lambda e: abs(e[0] - (t1 - a.window)))
    c = Constants.from_case(case)
    kind, material = static["kind"], static["material"]
    x, v = s1["position"], s1["velocity"]
    start, index = neighbor_list(x, c.re_lap)
    g_now = rheo.shear_rate(x, v, kind, start, index, c.re_n, c.n0, rheo.CORRECTION_MIN_EIGEN)
    v_mean = (x - s0["position"]) / (t1 - t0)
    g_mean = rheo.shear_rate(x, v_mean, kind, start, index, c.re_n, c.n0, rheo.CORRECTION_MIN_EIGEN)
    sel = (kind == 0) & (material == k) & (x[:, -1] > 3 * case.spacing)
    r = case.materials[k].rheology
    ratio = None
    if r.liquefied and r.friction_angle is not None and r.effective_stress == "pressure" and "pore_pressure" in s1:
        g = math.sqrt(sum(q * q for q in case.gravity))
        level = np.full(x.shape[0], r.water_level)
        sigma = rheo.current_effective_stress(x, s1["pressure"], kind, start, index, c.re_n, level,
                                              PORE_WATER_DENSITY * g) - s1["pore_pressure"]
        geo = cons.overburden_stress(x, material, kind, np.arange(len(names)) == k,
                                     np.array([(m.density - PORE_WATER_DENSITY) * g for m in case.materials]), case.spacing)
        ratio = np.divide(sigma, geo, out=np.zeros_like(sigma), where=geo > 0)
    print(f"{a.run_dir}: {a.material} at t = {t1:g} s, mean velocity over {t0:g}-{t1:g} s; medians per region")
    for lo, hi in zip(a.regions[:-1], a.regions[1:]):
        m = sel & (x[:, 0] >= lo) & (x[:, 0] < hi)
        if not m.any():
            continue
        line = (f"  x {lo:.2f}-{hi:.2f} m ({m.sum()} particles): shear rate {np.median(g_now[m]):.2e} 1/s now, "
                f"{np.median(g_mean[m]):.2e} over the window; speed over the window "
                f"{np.median(np.linalg.norm(v_mean[m], axis=1)):.2e} m/s")
        if "effective_viscosity" in s1:
            line += f"; effective viscosity {np.median(s1['effective_viscosity'][m]):.1f} m^2/s"
        if ratio is not None:
            line += f"; sigma'/sigma'_geo 5th / 50th percentile {np.percentile(ratio[m], 5):.2f} / {np.median(ratio[m]):.2f}"
        print(line)
    if a.profile is not None:
        floor = case.tank.min[-1]
        every = (kind == 0) & (material == k)
        print(f"mean horizontal velocity over the window (mm/s) in bands {a.profile:g} m high from the floor up")
        for lo, hi in zip(a.regions[:-1], a.regions[1:]):
            m = every & (x[:, 0] >= lo) & (x[:, 0] < hi)
            if not m.any():
                continue
            band = np.floor((x[m, -1] - floor) / a.profile).astype(int)
            u = v_mean[m, 0]
            cells = [f"{b * a.profile:.2f}: {1e3 * u[band == b].mean():+.3f}" for b in range(band.min(), band.max() + 1)
                     if (band == b).any()]
            print(f"  x {lo:.2f}-{hi:.2f} m  " + "  ".join(cells))
    return 0


if __name__ == "__main__":
    sys.exit(main())
