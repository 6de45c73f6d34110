"""Terzaghi's one-dimensional consolidation of a liquefied sand layer (mps_cli/consolidation.py): a layer H = 0.1 m
thick and W = 0.1 m wide at rest in a closed-bottom tank, drained at the top, impervious at the floor, with a
uniform initial excess pore pressure u0 (``initial_pore_pressure = "uniform"``), c_v chosen so that T_v = 1 at
0.2 s. Its average degree of consolidation against Terzaghi's (K. Terzaghi 1943, *Theoretical Soil Mechanics*,
Wiley, ch. XIII):

    U(T_v) = 1 - sum_m 2/M^2 exp(-M^2 T_v),   M = pi (2m + 1) / 2,   T_v = c_v t / H_dr^2,

with H_dr = H - l0/2 (the drained boundary lies at the centres of the drained top-row particles) and U = 1 - sum_i
u_i l0^2 / (u0 W H_dr) (each particle stands for l0^2 of the layer). Both tiers: l0 = 5 mm (20 x 20 particles,
the figure the docs quote) and l0 = 1 cm (the error falls with the spacing), a few seconds each.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .common import pyplot
from .registry import Check, register

H, W, TEND = 0.1, 0.1, 0.2  # sand layer thickness and tank width (m); T_v = 1 at TEND (s)
RHO_SAT, RHO_W = 1900.0, 1000.0  # kg/m^3, the saturated sand and the pore water
U_TOL = 0.05  # max |U - U_Terzaghi| over T_v in [0.05, 1], absolute (the issue: Terzaghi within 5%)
MOVE_TOL = 0.25  # l0: the layer stays put (a test of consolidation, not of flow)
CONVERGENCE = 0.7  # the error at l0 = 5 mm below 0.7 times that at 1 cm (first order in l0: 0.5)
WINDOW = (0.05, 1.0)  # T_v
SPACINGS = (0.005, 0.01)  # m; the first is the figure's


def terzaghi_u(tv, terms: int = 200) -> np.ndarray:
    """Average degree of consolidation U(T_v) of a layer drained on one side, uniform u0 (Terzaghi 1943)."""
    m = np.arange(terms)
    big_m = np.pi * (2 * m + 1) / 2
    return 1.0 - np.sum(2.0 / big_m**2 * np.exp(-np.outer(np.atleast_1d(tv), big_m**2)), axis=1)


def layer_case(l0, cv, end_time=TEND, profile="uniform", water=0.0, ratio=1.0, output_interval=None, vtu=False):
    """A liquefied sand layer H thick in a closed-bottom tank W wide (l0 m, c_v m^2/s, to `end_time` s),
    optionally under `water` m of water; `profile` and `ratio` the initial excess pore pressure's."""
    from mps_cli.case import parse_case

    mats = {"sand": {"density": RHO_SAT, "kinematic_viscosity": 1e-2,
                     "rheology": {"model": "liquefied", "consolidation_coefficient": cv,
                                  "initial_pore_pressure": profile, "initial_pore_pressure_ratio": ratio}}}
    blocks = [{"material": "sand", "min": [0.0, 0.0], "max": [W, H]}]
    if water > 0:
        mats["water"] = {"density": RHO_W, "kinematic_viscosity": 1e-6}
        blocks.append({"material": "water", "min": [0.0, H], "max": [W, H + water]})
    raw = {
        "case": {"name": "consolidation", "description": "liquefied sand layer"}, "particles": {"spacing": l0},
        "physics": {"gravity": [0.0, -9.81]}, "materials": mats, "fluid": blocks,
        "tank": {"min": [0.0, 0.0], "max": [W, H + water + 0.05]},
        "time": {"end_time": end_time, "step": 1e-3, "adaptive": True,
                 "output_interval": output_interval or end_time / 20},
        "solver": {"linear_solver": "cg"}, "output": {"vtu": vtu},
    }
    return parse_case(raw, "consolidation")


def run_terzaghi(l0: float) -> dict:
    """Run the layer at spacing `l0` (m) to T_v = 1: "rows" [(T_v, U, U_terzaghi)] at every snapshot, "moved" the
    largest sand displacement (m), "u0" (Pa) and whether the initial field is uniform, and "drained" the number of
    drained particles (the top row's W / l0)."""
    from mps_cli.particles import build_particles
    from mps_cli.simulation import Simulation

    h_dr = H - l0 / 2
    cv = h_dr**2 / TEND
    case = layer_case(l0, cv)
    p = build_particles(case)
    sand = p.material == 0
    u0 = float(p.pore_pressure[sand].max())
    uniform = bool(np.all(p.pore_pressure[sand] == u0))  # one value: sigma'_v0 of the deepest particle (y = l0/2)
    x0 = p.position.copy()
    rows, moved = [], [0.0]

    def cb(parts, t, step):
        tv = cv * t / h_dr**2
        u = 1.0 - parts.pore_pressure[sand].sum() * l0**2 / (u0 * W * h_dr)
        rows.append((tv, u, float(terzaghi_u(tv)[0])))
        moved[0] = max(moved[0], float(np.sqrt(((parts.position[sand] - x0[sand]) ** 2).sum(axis=1)).max()))

    sim = Simulation(case, p, on_output=cb)
    sim.run()
    return {"l0": l0, "rows": rows, "moved": moved[0], "u0": u0, "uniform": uniform,
            "drained": sim.stepper.consolidation.n_drained}


def max_error(res: dict) -> float:
    """max |U - U_T| over T_v in WINDOW."""
    return max(abs(u - ut) for tv, u, ut in res["rows"] if WINDOW[0] - 1e-9 <= tv <= WINDOW[1] + 1e-9)


@register("terzaghi", checks="1D consolidation of a liquefied sand layer: U(T_v)",
          source="Terzaghi 1943, Theoretical Soil Mechanics, ch. XIII (analytic)",
          tolerance="max abs(U - U_T) <= 0.05 over T_v in [0.05, 1] at l0 = 5 mm; the error falls with l0",
          minutes={"quick": 0.1, "full": 0.1}, docs="docs/validation/terzaghi.md")
def run(tier: str, out: Path) -> list[Check]:
    res = {l0: run_terzaghi(l0) for l0 in SPACINGS}
    fine, coarse = res[SPACINGS[0]], res[SPACINGS[1]]
    l0 = fine["l0"]
    _plot(res, out / "terzaghi.png")
    samples = sum(WINDOW[0] - 1e-9 <= tv <= WINDOW[1] + 1e-9 for tv, _, _ in fine["rows"])
    return [
        Check.at_most(f"max abs(U - U_T), T_v in [0.05, 1], l0 = {1e3 * l0:g} mm", max_error(fine), U_TOL,
                      reference="Terzaghi 1943"),
        Check.at_least("snapshots in the window", samples, 20),
        Check.at_most("error at 5 mm / error at 1 cm", max_error(fine) / max_error(coarse), CONVERGENCE,
                      reference="0.5 (first order)"),
        Check.at_most("largest sand displacement (l0)", fine["moved"] / l0, MOVE_TOL),
        Check.relative("initial u_e, uniform", fine["u0"] if fine["uniform"] else float("nan"),
                       (RHO_SAT - RHO_W) * 9.81 * (H - l0 / 2), 1e-12, "Pa"),
        Check.absolute("drained particles (the top row)", fine["drained"], round(W / l0), 0.0),
    ]


def _plot(res: dict, path: Path) -> None:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 4), constrained_layout=True)
    tv = np.linspace(0.0, 1.0, 200)
    ax.plot(tv, terzaghi_u(tv), "k-", lw=1.2, label="Terzaghi 1943")
    for k, (l0, r) in enumerate(sorted(res.items())):
        rows = np.array(r["rows"])
        ax.plot(rows[:, 0], rows[:, 1], f"C{k}o", ms=4, mfc="none", label=f"mps-cli, l0 = {1e3 * l0:g} mm")
    ax.set_xlabel("T_v = c_v t / H_dr^2")
    ax.set_ylabel("average degree of consolidation U")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.savefig(path, dpi=110)
    plt.close(fig)
