"""A drained, submerged sand block with a vertical face (cases/granular_drained_slope.toml, the mu(J) rheology): it
must collapse to a slope within 2 deg of its friction angle (30 deg) and stop (the issue's drained slope). Not met
today (docs/validation/granular-collapse.md, "Drained slope": the face stands at 23 deg and creeps at 5.7 mm/s at
3 s); the full tier runs the case as shipped to 3 s and fails there.

The measures of a slope, from a run directory (also the elasto-plastic slope's,
mps_cli/validation/elastoplastic_drained_slope.py), per snapshot:

* the face slope: the mean slope of the material's surface where it lies between 10% and 90% of its initial height
  (a least-squares line through the tops of the l0-wide columns there);
* the steepest local slope (over 10 l0 of the surface at the instant, mps_cli/postprocess/deposit.max_slope) and the
  99th percentile of the grains' mean speed over the last 1 s;
* with `pressure` (:func:`pressure_ratios`): the mean pressure of the other material (the free water) in the lower
  half of the farthest quarter of the tank against rho_w |g| (top - y); the mean total pressure of the material's
  lower half over the back third of its initial length against the weight above it, rho_w |g| (top_w - top) + rho
  |g| (top - y); and the mean effective pressure p' (the friction law's, written with the snapshots) there against
  the buoyant weight (rho - rho_w) |g| (top - y) (tops: the 99th percentile of the particles' heights plus l0 / 2);
* with `stress` (:func:`stress_state`): the grains between 2 and 6 l0 below the surface where it lies between 10% and
  90% of the initial height, their effective stress sigma' = -p' I + 2 rho nu D (p' and nu the law's, written with
  the snapshot; D from the velocity the law saw, the filtered one with solver.shear_rate_filter) in the axes of the
  face slope theta: K = S / N, the slope-parallel normal stress over the slope-normal one (compressions), the
  mobilised friction T / N on slope-parallel planes, q / (mu_s p') (1: at the static yield), and the steepest slope
  such a state can hold at the yield (:func:`yield_slope`). Medians over those grains. For an elasto-plastic
  material the deviatoric stress is the snapshot's own ``deviatoric_stress`` and mu_s is sin(phi), its Mohr-Coulomb
  yield sqrt(J2) <= sin(phi) p' (mps_cli/rheology/elastoplastic.py).

``slope_table(RUN_DIR, pressure=True, stress=True)`` prints these as the docs' tables. The quick tier runs the case
at l0 = 2 cm to 1.2 s: the band under the forming face is at the yield (a failing face is at limiting equilibrium).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .common import pyplot, run_case_file
from .registry import Check, register

CASE = "granular_drained_slope.toml"
FRICTION_ANGLE = 30.0  # deg, the sand's (mu_s = tan 30 deg)
SLOPE_TOL = 2.0  # deg: the face within 2 deg of the friction angle (the target)
AT_YIELD = 0.05  # the band's median q / (mu_s p') within 5% of 1 while the face fails
OVERRIDES = {"quick": ("particles.spacing=0.02", "time.output_interval=0.2", "time.end_time=1.2", "output.vtu=false"),
             "full": ("output.vtu=false",)}


def face_slope(x: np.ndarray, y: np.ndarray, l0: float, h0: float) -> float:
    """Mean slope (deg, positive falling with x) of the surface tops between 0.1 h0 and 0.9 h0 (NaN: too few)."""
    from mps_cli.postprocess.deposit import surface_profile

    xc, top = surface_profile(x, y, l0)
    sel = ~np.isnan(top) & (top > 0.1 * h0) & (top < 0.9 * h0)
    if sel.sum() < 3:
        return float("nan")
    return math.degrees(math.atan(-np.polyfit(xc[sel], top[sel], 1)[0]))


def _names(f) -> list[str]:
    return [n.decode() if isinstance(n, bytes) else n for n in f["particles"].attrs["material_names"]]


def _material(run_dir: Path, material: str | None) -> str | None:
    """`material`, else the [postprocess] material of the run's case (None: the first)."""
    if material is not None:
        return material
    from mps_cli.case import load_case

    return load_case(Path(run_dir) / "case.toml").postprocess.get("material")


def read(run_dir: Path, material: str | None):
    """(l0 m, times s, positions (n, dim) m of the material's fluid particles per snapshot)."""
    import h5py

    with h5py.File(Path(run_dir) / "particles.h5", "r", locking=False) as f:
        names = _names(f)
        k = names.index(material) if material else 0
        sel = (f["particles/kind"][()] == 0) & (f["particles/material"][()] == k)
        snaps = sorted(f["snapshots"])
        times = np.array([f["snapshots"][s].attrs["time"] for s in snaps])
        pos = [f["snapshots"][s]["position"][()][sel] for s in snaps]
        return float(f.attrs["spacing"]), times, pos


def pressure_ratios(run_dir: Path, material: str | None):
    """Per snapshot (time s, free water, the material's total pressure, its p'): the ratios of `pressure` (module
    docstring); the water is the first other material."""
    import h5py

    from mps_cli.case import load_case

    with h5py.File(Path(run_dir) / "particles.h5", "r", locking=False) as f:
        names = _names(f)
        k = names.index(material) if material else 0
        kind, mat = f["particles/kind"][()], f["particles/material"][()]
        sand, water = (kind == 0) & (mat == k), (kind == 0) & (mat != k)
        l0, g = float(f.attrs["spacing"]), 9.81
        snaps = sorted(f["snapshots"])
        x0 = f["snapshots"][snaps[0]]["position"][()]
        back = sand & (x0[:, 0] < x0[sand, 0].min() + (x0[sand, 0].max() - x0[sand, 0].min()) / 3.0)
        far = water & (x0[:, 0] > x0[:, 0].max() - 0.25 * (x0[:, 0].max() - x0[:, 0].min()))
        case = load_case(Path(run_dir) / "case.toml")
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
    (1 - K)^2 / 4) (0 where the state cannot be at rest). It is atan mu at K = 1 (simple shear), asin mu at its
    best K = (1 + mu^2) / (1 - mu^2), and less in a spreading, active state K < 1."""
    lim = mu * mu * (1.0 + k) ** 2 / 4.0 - (1.0 - k) ** 2 / 4.0
    return math.degrees(math.atan(math.sqrt(lim))) if lim > 0.0 else 0.0


def stress_state(run_dir: Path, material: str | None, slopes: dict[int, float], h0: float):
    """{snapshot index: (K, T / N, q / (mu_s p'), steepest slope at the yield for that K in deg, grains)} for the
    snapshots in `slopes` (index -> face slope, deg), as described for `stress` in the module docstring; h0 (m)
    the material's initial height."""
    import h5py

    from mps_cli.rheology import kinematics
    from mps_cli.case import load_case
    from mps_cli.neighbors import neighbor_list
    from mps_cli.postprocess.deposit import surface_profile
    from mps_cli.stepper import Constants

    case = load_case(Path(run_dir) / "case.toml")
    names = [m.name for m in case.materials]
    k = names.index(material) if material else 0
    mat = case.materials[k]
    plastic = mat.rheology.elastoplastic  # the stress is state: s, and the yield sqrt(J2) <= sin(phi) p'
    mu_s = (math.sin if plastic else math.tan)(math.radians(mat.rheology.friction_angle))
    c = Constants.from_case(case)
    out = {}
    with h5py.File(Path(run_dir) / "particles.h5", "r", locking=False) as f:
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
                grad = kinematics.velocity_gradient(pos, vel, kind, start, index, c.re_n, c.n0, kinematics.CORRECTION_MIN_EIGEN)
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


def series(run_dir: Path, material: str | None = None, every: float = 0.5, pressure: bool = False,
           stress: bool = False) -> list[dict]:
    """One dict per snapshot printed (every `every` s, and the last): "t" (s), "face", "steepest" (deg), "p99" (m/s,
    NaN before 1 s), with `pressure` "water", "total", "p_eff" (the ratios) and with `stress` "K", "T/N", "q/yield",
    "yield_slope" (NaN where the band is empty)."""
    from mps_cli.postprocess.deposit import max_slope, p99_mean_speed

    material = _material(run_dir, material)
    l0, times, pos = read(run_dir, material)
    h0 = float(pos[0][:, 1].max() + 0.5 * l0)
    v99 = p99_mean_speed(times, pos)
    printed, last = [], -1e9  # the snapshots printed: every `every` s, and the last
    for i, t in enumerate(times):
        if t - last >= every - 1e-9 or i == len(times) - 1:
            last = t
            printed.append(i)
    slopes = {i: face_slope(pos[i][:, 0], pos[i][:, 1], l0, h0) for i in printed}
    ratios = pressure_ratios(run_dir, material) if pressure else None
    states = stress_state(run_dir, material, slopes, h0) if stress else {}
    rows = []
    for i in printed:
        r = {"t": float(times[i]), "face": slopes[i], "steepest": max_slope(pos[i][:, 0], pos[i][:, 1], l0)[0],
             "p99": float(v99[i])}
        if ratios is not None:
            r.update(zip(("water", "total", "p_eff"), ratios[i][1:]))
        if stress:
            r.update(zip(("K", "T/N", "q/yield", "yield_slope"), states.get(i, (float("nan"),) * 4)[:4]))
        rows.append(r)
    return rows


def slope_table(run_dir: Path, material: str | None = None, every: float = 0.5, pressure: bool = False,
                stress: bool = False) -> str:
    """:func:`series` as the docs' markdown table."""
    rows = series(run_dir, material, every, pressure, stress)
    head = "| t (s) | face slope (deg) | steepest local (deg) | p99 mean speed over the last 1 s (mm/s) |"
    rule = "|---|---|---|---|"
    if pressure:
        head += " water P / rho_w g (top_w - y) | total P / weight above | p' / buoyant weight |"
        rule += "---|---|---|"
    if stress:
        head += " K = S / N | T / N | q / (mu_s p') | slope at yield (deg) |"
        rule += "---|---|---|---|"
    lines = [head, rule]
    for r in rows:
        speed = "" if np.isnan(r["p99"]) else f"{1e3 * r['p99']:.2f}"
        line = f"| {r['t']:.2f} | {r['face']:.1f} | {r['steepest']:.1f} | {speed} |"
        if pressure:
            line += f" {r['water']:.2f} | {r['total']:.2f} | {r['p_eff']:.2f} |"
        if stress:
            line += (" | | | |" if np.isnan(r["K"]) else
                     f" {r['K']:.2f} | {r['T/N']:.2f} | {r['q/yield']:.2f} | {r['yield_slope']:.1f} |")
        lines.append(line)
    return "\n".join(lines)


def slope_checks(rows: list[dict], tier: str, stop_speed: float, stop_name: str) -> list[Check]:
    """Quick: the band under the forming face at the yield at every printed snapshot with a band; full: the face at
    the end within SLOPE_TOL of FRICTION_ANGLE and stopped (p99 below `stop_speed`, m/s)."""
    if tier == "quick":
        q = [r["q/yield"] for r in rows if np.isfinite(r.get("q/yield", float("nan")))]
        worst = max(q, key=lambda v: abs(v - 1.0)) if q else float("nan")
        return [Check.absolute("band under the face: median q / (mu_s p'), farthest from 1", worst, 1.0, AT_YIELD),
                Check.at_least("snapshots with a band under the face", len(q), 1)]
    end = rows[-1]
    return [Check.absolute(f"face slope at {end['t']:g} s", end["face"], FRICTION_ANGLE, SLOPE_TOL, "deg"),
            Check.at_most(f"p99 mean speed over 1 s at {end['t']:g} s ({stop_name})", 1e3 * end["p99"],
                          1e3 * stop_speed, "mm/s")]


def plot(run_dir: Path, rows: list[dict], path: Path, title: str) -> None:
    """The final surface of the material against the target slope, and the face slope against time."""
    plt = pyplot()
    l0, times, pos = read(run_dir, _material(run_dir, None))
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True)
    ax.scatter(pos[0][:, 0], pos[0][:, 1], s=1, c="0.8", label="t = 0")
    ax.scatter(pos[-1][:, 0], pos[-1][:, 1], s=1.5, c="C1", label=f"t = {times[-1]:g} s")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(fontsize=8, markerscale=4)
    t = [r["t"] for r in rows]
    bx.plot(t, [r["face"] for r in rows], "C0o-", label="face slope (10-90% of the height)")
    bx.axhspan(FRICTION_ANGLE - SLOPE_TOL, FRICTION_ANGLE + SLOPE_TOL, color="C2", alpha=0.2,
               label=f"target {FRICTION_ANGLE:g} +- {SLOPE_TOL:g} deg")
    bx.set_xlabel("t (s)")
    bx.set_ylabel("deg")
    bx.grid(alpha=0.3)
    bx.legend(fontsize=8)
    fig.suptitle(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_slope(case: str, tier: str, out: Path, overrides: dict, stop_speed: float, stop_name: str,
              title: str) -> list[Check]:
    """Run `case` with `overrides[tier]` into out/run, write the table (slope.md) and the figure; the checks."""
    run_dir = run_case_file(case, out / "run", overrides[tier])
    rows = series(run_dir, every=0.2 if tier == "quick" else 0.5, pressure=tier == "full", stress=True)
    (out / "slope.md").write_text(slope_table(run_dir, every=0.2 if tier == "quick" else 0.5, pressure=tier == "full",
                                              stress=True) + "\n")
    plot(run_dir, rows, out / f"{Path(case).stem}.png", title)
    return slope_checks(rows, tier, stop_speed, stop_name)


@register("granular_drained_slope", checks="drained submerged mu(J) sand face: the slope it stands at, stopped",
          source="the sand's friction angle, 30 deg (the issue's drained slope)",
          tolerance="quick: the failing face at the yield (q / (mu_s p') within 5%); full: face within 2 deg of 30 "
                    "deg, p99 below 1 mm/s at 3 s",
          minutes={"quick": 0.3, "full": 12.0},  # full: 17 minutes on one core beside three other runs (the docs)
          docs="docs/validation/granular-collapse.md")
def run(tier: str, out: Path) -> list[Check]:
    from mps_cli.postprocess.deposit import STOP_SPEED

    return run_slope(CASE, tier, out, OVERRIDES, STOP_SPEED, "stopped: 1 mm/s",
                     "drained submerged sand block, mu(J)")
