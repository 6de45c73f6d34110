"""A standing interfacial wave between two fluids of density ratio 1900/1000 in a closed box: the period against
linear theory, the test of the pressure gradient at a density jump (the sand-water interface of hamada1998).

A heavy layer (1900 kg/m^3, depth h1 = 0.1 m) under a light one (1000 kg/m^3, depth h2 = 0.1 m) fills a closed
box of width L = 0.4 m (rigid lid: no free surface). At t = 0 the interface is y = h1 + a cos(k x), k = pi / L
(the first sloshing mode), a = 0.02 m, everything at rest. Linear inviscid theory for two superposed layers
between rigid horizontal walls (Lamb 1932, Hydrodynamics, art. 231) gives the frequency

    omega^2 = g k (rho1 - rho2) / (rho1 coth(k h1) + rho2 coth(k h2))       (rad/s)

(T = 1.5875 s here). The measured interface amplitude a(t) is the cos(k x) Fourier coefficient of the heights of
the particles that started in the heavy fluid's top row; a damped cosine A exp(-delta t) cos(omega t + phi) + c is
fitted to it over 2.5 periods. Both fluids have nu = 1e-6 m^2/s (the theory is inviscid; the heavy fluid's viscosity
is the sand's only in hamada1998, and the buoyancy at the density jump is what this checks). The case is built in
memory (no case file). Other schemes: ``measure(l0, solver={"gradient_correction": False})``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .registry import Check, register

L, H1, H2, AMP, G = 0.4, 0.1, 0.1, 0.02, 9.8  # box width, layer depths, initial amplitude (m), gravity (m/s^2)
RHO1, RHO2, NU = 1900.0, 1000.0, 1.0e-6  # heavy, light (kg/m^3); both kinematic viscosities (m^2/s)
PERIOD_REL = 0.05  # issue "hamada1998, converged": the two-fluid validation's period within 5% of Lamb's
MISFIT_FRACTION = 0.10  # the damped cosine describes the signal: rms misfit below 10% of the initial amplitude
PERIODS = 2.5  # run length in theoretical periods
SPACINGS = {"quick": (0.01,), "full": (0.01, 0.005)}  # l0 (m); the docs' table quotes both


def theory_period(length=L, h1=H1, h2=H2, rho1=RHO1, rho2=RHO2, g=G) -> float:
    """Period (s) of the first standing interfacial mode between rigid lids (Lamb 1932, art. 231)."""
    k = math.pi / length
    omega2 = g * k * (rho1 - rho2) / (rho1 / math.tanh(k * h1) + rho2 / math.tanh(k * h2))
    return 2.0 * math.pi / math.sqrt(omega2)


def make_case(l0: float, end_time: float, solver: dict):
    """The two-layer box at spacing `l0` (m) run to `end_time` (s), with [solver] keys `solver` over the defaults."""
    from mps_cli.case import parse_case

    raw = {
        "case": {"name": "interfacial_wave"}, "particles": {"spacing": l0}, "physics": {"gravity": [0.0, -G]},
        "materials": {"heavy": {"density": RHO1, "kinematic_viscosity": NU},
                      "light": {"density": RHO2, "kinematic_viscosity": NU}},
        "fluid": [{"material": "heavy", "min": [0, 0], "max": [L, H1]},
                  {"material": "light", "min": [0, H1], "max": [L, H1 + H2]}],
        "tank": {"min": [0.0, 0.0], "max": [L, H1 + H2], "open_top": False},
        "time": {"end_time": end_time, "step": 2e-3, "adaptive": True, "output_interval": 0.01},
        "solver": {"free_surface_threshold": 0.0, "clip_negative_pressure": False, **solver},
        "output": {"vtu": False},
    }
    return parse_case(raw, "interfacial_wave")


def initial_particles(case, amplitude: float = AMP):
    """The case's particles with the interface moved to y = h1 + a cos(k x); returns (particles, tracked), tracked
    the indices of the heavy fluid's top row (within l0 below the interface)."""
    from mps_cli.operators import FLUID
    from mps_cli.particles import build_particles

    p = build_particles(case)
    k, l0 = math.pi / L, case.spacing
    fluid = p.kind == FLUID
    x, y = p.position[:, 0], p.position[:, 1]
    surface = H1 + amplitude * np.cos(k * x)
    heavy = fluid & (y < surface)
    light = fluid & ~heavy
    p.material[heavy], p.material[light] = 0, 1
    p.density[heavy], p.density[light] = RHO1, RHO2
    p.viscosity[fluid] = NU
    tracked = np.flatnonzero(heavy & (y > surface - l0))
    return p, tracked


def amplitude_of(x: np.ndarray, y: np.ndarray) -> float:
    """The cos(k x) coefficient (m) of heights y at abscissae x (least squares with a constant)."""
    basis = np.column_stack([np.ones_like(x), np.cos(math.pi / L * x)])
    return float(np.linalg.lstsq(basis, y, rcond=None)[0][1])


def damped_cosine(t, amp, delta, omega, phi, c):
    """A exp(-delta t) cos(omega t + phi) + c (m), t in s."""
    return amp * np.exp(-delta * t) * np.cos(omega * t + phi) + c


def fit_damped_cosine(t: np.ndarray, a: np.ndarray, period_guess: float) -> dict:
    """Fit A exp(-delta t) cos(omega t + phi) + c to a(t); returns period (s), damping delta (1/s), amplitude A (m),
    the rms misfit (m) and the fitted parameters."""
    from scipy.optimize import curve_fit

    p0 = [a[0], 0.1, 2 * math.pi / period_guess, 0.0, 0.0]
    params, _ = curve_fit(damped_cosine, t, a, p0=p0, maxfev=20000)
    amp, delta, omega = params[:3]
    resid = a - damped_cosine(t, *params)
    return {"period": 2 * math.pi / abs(omega), "damping": float(delta), "amplitude": float(abs(amp)),
            "rms_misfit": float(np.sqrt(np.mean(resid ** 2))), "params": [float(v) for v in params]}


def measure(l0: float = 0.01, periods: float = PERIODS, solver: dict | None = None) -> dict:
    """Run the wave for `periods` theoretical periods at spacing `l0` (m) with [solver] keys `solver`; returns the
    fitted period, its error against theory, the damping and the amplitude history."""
    from mps_cli.simulation import Simulation

    t_th = theory_period()
    case = make_case(l0, periods * t_th, solver or {})
    p, tracked = initial_particles(case)
    hist = []

    def cb(parts, t, step):
        hist.append((t, amplitude_of(parts.position[tracked, 0], parts.position[tracked, 1])))

    Simulation(case, p, on_output=cb).run()
    t, a = np.array(hist).T
    fit = fit_damped_cosine(t, a, t_th)
    return {"l0": l0, "fluid_particles": int(np.count_nonzero(p.kind == 0)), "theory_period": t_th, **fit,
            "period_error": fit["period"] / t_th - 1.0, "t": t.tolist(), "a": a.tolist()}


@register("interfacial_wave", checks="period of a standing wave on a 1900 / 1000 kg/m^3 interface in a closed box",
          source="Lamb 1932, Hydrodynamics, art. 231 (two layers between rigid lids)",
          tolerance="period within 5%; damped-cosine rms misfit below 10% of the initial amplitude",
          minutes={"quick": 0.5, "full": 2.5},  # measured on one thread beside other runs: 26 s and 137 s
          docs="docs/validation/interfacial-wave.md")
def run(tier: str, out: Path) -> list[Check]:
    results = [measure(l0) for l0 in SPACINGS[tier]]
    _plot(results, out / "interfacial_wave.png")
    (out / "interfacial_wave_table.md").write_text(table(results) + "\n")
    checks = []
    for m in results:
        at = f", l0 = {m['l0']:g} m"
        checks += [Check.relative("period" + at, m["period"], m["theory_period"], PERIOD_REL, "s"),
                   Check.at_most("rms misfit of the damped cosine" + at, m["rms_misfit"], MISFIT_FRACTION * AMP, "m")]
    return checks


def table(results: list[dict]) -> str:
    """:func:`measure` results as the page's table."""
    lines = ["| l0 (m) | fluid particles | period (s) | error vs Lamb | damping (1/s) | rms misfit (m) |",
             "|---|---|---|---|---|---|"]
    lines += [f"| {m['l0']:g} | {m['fluid_particles']} | {m['period']:.4f} | {100 * m['period_error']:+.1f}% | "
              f"{m['damping']:.3f} | {m['rms_misfit']:.4f} |" for m in results]
    return "\n".join(lines)


def _plot(results: list[dict], path: Path) -> None:
    from .common import pyplot

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.8), constrained_layout=True)
    t_th = theory_period()
    for k, m in enumerate(results):
        t = np.array(m["t"])
        ax.plot(t, m["a"], f"C{k}-", lw=1.0, label=f"mps-cli, l0 = {m['l0']:g} m: T = {m['period']:.4f} s "
                f"({100 * m['period_error']:+.1f}%)")
        ax.plot(t, damped_cosine(t, *m["params"]), f"C{k}:", lw=1.0)
    t = np.linspace(0.0, PERIODS * t_th, 400)
    ax.plot(t, AMP * np.cos(2 * math.pi * t / t_th), "k--", lw=0.8, label=f"Lamb (1932), undamped: T = {t_th:.4f} s")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("interface amplitude a (m)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)
