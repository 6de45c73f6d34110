"""Immersed granular columns, loose against dense (the set-up of Rondon, Pouliquen & Aussillous 2011, Phys. Fluids
23:073301), with the mu(J) rheology and dilatancy: run-out, basal excess pore pressure while flowing, and when each
stops.

cases/immersed_collapse.toml is the loose column (phi0 = 0.55, H0 = 4.8 cm); the dense one has phi0 = 0.60 and
H0 = 4.2 cm (the same grain volume) and the mixture density 0.60 x 2500 + 0.40 x 1000 = 1900 kg/m^3. Each is run
with the case's dilatancy (K = 4) and with K = 0. Checked against the experiment's findings
(mps_cli/data/granular_collapse.md): the basal excess pore pressure is positive for the loose column and negative for
the dense one while they flow (the mean over 0.1-1 s, two standard errors off zero); the dense run-out is 0.5 +- 0.15
of the loose one; the loose column stops within 5 s (the 99th percentile of the mean speed over 1 s below 1 mm/s)
while the dense one still moves at 10 s; with K = 0 the two run-outs are within 20% of each other.

Quick tier: both columns with K = 4 at l0 = 4 mm (L0 = 15 l0) to 1 s: the dense column's suction and its slower
front. Full tier: the case's l0 = 2 mm, the four runs to 10 s (30-40 minutes each on one core; the docs' tables).
Not met today (docs/validation/granular-collapse.md): the loose column's basal pressure is not positive, the loose
column does not stop within 5 s, and the dense / loose run-out ratio is 0.80.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .common import case_path, pyplot
from .registry import Check, register

CASE = "immersed_collapse.toml"
COLUMNS = {"loose": {"phi": 0.55, "height": 0.048}, "dense": {"phi": 0.60, "height": 0.042}}
RHO_P, RHO_F = 2500.0, 1000.0  # kg/m^3, beads and fluid (Rondon et al. 2011)
FLOW_WINDOW = (0.1, 1.0)  # s: the first second of the collapse, while both columns flow
RUNOUT_RATIO = (0.5, 0.15)  # dense / loose run-out with dilatancy: "about half as far" (Rondon et al. 2011)
ZERO_K_SPREAD = 0.20  # K = 0: the two run-outs within 20% (the initial volume fraction only sets the height)
LOOSE_STOPS_BY = 5.0  # s: the loose column stops within about 5 s (Rondon et al. 2011, their fig. of the fronts)
DENSE_MOVES_AT = 10.0  # s: the dense column still flows (tens of seconds)
FRONT_WINDOW = 0.5  # s: the quick tier compares the fronts' advance over the first FRONT_WINDOW seconds
QUICK = ("particles.spacing=0.004",)
END_TIME = {"quick": 1.0, "full": None}  # None: the case's 10 s


def make_case(column: str, dilatancy: float | None = None, end_time: float | None = None,
              overrides: list[str] | None = None):
    """The case file with the `column`'s volume fraction, height and mixture density; `dilatancy` K (None: the
    case's)."""
    from mps_cli.case import apply_overrides, load_raw, parse_case

    path = case_path(CASE)
    raw = load_raw(path)
    c = COLUMNS[column]
    beads = raw["materials"]["beads"]
    beads["density"] = c["phi"] * RHO_P + (1.0 - c["phi"]) * RHO_F
    beads["rheology"]["volume_fraction"] = c["phi"]
    if dilatancy is not None:
        beads["rheology"]["dilatancy"] = dilatancy
    raw["fluid"][0]["max"][1] = c["height"]
    raw["fluid"][1]["min"][1] = c["height"]
    if end_time is not None:
        raw["time"]["end_time"] = end_time
    raw["case"]["name"] = f"immersed_collapse_{column}"
    return parse_case(apply_overrides(raw, overrides or []), str(path))


def basal_mean(times: np.ndarray, basal: np.ndarray, window=FLOW_WINDOW) -> tuple[float, float]:
    """(mean, two standard errors) of the basal u_e (Pa) over the snapshots in `window` (s). The snapshot values
    scatter by about +-100 Pa (the particles' pressure noise), so the sign is read from the mean and its error, not
    from one snapshot."""
    sel = (times >= window[0] - 1e-9) & (times <= window[1] + 1e-9)
    v = basal[sel]
    return float(v.mean()), float(2.0 * v.std(ddof=1) / np.sqrt(v.size)) if v.size > 1 else float("nan")


def measure(column: str, dilatancy: float | None = None, end_time: float | None = None,
            overrides: list[str] | None = None) -> dict:
    """Run one column in memory; front (m: the deposit's edge, mps_cli.postprocess.deposit) and mean basal
    u_e (Pa, the bottom row under the initial column) per snapshot, the 99th percentile of the mean speed over the
    last 1 s (m/s) per snapshot, and the measures of the module docstring."""
    from mps_cli.operators import FLUID
    from mps_cli.particles import build_particles
    from mps_cli.postprocess.deposit import deposit_front, p99_mean_speed, value_at
    from mps_cli.simulation import Simulation

    case = make_case(column, dilatancy, end_time, overrides)
    p = build_particles(case)
    l0 = case.spacing
    length = case.postprocess["boundary_a"]
    grains = np.flatnonzero((p.kind == FLUID) & (p.material == case.material_index("beads")))
    times, front, basal, positions = [], [], [], []

    def cb(parts, t, step):
        x = parts.position[grains]
        times.append(t)
        front.append(deposit_front(x[:, 0], l0))  # the deposit's edge (grains carried off in suspension not counted)
        base = (x[:, 1] < 1.5 * l0) & (x[:, 0] < length)
        basal.append(float(parts.pore_pressure[grains][base].mean()) if base.any() else 0.0)
        positions.append(x.copy())

    Simulation(case, p, on_output=cb).run()
    times, front, basal = np.array(times), np.array(front), np.array(basal)
    v99 = p99_mean_speed(times, positions)  # 99th percentile of the mean speed over the last 1 s, m/s
    stop = None  # the first time after which the front moves less than 1 mm in 1 s
    for i, t in enumerate(times):
        later = (times >= t) & (times <= t + 1.0 + 1e-9)
        if times[later][-1] >= t + 1.0 - 1e-9 and front[later].max() - front[i] < 1e-3:
            stop = float(t)
            break
    return {"column": column, "K": case.materials[0].rheology.dilatancy, "l0": l0, "L0": length,
            "runout": float(front[-1] - length), "runout_rel": float((front[-1] - length) / length), "times": times,
            "front": front, "basal": basal, "p99": v99, "basal_mean": basal_mean(times, basal), "front_stop": stop,
            "p99_at_5": value_at(times, v99, LOOSE_STOPS_BY), "p99_end": value_at(times, v99, float(times[-1])),
            "end_time": float(times[-1]), "final": positions[-1]}


def _nan(v) -> float:
    return float("nan") if v is None else float(v)


def checks(res: dict, tier: str) -> list[Check]:
    """The checks of the runs `res` {(column, K): measure's dict}; the full tier's need the 10 s runs and K = 0."""
    from mps_cli.postprocess.deposit import STOP_SPEED

    k = max(kk for (_, kk) in res)
    loose, dense = res[("loose", k)], res[("dense", k)]
    (d_mean, d_err), (l_mean, l_err) = dense["basal_mean"], loose["basal_mean"]
    out = [Check.at_most("dense, basal u_e over 0.1-1 s + 2 s.e.", d_mean + d_err, 0.0, "Pa",
                         reference="< 0 (suction: Rondon et al. 2011)")]
    if tier == "quick":
        adv = {c: float(np.interp(FRONT_WINDOW, m["times"], m["front"]) - m["front"][0]) for c, m in
               (("loose", loose), ("dense", dense))}
        out.append(Check.at_most(f"front advance over {FRONT_WINDOW:g} s, dense / loose", adv["dense"] / adv["loose"],
                                 1.0, reference="< 1 (the dense column flows slowly)"))
        return out
    mm_s = 1e3
    out += [
        Check.at_least("loose, basal u_e over 0.1-1 s - 2 s.e.", l_mean - l_err, 0.0, "Pa",
                       reference="> 0 (Rondon et al. 2011)"),
        Check.absolute("run-out dense / loose (K = 4)", dense["runout"] / loose["runout"], RUNOUT_RATIO[0],
                       RUNOUT_RATIO[1]),
        Check.at_most(f"loose, p99 mean speed over 1 s at {LOOSE_STOPS_BY:g} s", mm_s * _nan(loose["p99_at_5"]),
                      mm_s * STOP_SPEED, "mm/s", reference="stopped"),
        Check.at_least(f"dense, p99 mean speed over 1 s at {DENSE_MOVES_AT:g} s", mm_s * _nan(dense["p99_end"]),
                       mm_s * STOP_SPEED, "mm/s", reference="still moving"),
        Check.relative("run-out dense / loose (K = 0)", res[("dense", 0.0)]["runout"] / res[("loose", 0.0)]["runout"],
                       1.0, ZERO_K_SPREAD),
    ]
    return out


def plot(res: dict, path: Path) -> None:
    """The fronts' run-out and the basal excess pore pressure against time, each run."""
    plt = pyplot()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True)
    for (col, k), m in sorted(res.items()):
        style = "-" if k > 0 else ":"
        c = "C0" if col == "loose" else "C3"
        ax.plot(m["times"], (m["front"] - m["L0"]) / m["L0"], style, color=c, label=f"{col}, K = {k:g}")
        if k > 0:
            bx.plot(m["times"], m["basal"], style, color=c, lw=0.8, label=f"{col}, K = {k:g}")
    bx.axvspan(*FLOW_WINDOW, color="0.9", zorder=0, label="the mean's window")
    bx.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("run-out (L - L0) / L0")
    bx.set_xlabel("t (s)")
    bx.set_ylabel("basal excess pore pressure (Pa)")
    for a in (ax, bx):
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    l0 = next(iter(res.values()))["l0"]
    fig.suptitle(f"immersed columns (Rondon et al. 2011 set-up), l0 = {1e3 * l0:g} mm")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def save_series(m: dict, path: Path) -> None:
    """A run's front (m) and basal excess pore pressure (Pa) against time (s), CSV."""
    np.savetxt(path, np.column_stack([m["times"], m["front"], m["basal"]]), delimiter=",",
               header="time_s,front_m,basal_excess_pore_pressure_Pa", comments="")


@register("immersed_collapse", checks="immersed loose and dense columns: basal pore pressure, run-outs, stops",
          source="Rondon, Pouliquen & Aussillous 2011 (mps_cli/data/granular_collapse.md)",
          tolerance="dense basal u_e < 0 (2 s.e.); full: loose u_e > 0, dense / loose run-out 0.5 +- 0.15, loose "
                    "stopped by 5 s, dense moving at 10 s, K = 0 run-outs within 20%",
          minutes={"quick": 1.8, "full": 150.0},  # full: four runs of 30-40 minutes each on one core (the docs)
          docs="docs/validation/granular-collapse.md")
def run(tier: str, out: Path) -> list[Check]:
    over = list(QUICK) if tier == "quick" else []
    variants = [("loose", None), ("dense", None)] + ([("loose", 0.0), ("dense", 0.0)] if tier == "full" else [])
    res = {}
    for col, k in variants:
        m = measure(col, k, END_TIME[tier], over)
        res[(col, m["K"])] = m
        save_series(m, out / f"{col}_K{m['K']:g}.csv")
    plot(res, out / "immersed_collapse.png")
    return checks(res, tier)
