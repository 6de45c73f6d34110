"""hamada1998 (cases/hamada1998.toml): the reference paper's lateral-spreading case (Hamada & Wakamatsu 1998 as the
paper reconstructs it; a liquefied sand of constant viscosity flowing into water), measured as `mps postprocess`
measures it (mps_cli/postprocess/lateral.py: the displacement at A, the plateau and the slope behind A over fixed
windows of ground; docs/user-guide/postprocess.md, "Definitions").

Quick tier: a regression guard, not a validation. The case at l0 = 0.01 m (the paper's spacing) to 2 s; its
displacement at A and plateau at 1.0 / 1.5 / 2.0 s within 1 cm of the figures this run gave when they were
recorded (RECORDED below). A change of the solver that moves them by more than 1 cm fails it; a figure inside the
band says nothing about the experiment.

Full tier: the convergence study of docs/validation/hamada1998.md, "Convergence with the particle spacing": the case
at l0 = 0.01, 0.007, 0.005 and 0.0035 m (`convergence_study`, which also runs the same study with another scheme,
its `overrides`). The case's spacing (0.005 m) against the finest (0.0035 m): the displacement at A and the plateau
within 10% or 1 cm, whichever is larger; the surface displacement curve within 1.5 cm more than 2 cm behind A; and
the finest run against the converged figures the docs quote (CONVERGED), in the same band.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from .common import pyplot, run_case_file
from .registry import Check, register

CASE = "hamada1998.toml"
TIMES = (1.0, 1.5, 2.0)  # s, the case's [postprocess] times (the paper's Fig. 3a)
NO_VTU = "output.vtu=false"

# Quick tier. Recorded 2026-12-23 with the solver of commit 669fb41 by `NUMBA_NUM_THREADS=1 mps validate hamada1998
# --tier quick` (its run: `mps run cases/hamada1998.toml --set particles.spacing=0.01 --set output.vtu=false`; 8478
# particles, 2742 steps). Run-to-run spread: the same run on two numba threads gives the same positions bit for bit;
# before commit 50bedbf seeded the AMG set-up's random start vectors, the same run gave figures up to 3.9 mm away
# (0.2172 / 0.1747 / 0.1734 m at A, 0.0356 / 0.0821 / 0.1611 m on the plateau): the effect of a perturbation at
# round-off, well inside the 1 cm.
QUICK_OVERRIDES = ("particles.spacing=0.01", NO_VTU)
RECORDED = {"disp_a": (0.21952, 0.17850, 0.17730), "plateau": (0.03575, 0.08266, 0.16216),  # m at TIMES
            # the displacement near A (3-10 cm behind A, off the sand's top corner), recorded 2026-12-23 with the
            # solver of commit eb6dc00 by the same command on two threads (2735 steps); that run read 0.2199 / 0.1851 /
            # 0.1817 m at A and 0.0357 / 0.0813 / 0.1604 m on the plateau, within 0.5 cm of the figures above
            "disp_near_a": (0.24506, 0.20862, 0.20434)}
GUARDED = (("disp_a", "displacement at A"), ("disp_near_a", "displacement near A"), ("plateau", "plateau"))
RECORDED_TOL = 0.01  # m: the issue: "a quick-tier benchmark at 0.01 m with its recorded figures (within 1 cm)"

# Full tier: the study the docs quote (docs/validation/hamada1998.md; docs/figures/hamada1998_convergence_table.txt)
SPACINGS = (0.01, 0.007, 0.005, 0.0035)  # m, coarse to fine
CASE_SPACING = 0.005  # m, the spacing cases/hamada1998.toml runs at
# The converged figures: the finest run of the docs' study, l0 = 0.0035 m (65,028 particles), at TIMES; remade
# 2026-12-23 with commit eb6dc00 by `mps validate hamada1998 --tier full` (8278 steps, two threads). The study of an
# earlier solver gave 0.221 / 0.189 / 0.204 m at A and 0.035 / 0.088 / 0.184 m on the plateau
CONVERGED = {"disp_a": (0.229, 0.198, 0.206), "plateau": (0.035, 0.089, 0.184)}  # m
BAND_REL, BAND_ABS = 0.10, 0.01  # the convergence target: within 10% or 1 cm, whichever is larger
CURVE_TOL = 0.015  # m: the surface displacement curve between the two finest spacings (the target)
CURVE_BIN = 0.01  # m of initial position: the surface displacement curves are compared on bins this wide
CORNER = 0.02  # m: the top corner of the sand at A, reported apart (its few particles move most with the spacing)
QUANTITIES = (("disp_a", "disp. at A", "m"), ("disp_near_a", "disp. near A", "m"), ("plateau", "plateau", "m"),
              ("slope", "slope", "deg"))


def band(reference: float) -> float:
    """The convergence band (m) about a figure: 10% of it or 1 cm, whichever is larger."""
    return max(BAND_REL * abs(reference), BAND_ABS)


def measure(run_dir: Path, times=None):
    """(run, cfg, times, res, every) of a finished lateral-spreading run: `every` the lateral measures
    (lateral.analyse) at every snapshot, `res` the same at `times` (default the case's [postprocess] times)."""
    from mps_cli.postprocess import lateral as lt
    from mps_cli.postprocess.rundir import PostprocessError, load_run

    run = load_run(run_dir)
    cfg = lt.lateral_config(run)
    if cfg is None:
        raise PostprocessError(f"{run_dir}: the case has no [postprocess] material / boundary_a (lateral measures)")
    ts = list(times or [float(t) for t in run.case.postprocess.get("times", [])] or [float(run.times[-1])])
    idx = [run.index_at(t) for t in ts]
    every = lt.analyse(run, cfg, list(range(len(run.times))))  # every snapshot (disp_a against time)
    res = {**every, "metrics": [every["metrics"][i] for i in idx],  # the same numbers at the asked times
           "displacement": [every["displacement"][i] for i in idx],
           "profile": [every["profile"][0]] + [every["profile"][i + 1] for i in idx]}
    return run, cfg, ts, res, every


def binned_curve(distance: np.ndarray, disp: np.ndarray, width: float = CURVE_BIN):
    """(bin centres, median displacement per bin) of a surface displacement curve, on bins `width` m wide of the
    initial distance from the upstream end (NaN where a bin holds no particle)."""
    edges = np.arange(0.0, distance.max() + width, width)
    k = np.digitize(distance, edges) - 1
    med = np.array([np.median(disp[k == i]) if np.any(k == i) else np.nan for i in range(len(edges) - 1)])
    return 0.5 * (edges[:-1] + edges[1:]), med


def profile_difference(r1, r2, k: int):
    """(max |difference| m, x m) between two runs' surface elevation change h(t_k) - h(0) (the profile less its
    initial height, which sits l0/2 below the nominal surface at each spacing), the finer run's interpolated onto the
    coarser's profile bins; NaN bins (no sand) skipped."""
    x1, x2 = np.asarray(r1["profile_x"]), np.asarray(r2["profile_x"])
    d1 = np.asarray(r1["profile"][k + 1]) - np.asarray(r1["profile"][0])
    d2 = np.interp(x1, x2, np.asarray(r2["profile"][k + 1]) - np.asarray(r2["profile"][0]), left=np.nan, right=np.nan)
    diff = np.abs(d1 - d2)
    if not np.any(np.isfinite(diff)):
        return math.nan, math.nan
    i = int(np.nanargmax(diff))
    return float(diff[i]), float(x1[i])


def observed_order(h, f):
    """(p, f_inf) from three spacings h (coarse to fine) and values f, or (nan, nan) unless they converge
    monotonically with an order p in [0.05, 8]: solves (f1 - f2) / (f2 - f3) = (h1^p - h2^p) / (h2^p - h3^p)
    for p by bisection (Richardson extrapolation, f = f_inf + C h^p)."""
    (h1, h2, h3), (f1, f2, f3) = h, f
    e12, e23 = f1 - f2, f2 - f3
    if e23 == 0 or e12 * e23 <= 0:
        return math.nan, math.nan
    target = e12 / e23

    def g(p):
        return (h1 ** p - h2 ** p) / (h2 ** p - h3 ** p) - target

    lo, hi = 0.05, 8.0
    if g(lo) * g(hi) > 0:
        return math.nan, math.nan
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if g(lo) * g(mid) > 0 else (lo, mid)
    p = 0.5 * (lo + hi)
    return p, f3 - e23 * h3 ** p / (h2 ** p - h3 ** p)


def pair_differences(r1: dict, r2: dict, times) -> list[dict]:
    """Per time, the coarser run r1 against the finer r2 (both `res` of `measure`): the displacement at A and its
    band, the surface displacement curve's largest |difference| (1 cm bins; also without the CORNER at A) and the
    surface elevation change's (no target)."""
    out = []
    for k, t in enumerate(times):
        f1, f2 = r1["metrics"][k]["disp_a"], r2["metrics"][k]["disp_a"]
        c1, m1 = binned_curve(r1["distance"], r1["displacement"][k])
        _, m2 = binned_curve(r2["distance"], r2["displacement"][k])
        n = min(len(m1), len(m2))
        diff = np.abs(m1[:n] - m2[:n])
        behind = c1[:n] < float(np.max(r1["distance"])) - CORNER  # without the corner particles at A
        pmax, pwhere = profile_difference(r1, r2, k)
        out.append({"time": t, "disp_a_diff_m": f1 - f2, "disp_a_tolerance_m": band(f2),
                    "disp_a_ok": abs(f1 - f2) <= band(f2), "curve_max_diff_m": float(np.nanmax(diff)),
                    "curve_max_diff_at_distance_m": float(c1[int(np.nanargmax(diff))]),
                    "curve_ok": float(np.nanmax(diff)) <= CURVE_TOL,
                    "curve_max_diff_behind_corner_m": float(np.nanmax(diff[behind])),
                    "profile_change_max_diff_m": pmax, "profile_change_max_diff_at_x_m": pwhere})
    return out


def convergence_study(out: Path, case=CASE, spacings=SPACINGS, overrides=(), times=None) -> dict:
    """The case at each spacing (`--set particles.spacing=S --set output.vtu=false` and `overrides`) into
    out/l0=S (a finished run kept with `mps validate --reuse`), measured at `times` (default the case's). Writes
    out/convergence.{csv,md,json,png}: one row per spacing; the two finest spacings against the targets (the
    displacement at A within 10% or 1 cm; the surface displacement curve within 1.5 cm, also without the 2 cm at A;
    the surface elevation change, no target); with three or more spacings the observed order and the Richardson
    estimate where the three finest converge monotonically. Returns the summary (convergence.json) with "curves",
    the measures of each spacing, added."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    spacings = sorted(set(float(s) for s in spacings), reverse=True)  # coarse to fine
    overrides = [str(o) for o in overrides]
    rows, curves = [], []
    for s in spacings:
        d = run_case_file(case, out / f"l0={s:g}", [f"particles.spacing={s!r}", NO_VTU, *overrides])
        run, cfg, ts, res, every = measure(d, times)
        man = run.manifest
        row = {"l0_m": s, "particles": int(len(run.kind)), "steps": man.get("steps"),
               "wall_s": round(float(man.get("wall_seconds", math.nan)), 1), "completed": man.get("completed"),
               "frozen_particles": man.get("frozen_particles")}
        for m in res["metrics"]:
            for q, _, _ in QUANTITIES:
                row[f"{q}_t={m['time']:g}"] = m[q]
        rows.append(row)
        curves.append((s, run, cfg, ts, res, every))
    times = curves[0][3]
    with open(out / "convergence.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    lines = [f"# Convergence of {case} ({', '.join(overrides) or 'as in the case'})", "",
             "| l0 (m) | particles | steps | wall (s) | " + " | ".join(
                 f"{lab} {' / '.join(f'{t:g}' for t in times)} s ({u})" for _, lab, u in QUANTITIES) + " |",
             "|---" * (4 + len(QUANTITIES)) + "|"]
    for r in rows:
        cells = [f"{r['l0_m']:g}", f"{r['particles']}", f"{r['steps']}", f"{r['wall_s']:g}"]
        for q, _, u in QUANTITIES:
            fmt = "{:.3f}" if u == "m" else "{:.1f}"
            cells.append(" / ".join(fmt.format(r[f"{q}_t={t:g}"]) for t in times))
        lines.append("| " + " | ".join(cells) + " |")
    summary = {"case": str(case), "overrides": overrides, "rows": rows}
    if len(rows) >= 2:
        (s1, *_, r1, _), (s2, *_, r2, _) = curves[-2], curves[-1]
        lines += ["", f"Two finest spacings, l0 = {s1:g} and {s2:g} m (targets: displacement at A within 10% or "
                  f"1 cm, whichever is larger; surface displacement within {CURVE_TOL * 100:g} cm anywhere, on "
                  f"{CURVE_BIN * 100:g} cm bins):", ""]
        pair = pair_differences(r1, r2, times)
        for c in pair:
            f1 = r1["metrics"][times.index(c["time"])]["disp_a"]
            lines.append(f"* t = {c['time']:g} s: displacement at A {f1:.3f} / {f1 - c['disp_a_diff_m']:.3f} m, "
                         f"difference {c['disp_a_diff_m']:+.3f} m (allowed {c['disp_a_tolerance_m']:.3f}): "
                         f"{'within' if c['disp_a_ok'] else 'OUTSIDE'}; surface curve max |difference| "
                         f"{c['curve_max_diff_m'] * 100:.1f} cm at {c['curve_max_diff_at_distance_m']:.2f} m from the "
                         f"upstream end: {'within' if c['curve_ok'] else 'OUTSIDE'} "
                         f"({c['curve_max_diff_behind_corner_m'] * 100:.1f} cm without the {CORNER * 100:g} cm at A); "
                         f"surface elevation change (profile less its t = 0 height) max |difference| "
                         f"{c['profile_change_max_diff_m'] * 100:.1f} cm at x = {c['profile_change_max_diff_at_x_m']:.2f}"
                         " m (no target)")
        summary["finest_pair"] = pair
    if len(rows) >= 3:
        hs = [c[0] for c in curves[-3:]]
        lines += ["", f"Observed order and Richardson estimate over l0 = {', '.join(f'{h:g}' for h in hs)} m "
                  "(only where the three converge monotonically):", ""]
        rich = []
        for q, lab, u in QUANTITIES:
            for t in times:
                f = [r[f"{q}_t={t:g}"] for r in rows[-3:]]
                p, finf = observed_order(hs, f)
                rich.append({"quantity": q, "time": t, "order": p, "extrapolated": finf})
                why = ("not monotone" if (f[0] - f[1]) * (f[1] - f[2]) <= 0 else
                       "monotone, but the differences do not shrink as any order p in [0.05, 8] would have them")
                lines.append(f"* {lab} at {t:g} s: " + (f"p = {p:.2f}, converged estimate {finf:.3f} {u}"
                             if math.isfinite(p) else f"{why} (no estimate): " + " / ".join(f"{v:.3f}" for v in f)))
        summary["richardson"] = rich
    (out / "convergence.md").write_text("\n".join(lines) + "\n")
    (out / "convergence.json").write_text(json.dumps(summary, indent=1, default=float))
    plot_convergence(out / "convergence.png", curves, times, str(case))
    summary["curves"] = curves
    return summary


def plot_convergence(path: Path, curves, times, title: str) -> None:
    """Displacement at A against time per spacing; the surface displacement and profile at the first and last time."""
    plt = pyplot()
    fig, ax = plt.subplots(2, 3, figsize=(15, 7.5))
    pick = [0, len(times) - 1] if len(times) > 1 else [0]
    for s, run, cfg, ts, res, every in curves:
        lab = f"l0 = {s:g} m ({len(run.kind)} particles)"
        ax[0, 0].plot(run.times, [m["disp_a"] for m in every["metrics"]], label=lab)
        for col, k in enumerate(pick):
            c, med = binned_curve(res["distance"], res["displacement"][k])
            ax[0, 1 + col].plot(c, med, label=lab)
            ax[1, 1 + col].plot(res["profile_x"], res["profile"][k + 1], label=lab)
        ax[1, 0].plot(res["profile_x"], res["profile"][0], label=lab)
    ax[0, 0].set(xlabel="t (s)", ylabel="displacement at A (m)", title="displacement at A")
    for col, k in enumerate(pick):
        ax[0, 1 + col].set(xlabel="initial distance from the upstream end (m)", ylabel="displacement (m)",
                           title=f"surface displacement at {times[k]:g} s ({CURVE_BIN * 100:g} cm bins)")
        ax[1, 1 + col].set(xlabel="x (m)", ylabel="surface elevation (m)", title=f"surface profile at {times[k]:g} s")
    ax[1, 0].set(xlabel="x (m)", ylabel="surface elevation (m)", title="surface profile at t = 0")
    for a_ in ax.flat:
        if not a_.lines:  # one time only: its column of the last time stays empty
            a_.set_visible(False)
            continue
        a_.grid(alpha=0.3)
        a_.legend(fontsize=7)
    fig.suptitle(f"spatial convergence: {title}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def lateral_figures(run, cfg, res, out: Path, stem: str) -> None:
    """The displacement (the paper's Fig. 3a) and profile (Fig. 3b) figures of `mps postprocess` for one run."""
    from mps_cli.postprocess import plots as pl

    title = f"{run.case.name}, l0 = {run.l0:g} m"
    pl.plot_displacement(out / f"{stem}_displacement.png", res, cfg, run.case.reference, title)
    pl.plot_profile(out / f"{stem}_profile.png", res, cfg, run.case.reference, title)


def _at(res, t: float) -> dict:
    return next(m for m in res["metrics"] if abs(m["time"] - t) < 1e-9)


@register("hamada1998", checks="the reference paper's lateral spreading: displacement at A, near A and plateau at "
                                "1 / 1.5 / 2 s",
          source="quick: this code's recorded figures at l0 = 0.01 m (a regression guard); full: the convergence "
                 "study's finest run, l0 = 0.0035 m (docs/validation/hamada1998.md)",
          tolerance="quick: within 1 cm of the recorded figures; full: l0 = 0.005 m within 10% or 1 cm of "
                    "l0 = 0.0035 m, the surface curve within 1.5 cm behind the corner at A",
          # quick measured on the 2-core machine, one thread (the run 74 s beside another run; 131 s in all with the
          # machine oversubscribed); full
          # estimated from the docs' study (99 + 383 + 966 s, and 1403 s on two threads for 0.0035 m: about
          # 2400 s on one), the runs one after the other
          minutes={"quick": 1.4, "full": 65}, docs="docs/validation/hamada1998.md")
def run(tier: str, out: Path) -> list[Check]:
    if tier == "quick":
        run_dir = run_case_file(CASE, out / "run", QUICK_OVERRIDES)
        r, cfg, ts, res, _ = measure(run_dir, TIMES)
        lateral_figures(r, cfg, res, out, "hamada1998")
        checks = []
        for q, label in GUARDED:
            for k, t in enumerate(TIMES):
                checks.append(Check.absolute(f"{label} at {t:g} s, l0 = 0.01 m (recorded)", _at(res, t)[q],
                                             RECORDED[q][k], RECORDED_TOL, "m"))
        checks.append(Check.at_most("particles that left the domain", r.manifest.get("frozen_particles", math.nan), 0))
        return checks
    s = convergence_study(out / "convergence", CASE, SPACINGS, (), TIMES)
    curves = {c[0]: c for c in s["curves"]}
    (_, rc, cfg, _, case_res, _), (_, _, _, _, fine, _) = curves[CASE_SPACING], curves[SPACINGS[-1]]
    lateral_figures(rc, cfg, case_res, out, "hamada1998")
    plt_src = out / "convergence" / "convergence.png"
    (out / "hamada1998_convergence.png").write_bytes(plt_src.read_bytes())
    checks = []
    for q, label in GUARDED:
        for t in TIMES:
            ref = _at(fine, t)[q]
            checks.append(Check.absolute(f"{label} at {t:g} s, l0 = {CASE_SPACING:g} m against {SPACINGS[-1]:g} m",
                                         _at(case_res, t)[q], ref, band(ref), "m"))
    pair = {c["time"]: c for c in pair_differences(case_res, fine, TIMES)} if SPACINGS[-2] == CASE_SPACING else {}
    for t, c in pair.items():
        checks.append(Check.at_most(f"surface displacement curve at {t:g} s, more than {CORNER * 100:g} cm behind A: "
                                    "largest difference of the two finest", c["curve_max_diff_behind_corner_m"],
                                    CURVE_TOL, "m"))
    for q, label in (("disp_a", "displacement at A"), ("plateau", "plateau")):
        for k, t in enumerate(TIMES):
            checks.append(Check.absolute(f"{label} at {t:g} s, l0 = {SPACINGS[-1]:g} m against the docs' converged",
                                         _at(fine, t)[q], CONVERGED[q][k], band(CONVERGED[q][k]), "m"))
    lost = max(int(r["frozen_particles"] or 0) for r in s["rows"])
    checks.append(Check.at_most("particles that left the domain (any spacing)", lost, 0))
    return checks
