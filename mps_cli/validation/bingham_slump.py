"""Bingham slump (cases/bingham_slump.toml): the final deposit of a yield-stress block released against the wall,
against the static shallow-layer profile of Liu & Mei (1989, J. Fluid Mech. 207:505),

    h(x) = sqrt(2 tau_y (x_N - x) / (rho g)),       x_N the front,

taken with x_N the simulated front. The surface h(x) of the last snapshot is the top particle centre + l0/2 per
l0-wide column, averaged over bins of 5 columns (a single column's top particle is only good to l0/2); the front x_N
is the right edge of the last column of the deposit attached to the wall; the error is taken over the middle of the
deposit, [0.25, 0.75] x_N. "Stopped": every particle slower than 0.02 m/s over the last 0.5 s, and the front particle
moved less than l0 in the last second. Any run of a Bingham block against the wall at x = 0 (other viscosities, end
times): ``print(report(RUN_DIR))``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from .common import pyplot, run_case_file
from .registry import Check, register

BIN = 5  # columns (of width l0) averaged into one height
MIDDLE = (0.25, 0.75)  # the middle of the deposit, as fractions of the front position x_N
HEIGHT_TOLERANCE = 0.10  # relative, the target
STOPPED_SPEED = 0.02  # m/s: the collapse peaks at 0.6 m/s, sqrt(g H0) = 1.7 m/s; the residual is the particle-scale
#                       noise of MPS (docs/validation/bingham-slump.md)
MIN_BINS = 6  # bins in the middle of the deposit: fewer and the comparison says little
# variant -> (overrides, largest front motion in the last second in l0). The filtered shear rate
# (solver.shear_rate_filter, rheology/kinematics.py) stops the deposit to within 0.2 l0 (measured 0.8 mm; unfiltered 6.8 mm).
VARIANTS = {"instantaneous": ((), 1.0), "filtered": (("solver.shear_rate_filter=0.25",), 0.2)}
TIER_VARIANTS = {"quick": ("instantaneous",), "full": ("instantaneous", "filtered")}


def deposit_profile(position: np.ndarray, l0: float):
    """(x_c, h, x_N, tip): column centres (m) and surface heights (m, top particle centre + l0/2) of the deposit,
    the contiguous run of occupied l0-wide columns from the wall at x = 0, its front x_N (m, the right edge of the
    last occupied column: the most advanced particle still attached to the bulk, to l0/2), and the x (m) of the most
    advanced particle of the deposit."""
    col = np.floor(position[:, 0] / l0 + 1e-9).astype(int)
    top = np.full(col.max() + 1, -np.inf)
    np.maximum.at(top, col, position[:, 1])
    empty = ~np.isfinite(top)
    k = int(np.argmax(empty)) if empty.any() else len(top)
    x_n = k * l0
    return (np.arange(k) + 0.5) * l0, top[:k] + 0.5 * l0, x_n, float(position[position[:, 0] < x_n, 0].max())


def liu_mei(x, x_n, tau_y, rho, g):
    """Final shallow-layer Bingham profile h(x) = sqrt(2 tau_y (x_N - x) / (rho g)) (m; Liu & Mei 1989)."""
    return np.sqrt(np.maximum(2.0 * tau_y * (x_n - np.asarray(x)) / (rho * g), 0.0))


def measure(run_dir: Path) -> dict:
    """The deposit of a finished slump run (its case.toml: one bingham material, the block against the wall at x = 0,
    gravity along -y) against Liu & Mei: front x_N (m) and the mass-conserving theory's, the bins' relative height
    errors over the middle, the largest speed over the last 0.5 s (m/s), the front particle's motion in the last
    second (m), and the profile for a figure."""
    from mps_cli.case import load_case
    from mps_cli.output.hdf5 import read_snapshots

    run_dir = Path(run_dir)
    case = load_case(run_dir / "case.toml")
    mat = next(m for m in case.materials if m.rheology.model == "bingham")
    tau, rho, g, l0 = mat.rheology.yield_stress, mat.density, abs(case.gravity[-1]), case.spacing
    static, snaps = read_snapshots(run_dir / "particles.h5", fields=("position", "velocity"))
    fluid = static["kind"] == 0
    t_end, _, last = snaps[-1]
    xc, h, x_n, tip = deposit_profile(last["position"][fluid], l0)
    nb = len(xc) // BIN
    xb = xc[: nb * BIN].reshape(nb, BIN).mean(axis=1)
    hb = h[: nb * BIN].reshape(nb, BIN).mean(axis=1)
    theory = liu_mei(xc[: nb * BIN], x_n, tau, rho, g).reshape(nb, BIN).mean(axis=1)
    err = (hb - theory) / theory
    mid = (xb > MIDDLE[0] * x_n) & (xb < MIDDLE[1] * x_n)
    speed = max(np.linalg.norm(s["velocity"][fluid], axis=1).max() for t, _, s in snaps if t >= t_end - 0.5 - 1e-9)
    before = [deposit_profile(s["position"][fluid], l0)[3] for t, _, s in snaps if abs(t - (t_end - 1.0)) < 1e-9]
    b = case.blocks[0]
    # the shallow-layer deposit of the block's area ends at x_N = (3 H0 L0 / (2 sqrt(2a)))^(2/3), a = tau/(rho g)
    x_mass = (3 * (b.max[0] - b.min[0]) * (b.max[1] - b.min[1]) / (2 * math.sqrt(2 * tau / (rho * g)))) ** (2 / 3)
    try:
        meta = json.loads((run_dir / "run.json").read_text())
    except (OSError, ValueError):
        meta = {}
    return {"t": t_end, "l0": l0, "x_N": x_n, "x_N_mass": x_mass, "max_err": float(np.abs(err[mid]).max()),
            "mean_err": float(err[mid].mean()), "middle_bins": int(mid.sum()), "max_speed": float(speed),
            "front_moved": tip - before[0] if before else float("nan"), "bins": list(zip(xb.tolist(), err.tolist())),
            "xc": xc, "h": h, "theory": liu_mei(xc, x_n, tau, rho, g), "block": (b.max[0], b.max[1]),
            "completed": meta.get("completed") is True, "frozen": meta.get("frozen_particles", 0)}


def report(run_dir: Path) -> str:
    """:func:`measure` of a run in two lines."""
    r = measure(run_dir)
    return (f"{Path(run_dir).name}: t = {r['t']:g} s, x_N = {r['x_N']:.3f} m (mass-conserving theory "
            f"{r['x_N_mass']:.3f} m); h - Liu & Mei over [{MIDDLE[0]}, {MIDDLE[1]}] x_N: max {r['max_err']:.1%}, "
            f"mean {r['mean_err']:+.1%}; max speed over the last 0.5 s {r['max_speed']:.4f} m/s; front moved "
            f"{r['front_moved'] * 1e3:.1f} mm in the last 1 s\n"
            "  bins (x m: error): " + " ".join(f"{x:.3f}:{e:+.3f}" for x, e in r["bins"]))


@register("bingham_slump", checks="final deposit of a Bingham block slumping on a no-slip floor; it stops",
          source="Liu & Mei 1989, J. Fluid Mech. 207:505 (static shallow-layer profile)",
          tolerance="heights within 10% over [0.25, 0.75] x_N; below 0.02 m/s over the last 0.5 s; front still "
                    "to l0 (0.2 l0 filtered) in the last 1 s",
          minutes={"quick": 1.0, "full": 2.5},  # measured 59 s; full 340 s beside two other jobs (a run alone: ~1 min)
          docs="docs/validation/bingham-slump.md")
def run(tier: str, out: Path) -> list[Check]:
    checks, results = [], {}
    for name in TIER_VARIANTS[tier]:
        overrides, front_limit = VARIANTS[name]
        m = results[name] = measure(run_case_file("bingham_slump.toml", out / name, overrides))
        checks += [
            Check.at_most(f"{name}: height error, max over the middle bins", m["max_err"], HEIGHT_TOLERANCE,
                          reference="Liu & Mei h(x)"),
            Check.at_least(f"{name}: bins in the middle of the deposit", m["middle_bins"], MIN_BINS),
            Check.at_most(f"{name}: max particle speed over the last 0.5 s", m["max_speed"], STOPPED_SPEED, "m/s"),
            Check.at_most(f"{name}: front particle motion in the last 1 s", m["front_moved"], front_limit * m["l0"],
                          "m"),
            Check.at_least(f"{name}: run completed, no frozen particle", float(m["completed"] and not m["frozen"]),
                           1.0),
        ]
    _plot(results, out / "bingham_slump.png")
    return checks


def _plot(results: dict, path: Path) -> None:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.5), constrained_layout=True)
    for k, (name, m) in enumerate(results.items()):
        ax.plot(m["xc"], m["h"], f"C{k}-", lw=1.0, label=f"mps-cli, {name}: t = {m['t']:g} s, max error "
                f"{m['max_err']:.1%} over [0.25, 0.75] x_N")
    m = next(iter(results.values()))
    ax.plot(m["xc"], m["theory"], "k--", lw=1.2, label=f"Liu & Mei (1989), x_N = {m['x_N']:.3f} m")
    w, h = m["block"]
    ax.plot([0, w, w], [h, h, 0], color="0.6", lw=0.8, label="the block at t = 0")
    for f in MIDDLE:
        ax.axvline(f * m["x_N"], color="0.7", ls=":", lw=0.8)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("surface height h (m)")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper right")
    fig.savefig(path, dpi=110)
    plt.close(fig)
