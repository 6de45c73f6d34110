#!/usr/bin/env python
"""A pile section towed through a Bingham fluid (cases/bingham_pile.toml): the force against creeping-flow results.

    mps run cases/bingham_pile.toml --out runs/bingham_pile [--set materials.clay.rheology.yield_stress=1000]
    python scripts/bingham_pile.py RUN_DIR [RUN_DIR ...]

For each run: Bi = tau_y D / (mu_p U) from its case.toml (mu_p = rho nu_p, U the pile's speed at the end, D its
diameter), the force of the fluid on the pile per metre, -F_x, averaged over the last half of the run
(forces_pile.csv), made dimensionless as F / (tau_y D) (pressure part, viscous part, total), beside

* Tokpavi, Magnin & Jay (2008, J. Non-Newtonian Fluid Mech. 154:65) for creeping Bingham flow past a cylinder in an
  unbounded domain, C_D / Bi = F / (tau_y D) = a + b Bi^c (a = 11.98, b = 20.43, c = -0.68: the correlation as
  quoted in tests/data/obstacle_and_spreading_reference_values.toml, whose header says it is to be verified against
  the paper);
* Randolph & Houlsby (1984, Geotechnique 34:613), the limiting pressure on a rough pile in rigid-plastic soil,
  N_p = 11.94 (the Bi -> infinity limit).
"""

from __future__ import annotations

import sys
import tomllib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mps_cli.bodies import force_file, read_forces  # noqa: E402
from mps_cli.case import load_case  # noqa: E402

REFERENCE = ROOT / "tests" / "data" / "obstacle_and_spreading_reference_values.toml"


def reference() -> dict:
    return tomllib.loads(REFERENCE.read_text())


def tokpavi(bi: float) -> float:
    """F / (tau_y D) of Tokpavi et al. (2008) at Bingham number bi."""
    r = reference()["tokpavi_2008_bingham_cylinder"]
    return r["a"] + r["b"] * bi ** r["c"]


def measure(run_dir: Path, body: str = "pile") -> dict:
    run_dir = Path(run_dir)
    case = load_case(run_dir / "case.toml")
    b = next(x for x in case.bodies if x.name == body)
    mat = next(m for m in case.materials if m.rheology.model == "bingham")
    tau_y, mu_p = mat.rheology.yield_stress, mat.density * mat.rheology.plastic_viscosity
    f = read_forces(force_file(run_dir, body))
    u = float(np.hypot(f["u"][-1], f["v"][-1]))
    d = 2.0 * b.radius
    bi = tau_y * d / (mu_p * u)
    late = f["t"] >= 0.5 * f["t"][-1]
    scale = tau_y * d
    out = {"run": str(run_dir), "Bi": bi, "l0": case.spacing, "D_over_l0": d / case.spacing,
           "box_over_D": [(hi - lo) / d for lo, hi in zip(case.tank.min, case.tank.max)],
           "window_s": [0.5 * float(f["t"][-1]), float(f["t"][-1])],
           "pressure": float(-f["fx_p"][late].mean() / scale), "viscous": float(-f["fx_v"][late].mean() / scale),
           "std_pressure": float(f["fx_p"][late].std() / scale),
           "cross_flow": float((f["fy_p"][late] + f["fy_v"][late]).mean() / scale)}  # F_y on the pile
    out["total"] = out["pressure"] + out["viscous"]
    out["tokpavi"] = tokpavi(bi)
    out["error_tokpavi"] = out["total"] / out["tokpavi"] - 1.0
    out["randolph_houlsby_rough"] = reference()["randolph_houlsby_1984"]["N_p_rough"]
    out["error_randolph_houlsby"] = out["total"] / out["randolph_houlsby_rough"] - 1.0
    return out


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not argv:
        print(__doc__.split("\n\n")[1], file=sys.stderr)
        return 2
    print(f"{'run':<40} {'Bi':>7} {'D/l0':>5} {'box/D':>9} {'F_p':>6} {'F_v':>6} {'F/(tau_y D)':>11} "
          f"{'Tokpavi':>8} {'error':>7} {'vs 11.94':>8}")
    for d in argv:
        try:
            r = measure(Path(d))
        except (OSError, ValueError, StopIteration) as exc:
            print(f"error: {d}: cannot read ({exc})", file=sys.stderr)
            return 1
        box = "x".join(f"{v:g}" for v in r["box_over_D"])
        print(f"{r['run']:<40} {r['Bi']:7.4g} {r['D_over_l0']:5.0f} {box:>9} {r['pressure']:6.2f} {r['viscous']:6.2f} "
              f"{r['total']:11.2f} {r['tokpavi']:8.2f} {100 * r['error_tokpavi']:+6.1f}% "
              f"{100 * r['error_randolph_houlsby']:+7.1f}%")
    return 0


if __name__ == "__main__":
    sys.exit(main())
