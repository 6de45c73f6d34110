#!/usr/bin/env python
"""The rest noise of a run: its material's particle speeds over a span of snapshots, one line per run.

    mps postprocess RUN_DIR                      # writes RUN_DIR/post/curves.csv first
    python scripts/rest_noise.py RUN_DIR [RUN_DIR ...] [--from 1] [--to 3]

For the snapshots with ``--from`` <= t <= ``--to`` (s) it prints, from the ``[postprocess] material`` columns
of ``post/curves.csv`` (docs/user-guide/postprocess.md, "Definitions"), the range and the median (mm/s) of
the fastest particle's speed and of the 99th percentile of the speeds at the instant, and of the same two
for the mean velocity over the last ``rest_window`` (snapshots less than one window after t = 0 have none).
On ``cases/liquefied_still_bed.toml`` (sand at rest under still water) that is the MPS rest noise a
"stopped" sand is judged against (docs/method.md, "hamada1998_liquefied").
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

COLUMNS = [("max_material_speed_m_s", "fastest"), ("p99_material_speed_m_s", "p99"),
           ("max_material_rate_m_s", "mean-velocity fastest"), ("p99_material_rate_m_s", "mean-velocity p99")]


def noise(run_dir: Path, t_from: float, t_to: float) -> dict:
    """{label: (min, median, max) in mm/s, "snapshots": count} over the span; ValueError with a one-line reason."""
    path = run_dir / "post" / "curves.csv"
    try:
        rows = list(csv.DictReader(path.open()))
    except FileNotFoundError:
        raise ValueError(f"{path}: not found (run `mps postprocess {run_dir}` first)")
    if not rows or COLUMNS[0][0] not in rows[0]:
        raise ValueError(f"{path}: no material speeds (the case has no [postprocess] material)")
    t = np.array([float(r["time_s"]) for r in rows])
    sel = (t >= t_from - 1e-9) & (t <= t_to + 1e-9)
    if not sel.any():
        raise ValueError(f"{run_dir}: no snapshot between {t_from:g} and {t_to:g} s (it has {t[0]:g}-{t[-1]:g} s)")
    out = {"snapshots": int(sel.sum())}
    for col, label in COLUMNS:
        v = np.array([float(r[col]) if r.get(col) not in (None, "", "nan") else np.nan for r in rows])[sel] * 1e3
        v = v[np.isfinite(v)]
        out[label] = (v.min(), float(np.median(v)), v.max()) if v.size else None
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run_dirs", type=Path, nargs="+")
    ap.add_argument("--from", dest="t_from", type=float, default=1.0, help="s, first snapshot time (1)")
    ap.add_argument("--to", dest="t_to", type=float, default=np.inf, help="s, last snapshot time (the end)")
    a = ap.parse_args(argv)
    if a.t_to < a.t_from:
        print(f"error: --to {a.t_to:g} is before --from {a.t_from:g}", file=sys.stderr)
        return 2
    print("mm/s over the snapshots: min-max (median)")
    for d in a.run_dirs:
        try:
            r = noise(d, a.t_from, a.t_to)
        except ValueError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        parts = [f"{label} " + (f"{v[0]:.2f}-{v[2]:.2f} ({v[1]:.2f})" if v else "-") for _, label in COLUMNS
                 for v in [r[label]]]
        print(f"{d}: {r['snapshots']} snapshots; " + "; ".join(parts))
    return 0


if __name__ == "__main__":
    sys.exit(main())
