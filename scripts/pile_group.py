#!/usr/bin/env python
"""The force on each pile of a group towed through a Bingham soil (cases/pile_group.toml), against a single pile.

    mps run cases/pile_group.toml --out runs/pile_group
    python scripts/pile_group.py runs/pile_group [--single runs/bingham_pile_bi10]

For each body of the run: the in-line force per metre (-F_x, pressure and viscous parts) and the cross-flow force
(F_y) averaged over the last half of the run, as F / (tau_y D), and the in-line force as a fraction of the single
pile's: of the run given with --single (cases/bingham_pile.toml at the same Bi and spacing), else of the creeping-flow
correlation of Tokpavi, Magnin & Jay (2008) at the group's Bingham number (scripts/bingham_pile.py). The group
factor is the mean of the piles' fractions. Figures: docs/validation/spheric-test6.md, "A pile group".
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))

from bingham_pile import measure, tokpavi  # noqa: E402
from mps_cli.case import load_case  # noqa: E402


def summarise(run_dir: Path, single: Path | None = None) -> dict:
    case = load_case(run_dir / "case.toml")
    piles = []
    for b in case.bodies:
        m = measure(run_dir, b.name)  # in-line and cross-flow forces over the last half, / (tau_y D)
        m["name"] = b.name
        m["centre"] = list(b.centre)
        piles.append(m)
    if single is not None:
        ref = measure(single)
        ref_total, ref_label = ref["total"], f"single pile run {single} (Bi {ref['Bi']:.3g}, D/l0 {ref['D_over_l0']:.0f})"
    else:
        ref_total = tokpavi(piles[0]["Bi"])
        ref_label = f"Tokpavi et al. (2008) at Bi = {piles[0]['Bi']:.3g}"
    for m in piles:
        m["fraction_of_single"] = m["total"] / ref_total
    return {"run": str(run_dir), "piles": piles, "single": ref_total, "single_from": ref_label,
            "group_factor": float(np.mean([m["fraction_of_single"] for m in piles]))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--single", type=Path, default=None, help="a run of cases/bingham_pile.toml to compare with")
    a = ap.parse_args(argv)
    s = summarise(a.run_dir, a.single)
    print(f"{s['run']}: force per metre over the last half of the run, / (tau_y D); single pile: "
          f"{s['single']:.2f} from {s['single_from']}")
    print(f"{'pile':<16} {'centre (m)':>14} {'F_p':>6} {'F_v':>6} {'in-line':>8} {'cross':>7} {'/ single':>9}")
    for m in s["piles"]:
        c = ", ".join(f"{v:.2f}" for v in m["centre"])
        print(f"{m['name']:<16} {c:>14} {m['pressure']:6.2f} {m['viscous']:6.2f} {m['total']:8.2f} "
              f"{m['cross_flow']:7.2f} {m['fraction_of_single']:9.2f}")
    print(f"group factor (mean in-line force / single pile): {s['group_factor']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
