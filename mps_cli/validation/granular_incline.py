"""A layer of dry beads on a bed tilted by theta, with a free toe: it must stand below its repose angle and flow
above it (a check of the friction itself).

The layer (cases/granular_collapse.toml's glass beads: mu_s = tan 20.9 deg, Jop et al. 2006) lies on the floor of a
tank tilted by theta (gravity rotated: g = 9.81 (sin theta, -cos theta)), from the up-slope wall at x = 0 to x = L;
beyond it the floor is bare, so the toe is a free vertical face. A Coulomb layer collapses at its toe and, below the
repose angle, nowhere else: the mid part (x in L/4 .. 3L/4 at t = 0) is an infinite slope whose stress ratio
tan theta is below mu_s, so it stays at rest; above the repose angle the whole layer flows. Measured per snapshot:
the 99th percentile of the mean speed over the last 1 s of the mid part's grains (mps_cli.postprocess.deposit, the
project's "stopped" measure), at the end the mid part's mean down-slope speed by row, and the pressure of the lower
half of the mid part against the overburden rho g cos(theta) (top - y) (the friction the law gives is mu p', so a
pressure 10% short is a friction 10% short).

"Stands": the p99 mean speed at the end below the model's stop measure (1 mm/s; the elasto-plastic sand's 0.1 mm/s,
mps_cli/validation/elastoplastic_incline.py); "flows": above 1 mm/s. Quick tier: 25 deg at l0 = 5 mm (6 rows) to
1.5 s. Full tier: 15, 19 and 25 deg at the docs' l0 = 2.5 mm (12 rows) to 2.5 s. Not met today
(docs/validation/granular-collapse.md, "A layer on an incline"): the layer does not stand at 15 or 19 deg.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .common import case_path, pyplot
from .registry import Check, register

CASE = "granular_collapse.toml"
FLOWS = 1e-3  # m/s: "flows" is p99 mean speed over 1 s above the project's stop measure (deposit.STOP_SPEED)
ANGLES = {"quick": (25.0,), "full": (15.0, 19.0, 25.0)}  # deg; the beads' repose angle is 20.9 deg
RESOLUTION = {"quick": {"l0": 0.005, "rows": 6, "end_time": 1.5}, "full": {"l0": 0.0025, "rows": 12, "end_time": 2.5}}


def make_case(angle: float, l0: float = 0.0025, rows: int = 12, length: float = 0.4, end_time: float = 2.5,
              overrides: list[str] | None = None, newtonian: float | None = None, case_file: str | Path = CASE,
              toe_wall: bool = False):
    """The bead layer `rows` spacings deep and `length` m long on a floor tilted by `angle` (deg), in a tank 1.75
    `length` long (the toe free; `toe_wall`: the tank ends at the toe, a wall holds it), to `end_time` s;
    `newtonian` (m^2/s): a Newtonian layer of that viscosity instead of the beads' mu(I) (the same density and
    implicit viscous solve)."""
    from mps_cli.case import apply_overrides, load_raw, parse_case

    path = Path(case_file) if Path(case_file).is_file() else case_path(str(case_file))
    raw = load_raw(path)
    material = next(iter(raw["materials"]))
    if newtonian is not None:
        raw["materials"][material].pop("rheology")
        raw["materials"][material]["kinematic_viscosity"] = newtonian
    th = math.radians(angle)
    raw["physics"]["gravity"] = [9.81 * math.sin(th), -9.81 * math.cos(th)]
    raw["particles"]["spacing"] = l0
    raw["fluid"][0]["max"] = [length, rows * l0]
    raw["tank"]["max"] = [(1.0 if toe_wall else 1.75) * length, 2 * rows * l0]
    raw["time"]["end_time"] = end_time
    raw["time"]["output_interval"] = 0.1
    raw["postprocess"]["boundary_a"] = length
    raw["case"]["name"] = "granular_incline"
    raw["case"]["description"] = f"dry bead layer on a {angle:g} deg incline, free toe"
    return parse_case(apply_overrides(raw, overrides or []), str(path))


def measure(angle: float, overrides: list[str] | None = None, end_time: float = 2.5, l0: float = 0.0025,
            rows: int = 12, length: float = 0.4, newtonian: float | None = None, case_file: str | Path = CASE,
            toe_wall: bool = False) -> dict:
    """Run one layer in memory: times (s), the mid part's p99 mean speed over 1 s (m/s) per snapshot, its mean
    down-slope speed over the last 1 s by row (m/s, bottom row first), the lower half's pressure / overburden per
    snapshot, the friction angle (deg; None for a Newtonian layer) and the final positions of the mid part (m)."""
    from mps_cli.operators import FLUID
    from mps_cli.particles import build_particles
    from mps_cli.postprocess.deposit import p99_mean_speed
    from mps_cli.postprocess.front import window_back
    from mps_cli.simulation import Simulation

    case = make_case(angle, l0, rows, length, end_time, overrides, newtonian, case_file, toe_wall)
    p = build_particles(case)
    grains = np.flatnonzero(p.kind == FLUID)
    x0 = p.position[grains].copy()
    mid = (x0[:, 0] > 0.25 * length) & (x0[:, 0] < 0.75 * length)
    times, positions, ratio = [], [], []
    rho_g = case.materials[0].density * 9.81 * math.cos(math.radians(angle))  # Pa/m, the weight normal to the bed

    def cb(parts, t, step):
        x = parts.position[grains[mid]]
        times.append(t)
        positions.append(x.copy())
        # the lower half of the mid part: its pressure against the overburden rho g cos(theta) (top - y)
        top = float(np.percentile(x[:, 1], 99.5)) + 0.5 * l0
        low = x[:, 1] < 0.5 * rows * l0
        ratio.append(float(parts.pressure[grains[mid]][low].mean() / (rho_g * (top - x[low, 1])).mean()))

    Simulation(case, p, on_output=cb).run()
    times = np.array(times)
    v99 = p99_mean_speed(times, positions)
    j = int(window_back(times, 1.0)[-1])  # the snapshot 1 s before the last
    ux = (positions[-1][:, 0] - positions[j][:, 0]) / (times[-1] - times[j])
    row = np.floor(x0[mid, 1] / l0).astype(int)
    by_row = np.array([ux[row == r].mean() for r in range(rows)])
    return {"angle": angle, "times": times, "p99": v99, "by_row": by_row, "pressure_ratio": np.array(ratio),
            "friction_angle": None if newtonian is not None else case.materials[0].rheology.friction_angle,
            "final": positions[-1], "l0": l0}


def checks(m: dict, stop_speed: float) -> list[Check]:
    """"Stands" below the friction angle (p99 at the end below `stop_speed`, m/s), "flows" above it (above FLOWS)."""
    v = 1e3 * float(m["p99"][-1])
    t = f"{m['times'][-1]:g} s"
    phi = m["friction_angle"]
    if m["angle"] < phi:
        return [Check.at_most(f"{m['angle']:g} deg (phi {m['angle'] - phi:+.1f}): mid part's p99 mean speed at {t}",
                              v, 1e3 * stop_speed, "mm/s", reference="stands")]
    return [Check.at_least(f"{m['angle']:g} deg (phi +{m['angle'] - phi:.1f}): mid part's p99 mean speed at {t}", v,
                           1e3 * FLOWS, "mm/s", reference="flows")]


def table(runs: list[dict]) -> str:
    """The docs' table: per angle the mid part's p99 mean speed over 1 s at 1 / 1.5 / 2 / 2.5 s, its down-slope speed
    by row (bottom / middle / top) over the last 1 s, and the lower half's pressure / overburden after 0.1 s."""
    from mps_cli.postprocess.deposit import value_at

    lines = ["| theta (deg) | mid part: p99 mean speed over 1 s at 1 / 1.5 / 2 / 2.5 s (mm/s) | down-slope speed by row, "
             "bottom / middle / top, last 1 s (mm/s) | pressure / overburden, lower half, min / mean / max after 0.1 s |",
             "|---|---|---|---|"]
    for m in runs:
        at = [value_at(m["times"], m["p99"], t) for t in (1.0, 1.5, 2.0, 2.5)]
        at = " / ".join("-" if v is None else f"{1e3 * v:.2f}" for v in at)
        rows = m["by_row"]
        by_row = " / ".join(f"{1e3 * rows[i]:.2f}" for i in (0, len(rows) // 2, len(rows) - 1))
        r = m["pressure_ratio"][m["times"] > 0.1 - 1e-9]
        lines.append(f"| {m['angle']:g} | {at} | {by_row} | {r.min():.2f} / {r.mean():.2f} / {r.max():.2f} |")
    return "\n".join(lines) + "\n"


def plot(runs: list[dict], path: Path, title: str, stop_speed: float) -> None:
    """The mid part's p99 mean speed over 1 s against time, each angle, with the stop and flow thresholds."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 4), constrained_layout=True)
    for k, m in enumerate(runs):
        ax.semilogy(m["times"], 1e3 * m["p99"], f"C{k}o-", ms=3, label=f"theta = {m['angle']:g} deg")
    ax.axhline(1e3 * stop_speed, color="k", ls="--", lw=0.8, label="stands below")
    if FLOWS != stop_speed:
        ax.axhline(1e3 * FLOWS, color="k", ls=":", lw=0.8, label="flows above")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("mid part: p99 mean speed over 1 s (mm/s)")
    ax.set_title(title)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


@register("granular_incline", checks="dry mu(I) bead layer on an incline: stands below the repose angle, flows above",
          source="Coulomb friction, mu_s = tan 20.9 deg (Jop et al. 2006)",
          tolerance="flows: p99 mean speed over 1 s above 1 mm/s (25 deg); full: stands (below 1 mm/s) at 15 and "
                    "19 deg",
          minutes={"quick": 0.4, "full": 6.2},  # both measured, one thread
          docs="docs/validation/granular-collapse.md")
def run(tier: str, out: Path) -> list[Check]:
    from mps_cli.postprocess.deposit import STOP_SPEED

    r = RESOLUTION[tier]
    runs = [measure(a, end_time=r["end_time"], l0=r["l0"], rows=r["rows"]) for a in ANGLES[tier]]
    (out / "incline.md").write_text(table(runs))
    plot(runs, out / "granular_incline.png", f"mu(I) bead layer, {r['rows']} rows of {1e3 * r['l0']:g} mm", STOP_SPEED)
    return [c for m in runs for c in checks(m, STOP_SPEED)]
