"""The bead layer on an incline (mps_cli/validation/granular_incline.py: 12 rows at l0 = 2.5 mm on a floor tilted by
theta, a free toe) with elasto-plastic (Mohr-Coulomb) beads (cases/elastoplastic_collapse.toml, phi = 20.9 deg): at
phi - 3 deg it must stay (stopped dead: the mid part's p99 mean speed over 1 s below 0.1 mm/s,
mps_cli/postprocess/stress.STOPPED_DEAD), at phi + 3 deg it must flow (above 1 mm/s) (issue: elasto-plastic sand,
item 3).

Quick tier: phi + 3 deg at l0 = 5 mm (6 rows) to 1.5 s. Full tier: phi -+ 3 deg at l0 = 2.5 mm to 2.5 s (the docs'
runs). Not met today (docs/validation/elastoplastic.md, "Incline"): at phi - 3 deg the layer slows to 4 mm/s by
2.5 s but does not stay.
"""

from __future__ import annotations

from pathlib import Path

from . import granular_incline as gi
from .registry import Check, register

CASE = "elastoplastic_collapse.toml"
PHI = 20.9  # deg, the beads' friction angle (the case file's)
ANGLES = {"quick": (PHI + 3.0,), "full": (PHI - 3.0, PHI + 3.0)}


@register("elastoplastic_incline", checks="elasto-plastic bead layer on an incline: stays at phi - 3 deg, flows at "
          "phi + 3 deg", source="Mohr-Coulomb friction, phi = 20.9 deg (the issue's target)",
          tolerance="flows: p99 mean speed over 1 s above 1 mm/s (phi + 3); full: stopped dead (below 0.1 mm/s) at "
                    "phi - 3",
          minutes={"quick": 0.4, "full": 5.0},  # both measured, one thread
          docs="docs/validation/elastoplastic.md")
def run(tier: str, out: Path) -> list[Check]:
    from mps_cli.postprocess.stress import STOPPED_DEAD

    r = gi.RESOLUTION[tier]
    runs = [gi.measure(a, end_time=r["end_time"], l0=r["l0"], rows=r["rows"], case_file=CASE) for a in ANGLES[tier]]
    (out / "incline.md").write_text(gi.table(runs))
    gi.plot(runs, out / "elastoplastic_incline.png",
            f"elasto-plastic bead layer, {r['rows']} rows of {1e3 * r['l0']:g} mm", STOPPED_DEAD)
    return [c for m in runs for c in gi.checks(m, STOPPED_DEAD)]
