"""Hydrostatic tank (cases/hydrostatic.toml): water 0.3 m deep at rest in a tank 0.4 m wide. The time-averaged
pressure of the particles next to the bottom against rho g h, and the tank staying still: no particle leaves it,
the surface stays within l0 of its first row, rms speed below 3% and every particle below 10% of sqrt(g H)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .registry import Check, register

RHO, G, H, W = 1000.0, 9.81, 0.3, 0.4  # the case: water (kg/m^3), gravity (m/s^2), depth and tank width (m)
PRESSURE_REL = 0.03  # issue "The core": the bottom pressure within 3% of rho g h
RMS_FRACTION = 0.03  # rms fluid speed below 3% of sqrt(g H)
MAX_FRACTION = 0.10  # every particle below 10% of sqrt(g H)
SURFACE_L0 = 1.0  # the surface within l0 of its first row
PAPER_SCHEME = ("solver.gradient_correction=false", "solver.collision_distance=0.5")  # the paper's eq. 1


def record(overrides=()) -> tuple[float, list[tuple]]:
    """Run the tank to 2 s, sampling every 5 ms; returns l0 and per sample after 0.5 s (t, mean bottom pressure,
    mean rho g (H - y) of the same particles, rms speed, all inside, surface height, max speed)."""
    from mps_cli.case import load_case
    from mps_cli.operators import FLUID
    from mps_cli.particles import build_particles
    from mps_cli.postprocess.surface import surface_height
    from mps_cli.simulation import Simulation

    from .common import case_path

    # dense sampling (300 samples over 0.5-2 s): single particles' pressures are noisy, and a handful of snapshots
    # gives a mean that depends on when they fall (+-2%)
    case = load_case(case_path("hydrostatic.toml"), ["time.end_time=2.0", "time.output_interval=0.005", *overrides])
    l0 = case.spacing
    rec = []

    def cb(parts, t, step):
        f = parts.kind == FLUID
        x, y = parts.position[f, 0], parts.position[f, 1]
        bottom = (y < 1.5 * l0) & (x > 3 * l0) & (x < W - 3 * l0)  # next to the floor, 3 l0 from the side walls
        speed = np.sqrt((parts.velocity[f] ** 2).sum(axis=1))
        inside = bool(np.all((parts.position[f] > -1e-9) & (parts.position[f] < [W + 1e-9, 0.4])))
        # rho g h, h the depth of the particle's centre below H: each particle carries l0^2 of water, so the weight
        # above a particle per unit width is rho g (H - y) with H = N l0^2 / W = 0.3 m, whatever the packing
        rec.append((t, parts.pressure[f][bottom].mean(), (RHO * G * (H - y[bottom])).mean(),
                    float(np.sqrt((speed ** 2).mean())), inside, surface_height(x, y, l0), float(speed.max())))

    Simulation(case, build_particles(case), on_output=cb).run()
    return l0, [r for r in rec if r[0] >= 0.5]  # after the start-up transient


def checks(l0: float, rec: list[tuple]) -> list[Check]:
    c = math.sqrt(G * H)  # gravity-wave speed, 1.72 m/s
    p_mean, p_exact = float(np.mean([r[1] for r in rec])), float(np.mean([r[2] for r in rec]))
    move = max(abs(r[5] - (H - 0.5 * l0)) for r in rec) / l0
    return [
        Check.relative("bottom pressure, time mean", p_mean, p_exact, PRESSURE_REL, "Pa"),
        Check.at_most("rms speed / sqrt(gH)", max(r[3] for r in rec) / c, RMS_FRACTION),
        Check.at_most("max particle speed / sqrt(gH)", max(r[6] for r in rec) / c, MAX_FRACTION),
        Check.at_most("surface move (l0)", move, SURFACE_L0),
        Check.at_least("particles inside the tank (fraction of samples)", float(np.mean([r[4] for r in rec])), 1.0),
    ]


@register("hydrostatic", checks="bottom pressure of water at rest; the tank stays still",
          source="analytic: p = rho g h", tolerance="pressure within 3%; speeds below 3% (rms) / 10% (max) of sqrt(gH)",
          minutes={"quick": 0.7, "full": 0.7}, docs="docs/validation/hydrostatic.md")
def run(tier: str, out: Path) -> list[Check]:
    l0, rec = record()
    _plot(rec, out / "hydrostatic.png")
    return checks(l0, rec)


def _plot(rec, path: Path):
    from .common import pyplot

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.5), constrained_layout=True)
    t = [r[0] for r in rec]
    ax.plot(t, [r[1] for r in rec], lw=0.8, label="mean pressure of the bottom particles")
    ax.plot(t, [r[2] for r in rec], "k--", lw=1.2, label="rho g h")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("pressure (Pa)")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)
