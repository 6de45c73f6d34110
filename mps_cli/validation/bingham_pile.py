"""A pile section towed through a Bingham fluid (cases/bingham_pile.toml): the force against creeping-flow results.

For each run: Bi = tau_y D / (mu_p U) from its case.toml (mu_p = rho nu_p, U the pile's speed at the end, D its
diameter), the force of the fluid on the pile per metre, -F_x, averaged over the last half of the run
(forces_pile.csv), made dimensionless as F / (tau_y D) (pressure part, viscous part, total), beside

* Tokpavi, Magnin & Jay (2008, J. Non-Newtonian Fluid Mech. 154:65) for creeping Bingham flow past a cylinder in an
  unbounded domain, C_D / Bi = F / (tau_y D) = a + b Bi^c (a = 11.98, b = 20.43, c = -0.68: the correlation as
  quoted in mps_cli/data/obstacle_and_spreading_reference_values.toml, whose header says it is to be verified
  against the paper);
* Randolph & Houlsby (1984, Geotechnique 34:613), the limiting pressure on a rough pile in rigid-plastic soil,
  N_p = 11.94 (the Bi -> infinity limit).

Any run of a pile case (another box, spacing, Bingham number): ``print(report([RUN_DIR, ...]))``.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np

from .common import pyplot, run_case_file
from .registry import Check, register

REFERENCE = Path(__file__).resolve().parents[1] / "data" / "obstacle_and_spreading_reference_values.toml"
# the 10% of the project's force validations (SPHERIC Test 6's target); the correlation, as quoted, is not known
# to better than that (its header: to be verified against the paper)
TOKPAVI_REL = 0.10
PARTICLE = 'solver.viscosity_average="particle"'  # nu_i lap u, the default until the harmonic pair viscosity
# run name -> (Bingham number, overrides of cases/bingham_pile.toml: yield_stress = Bi x 1 Pa, mu_p U / D = 1 Pa)
RUNS = {
    "bi10_d10_particle": (10, ("particles.spacing=0.01", "materials.clay.rheology.yield_stress=10", PARTICLE)),
    "bi10_d10": (10, ("particles.spacing=0.01", "materials.clay.rheology.yield_stress=10")),
    "bi100_d10": (100, ("particles.spacing=0.01",)),
    "bi100_d20": (100, ()),  # the case
    "bi1000_d10": (1000, ("particles.spacing=0.01", "materials.clay.rheology.yield_stress=1000")),
}
# quick: Bi = 10 at D/10 with the per-particle viscosity, the one set-up that meets the correlation now (-2.4%); the
# default harmonic pair viscosity gives -23% there, and Bi = 100 and 1000 miss it with either (issue 40): the full
# tier checks those against the same target
TIER_RUNS = {"quick": ("bi10_d10_particle",), "full": tuple(RUNS)}


def reference() -> dict:
    return tomllib.loads(REFERENCE.read_text())


def tokpavi(bi: float) -> float:
    """F / (tau_y D) of Tokpavi et al. (2008) at Bingham number bi."""
    r = reference()["tokpavi_2008_bingham_cylinder"]
    return r["a"] + r["b"] * bi ** r["c"]


def measure(run_dir: Path, body: str = "pile") -> dict:
    """Bi, the spacing and the box of a finished run, and the force on `body` per metre over the last half of the
    run as F / (tau_y D) (pressure, viscous, total, its pressure part's std, the cross-flow force), against Tokpavi
    et al. and Randolph & Houlsby. ``run`` is the run folder's name."""
    from mps_cli.bodies import force_file, read_forces
    from mps_cli.case import load_case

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
    out = {"run": run_dir.name, "Bi": bi, "l0": case.spacing, "D_over_l0": d / case.spacing,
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


def table(rows: list[dict]) -> str:
    """Measured rows (:func:`measure`) as the page's table."""
    lines = ["| run | Bi | D/l0 | box / D | F_p | F_v | F / (tau_y D) | Tokpavi et al. | error | vs 11.94 |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if "total" not in r:
            lines.append(f"| {r['run']} | {r['Bi']:g} | | | | | {r['failed']} | {tokpavi(r['Bi']):.2f} | | |")
            continue
        box = " x ".join(f"{v:g}" for v in r["box_over_D"])
        lines.append(f"| {r['run']} | {r['Bi']:.4g} | {r['D_over_l0']:.0f} | {box} | {r['pressure']:.2f} | "
                     f"{r['viscous']:.2f} | {r['total']:.2f} | {r['tokpavi']:.2f} | {100 * r['error_tokpavi']:+.1f}% | "
                     f"{100 * r['error_randolph_houlsby']:+.1f}% |")
    return "\n".join(lines)


def report(run_dirs) -> str:
    """The table of the runs `run_dirs`."""
    return table([measure(Path(d)) for d in run_dirs])


@register("bingham_pile", checks="force on a pile towed through a Bingham fluid, creeping flow",
          source="Tokpavi, Magnin & Jay 2008 (correlation); Randolph & Houlsby 1984 (plastic limit)",
          tolerance="F / (tau_y D) within 10% of Tokpavi et al.; quick: Bi = 10 (per-particle viscosity); "
                    "full: Bi = 10, 100, 1000",
          minutes={"quick": 0.8, "full": 20.0},  # full: measured 46 + 35 + 79 + 52 s, and the case (D/20) 727 s on the
          #                                         page (an estimate: not rerun with the harmonic viscosity)
          docs="docs/validation/spheric-test6.md")
def run(tier: str, out: Path) -> list[Check]:
    from mps_cli.simulation import SimulationFailed

    rows, checks = [], []
    for name in TIER_RUNS[tier]:
        bi, overrides = RUNS[name]
        try:
            r = measure(run_case_file("bingham_pile.toml", out / name, (*overrides, "output.vtu=false")))
        except SimulationFailed as exc:  # Bi = 1000 blew up at t = 3.0 s (the page): a failed row, the others go on
            r = {"run": name, "Bi": bi, "failed": f"stopped at t = {exc.time:.2f} s"}
        r["viscosity"] = "per-particle" if PARTICLE in overrides else "harmonic (the default)"
        rows.append(r)
        label = (f"F / (tau_y D), Bi = {bi:g}, {name.split('_')[1].replace('d', 'D/')}"
                 + (", per-particle viscosity" if PARTICLE in overrides else ""))
        checks.append(Check.relative(label, r.get("total", float("nan")), tokpavi(bi), TOKPAVI_REL))
    (out / "bingham_pile_table.md").write_text(table(rows) + "\n")
    _plot(rows, out / "bingham_pile.png")
    return checks


def _plot(rows: list[dict], path: Path) -> None:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 4), constrained_layout=True)
    bi = np.logspace(0, 3.3, 200)
    ax.semilogx(bi, [tokpavi(b) for b in bi], "k-", lw=1.2, label="Tokpavi, Magnin & Jay (2008)")
    ax.fill_between(bi, [(1 - TOKPAVI_REL) * tokpavi(b) for b in bi], [(1 + TOKPAVI_REL) * tokpavi(b) for b in bi],
                    color="0.85", lw=0, label="within 10%")
    ax.axhline(reference()["randolph_houlsby_1984"]["N_p_rough"], color="0.4", ls="--", lw=0.8,
               label="Randolph & Houlsby (1984), rough pile")
    for r in rows:
        if "total" in r:
            ax.plot(r["Bi"], r["total"], "o" if r["D_over_l0"] < 15 else "s",
                    color="C2" if r.get("viscosity", "").startswith("per") else "C0",
                    label=f"mps-cli, D/l0 = {r['D_over_l0']:.0f}, {r.get('viscosity', '')} viscosity")
    h, lab = ax.get_legend_handles_labels()
    keep = dict(zip(lab, h))
    ax.legend(keep.values(), keep.keys(), fontsize=8)
    ax.set_xlabel("Bi = tau_y D / (mu_p U)")
    ax.set_ylabel("F / (tau_y D)")
    ax.grid(alpha=0.3, which="both")
    fig.savefig(path, dpi=110)
    plt.close(fig)
