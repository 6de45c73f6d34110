#!/usr/bin/env python
"""The residual slope of a lateral-spreading run under three readings of "near A".

    mps postprocess RUN_DIR            # writes RUN_DIR/post/profile.csv and summary.json first
    python scripts/slope_windows.py RUN_DIR [--length 0.3] [--steepest 0.1]

For every post-processed time, from the surface profile of ``post/profile.csv``
(highest attached sand particle per 2 l0 bin, 3-bin running mean, as
``mps postprocess`` makes it) and the displacement at A of ``post/summary.json``:

* ``fixed``: the least-squares slope over 0 to ``--length`` m behind boundary A
  where it stood at t = 0 (``mps postprocess``'s own figure, the case's
  ``slope_window``);
* ``displaced``: the same window behind the surface point that started at A,
  i.e. A moved on by its displacement at that time;
* ``steepest``: the steepest least-squares slope over ``--steepest`` m of the
  profile between the displaced A and the far end of the fixed window
  (windows starting at every bin), and where it starts; the front of the
  deposit beyond the displaced A is left out.

Angles in degrees, positive when the surface falls in the flow direction. The
docs/validation/hamada1998-liquefied.md quotes the hamada1998_liquefied figures ( "hamada1998_liquefied
against the experiment's final state").
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np

from mps_cli.postprocess.surface import slope_angle


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--length", type=float, default=0.3, help="m, length of the fixed and displaced windows (0.3)")
    ap.add_argument("--steepest", type=float, default=0.1, help="m, length of the steepest-window search (0.1)")
    a = ap.parse_args(argv)
    post = a.run_dir / "post"
    try:
        summary = json.loads((post / "summary.json").read_text())
        rows = list(csv.DictReader((post / "profile.csv").open()))
    except FileNotFoundError as e:
        print(f"error: {e.filename}: not found (run `mps postprocess {a.run_dir}` first)", file=sys.stderr)
        return 2
    lat = summary.get("lateral")
    if not lat:
        print(f"error: {post / 'summary.json'}: no lateral-spreading metrics (the case has no [postprocess])", file=sys.stderr)
        return 2
    x_a, direction = lat["config"]["boundary_a_m"], lat["config"]["flow_direction"]
    x = np.array([float(r["x_m"]) for r in rows])
    print(f"{'t (s)':>6} {'disp. A (m)':>11} {'fixed (deg)':>11} {'displaced (deg)':>15} {'steepest (deg)':>14}  steepest starts at x (m)")
    for m in lat["metrics"]:
        col = f"elevation_m_t={m['time']}"
        if col not in rows[0]:
            continue
        h = np.array([float(r[col]) if r[col] else np.nan for r in rows])
        ok = ~np.isnan(h)
        xs, hs = x[ok], h[ok]
        fixed = slope_angle(xs, hs, x_a, (0.0, a.length), direction)
        x_moved = x_a + direction * m["disp_a"]
        displaced = slope_angle(xs, hs, x_moved, (0.0, a.length), direction)
        best, at = -np.inf, float("nan")
        lo = -direction * x_moved
        hi = -direction * (x_a - direction * (a.length - a.steepest))
        for x0 in xs[(-direction * xs >= lo - 1e-9) & (-direction * xs <= hi + 1e-9)]:  # behind the displaced A
            s = slope_angle(xs, hs, x0, (0.0, a.steepest), direction)
            if np.isfinite(s) and s > best:
                best, at = s, x0
        print(f"{m['time']:6.2f} {m['disp_a']:11.3f} {fixed:11.1f} {displaced:15.1f} {best:14.1f}  {at:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
