"""Print a sweep summary (SWEEP_DIR/summary/compare.csv) as a Markdown table, as in the README.

    python scripts/sweep_table.py SWEEP_DIR/summary/compare.csv [--param KEY]

One row per run: the swept value, displacement at boundary A and plateau displacement (m) and slope behind A
(deg) at each summary time, status and wall time (s).
"""

from __future__ import annotations

import argparse
import csv
import re
import sys


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("csv_file")
    ap.add_argument("--param", default="materials.sand.kinematic_viscosity", help="the swept key (a column of the CSV)")
    a = ap.parse_args(argv)
    try:
        with open(a.csv_file, newline="") as fh:
            rows = list(csv.DictReader(fh))
    except OSError as exc:
        print(f"error: {a.csv_file}: {exc.strerror}", file=sys.stderr)
        return 2
    if not rows or a.param not in rows[0]:
        print(f"error: {a.csv_file}: no column {a.param!r}", file=sys.stderr)
        return 2
    times = sorted({m.group(1) for k in rows[0] for m in [re.fullmatch(r"disp_a_m_t=(.+)", k)] if m}, key=float)
    cols = [("disp_a_m", "disp. A (m)"), ("plateau_m", "plateau (m)"), ("slope_deg", "slope (deg)")]
    head = [a.param.split(".")[-1]] + [f"{lab} {t} s" for q, lab in cols for t in times] + ["status", "wall (s)"]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for r in sorted(rows, key=lambda r: float(r[a.param]) if r[a.param] else float("inf")):
        vals = []
        for q, _ in cols:
            for t in times:
                v = r.get(f"{q}_t={t}", "")
                vals.append("-" if v == "" else (f"{float(v):.3f}" if q.endswith("_m") else f"{float(v):.1f}"))
        wall = r.get("wall_seconds") or ""
        print("| " + " | ".join([r[a.param], *vals, r.get("status", ""), f"{float(wall):.0f}" if wall else "-"]) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
