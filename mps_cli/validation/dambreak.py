"""Dam break (cases/dambreak.toml, column L = 0.146 m, l0 = L/20): the surge front Z = x/L against T = t sqrt(2g/L)
over T in [0.4, 2.5], against Martin & Moyce (1952, n^2 = 2; mps_cli/data/martin_moyce_1952_n2_2.csv) and the MPS
curve of Koshizuka & Oka (1996, mps_cli/data/koshizuka_oka_1996_dambreak.csv). The front is the one
`mps postprocess` reports (mps_cli/postprocess/front.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .common import pyplot, run_case_file
from .registry import Check, register

# The experiment is also compared with the usual +0.175 shift in T for the gate's lift (docs/validation/dam-break.md):
# an inviscid simulation runs ahead early on because the gate took time to lift. Unshifted, the front must be no
# further from the experiment than the published MPS curve itself (13%).
MARTIN_MOYCE_SHIFTED = 0.10  # issue "The core": mean |dZ|/Z at most 10% over T in [0.4, 2.5]
KOSHIZUKA_OKA = 0.05  # MPS against MPS on the same set-up
OVERRIDES = {"quick": ("time.end_time=0.24", "output.vtu=false"), "full": ("time.end_time=0.30", "output.vtu=false")}


def measure(run_dir: Path) -> dict:
    """Front curve (T, Z) and its errors (mps_cli/postprocess/front.py) of a finished dam-break run."""
    from mps_cli.postprocess.front import (DAMBREAK_REFERENCES, dambreak_errors, front_error, generic_curves,
                                           reference_curve)
    from mps_cli.postprocess.rundir import load_run

    run = load_run(run_dir)
    c = generic_curves(run)  # front: attached particle furthest along the floor, + l0/2 (the fluid edge)
    ko = reference_curve(*DAMBREAK_REFERENCES["koshizuka_oka"][:2])
    mm = reference_curve(*DAMBREAK_REFERENCES["martin_moyce"][:2])
    return {"T": c["T"], "Z": c["Z"], "l0": run.l0, "L": run.case.reference["column_width"], **dambreak_errors(c["T"], c["Z"]),
            "ko_vs_mm": front_error(ko[:, 0], ko[:, 1], mm), "ko": ko, "mm": mm}


@register("dambreak", checks="2D dam-break surge front Z(T), L/20",
          source="Martin & Moyce 1952 (n^2 = 2); Koshizuka & Oka 1996 (MPS)",
          tolerance="mean |dZ|/Z <= 10% (experiment, T + 0.175), <= 5% (MPS), unshifted <= the MPS curve's own",
          minutes={"quick": 0.4, "full": 0.5}, docs="docs/validation/dam-break.md")
def run(tier: str, out: Path) -> list[Check]:
    m = measure(run_case_file("dambreak.toml", out / "run", OVERRIDES[tier]))
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4), constrained_layout=True)
    ax.plot(m["T"], m["Z"], "C0-", label=f"mps-cli, l0 = L/{m['L'] / m['l0']:.0f}")
    ax.plot(m["mm"][:, 0], m["mm"][:, 1], "ks", mfc="none", label="Martin & Moyce 1952")
    ax.plot(m["ko"][:, 0], m["ko"][:, 1], "C3^", mfc="none", label="Koshizuka & Oka 1996 (MPS)")
    ax.set_xlabel("T = t sqrt(2g/L)")
    ax.set_ylabel("Z = x / L")
    ax.set_xlim(0, 3.5)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.savefig(out / "dambreak.png", dpi=110)
    plt.close(fig)
    monotone = float(np.min(np.diff(m["Z"]))) * m["L"] / m["l0"]  # l0 units; a front that retreats is broken
    return [
        Check.at_most("front error vs experiment, T + 0.175", m["error_martin_moyce_shifted"], MARTIN_MOYCE_SHIFTED),
        Check.at_most("front error vs experiment, unshifted", m["error_martin_moyce"], m["ko_vs_mm"],
                      reference="the MPS curve's own error"),
        Check.at_most("front error vs Koshizuka & Oka MPS", m["error_koshizuka_oka"], KOSHIZUKA_OKA),
        Check.at_least("largest front retreat between snapshots (l0)", monotone, -0.5),
        Check.at_least("run covers the window: last T", float(m["T"][-1]), 2.5),
    ]
