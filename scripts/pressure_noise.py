"""Pressure against hydrostatic, snapshot by snapshot or step by step, in a window: how steady the MPS pressure is.

    python scripts/pressure_noise.py RUN_DIR [--material water] [--x 0.05 0.15] [--below 0.1]
    python scripts/pressure_noise.py --per-step CASE --end-time 0.45 [--from 0.3] [--set KEY=VALUE] [--flat-sand]
    python scripts/pressure_noise.py --late RUN_DIR [--steps 100] [--set KEY=VALUE]

For the fluid particles of MATERIAL with x in [X0, X1] and height below BELOW (m), prints per snapshot the
mean of P - rho_w |g| (s - y), s the highest such particle of the window's column plus l0/2 (the local water
surface, mass-based as in the hydrostatic tests), then the mean and standard deviation over the snapshots.
Written for the water in front of boundary A in the hamada1998 cases (the defaults), where the pressure the
liquefied sand's strength is made from comes from (docs/limitations.md).

--per-step runs CASE (no output written) and takes the same window after every step from --from on; it prints
the mean and standard deviation, the standard deviation of the step-to-step change and the lag-1
autocorrelation (white noise: about 0; a slow drift: near 1). --flat-sand (hamada1998 geometry) puts a flat
sand layer 0.3 m deep under 0.15 m of water over the whole tank: the same tank without flow (use it with
--material sand; the deviation is then from rho_sand |g| (s - y), whose standard deviation is still the noise).

--late RUN_DIR takes the last complete snapshot of RUN_DIR (as `mps run --resume` restores it), applies the
--set overrides to its case.toml, runs --steps steps of the snapshot's dt (nothing written) and prints, per
material over the second half of the steps: the rms of each particle's step-to-step pressure change, the median
over the particles of their pressure's standard deviation, and the median, 99th percentile and largest speed at
the end. The per-step noise of a late, nearly still state (docs/limitations.md). For granular materials also:
how often the effective viscosity changes by more than a factor of 2 from one step to the next and how often it
goes back and forth, and the step-to-step change of p' and its lag-1 correlation.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mps_cli.case import apply_overrides, load_raw, parse_case  # noqa: E402
from mps_cli.output.hdf5 import read_snapshots  # noqa: E402

# --flat-sand: the hamada1998 tank with the sand layer under the water everywhere (no partition, no flow)
FLAT_SAND = [{"material": "sand", "min": [0.0, 0.0], "max": [1.7, 0.3]},
             {"material": "water", "min": [0.0, 0.3], "max": [1.7, 0.45]}]


def window_deviation(x, pressure, fluid, window, below, rho_g, l0):
    """(mean of P - rho g (s - y) over the window's particles below `below` (Pa), their number, s (m)), or None
    when the window is empty; `fluid` (n,) bool: the particles of the material."""
    col = fluid & (x[:, 0] >= window[0]) & (x[:, 0] <= window[1])
    low = col & (x[:, 1] < below)
    if not low.any():
        return None
    surface = x[col, 1].max() + 0.5 * l0
    return float((pressure[low] - rho_g * (surface - x[low, 1])).mean()), int(low.sum()), surface


def per_step(case, k, a, rho_g) -> np.ndarray:
    """Run `case` to a.end_time (no output) and return the window deviation (Pa) of material `k` after each step
    from a.start on."""
    from mps_cli.particles import build_particles
    from mps_cli.simulation import Simulation

    p = build_particles(case)
    fluid = (p.kind == 0) & (p.material == k)
    sim = Simulation(case, p)
    step, dev = sim.stepper.step, []

    def recorded(parts, dt, *times):
        info = step(parts, dt, *times)
        if sim.t + dt >= a.start:
            w = window_deviation(parts.position, parts.pressure, fluid, a.x, a.below, rho_g, case.spacing)
            if w is not None:
                dev.append(w[0])
        return info

    sim.stepper.step = recorded
    sim.run(end_time=a.end_time, initial_output=False)
    return np.array(dev)


def late(run_dir: Path, overrides: list[str], steps: int) -> int:
    """--late: the per-step pressure noise of the last snapshot of `run_dir`, per material (module docstring)."""
    from mps_cli.output.hdf5 import last_resumable, read_state
    from mps_cli.run import particles_from_state
    from mps_cli.stepper import Stepper

    raw = load_raw(run_dir / "case.toml")
    case = parse_case(apply_overrides(raw, overrides) if overrides else raw, str(run_dir / "case.toml"))
    _, last, _ = last_resumable(run_dir / "particles.h5")
    if last is None:
        print(f"error: {run_dir / 'particles.h5'}: no complete snapshot", file=sys.stderr)
        return 1
    attrs, arr = read_state(run_dir / "particles.h5", last)
    p = particles_from_state(case, arr, run_dir / "particles.h5", last)  # as `mps run --resume` restores it
    st, dt = Stepper(case, p), float(attrs["dt"])
    pressures, nus, pes = [], [], []
    for _ in range(steps):
        st.step(p, dt)
        pressures.append(p.pressure.copy())
        nus.append(p.viscosity.copy())
        if p.effective_pressure is not None:
            pes.append(p.effective_pressure.copy())
    P = np.array(pressures[steps // 2:])
    NU = np.log10(np.maximum(np.array(nus[steps // 2:]), 1e-12))
    PE = np.array(pes[steps // 2:]) if pes else None
    speed = np.linalg.norm(p.velocity, axis=1)
    print(f"{run_dir}: {steps} steps of {dt:.3g} s from t = {float(attrs['time']):g} s"
          + (f" with {' '.join(overrides)}" if overrides else "") + f"; the last {P.shape[0]}:")
    for k, m in enumerate(case.materials):
        sel = (p.kind == 0) & (p.material == k)
        if not sel.any():
            continue
        print(f"  {m.name}: step-to-step pressure change {np.sqrt((np.diff(P[:, sel], axis=0) ** 2).mean()):.0f} Pa rms, "
              f"median standard deviation {np.median(P[:, sel].std(axis=0)):.0f} Pa; speed median "
              f"{1e3 * np.median(speed[sel]):.2f}, 99th percentile {1e3 * np.percentile(speed[sel], 99):.2f}, "
              f"largest {1e3 * speed[sel].max():.2f} mm/s")
        if m.rheology.granular and PE is not None:
            d = np.diff(NU[:, sel], axis=0)  # log10 of the step-to-step viscosity ratio
            big = np.abs(d) > np.log10(2.0)
            flip = big[1:] & big[:-1] & (np.sign(d[1:]) != np.sign(d[:-1]))
            dp = np.diff(PE[:, sel], axis=0)
            corr = float((dp[1:] * dp[:-1]).mean() / max((dp * dp).mean(), 1e-300))
            print(f"    granular: effective viscosity changing by more than 2x in {100 * big.mean():.0f}% of the "
                  f"particle-steps, back and forth (up then down, or down then up) in {100 * flip.mean():.0f}%; p' "
                  f"mean {PE[:, sel].mean():.0f} Pa, step-to-step change {np.sqrt((dp ** 2).mean()):.0f} Pa rms, lag-1 "
                  f"correlation of the changes {corr:+.2f} (-0.5: white noise on a steady level)")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path, nargs="?", help="a run directory (snapshot mode)")
    ap.add_argument("--material", default="water")
    ap.add_argument("--x", nargs=2, type=float, default=(0.05, 0.15), metavar=("X0", "X1"), help="m")
    ap.add_argument("--below", type=float, default=0.1, help="m: particles below this height")
    ap.add_argument("--per-step", type=Path, metavar="CASE", help="run CASE and take the window after every step")
    ap.add_argument("--end-time", type=float, default=0.45, help="s, --per-step: end of the run")
    ap.add_argument("--from", dest="start", type=float, default=0.3, help="s, --per-step: first step taken")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                    help="--per-step: override a case key, as mps run --set")
    ap.add_argument("--flat-sand", action="store_true", help="--per-step: a flat sand layer, no partition")
    ap.add_argument("--late", type=Path, metavar="RUN_DIR", help="the per-step noise from RUN_DIR's last snapshot")
    ap.add_argument("--steps", type=int, default=100, help="--late: steps to run (default 100)")
    a = ap.parse_args(argv)
    if a.late is not None:
        return late(a.late, a.overrides, a.steps)
    if (a.run_dir is None) == (a.per_step is None):
        print("error: give either RUN_DIR or --per-step CASE", file=sys.stderr)
        return 2
    source = a.per_step if a.per_step is not None else a.run_dir / "case.toml"
    raw = apply_overrides(load_raw(source), a.overrides) if a.overrides else load_raw(source)
    if a.flat_sand:
        raw = {**raw, "fluid": FLAT_SAND}
    case = parse_case(raw, str(source))
    names = [m.name for m in case.materials]
    if a.material not in names:
        print(f"error: --material: {a.material!r} is not a material of {source} ({', '.join(names)})", file=sys.stderr)
        return 2
    k = names.index(a.material)
    rho_g = case.materials[k].density * abs(case.gravity[-1])
    if a.per_step is not None:
        dev = per_step(case, k, a, rho_g)
        if dev.size < 3:
            print("error: fewer than 3 steps with particles in the window", file=sys.stderr)
            return 1
        c = dev - dev.mean()
        print(f"over {dev.size} steps from t = {a.start:g} s: mean {dev.mean():+.0f} Pa, standard deviation "
              f"{dev.std():.0f} Pa, step-to-step change {np.diff(dev).std():.0f} Pa (standard deviation), lag-1 "
              f"autocorrelation {float((c[:-1] * c[1:]).sum() / (c * c).sum()):+.2f}")
        return 0
    static, snaps = read_snapshots(a.run_dir / "particles.h5", fields=("position", "pressure"))
    fluid = (static["kind"] == 0) & (static["material"] == k)
    dev = []
    for t, _, s in snaps:
        if t <= 0.0:
            continue
        w = window_deviation(s["position"], s["pressure"], fluid, a.x, a.below, rho_g, case.spacing)
        if w is None:
            continue
        dev.append(w[0])
        surface = w[2]
        print(f"t = {t:7.3f} s   P - rho g (s - y) = {w[0]:+8.0f} Pa   ({w[1]} particles, surface {surface:.3f} m)")
    if not dev:
        print("error: no particle in the window", file=sys.stderr)
        return 1
    dev = np.array(dev)
    print(f"over {len(dev)} snapshots: mean {dev.mean():+.0f} Pa, standard deviation {dev.std():.0f} Pa, "
          f"range {dev.min():+.0f} to {dev.max():+.0f} Pa (hydrostatic at the floor {rho_g * (surface):.0f} Pa)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
