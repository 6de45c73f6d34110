"""A drained, submerged elasto-plastic (Mohr-Coulomb) sand block with a vertical face
(cases/elastoplastic_drained_slope.toml: the geometry of the granular drained slope, phi = 30 deg, G = 2 MPa): it
must collapse to a slope within 2 deg of its friction angle and stop dead (the 99th percentile of the mean speed over
1 s below 0.1 mm/s; issue: elasto-plastic sand, item 3). The measures are the granular slope's
(mps_cli/validation/granular_drained_slope.py).

Quick tier: l0 = 2 cm to 1.2 s: the band under the forming face is at the Mohr-Coulomb yield. Full tier: l0 = 1 cm to
5 s (the docs' table, with the pressure and stress columns). Not met today (docs/validation/elastoplastic.md,
"Drained slope"): the face stands at 19 deg and creeps at 3 mm/s.
"""

from __future__ import annotations

from pathlib import Path

from . import granular_drained_slope as gs
from .registry import Check, register

CASE = "elastoplastic_drained_slope.toml"
OVERRIDES = {"quick": ("particles.spacing=0.02", "time.output_interval=0.2", "time.end_time=1.2", "output.vtu=false"),
             "full": ("particles.spacing=0.01", "time.end_time=5.0", "output.vtu=false")}


@register("elastoplastic_drained_slope",
          checks="drained submerged elasto-plastic sand face: the slope it stands at, stopped dead",
          source="the sand's friction angle, 30 deg (the issue's target)",
          tolerance="quick: the failing face at the yield (q / (sin phi p') within 5%); full: face within 2 deg of "
                    "30 deg, p99 below 0.1 mm/s at 5 s",
          minutes={"quick": 0.2, "full": 2.1},  # both measured, one thread
          docs="docs/validation/elastoplastic.md")
def run(tier: str, out: Path) -> list[Check]:
    from mps_cli.postprocess.stress import STOPPED_DEAD

    return gs.run_slope(CASE, tier, out, OVERRIDES, STOPPED_DEAD, "stopped dead: 0.1 mm/s",
                        "drained submerged sand block, elasto-plastic")
