#!/usr/bin/env python
"""Dry granular column collapse with the mu(I) rheology: run-out, final height, deposit slope and stop time.

A planar column L0 long and H0 = a L0 high of glass beads (cases/granular_collapse.toml: the mu(I) parameters
of Jop, Forterre & Pouliquen 2006) is released from the back wall at t = 0. Reported against the published
figures (tests/data/granular_collapse.md, after Lube et al. 2005, Lajeunesse et al. 2005, Sarlin et al. 2021,
Lagree et al. 2011):

* run-out r = (L_inf - L0) / L0 within 1.2 a .. 2.3 a (L_inf: the farthest grain's outer edge);
* final height at the back wall H_inf (for a = 0.5 the top survives: H_inf = H0 within one spacing);
* the steepest local slope of the deposit's surface (a line through 11 columns, 10 l0, of the surface profile
  averaged over the last 0.5 s) against the repose angle atan(mu_s) + 2 deg;
* the stop time: the earliest snapshot time t after which the 99th percentile of the grains' mean speed over
  [t, t + 1 s] is below 1 mm/s and the front moves less than 2 mm (the project's "stopped" measure), against
  2.5-5 sqrt(H0/g).

    python scripts/granular_collapse.py                 # a = 0.5 and 2, L0 = 40 l0 (l0 = 5 mm)
    python scripts/granular_collapse.py --aspect 0.5 --set solver.viscosity_average='"arithmetic"'
    python scripts/granular_collapse.py --case cases/elastoplastic_collapse.toml   # the elasto-plastic grains

The stop measure and its 1 mm/s are the granular models'; the elasto-plastic sand's "stopped dead" is 0.1 mm/s,
which the last column shows against.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from mps_cli.case import CaseError, apply_overrides, load_raw, parse_case  # noqa: E402
from mps_cli.operators import FLUID  # noqa: E402
from mps_cli.particles import build_particles  # noqa: E402
from mps_cli.postprocess.deposit import (STOP_WINDOW, deposit_front, max_slope, p99_mean_speed,  # noqa: E402
                                         stop_time, surface_profile)
from mps_cli.simulation import Simulation  # noqa: E402

CASE = ROOT / "cases" / "granular_collapse.toml"
ENVELOPE = (1.2, 2.3)  # r / a, the published band for a <= ~2 (tests/data/granular_collapse.md)
SLOPE_AVERAGE = 0.5  # s: the surface profile averaged over the snapshots of the run's last SLOPE_AVERAGE seconds


def make_case(aspect: float, cells: int = 40, l0: float = 0.005, end_time: float | None = None,
              overrides: list[str] | None = None, case_file: Path = CASE):
    """The case file with a column of `cells` spacings long and `aspect` times as high, the tank sized for a run-out
    of 2.5 a + 0.5 L0 past the column and 1.5 H0 high, run to 5 sqrt(H0/g) plus the stop window (or `end_time`)."""
    raw = load_raw(case_file)
    length = cells * l0
    height = round(aspect * cells) * l0
    raw["particles"]["spacing"] = l0
    raw["fluid"][0]["max"] = [length, height]
    raw["tank"]["max"] = [length * (1.5 + 2.5 * aspect), 1.5 * height]
    raw["postprocess"]["boundary_a"] = length
    raw["time"]["end_time"] = end_time or round(5.0 * math.sqrt(height / 9.81) + STOP_WINDOW + 0.1, 2)
    raw["case"]["description"] = f"dry glass-bead column collapse, a = {aspect:g}"
    raw = apply_overrides(raw, overrides or [])
    return parse_case(raw, str(case_file))


def measure(aspect: float, cells: int = 40, l0: float = 0.005, overrides: list[str] | None = None,
            end_time: float | None = None, case_file: Path = CASE) -> dict:
    """Run one collapse in memory; returns the measures of the module docstring."""
    case = make_case(aspect, cells, l0, end_time, overrides, case_file)
    p = build_particles(case)
    grains = np.flatnonzero(p.kind == FLUID)
    length = cells * l0
    height = float(p.position[grains, 1].max() + 0.5 * l0)
    times, positions = [], []

    def cb(parts, t, step):
        times.append(t)
        positions.append(parts.position[grains].copy())

    Simulation(case, p, on_output=cb).run()
    times = np.array(times)
    front = np.array([deposit_front(x[:, 0], l0) for x in positions])
    final = positions[-1]
    h_inf = float(final[final[:, 0] < 2 * l0, 1].max() + 0.5 * l0)
    # the surface profile averaged over the last SLOPE_AVERAGE seconds (the particle jitter averaged out)
    late = [surface_profile(x[:, 0], x[:, 1], l0)[1] for t, x in zip(times, positions) if t >= times[-1] - SLOPE_AVERAGE - 1e-9]
    width = max(len(tp) for tp in late)
    stack = np.full((len(late), width), np.nan)
    for k, tp in enumerate(late):
        stack[k, : len(tp)] = tp
    with np.errstate(all="ignore"):
        mean_top = np.where(np.isnan(stack).any(axis=0), np.nan, np.nanmean(stack, axis=0))
    slope, slope_at = max_slope(final[:, 0], final[:, 1], l0, mean_top)
    slope_now = max_slope(final[:, 0], final[:, 1], l0)[0]
    t_stop, p99 = stop_time(times, positions, front)
    v99 = p99_mean_speed(times, positions)
    t_ref = math.sqrt(height / 9.81)
    mu_s = math.tan(math.radians(case.materials[0].rheology.friction_angle))
    return {"aspect": aspect, "l0": l0, "L0": length, "H0": height, "runout": (front[-1] - length) / length,
            "runout_over_a": (front[-1] - length) / length / aspect, "H_inf": h_inf, "max_slope_deg": slope,
            "max_slope_at": slope_at, "max_slope_last_snapshot_deg": slope_now, "repose_deg": math.degrees(math.atan(mu_s)), "t_stop": t_stop,
            "t_stop_over_t_ref": None if t_stop is None else t_stop / t_ref, "t_ref": t_ref,
            "p99_mean_speed_last": p99, "end_time": float(times[-1]), "times": times, "front": front,
            "p99_mean_speed": v99}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--aspect", type=float, action="append", default=None, help="a = H0/L0, repeatable (default 0.5 2)")
    ap.add_argument("--cells", type=int, default=40, help="L0 in spacings (default 40)")
    ap.add_argument("--spacing", type=float, default=0.005, help="l0 (m, default 0.005)")
    ap.add_argument("--end-time", type=float, default=None, help="s (default 5 sqrt(H0/g) + 1.1 s)")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE", help="a case key (repeat)")
    ap.add_argument("--case", type=Path, default=CASE, help="the case file of the grains (default "
                    "cases/granular_collapse.toml)")
    ap.add_argument("--save", type=Path, default=None, help="write each run's front and p99 mean speed over the last "
                    "1 s against time (CSV, a<A>.csv) into this folder")
    a = ap.parse_args(argv)
    aspects = a.aspect or [0.5, 2.0]
    try:
        for asp in aspects:
            make_case(asp, a.cells, a.spacing, a.end_time, a.sets, a.case)  # a bad key or value: one line before any run
    except CaseError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print("| a | L0 (m) | run-out r | r / a (1.2-2.3) | H_inf / H0 | steepest slope (deg; repose + 2) "
          "| t_stop / sqrt(H0/g) (2.5-5) | p99 mean speed, last 1 s (mm/s) |")
    print("|---|---|---|---|---|---|---|---|")
    for asp in aspects:
        m = measure(asp, a.cells, a.spacing, a.sets, a.end_time, a.case)
        if a.save is not None:
            a.save.mkdir(parents=True, exist_ok=True)
            np.savetxt(a.save / f"a{asp:g}.csv", np.column_stack([m["times"], m["front"], m["p99_mean_speed"]]),
                       delimiter=",", header="time_s,front_m,p99_mean_speed_last_1s_m_per_s", comments="")
        ts = "not stopped" if m["t_stop"] is None else f"{m['t_stop_over_t_ref']:.2f}"
        print(f"| {asp:g} | {m['L0']:.3f} | {m['runout']:.3f} | {m['runout_over_a']:.2f} | {m['H_inf'] / m['H0']:.3f} "
              f"| {m['max_slope_deg']:.1f} at x = {m['max_slope_at']:.3f} m ({m['repose_deg'] + 2:.1f}) | {ts} "
              f"| {1e3 * m['p99_mean_speed_last']:.2f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
