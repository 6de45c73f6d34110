"""Two layers at rest: 0.1 m of liquefied sand (1900 kg/m^3, nu = 1e-2 m^2/s) under 0.1 m of water (1000 kg/m^3,
nu = 1e-6 m^2/s) in a tank 0.3 m wide, l0 = 0.01 m, the default scheme with the cg solver, run for 1.2 s and sampled
every 5 ms (single-particle pressures are noisy: a handful of snapshots gives a mean that depends on when they fall).
The case is built in memory (no case file).

Checks: the bottom pressure against the weight of both layers above it (each particle carries l0^2, so the layers
weigh rho_w g H_w and rho_s g (H_s - y) above a bottom particle's centre, however they pack), averaged over 0.4-1.2 s;
the excess pressure over hydrostatic,

    excess = P - (rho_w g (H - max(y, H_s)) + rho_s g max(H_s - y, 0)),     H = 0.2 m the nominal water surface,

in the rows 0.5 l0 below and above the interface, averaged over the same window: the water rows read about
-rho_w g l0 / 2 = -49 Pa even for an exact hydrostatic field (the top row's centres lie l0/2 below H with P = 0
there), so the jump across the interface is what matters; the interface stays flat (rms vertical displacement of the
top sand row) and unmixed (no sand above it, no water below it). Other schemes: ``measure(solver={...})``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .registry import Check, register

HS, HW, W, L0 = 0.1, 0.1, 0.3, 0.01  # sand layer, water layer, tank width, spacing (m)
RHO_S, RHO_W, G = 1900.0, 1000.0, 9.8  # kg/m^3, m/s^2
NU_S, NU_W = 1.0e-2, 1.0e-6  # m^2/s
WINDOW = 0.4  # s: the pressure means are over t >= WINDOW (after the start-up transient)
FLAT_AFTER = 1.0  # s: the interface is judged flat from here
BOTTOM_REL = 0.01  # issue "hamada1998, converged": bottom pressure within 1% of the weight (issue "Two materials": 3%)
JUMP_PA = 15.0  # issue "hamada1998, converged": at most 15 Pa across the interface rows
FLAT_L0 = 0.5  # the interface flat: rms vertical displacement of the top sand row below 0.5 l0
# the four combinations of the two scheme keys that differ at a density jump (the full tier's table)
SCHEMES = ({}, {"density_average": "particle"}, {"gradient_correction": False},
           {"density_average": "particle", "gradient_correction": False})


def make_case(solver: dict | None = None, end_time: float = 1.2):
    """The two-layer tank with [solver] keys `solver` over the defaults, sampled every 5 ms."""
    from mps_cli.case import parse_case

    raw = {
        "case": {"name": "two_layer"}, "particles": {"spacing": L0}, "physics": {"gravity": [0.0, -G]},
        "materials": {"sand": {"density": RHO_S, "kinematic_viscosity": NU_S},
                      "water": {"density": RHO_W, "kinematic_viscosity": NU_W}},
        "fluid": [{"material": "sand", "min": [0, 0], "max": [W, HS]},
                  {"material": "water", "min": [0, HS], "max": [W, HS + HW]}],
        "tank": {"min": [0.0, 0.0], "max": [W, 0.3]},
        "time": {"end_time": end_time, "step": 2e-3, "adaptive": True, "output_interval": 0.005},
        "solver": {"linear_solver": "cg", **(solver or {})},
        "output": {"vtu": False},
    }
    return parse_case(raw, "two_layer")


def hydrostatic(y: np.ndarray) -> np.ndarray:
    """Weight of the layers above height y per unit width (Pa): water above the interface, then sand."""
    return RHO_W * G * (HS + HW - np.maximum(y, HS)) + RHO_S * G * np.maximum(HS - y, 0.0)


def measure(solver: dict | None = None) -> dict:
    """Run the tank with [solver] keys `solver`; returns the bottom pressure over the weight, the excess pressure of
    the rows at -1.5, -0.5, +0.5, +1.5 l0 from the interface (Pa), the jump across the two interface rows (Pa), the
    largest rms interface displacement after 1 s (l0), the particles that crossed the interface (largest count of a
    sample) and the time-averaged pressure of each particle row (height, pressure, weight above)."""
    from mps_cli.operators import FLUID
    from mps_cli.particles import build_particles
    from mps_cli.simulation import Simulation

    case = make_case(solver)
    p = build_particles(case)
    sand, water = p.material == 0, p.material == 1
    y0 = p.position[:, 1].copy()
    interface = sand & (y0 > HS - L0)  # the top sand row
    nrows = int(round((HS + HW) / L0)) + 2
    acc = {"y": np.zeros(nrows), "p": np.zeros(nrows), "n": np.zeros(nrows)}
    rec = []

    def cb(parts, t, step):
        f = parts.kind == FLUID
        x, y, P = parts.position[:, 0], parts.position[:, 1], parts.pressure
        mixed = int(np.count_nonzero(sand & (y > HS + 0.5 * L0)) + np.count_nonzero(water & (y < HS - 1.5 * L0)))
        rms = float(np.sqrt(np.mean((y[interface] - y0[interface]) ** 2)))
        if t < WINDOW - 1e-9:
            rec.append((t, np.nan, [np.nan] * 4, rms, mixed))
            return
        inner = f & (x > 3 * L0) & (x < W - 3 * L0)
        bottom = inner & (y < 1.5 * L0)
        weight = RHO_W * G * HW + RHO_S * G * (HS - y[bottom]).mean()
        excess = P - hydrostatic(y)
        rows = [float(excess[inner & (abs(y - (HS + k * L0)) < 0.5 * L0)].mean()) for k in (-1.5, -0.5, 0.5, 1.5)]
        rec.append((t, float(P[bottom].mean() / weight), rows, rms, mixed))
        r = np.clip(np.round((y[inner] - 0.5 * L0) / L0).astype(int), 0, nrows - 1)
        acc["y"] += np.bincount(r, y[inner], nrows)
        acc["p"] += np.bincount(r, P[inner], nrows)
        acc["n"] += np.bincount(r, minlength=nrows)

    Simulation(case, p, on_output=cb).run()
    late = [r for r in rec if r[0] >= WINDOW - 1e-9]
    rows = np.mean([r[2] for r in late], axis=0)
    k = acc["n"] > 0
    y_row, p_row = acc["y"][k] / acc["n"][k], acc["p"][k] / acc["n"][k]
    return {"solver": solver or {}, "bottom_over_weight": float(np.mean([r[1] for r in late])),
            "excess_rows_pa": rows.tolist(), "jump_pa": float(rows[1] - rows[2]),
            "jump_two_rows_pa": float(rows[0] - rows[3]),
            "interface_rms_l0": max(r[3] for r in rec if r[0] >= FLAT_AFTER - 1e-9) / L0,
            "mixed": max(r[4] for r in rec), "samples": len(late),
            "row_y": y_row.tolist(), "row_p": p_row.tolist(), "row_weight": hydrostatic(y_row).tolist()}


def checks(m: dict) -> list[Check]:
    return [
        Check.relative("bottom pressure / weight above, 0.4-1.2 s", m["bottom_over_weight"], 1.0, BOTTOM_REL),
        Check.absolute("excess pressure jump across the interface rows", m["jump_pa"], 0.0, JUMP_PA, "Pa"),
        Check.at_most("interface rms displacement after 1 s (l0)", m["interface_rms_l0"], FLAT_L0),
        Check.at_most("particles across the interface (most of a sample)", m["mixed"], 0),
    ]


@register("two_layer", checks="sand under water at rest: bottom pressure, no spurious pressure at the interface, "
          "flat and unmixed", source="analytic: the weight of both layers, rho g h",
          tolerance="bottom within 1%; at most 15 Pa across the interface rows; interface rms below 0.5 l0; no mixing",
          minutes={"quick": 0.2, "full": 0.4}, docs="docs/validation/two-layer.md")
def run(tier: str, out: Path) -> list[Check]:
    m = measure()
    _plot(m, out / "two_layer.png")
    if tier == "full":  # the four scheme combinations the docs compare; only the default is checked
        rows = [m] + [measure(s) for s in SCHEMES[1:]]
        lines = ["| solver | bottom / weight | excess at -1.5, -0.5, +0.5, +1.5 l0 from the interface (Pa) | "
                 "jump across the two interface rows (Pa) |", "|---|---|---|---|"]
        lines += [f"| {r['solver'] or 'default'} | {r['bottom_over_weight']:.4f} | "
                  + ", ".join(f"{e:.1f}" for e in r["excess_rows_pa"]) + f" | {r['jump_pa']:.1f} |" for r in rows]
        (out / "two_layer_schemes.md").write_text("\n".join(lines) + "\n")
    return checks(m)


def _plot(m: dict, path: Path) -> None:
    from .common import pyplot

    plt = pyplot()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(8, 4), sharey=True, constrained_layout=True)
    y, p, w = (np.array(m[k]) for k in ("row_y", "row_p", "row_weight"))
    a1.plot(p, y, "C0o", ms=3, label="mps-cli, row mean over 0.4-1.2 s")
    a1.plot(w, y, "k-", lw=1.0, label="weight of the layers above")
    a1.set_xlabel("pressure (Pa)")
    a1.set_ylabel("height y (m)")
    a1.legend(fontsize=8)
    a2.plot(p - w, y, "C3o-", ms=3)
    a2.axvline(-0.5 * RHO_W * G * L0, color="0.5", ls=":", lw=0.8)
    a2.set_xlabel("excess over the weight (Pa)")
    a2.set_title(f"bottom {100 * (m['bottom_over_weight'] - 1):+.2f}%, interface jump {m['jump_pa']:.1f} Pa", fontsize=9)
    for ax in (a1, a2):
        ax.axhline(HS, color="0.6", lw=0.6)
        ax.grid(alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)
