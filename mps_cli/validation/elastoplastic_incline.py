"""The bead layer on an incline (mps_cli/validation/granular_incline.py: 12 rows at l0 = 2.5 mm on a floor tilted by
theta) with elasto-plastic (Mohr-Coulomb) beads (cases/elastoplastic_collapse.toml, phi = 20.9 deg), started from an
infinite layer's least-mobilised state (initial_stress = "slope": sqrt(J2) / p' = sin theta, in equilibrium with
the tilted gravity): at phi - 3 deg it must stay (stopped dead: the mid part's p99 mean speed over 1 s below 0.1
mm/s, mps_cli/postprocess/stress.STOPPED_DEAD), at phi + 3 deg it must flow (above 1 mm/s) (issue: elasto-plastic
sand, item 3: "an infinite layer").

A finite layer stands for the infinite one differently at the two angles. At phi + 3 the toe is free (a wall
there would hold a finite layer up). At phi - 3 a wall holds the toe: a Coulomb layer with a free toe on a bed at
theta must slump until its surface is nowhere steeper than phi* (the isochoric flow's friction angle, tan phi* =
sin phi: 19.6 deg for the beads), 1.7 deg to the bed, so a layer 30 mm deep fails back over about 30 mm / tan 1.7
deg = 1 m from its toe, past the 0.4 m layer's far end (docs/validation/elastoplastic.md, "Incline").

Quick tier: phi + 3 deg at l0 = 5 mm (6 rows) to 1.5 s. Full tier: phi -+ 3 deg at l0 = 2.5 mm to 2.5 s (the docs'
runs). Not met today: see the page.
"""

from __future__ import annotations

from pathlib import Path

from . import granular_incline as gi
from .registry import Check, register

CASE = "elastoplastic_collapse.toml"
PHI = 20.9  # deg, the beads' friction angle (the case file's)
ANGLES = {"quick": (PHI + 3.0,), "full": (PHI - 3.0, PHI + 3.0)}
SLOPE = 'materials.beads.rheology.initial_stress="slope"'  # the infinite layer's least-mobilised state


@register("elastoplastic_incline", checks="elasto-plastic bead layer on an incline: stays at phi - 3 deg, flows at "
          "phi + 3 deg", source="Mohr-Coulomb friction, phi = 20.9 deg (the issue's target)",
          tolerance="flows: p99 mean speed over 1 s above 1 mm/s (phi + 3, free toe); full: stopped dead (below "
                    "0.1 mm/s) at phi - 3 (toe held by a wall)",
          minutes={"quick": 0.4, "full": 5.0},  # both measured, one thread
          docs="docs/validation/elastoplastic.md")
def run(tier: str, out: Path) -> list[Check]:
    from mps_cli.postprocess.stress import STOPPED_DEAD

    r = gi.RESOLUTION[tier]
    runs = [gi.measure(a, overrides=[SLOPE], end_time=r["end_time"], l0=r["l0"], rows=r["rows"], case_file=CASE,
                       toe_wall=a < PHI) for a in ANGLES[tier]]
    (out / "incline.md").write_text(gi.table(runs))
    gi.plot(runs, out / "elastoplastic_incline.png",
            f"elasto-plastic bead layer, {r['rows']} rows of {1e3 * r['l0']:g} mm", STOPPED_DEAD)
    return [c for m in runs for c in gi.checks(m, STOPPED_DEAD)]
