"""Hydrostatic tank (cases/hydrostatic.toml): water 0.3 m deep at rest in a tank 0.4 m wide. The time-averaged
pressure of the particles next to the bottom against rho g h, and the tank staying still: no particle leaves it,
the surface stays within l0 of its first row, rms speed below 3% and every particle below 10% of sqrt(g H).

Other settings of the same tank (the still-water studies of docs/limitations.md): ``print(report(overrides,
end_time))``, e.g. ``report(["solver.gradient_correction=false", "solver.collision_distance=0.5"], 4.0)``: the noise
and the bottom pressure over time windows. Different solver settings or thread counts give different realisations of
the particle noise; compare several before drawing conclusions."""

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


def record(overrides=(), end_time: float = 2.0, interval: float = 0.005) -> tuple[float, list[tuple]]:
    """Run the tank to `end_time` (s), sampling every `interval` (s), with case overrides `overrides` (the shipped
    tank's geometry: H and W are this module's); returns l0 and per sample after 0.5 s (t, mean bottom pressure,
    mean rho g (H - y) of the same particles, rms speed, all inside, surface height, max speed, mean
    rho g (H - l0/2 - y) (below the top row's centre), x and y of the fastest particle, the highest particle's y),
    speeds in m/s, pressures in Pa, lengths in m."""
    from mps_cli.case import load_case
    from mps_cli.operators import FLUID
    from mps_cli.particles import build_particles
    from mps_cli.postprocess.surface import surface_height
    from mps_cli.simulation import Simulation

    from .common import case_path

    # dense sampling (300 samples over 0.5-2 s): single particles' pressures are noisy, and a handful of snapshots
    # gives a mean that depends on when they fall (+-2%)
    case = load_case(case_path("hydrostatic.toml"), [f"time.end_time={end_time}", f"time.output_interval={interval}",
                                                     *overrides])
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
        k = int(np.argmax(speed))
        rec.append((t, parts.pressure[f][bottom].mean(), (RHO * G * (H - y[bottom])).mean(),
                    float(np.sqrt((speed ** 2).mean())), inside, surface_height(x, y, l0), float(speed[k]),
                    (RHO * G * (H - 0.5 * l0 - y[bottom])).mean(), float(x[k]), float(y[k]), float(y.max())))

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


def summary(l0: float, rec: list[tuple], window: tuple = (0.5, 1.5)) -> dict:
    """The still-water figures of a `record`: mean and largest rms speed, largest particle speed (m/s) and where,
    the highest particle (m), and the bottom pressure over rho g h (h below H, and below the top row's centre at
    H - l0/2) averaged over `window` (s) and over all of the record."""
    r = np.array([row[:4] + row[5:] for row in rec], dtype=float)  # t, p, exact, rms, surface, max, exact_top, x, y, top
    win = (r[:, 0] >= window[0] - 1e-9) & (r[:, 0] <= window[1] + 1e-9)
    k = int(np.argmax(r[:, 5]))
    return {"l0": l0, "t_end": float(r[-1, 0]), "rms_mean": float(r[:, 3].mean()), "rms_max": float(r[:, 3].max()),
            "max_speed": float(r[k, 5]), "max_speed_at": [float(r[k, 0]), float(r[k, 7]), float(r[k, 8])],
            "highest": float(r[:, 9].max()), "window": list(window),
            "bottom_over_rho_g_h": float(r[win, 1].mean() / r[win, 2].mean()),
            "bottom_over_rho_g_h_all": float(r[:, 1].mean() / r[:, 2].mean()),
            "bottom_over_top_row_window": float(r[win, 1].mean() / r[win, 6].mean()),
            "bottom_over_top_row_all": float(r[:, 1].mean() / r[:, 6].mean()),
            "inside": bool(all(row[4] for row in rec))}


def report(overrides=(), end_time: float = 1.5, interval: float = 0.02) -> str:
    """Run the tank with `overrides` to `end_time` (s), sampling every `interval` (s), and describe it."""
    return describe(summary(*record(overrides, end_time, interval)), overrides)


def describe(s: dict, overrides=()) -> str:
    """A :func:`summary` in four lines."""
    t, x, y = s["max_speed_at"]
    return "\n".join([
        f"water {H:g} m deep in a tank {W:g} m wide, l0 = {s['l0']:g} m, overrides {list(overrides) or 'none'}",
        f"after 0.5 s: rms speed {s['rms_mean']:.4f} m/s mean, {s['rms_max']:.4f} m/s at most; largest particle speed "
        f"{s['max_speed']:.3f} m/s (t = {t:.2f} s at ({x:.3f}, {y:.3f}) m); highest particle {s['highest']:.3f} m "
        f"(surface row at {H - 0.5 * s['l0']:.3f} m); every particle inside: {s['inside']}",
        f"bottom pressure / rho g h (h below H): {s['bottom_over_rho_g_h']:.4f} over {s['window'][0]:g}-"
        f"{s['window'][1]:g} s, {s['bottom_over_rho_g_h_all']:.4f} over 0.5-{s['t_end']:g} s",
        f"bottom pressure / rho g h (h below the top row's centre, H - l0/2): {s['bottom_over_top_row_window']:.4f} "
        f"over {s['window'][0]:g}-{s['window'][1]:g} s, {s['bottom_over_top_row_all']:.4f} over 0.5-{s['t_end']:g} s"])


@register("hydrostatic", checks="bottom pressure of water at rest; the tank stays still",
          source="analytic: p = rho g h", tolerance="pressure within 3%; speeds below 3% (rms) / 10% (max) of sqrt(gH)",
          minutes={"quick": 0.5, "full": 0.5}, docs="docs/validation/hydrostatic.md")
def run(tier: str, out: Path) -> list[Check]:
    l0, rec = record()
    _plot(rec, out / "hydrostatic.png")
    (out / "hydrostatic_summary.txt").write_text(describe(summary(l0, rec)) + "\n")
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
