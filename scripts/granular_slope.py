#!/usr/bin/env python
"""The slope a granular deposit stands at, from a run directory: per snapshot, the mean slope of the material's
surface where it lies between 10% and 90% of its initial height (a least-squares line through the tops of the
l0-wide columns there), the steepest local slope (over 10 l0 of the surface at the instant, mps_cli/postprocess/deposit.py) and the 99th
percentile of the grains' mean speed over the last 1 s.

    mps run cases/granular_drained_slope.toml --out runs/slope
    python scripts/granular_slope.py runs/slope               # material from [postprocess], else the first
    python scripts/granular_slope.py runs/slope --pressure    # and the pressures the friction law sees

With ``--pressure``, per printed snapshot also: the mean pressure of the other material (the free water) in the
lower half of the farthest quarter of the tank against rho_w |g| (top - y); the mean total pressure of the
material's lower half over the back third of its initial length against the weight above it, rho_w |g| (top_w -
top) + rho |g| (top - y); and the mean effective pressure p' (the friction law's, written with the snapshots)
there against the buoyant weight (rho - rho_w) |g| (top - y) (tops: the 99th percentile of the particles' heights
plus l0 / 2). p' is the small difference of two pressures: a relative error e of the total pressure is
e P / p' of p', some three times e for the lower half of the drained block.

With ``--stress``, per printed snapshot also the stress state of the slope: the grains between 2 and 6 l0 below
the surface where it lies between 10% and 90% of the initial height, their effective stress sigma' = -p' I +
2 rho nu D (p' and nu the law's, written with the snapshot; D from the velocity the law saw, the filtered one with
solver.shear_rate_filter) in the axes of the face slope theta: K = S / N, the slope-parallel normal stress over
the slope-normal one (compressions), the mobilised friction T / N on slope-parallel planes, q / (mu_s p') (1: at
the static yield), and the steepest slope such a state can hold at the yield, atan sqrt(mu_s^2 (1 + K)^2 / 4 -
(1 - K)^2 / 4) (the yield q <= mu p' with p' = (S + N) / 2: it is atan mu_s at K = 1, simple shear, and less in a
spreading, active state K < 1). Medians over those grains. For an elasto-plastic material (rheology.model =
"elastoplastic") the deviatoric stress is the snapshot's own ``deviatoric_stress`` and mu_s is sin(phi), its
Mohr-Coulomb yield sqrt(J2) <= sin(phi) p' (mps_cli/elastoplastic.py).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import h5py
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from mps_cli.postprocess.deposit import max_slope, p99_mean_speed, surface_profile  # noqa: E402


def face_slope(x: np.ndarray, y: np.ndarray, l0: float, h0: float) -> float:
    """Mean slope (deg, positive falling with x) of the surface tops between 0.1 h0 and 0.9 h0 (NaN: too few)."""
    xc, top = surface_profile(x, y, l0)
    sel = ~np.isnan(top) & (top > 0.1 * h0) & (top < 0.9 * h0)
    if sel.sum() < 3:
        return float("nan")
    return math.degrees(math.atan(-np.polyfit(xc[sel], top[sel], 1)[0]))


def read(run_dir: Path, material: str | None):
    """(l0, times, positions of the material's fluid particles per snapshot)."""
    with h5py.File(run_dir / "particles.h5", "r", locking=False) as f:
        names = list(f["particles"].attrs["material_names"])
        names = [n.decode() if isinstance(n, bytes) else n for n in names]
        k = names.index(material) if material else 0
        sel = (f["particles/kind"][()] == 0) & (f["particles/material"][()] == k)
        snaps = sorted(f["snapshots"])
        times = np.array([f["snapshots"][s].attrs["time"] for s in snaps])
        pos = [f["snapshots"][s]["position"][()][sel] for s in snaps]
        return float(f.attrs["spacing"]), times, pos


def pressure_ratios(run_dir: Path, material: str | None):
    """Per snapshot (time s, free water, the material's total pressure, its p'): the ratios of ``--pressure``
    (module docstring); the water is the first other material."""
    with h5py.File(run_dir / "particles.h5", "r", locking=False) as f:
        names = [n.decode() if isinstance(n, bytes) else n for n in f["particles"].attrs["material_names"]]
        k = names.index(material) if material else 0
        kind, mat = f["particles/kind"][()], f["particles/material"][()]
        sand, water = (kind == 0) & (mat == k), (kind == 0) & (mat != k)
        l0, g = float(f.attrs["spacing"]), 9.81
        snaps = sorted(f["snapshots"])
        x0 = f["snapshots"][snaps[0]]["position"][()]
        back = sand & (x0[:, 0] < x0[sand, 0].min() + (x0[sand, 0].max() - x0[sand, 0].min()) / 3.0)
        far = water & (x0[:, 0] > x0[:, 0].max() - 0.25 * (x0[:, 0].max() - x0[:, 0].min()))
        from mps_cli.case import load_case
        case = load_case(run_dir / "case.toml")
        rho = {m.name: m.density for m in case.materials}
        rho_s, rho_w = rho[names[k]], rho[names[int(mat[water][0])]] if water.any() else 0.0
        out = []
        for s in snaps:
            snap = f["snapshots"][s]
            pos, pr, pe = snap["position"][()], snap["pressure"][()], snap["effective_pressure"][()]
            top_w = float(np.percentile(pos[water, 1], 99)) + 0.5 * l0 if water.any() else 0.0
            top = float(np.percentile(pos[back, 1], 99)) + 0.5 * l0
            low = back & (pos[:, 1] < 0.5 * top)
            fl = far & (pos[:, 1] < 0.5 * top_w)
            rw = float(pr[fl].mean() / (rho_w * g * (top_w - pos[fl, 1])).mean()) if fl.any() else float("nan")
            total = (rho_w * g * max(top_w - top, 0.0) + rho_s * g * (top - pos[low, 1])).mean()
            buoyant = ((rho_s - rho_w) * g * (top - pos[low, 1])).mean()
            out.append((float(snap.attrs["time"]), rw, float(pr[low].mean() / total), float(pe[low].mean() / buoyant)))
        return out


def yield_slope(mu: float, k: float) -> float:
    """The steepest slope (deg) a stress state with K = S / N (slope-parallel over slope-normal normal stress) holds
    at the yield q <= mu p', p' = (S + N) / 2, q the in-plane shear stress radius: atan sqrt(mu^2 (1 + K)^2 / 4 -
    (1 - K)^2 / 4) (0 where the state cannot be at rest)."""
    lim = mu * mu * (1.0 + k) ** 2 / 4.0 - (1.0 - k) ** 2 / 4.0
    return math.degrees(math.atan(math.sqrt(lim))) if lim > 0.0 else 0.0


def stress_state(run_dir: Path, material: str | None, slopes: dict[int, float], h0: float):
    """{snapshot index: (K, T / N, q / (mu_s p'), steepest slope at the yield for that K in deg, grains)} for the
    snapshots in `slopes` (index -> face slope, deg), as described for ``--stress`` in the module docstring; h0 (m)
    the material's initial height."""
    from mps_cli import rheology as rheo
    from mps_cli.case import load_case
    from mps_cli.neighbors import neighbor_list
    from mps_cli.stepper import Constants
    case = load_case(run_dir / "case.toml")
    names = [m.name for m in case.materials]
    k = names.index(material) if material else 0
    mat = case.materials[k]
    plastic = mat.rheology.elastoplastic  # the stress is state: s, and the yield sqrt(J2) <= sin(phi) p'
    mu_s = (math.sin if plastic else math.tan)(math.radians(mat.rheology.friction_angle))
    c = Constants.from_case(case)
    out = {}
    with h5py.File(run_dir / "particles.h5", "r", locking=False) as f:
        kind = f["particles/kind"][()]
        sel = (kind == 0) & (f["particles/material"][()] == k)
        l0 = float(f.attrs["spacing"])
        snaps = sorted(f["snapshots"])
        for i, theta in slopes.items():
            snap = f["snapshots"][snaps[i]]
            if not np.isfinite(theta) or ("effective_viscosity" not in snap and "deviatoric_stress" not in snap):
                continue
            pos = snap["position"][()]
            if plastic:
                tau = snap["deviatoric_stress"][()]  # Pa, the elasto-plastic sand's own
            else:
                vel = snap["filtered_velocity"][()] if "filtered_velocity" in snap else snap["velocity"][()]
                start, index = neighbor_list(pos, c.re_lap)
                grad = rheo.velocity_gradient(pos, vel, kind, start, index, c.re_n, c.n0, rheo.CORRECTION_MIN_EIGEN)
                d = 0.5 * (grad + np.transpose(grad, (0, 2, 1)))
                tau = 2.0 * mat.density * snap["effective_viscosity"][()][:, None, None] * d  # Pa
            pe = snap["effective_pressure"][()]
            xc, top = surface_profile(pos[sel, 0], pos[sel, 1], l0)
            col = np.clip(np.floor(pos[:, 0] / l0).astype(int), 0, top.size - 1)
            depth = top[col] - pos[:, 1]
            band = sel & (top[col] > 0.1 * h0) & (top[col] < 0.9 * h0) & (depth > 2 * l0) & (depth < 6 * l0)
            if band.sum() < 5:
                continue
            th = math.radians(theta)
            s_ax, n_ax = np.array([math.cos(th), -math.sin(th)]), np.array([math.sin(th), math.cos(th)])
            t = tau[band]
            n_n = pe[band] - np.einsum("a,kab,b->k", n_ax, t, n_ax)
            s_s = pe[band] - np.einsum("a,kab,b->k", s_ax, t, s_ax)
            t_sn = np.einsum("a,kab,b->k", s_ax, t, n_ax)
            q = np.sqrt(0.5 * np.einsum("kab,kab->k", t, t))
            ok = (n_n > 0) & (pe[band] > 0)
            if ok.sum() < 5:
                continue
            kk = float(np.median(s_s[ok] / n_n[ok]))
            out[i] = (kk, float(np.median(np.abs(t_sn[ok]) / n_n[ok])), float(np.median(q[ok] / (mu_s * pe[band][ok]))),
                      yield_slope(mu_s, kk), int(ok.sum()))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--material", default=None, help="default: [postprocess] material of the run's case, else the first")
    ap.add_argument("--every", type=float, default=0.5, help="print every this many seconds (default 0.5)")
    ap.add_argument("--pressure", action="store_true",
                    help="also the free water's, the material's total and its effective pressure (module docstring)")
    ap.add_argument("--stress", action="store_true",
                    help="also the stress state of the slope and the steepest slope it can hold (module docstring)")
    a = ap.parse_args(argv)
    material = a.material
    if material is None:
        from mps_cli.case import load_case
        material = load_case(a.run_dir / "case.toml").postprocess.get("material")
    l0, times, pos = read(a.run_dir, material)
    h0 = float(pos[0][:, 1].max() + 0.5 * l0)
    v99 = p99_mean_speed(times, pos)
    print(f"material {material!r}, l0 = {l0:g} m, initial height {h0:.3f} m")
    ratios = pressure_ratios(a.run_dir, material) if a.pressure else None
    extra = (" water P / rho_w g (top_w - y) | total P / weight above | p' / buoyant weight |" if a.pressure else "")
    extra += " K = S / N | T / N | q / (mu_s p') | slope at yield (deg) |" if a.stress else ""
    print("| t (s) | face slope (deg) | steepest local (deg) | p99 mean speed over the last 1 s (mm/s) |" + extra)
    print("|---|---|---|---|" + ("---|---|---|" if a.pressure else "") + ("---|---|---|---|" if a.stress else ""))
    printed = []  # the snapshots printed: every `--every` s, and the last
    last = -1e9
    for i, t in enumerate(times):
        if t - last >= a.every - 1e-9 or i == len(times) - 1:
            last = t
            printed.append(i)
    slopes = {i: face_slope(pos[i][:, 0], pos[i][:, 1], l0, h0) for i in printed}
    states = stress_state(a.run_dir, material, slopes, h0) if a.stress else {}
    for i in printed:
        t, x, y = times[i], pos[i][:, 0], pos[i][:, 1]
        speed = "" if np.isnan(v99[i]) else f"{1e3 * v99[i]:.2f}"
        row = f"| {t:.2f} | {slopes[i]:.1f} | {max_slope(x, y, l0)[0]:.1f} | {speed} |"
        if ratios is not None:
            row += " {:.2f} | {:.2f} | {:.2f} |".format(*ratios[i][1:])
        if a.stress:
            row += (" {:.2f} | {:.2f} | {:.2f} | {:.1f} |".format(*states[i][:4]) if i in states else " | | | |")
        print(row)
    return 0


if __name__ == "__main__":
    sys.exit(main())
