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
D, U = 0.1, 0.01  # m, m/s: the case's pile and speed


def split_step(bi: float, d_over_l0: float) -> float:
    """s: the case's step rule, dt = min(0.0025 s, 0.025 D / (U Bi)) (10 / (D / l0))^2. The split step's error in the
    force grows with dt nu_eff / l0^2 (docs/validation/spheric-test6.md, "What sets the force: the time step"):
    Bi = 100, D/10 read -55 / -35 / -15% at 0.01 / 0.005 / 0.0025 s and no better below; Bi = 1000 needs ten
    times less, and D/20 four times less than D/10."""
    return min(0.0025, 0.025 * D / (U * bi)) * (10.0 / d_over_l0) ** 2


def _run(bi: float, d_over_l0: int) -> tuple:
    """Overrides of cases/bingham_pile.toml for Bi (yield_stress = Bi x 1 Pa) at D / l0, at the step rule."""
    return (f"particles.spacing={D / d_over_l0:g}", f"materials.clay.rheology.yield_stress={bi:g}",
            f"time.step={split_step(bi, d_over_l0):g}")


# run name -> (Bingham number, overrides of cases/bingham_pile.toml)
RUNS = {
    "bi10_d10": (10, _run(10, 10)),
    "bi100_d10": (100, _run(100, 10)),
    # the case, to 3 s (the full 6 s would take 20 min here): the mean over [1.5, 3] s, the pile moved 0.3 D
    "bi100_d20": (100, (*_run(100, 20), "time.end_time=3")),
    "bi1000_d10": (1000, _run(1000, 10)),
}
TIER_RUNS = {"quick": ("bi10_d10",), "full": tuple(RUNS)}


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
          tolerance="F / (tau_y D) within 10% of Tokpavi et al.; quick: Bi = 10 at D/10; full: Bi = 10, 100, 1000 "
                    "at D/10 and Bi = 100 at D/20, each at the case's step rule",
          minutes={"quick": 1.5, "full": 29.0},  # measured 86 s; 1,752 s on one thread beside other runs
          docs="docs/validation/spheric-test6.md")
def run(tier: str, out: Path) -> list[Check]:
    from mps_cli.simulation import SimulationFailed

    rows, checks = [], []
    for name in TIER_RUNS[tier]:
        bi, overrides = RUNS[name]
        try:
            r = measure(run_case_file("bingham_pile.toml", out / name, (*overrides, "output.vtu=false")))
        except SimulationFailed as exc:  # a failed row, the others go on
            r = {"run": name, "Bi": bi, "failed": f"stopped at t = {exc.time:.2f} s"}
        rows.append(r)
        label = f"F / (tau_y D), Bi = {bi:g}, {name.split('_')[1].replace('d', 'D/')}"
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
            coarse = r["D_over_l0"] < 15
            ax.plot(r["Bi"], r["total"], "o" if coarse else "s", color="C0" if coarse else "C1",
                    label=f"mps-cli, D/l0 = {r['D_over_l0']:.0f}")
    h, lab = ax.get_legend_handles_labels()
    keep = dict(zip(lab, h))
    ax.legend(keep.values(), keep.keys(), fontsize=8)
    ax.set_xlabel("Bi = tau_y D / (mu_p U)")
    ax.set_ylabel("F / (tau_y D)")
    ax.grid(alpha=0.3, which="both")
    fig.savefig(path, dpi=110)
    plt.close(fig)
