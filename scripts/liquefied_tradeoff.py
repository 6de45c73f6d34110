#!/usr/bin/env python
"""Displacement at A against residual slope for hamada1998_liquefied and its variants, beside the experiment.

    python scripts/liquefied_tradeoff.py [RUN_DIR ...] [--time 10] [--record scripts/data/liquefied_variants.csv]
                                         [--out docs/figures/liquefied_tradeoff.png]

Each point is one run's displacement at boundary A (m) and residual slope (deg) at ``--time`` s, as ``mps
postprocess`` reports them: from the record of measured runs (``--record``, one row per variant with its
``--set`` overrides; ``--record none`` for no record) and from any post-processed run directories given
(``RUN_DIR/post/summary.json``, which must hold ``--time``). The experiment's final state with the issue's
bands (A 0.26 +- 0.04 m, slope 25 +- 4 deg; PAPER.md, Hamada & Wakamatsu 1998) is drawn as a box.

It prints every point and a least-squares line disp_a = a + b slope through them, with the displacement that
line gives at 25 deg: the trade-off between run-out and slope that the variants share (docs/validation/,
"hamada1998_liquefied against the experiment's final state").
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
EXPERIMENT = {"disp_a": (0.26, 0.04), "slope": (25.0, 4.0)}  # issue 8's bands on PAPER.md's final state
MARKERS = "osD^v<>ph*"


def read_record(path: Path) -> list[dict]:
    """Rows of the record CSV (comment lines start with #): group, overrides, disp_a_m, slope_deg, plateau_m."""
    lines = [ln for ln in path.read_text().splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    rows = []
    for r in csv.DictReader(lines):
        rows.append({"group": r["group"], "label": r["overrides"] or "(none)", "disp_a": float(r["disp_a_m"]),
                     "slope": float(r["slope_deg"]), "plateau": float(r["plateau_m"])})
    return rows


def read_run(run_dir: Path, time: float) -> dict:
    """The metrics of a post-processed run at `time` (s); ValueError with a one-line reason otherwise."""
    try:
        summary = json.loads((run_dir / "post" / "summary.json").read_text())
    except FileNotFoundError:
        raise ValueError(f"{run_dir / 'post' / 'summary.json'}: not found (run `mps postprocess {run_dir}` first)")
    lat = summary.get("lateral")
    if not lat:
        raise ValueError(f"{run_dir}: no lateral-spreading metrics (the case has no [postprocess])")
    for m in lat["metrics"]:
        if abs(m["time"] - time) < 1e-9:
            try:
                overrides = json.loads((run_dir / "run.json").read_text()).get("overrides", [])
            except FileNotFoundError:
                overrides = []
            keep = [o for o in overrides if not o.startswith(("output.", "time.end_time"))]
            return {"group": "run directories", "label": " ".join(keep) or run_dir.name, "disp_a": m["disp_a"],
                    "slope": m["slope"], "plateau": m["plateau"]}
    times = ", ".join(f"{m['time']:g}" for m in lat["metrics"])
    raise ValueError(f"{run_dir}: no metrics at t = {time:g} s (it has {times}; `mps postprocess {run_dir} --times ...`)")


def plot(path: Path, points: list[dict], fit: tuple[float, float] | None, time: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    fig = Figure(figsize=(7.5, 5), layout="constrained")
    ax = fig.add_subplot()
    (a0, da), (s0, ds) = EXPERIMENT["disp_a"], EXPERIMENT["slope"]
    ax.add_patch(Rectangle((s0 - ds, a0 - da), 2 * ds, 2 * da, color="k", alpha=0.12, lw=0,
                           label="experiment, final (Hamada & Wakamatsu 1998) +- issue bands"))
    ax.plot([s0], [a0], "k*", ms=12)
    groups = list(dict.fromkeys(p["group"] for p in points))
    for k, g in enumerate(groups):
        pts = [p for p in points if p["group"] == g]
        ax.plot([p["slope"] for p in pts], [p["disp_a"] for p in pts], MARKERS[k % len(MARKERS)], color=f"C{k}",
                ms=7, label=g)
    if fit is not None:
        s = np.linspace(0.0, 30.0, 2)
        ax.plot(s, fit[0] + fit[1] * s, "--", color="0.4", lw=1, label="least-squares line through the runs")
    ax.set_xlim(0, 30)
    ax.set_ylim(0.1, 0.32)
    ax.set_xlabel("residual slope, 0-0.3 m behind A (deg)")
    ax.set_ylabel("surface displacement at A (m)")
    ax.set_title(f"hamada1998_liquefied variants at t = {time:g} s against the experiment's final state")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower left")
    FigureCanvasAgg(fig)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=150)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run_dirs", type=Path, nargs="*")
    ap.add_argument("--time", type=float, default=10.0, help="s, the post-processed time to compare (10)")
    ap.add_argument("--record", default=str(ROOT / "scripts" / "data" / "liquefied_variants.csv"),
                    help="CSV of measured variants at 10 s, or 'none'")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "figures" / "liquefied_tradeoff.png")
    a = ap.parse_args(argv)
    points = []
    if a.record != "none":
        if abs(a.time - 10.0) > 1e-9:
            print(f"error: --record holds t = 10 s figures; with --time {a.time:g} give --record none", file=sys.stderr)
            return 2
        try:
            points += read_record(Path(a.record))
        except (OSError, KeyError, ValueError) as e:
            print(f"error: {a.record}: not a record of variants ({e})", file=sys.stderr)
            return 2
    for d in a.run_dirs:
        try:
            points.append(read_run(d, a.time))
        except ValueError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
    if not points:
        print("error: no points (give run directories or a record)", file=sys.stderr)
        return 2
    print(f"{'disp. A (m)':>11} {'slope (deg)':>11} {'plateau (m)':>11}  group: overrides")
    for p in points:
        print(f"{p['disp_a']:11.3f} {p['slope']:11.1f} {p['plateau']:11.3f}  {p['group']}: {p['label']}")
    fit = None
    if len(points) >= 3:
        s = np.array([p["slope"] for p in points])
        d = np.array([p["disp_a"] for p in points])
        b, a0 = np.polyfit(s, d, 1)
        r = np.corrcoef(s, d)[0, 1]
        fit = (a0, b)
        print(f"least squares over {len(points)} runs: disp_a = {a0:.3f} {b:+.4f} slope (m, deg), r = {r:.2f}; "
              f"at {EXPERIMENT['slope'][0]:g} deg it gives {a0 + b * EXPERIMENT['slope'][0]:.3f} m "
              f"(experiment {EXPERIMENT['disp_a'][0]:g} +- {EXPERIMENT['disp_a'][1]:g} m)")
        inside = [p for p in points if abs(p["disp_a"] - EXPERIMENT["disp_a"][0]) <= EXPERIMENT["disp_a"][1]
                  and abs(p["slope"] - EXPERIMENT["slope"][0]) <= EXPERIMENT["slope"][1]]
        print(f"points inside both bands: {len(inside)} of {len(points)}")
    plot(a.out, points, fit, a.time)
    print(f"figure: {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
