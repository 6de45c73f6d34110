"""A rigid strip footing pressed into a weightless Tresca soil (cases/elastoplastic_footing.toml: B = 0.1 m = 10
l0, phi = 0, c = 1 kPa, G = 1 MPa, pushed down at 5 mm/s): the bearing pressure, read from the soil under the base
(mps_cli/postprocess/stress.footing_pressure), must reach Prandtl's limit (2 + pi) c (Prandtl 1920: the bearing
capacity factor N_c of a strip on a weightless Tresca soil) within 10% and not exceed it by more (a limit load;
issue: elasto-plastic sand, item 2).

Quick tier: to 2.5 s (12.5 mm of settlement), the peak. Full tier: to 5 s (25 mm, the docs' table), the peak and
the mean pressure past it (15-25 mm), which the limit load should hold too; not met today (4.0-4.4 c there,
docs/validation/elastoplastic.md, "Bearing capacity").
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .common import pyplot, run_case_file
from .registry import Check, register

CASE = "elastoplastic_footing.toml"
PRANDTL = 2.0 + math.pi  # q / c (Prandtl 1920)
REL = 0.10  # within 10% of (2 + pi) c (the target)
PLATEAU = (0.015, 0.025)  # m of settlement: past the peak, where the limit load should hold
END_TIME = {"quick": 2.5, "full": 5.0}  # s: 12.5 / 25 mm at 5 mm/s


@register("elastoplastic_footing", checks="strip footing on a weightless Tresca soil: the limit pressure",
          source="Prandtl 1920: q = (2 + pi) c", tolerance="peak within 10% of (2 + pi) c; full: mean over 15-25 mm "
          "of settlement within 10%", minutes={"quick": 1.5, "full": 2.9},  # both measured, one thread
          docs="docs/validation/elastoplastic.md")
def run(tier: str, out: Path) -> list[Check]:
    from mps_cli.case import load_case
    from mps_cli.postprocess.stress import footing_pressure

    from .common import case_path

    run_dir = run_case_file(CASE, out / "run", (f"time.end_time={END_TIME[tier]}", "output.vtu=false"))
    c = load_case(case_path(CASE)).materials[0].rheology.cohesion  # Pa
    f = footing_pressure(run_dir)
    q = f["q_soil"] / c
    _plot(f["settlement"], q, f["q_body"] / c, out / "elastoplastic_footing.png")
    peak = int(np.nanargmax(q))
    checks = [Check.relative(f"peak q / c (at {1e3 * f['settlement'][peak]:.1f} mm)", float(q[peak]), PRANDTL, REL)]
    if tier == "full":
        on = (f["settlement"] >= PLATEAU[0] - 1e-9) & (f["settlement"] <= PLATEAU[1] + 1e-9)
        checks.append(Check.relative("mean q / c over 15-25 mm", float(np.nanmean(q[on])), PRANDTL, REL))
    return checks


def _plot(settlement: np.ndarray, q: np.ndarray, q_body: np.ndarray, path: Path) -> None:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 4), constrained_layout=True)
    ax.plot(1e3 * settlement, q, "C0o-", ms=3, label="soil under the base, p' - s_zz")
    ax.plot(1e3 * settlement, q_body, "C1--", lw=0.8, label="pair forces on the body (a lower bound)")
    ax.axhspan((1 - REL) * PRANDTL, (1 + REL) * PRANDTL, color="C2", alpha=0.2, label="(2 + pi) c +- 10%")
    ax.set_xlabel("settlement (mm)")
    ax.set_ylabel("q / c")
    ax.set_title("strip footing, B = 10 l0, weightless Tresca soil")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)
