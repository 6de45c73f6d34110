"""Dry column collapse of elasto-plastic (Mohr-Coulomb) grains (cases/elastoplastic_collapse.toml: the glass-bead
column of cases/granular_collapse.toml, phi = 20.9 deg, G = 1 MPa): the run-out, surviving top and deposit slope
of the granular collapse (mps_cli/validation/granular_collapse.py, the same measures and published bands:
mps_cli/data/granular_collapse.md), and the elasto-plastic sand's own stop: "stopped dead" (the 99th percentile of
the grains' mean speed over 1 s below 0.1 mm/s, mps_cli/postprocess/stress.STOPPED_DEAD) within 2.5-5 sqrt(H0/g)
(issue: elasto-plastic sand, item 4).

Quick tier: a = 0.5 at L0 = 40 l0 (l0 = 5 mm) to 2.5 s, the docs' run. Full tier: the same run with the stop
check, and a = 2 to 3 s. Not met today (docs/validation/elastoplastic.md): the a = 0.5 deposit does not stop dead
(p99 1.31 mm/s at 2.5 s), and the a = 2 run-out is 2.47 a, past the band's 2.3 a.
"""

from __future__ import annotations

from pathlib import Path

from . import granular_collapse as gc
from .registry import Check, register

CASE = "elastoplastic_collapse.toml"
END_TIME = {0.5: 2.5, 2.0: 3.0}  # s, the docs' runs


@register("elastoplastic_collapse",
          checks="dry elasto-plastic column collapse: run-out, surviving top, deposit slope, stopped dead",
          source="Lube et al. 2005; Lajeunesse et al. 2005; Lagree et al. 2011 (mps_cli/data/granular_collapse.md)",
          tolerance="r in 1.2-2.3 a; H_inf = H0 within l0 (a = 0.5); slope <= phi + 2 deg; "
                    "full: stopped dead (0.1 mm/s) within 2.5-5 sqrt(H0/g)",
          minutes={"quick": 1.2, "full": 6.7},  # both measured, one thread
          docs="docs/validation/elastoplastic.md")
def run(tier: str, out: Path) -> list[Check]:
    from mps_cli.postprocess.stress import STOPPED_DEAD

    return gc.run_collapses(tier, out, END_TIME, out / "elastoplastic_collapse.png",
                            "dry collapse, elasto-plastic beads (phi = 20.9 deg), l0 = 5 mm", case_file=CASE,
                            stop_speed=STOPPED_DEAD, stop_name="stopped dead (0.1 mm/s) / sqrt(H0/g)")
