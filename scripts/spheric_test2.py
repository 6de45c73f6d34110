#!/usr/bin/env python
"""SPHERIC Test 2 (the MARIN 3D dam break with a box, Kleefsman et al. 2005): a run's gauges and sensors against
the experiment.

    mps run cases/spheric_dambreak_3d.toml --out runs/spheric_dambreak_3d
    python scripts/spheric_test2.py runs/spheric_dambreak_3d [--figure docs/figures/spheric_test2.png]

Reads RUN_DIR/probes.csv (the case's [[probe]] tables, mps_cli/probes.py: heights H1-H4 at the gauges, pressures
P1-P8 at the sensors, every step) and the experiment (tests/data/kleefsman2005_spheric_test2_exp.csv, its header
names the source). The gauge columns are read by arrival time (the case file and docs/validation/spheric-test2.md
say why): the file's H1 is the gauge 0.504 m from the door (x = 1.732 m), H2 the one 1.0 m from it (x = 2.228 m),
H3 the one behind the box, H4 the one in the reservoir; the case's probes carry the same names.

Printed, for the span of the run within [0, END] s:

* heights: the mean absolute error (m) of each gauge, the run interpolated at the experiment's samples;
* pressures P1-P4: the impact arrival (the first time the pressure exceeds ARRIVAL = 25% of the measured peak),
  the peak over the impact (t < 1 s) and the mean over MEAN_WINDOW = 0.5-2 s, of both series low-passed by the
  same centred moving average over SMOOTH = 0.01 s (the run's per-step pressure carries particle noise; the
  experiment is sampled every 1 ms), and their differences.

Targets (issue "Three dimensions"): H2 and H4 within 0.03 m mean absolute error; P1 and P3 arrival within 0.02 s,
peak within 25%, mean within 20%. Exit status 1 if RUN_DIR cannot be read. tests/test_spheric3d.py imports
:func:`compare` for the CI-sized run.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mps_cli.probes import FILE, read_probes  # noqa: E402

EXPERIMENT = ROOT / "tests" / "data" / "kleefsman2005_spheric_test2_exp.csv"
END = 2.0  # s: the robust part of the record (SPHERIC: H2, H4, P1-P3 up to about 2 s)
SMOOTH = 0.01  # s, width of the centred moving average of both pressure series
ARRIVAL = 0.25  # fraction of the measured (smoothed) peak that marks the impact's arrival
IMPACT = 1.0  # s: the peak is taken over t < IMPACT
MEAN_WINDOW = (0.5, 2.0)  # s
GAUGES = ("H1", "H2", "H3", "H4")
SENSORS = ("P1", "P2", "P3", "P4")
FIGURE = ROOT / "docs" / "figures" / "spheric_test2.png"


def read_experiment(path: Path = EXPERIMENT) -> dict[str, np.ndarray]:
    """{t, H1..H4 (m), P1..P8 (Pa)} of the experiment's CSV ('#' header lines; columns t_s, P1_Pa, ..., H4_m)."""
    lines = [ln for ln in Path(path).read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    names = [n.split("_")[0] for n in lines[0].split(",")]
    arr = np.array([[float(x) for x in ln.split(",")] for ln in lines[1:]])
    return {n: arr[:, k] for k, n in enumerate(names)}


def moving_average(t: np.ndarray, y: np.ndarray, width: float) -> np.ndarray:
    """Centred moving average of y(t) over [t - width/2, t + width/2] (cut at the ends of the series)."""
    c = np.concatenate([[0.0], np.cumsum(y)])
    lo = np.searchsorted(t, t - 0.5 * width, side="left")
    hi = np.searchsorted(t, t + 0.5 * width, side="right")
    return (c[hi] - c[lo]) / np.maximum(hi - lo, 1)


def _arrival(t: np.ndarray, p: np.ndarray, level: float) -> float:
    above = np.flatnonzero(p > level)
    return float(t[above[0]]) if above.size else float("nan")


def compare(run_dir: Path, experiment: dict | None = None) -> dict:
    """{"span": s, "heights": {H: {"mae_m"}}, "pressures": {P: {arrival, peak, mean of run and experiment and their
    differences}}, "run": probes, "experiment": ...} (module docstring)."""
    exp = experiment if experiment is not None else read_experiment()
    run = read_probes(Path(run_dir) / FILE)
    t = run["t"]
    span = min(END, float(t[-1]))
    te = exp["t"]
    sel = te <= span
    out = {"span": span, "heights": {}, "pressures": {}, "run": run, "experiment": exp}
    for g in GAUGES:
        if g in run:
            h = np.interp(te[sel], t, run[g])
            out["heights"][g] = {"mae_m": float(np.mean(np.abs(h - exp[g][sel])))}
    for s in SENSORS:
        if s not in run:
            continue
        ps, pe = moving_average(t, run[s], SMOOTH), moving_average(te, exp[s], SMOOTH)
        imp_r, imp_e = t < min(IMPACT, span), te < min(IMPACT, span)
        peak_e = float(pe[imp_e].max()) if imp_e.any() else float("nan")
        peak_r = float(ps[imp_r].max()) if imp_r.any() else float("nan")
        arr_r, arr_e = _arrival(t, ps, ARRIVAL * peak_e), _arrival(te, pe, ARRIVAL * peak_e)
        mr = (t >= MEAN_WINDOW[0]) & (t <= min(MEAN_WINDOW[1], span))
        me = (te >= MEAN_WINDOW[0]) & (te <= min(MEAN_WINDOW[1], span))
        mean_r = float(run[s][mr].mean()) if mr.any() else float("nan")
        mean_e = float(exp[s][me].mean()) if me.any() else float("nan")
        out["pressures"][s] = {
            "arrival_s": arr_r, "arrival_exp_s": arr_e, "arrival_diff_s": arr_r - arr_e,
            "peak_pa": peak_r, "peak_exp_pa": peak_e, "peak_rel": peak_r / peak_e - 1.0,
            "mean_pa": mean_r, "mean_exp_pa": mean_e, "mean_rel": mean_r / mean_e - 1.0,
            "smoothed": ps, "smoothed_exp": pe,
        }
    return out


def report(c: dict) -> str:
    lines = [f"run span 0-{c['span']:g} s (of the 0-{END:g} s compared)"]
    for g, v in c["heights"].items():
        lines.append(f"  {g}: mean absolute height error {v['mae_m']:.4f} m")
    for s, v in c["pressures"].items():
        lines.append(f"  {s}: arrival {v['arrival_s']:.3f} s (experiment {v['arrival_exp_s']:.3f} s, "
                     f"{v['arrival_diff_s']:+.3f} s); peak {v['peak_pa']:.0f} Pa (experiment {v['peak_exp_pa']:.0f} Pa, "
                     f"{100 * v['peak_rel']:+.0f}%); mean over {MEAN_WINDOW[0]:g}-{MEAN_WINDOW[1]:g} s {v['mean_pa']:.0f} Pa "
                     f"(experiment {v['mean_exp_pa']:.0f} Pa, {100 * v['mean_rel']:+.0f}%)")
    return "\n".join(lines)


def figure(c: dict, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    run, exp = c["run"], c["experiment"]
    fig = Figure(figsize=(11, 7.5), layout="constrained")
    axs = fig.subplots(2, 2).ravel()
    span = c["span"]
    for ax, name in zip(axs[:2], ("H2", "H4")):
        sel = exp["t"] <= END
        ax.plot(exp["t"][sel], exp[name][sel], "k-", lw=1.0, label="experiment (Kleefsman et al. 2005)")
        if name in run:
            ax.plot(run["t"], run[name], "-", color="C0", lw=1.0, label=f"this run (MAE {c['heights'][name]['mae_m']:.3f} m)")
        ax.set_ylabel(f"water height {name} (m)")
    for ax, name in zip(axs[2:], ("P1", "P3")):
        sel = exp["t"] <= END
        ax.plot(exp["t"][sel], exp[name][sel], "-", color="0.6", lw=0.5, label="experiment, raw")
        if name in c["pressures"]:
            v = c["pressures"][name]
            ax.plot(exp["t"], v["smoothed_exp"], "k-", lw=1.0, label=f"experiment, {1e3 * SMOOTH:g} ms mean")
            ax.plot(run["t"], v["smoothed"], "-", color="C3", lw=1.0, label=f"this run, {1e3 * SMOOTH:g} ms mean")
        ax.set_ylabel(f"pressure {name} (Pa)")
    for ax in axs:
        ax.set_xlim(0, END)
        ax.set_xlabel("t (s)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
        if span < END:
            ax.axvline(span, color="0.5", ls=":", lw=0.8)
    fig.suptitle(title)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--figure", type=Path, default=FIGURE, help=f"figure path (default {FIGURE.relative_to(ROOT)})")
    a = ap.parse_args(argv)
    try:
        c = compare(a.run_dir)
    except (OSError, ValueError) as exc:
        print(f"error: {a.run_dir}: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 1
    print(report(c))
    figure(c, a.figure, f"SPHERIC Test 2, run {a.run_dir.name}")
    print(f"figure: {a.figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
