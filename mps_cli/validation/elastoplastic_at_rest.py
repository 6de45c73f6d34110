"""A dry elasto-plastic sand block at rest (cases/elastoplastic_at_rest.toml: 0.4 m x 0.2 m between two walls, l0 =
1 cm, G = 2 MPa, nu = 0.3, phi = 30 deg, started from its K0 state): it must keep its geostatic stress, K =
sigma'_h / sigma'_v = K0 = nu / (1 - nu) (the elastic at-rest state of a laterally confined layer), with nothing of
its interior on the yield surface, and stand dead still (issue: elasto-plastic sand, item 1). Measured by
mps_cli/postprocess/stress.at_rest_state (K over the grains more than 3 spacings from the walls, the floor and the
top; the 99th percentile of the grains' mean speed over the last 1 s).

Quick tier: to 2 s. Full tier: to 3 s (the docs' table) with the stopped-dead check, which the split step does not
meet (0.143 mm/s at 3 s: docs/validation/elastoplastic.md, "At rest").
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .common import pyplot, run_case_file
from .registry import Check, register

CASE = "elastoplastic_at_rest.toml"
K_REL = 0.10  # K within 10% of nu / (1 - nu) (the target)
END_TIME = {"quick": 2.0, "full": 3.0}  # s


def k0(nu: float) -> float:
    """The at-rest coefficient of a laterally confined elastic layer, nu / (1 - nu)."""
    return nu / (1.0 - nu)


@register("elastoplastic_at_rest", checks="elasto-plastic sand block at rest: K0 stress state, stopped dead",
          source="elastic at rest: K0 = nu / (1 - nu)",
          tolerance="K within 10% of K0, interior not yielded; full: p99 mean speed over 1 s below 0.1 mm/s",
          minutes={"quick": 0.7, "full": 1.2}, docs="docs/validation/elastoplastic.md")  # both measured, one thread
def run(tier: str, out: Path) -> list[Check]:
    from mps_cli.case import load_case
    from mps_cli.postprocess.stress import STOPPED_DEAD, at_rest_state

    from .common import case_path

    t_end = END_TIME[tier]
    run_dir = run_case_file(CASE, out / "run", (f"time.end_time={t_end}", "output.vtu=false"))
    nu = load_case(case_path(CASE)).materials[0].rheology.poisson_ratio
    ref = k0(nu)
    states = [at_rest_state(run_dir, t=float(t)) for t in np.arange(1.0, t_end + 1e-9, 0.5)]
    end = states[-1]
    _plot(states, ref, STOPPED_DEAD, out / "elastoplastic_at_rest.png")
    out_checks = [Check.relative(f"K at {end['time']:g} s", end["K"], ref, K_REL),
                  Check.at_most(f"interior yielded at {end['time']:g} s (fraction)", end["yielded"], 0.0,
                                reference=0.0)]
    if tier == "full":
        out_checks.append(Check.at_most(f"p99 mean speed over 1 s at {end['time']:g} s", 1e3 * end["p99_mean_speed"],
                                        1e3 * STOPPED_DEAD, "mm/s", reference="stopped dead"))
    return out_checks


def _plot(states: list[dict], ref: float, stop: float, path: Path) -> None:
    plt = pyplot()
    t = [s["time"] for s in states]
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 3.6), constrained_layout=True)
    ax.plot(t, [s["K"] for s in states], "C0o-", label="K = sum sigma'_h / sum sigma'_v")
    ax.axhspan((1 - K_REL) * ref, (1 + K_REL) * ref, color="C2", alpha=0.2, label=f"K0 = {ref:.4f} +- 10%")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("K")
    bx.semilogy(t, [1e3 * s["p99_mean_speed"] for s in states], "C1o-", label="p99 mean speed over 1 s")
    bx.axhline(1e3 * stop, color="k", ls="--", lw=0.8, label="stopped dead")
    bx.set_xlabel("t (s)")
    bx.set_ylabel("mm/s")
    for a in (ax, bx):
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    fig.suptitle("elasto-plastic sand block at rest, l0 = 1 cm")
    fig.savefig(path, dpi=110)
    plt.close(fig)
