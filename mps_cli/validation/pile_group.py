"""The force on each pile of a group towed through a Bingham soil (cases/pile_group.toml), against a single pile.

A demonstration, not a benchmark: no published figure for this group is compared, so nothing is registered here
(`mps validate` does not list it). For each body of a run: the in-line force per metre (-F_x, pressure and viscous
parts) and the cross-flow force (F_y) averaged over the last half of the run, as F / (tau_y D)
(bingham_pile.measure), and the in-line force as a fraction of the single pile's: of a run of cases/bingham_pile.toml
at the same Bi and spacing when one is given, else of the creeping-flow correlation of Tokpavi, Magnin & Jay (2008)
at the group's Bingham number. The group factor is the mean of the piles' fractions.

    mps run cases/pile_group.toml --out runs/pile_group
    python -c "from mps_cli.validation import pile_group; print(pile_group.report('runs/pile_group'))"

Figures: docs/validation/spheric-test6.md, "A pile group".
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .bingham_pile import measure, tokpavi


def summarise(run_dir: Path, single: Path | None = None) -> dict:
    """Each pile's forces (:func:`bingham_pile.measure`) and fraction of the single pile's in-line force, and the
    group factor; `single` a run of cases/bingham_pile.toml, else Tokpavi et al. at the group's Bi."""
    from mps_cli.case import load_case

    run_dir = Path(run_dir)
    case = load_case(run_dir / "case.toml")
    piles = []
    for b in case.bodies:
        m = measure(run_dir, b.name)
        m["name"] = b.name
        m["centre"] = list(b.centre)
        piles.append(m)
    if single is not None:
        ref = measure(Path(single))
        ref_total = ref["total"]
        ref_label = f"single pile run {Path(single).name} (Bi {ref['Bi']:.3g}, D/l0 {ref['D_over_l0']:.0f})"
    else:
        ref_total = tokpavi(piles[0]["Bi"])
        ref_label = f"Tokpavi et al. (2008) at Bi = {piles[0]['Bi']:.3g}"
    for m in piles:
        m["fraction_of_single"] = m["total"] / ref_total
    return {"run": run_dir.name, "piles": piles, "single": ref_total, "single_from": ref_label,
            "group_factor": float(np.mean([m["fraction_of_single"] for m in piles]))}


def report(run_dir: Path, single: Path | None = None) -> str:
    """:func:`summarise` as the page's table."""
    s = summarise(run_dir, single)
    lines = [f"{s['run']}: force per metre over the last half of the run, / (tau_y D); single pile: "
             f"{s['single']:.2f} from {s['single_from']}",
             "| pile | centre (m) | F_p | F_v | in-line | cross-flow | / single pile |", "|---|---|---|---|---|---|---|"]
    for m in s["piles"]:
        c = ", ".join(f"{v:.2f}" for v in m["centre"])
        lines.append(f"| {m['name']} | {c} | {m['pressure']:.2f} | {m['viscous']:.2f} | {m['total']:.2f} | "
                     f"{m['cross_flow']:+.2f} | {m['fraction_of_single']:.2f} |")
    lines.append(f"group factor (mean in-line force / single pile): {s['group_factor']:.2f}")
    return "\n".join(lines)
