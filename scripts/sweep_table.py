"""Print a sweep summary (SWEEP_DIR/summary/compare.csv) as a Markdown table, as in the docs (docs/sweeps.md).

    python scripts/sweep_table.py SWEEP_DIR/summary/compare.csv [--param KEY ...] [--speed]

One row per run: the swept values (one column per --param, repeatable), displacement at boundary A and
plateau displacement (m) and slope behind A (deg) at each summary time, with --speed the fastest particle of
the case's [postprocess] material in the last snapshot and the 99th percentile of its particles' speeds (mm/s), and the same of
its particles' mean velocity over the last [postprocess] rest_window (default 1 s; the particle noise averages out),
status and wall time (s).
"""

from __future__ import annotations

import argparse
import csv
import re
import sys


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("csv_file")
    ap.add_argument("--param", action="append", default=None,
                    help="a swept key (a column of the CSV), repeatable (default materials.sand.kinematic_viscosity)")
    ap.add_argument("--speed", action="store_true", help="add the final max speed of the [postprocess] material")
    a = ap.parse_args(argv)
    try:
        with open(a.csv_file, newline="") as fh:
            rows = list(csv.DictReader(fh))
    except OSError as exc:
        print(f"error: {a.csv_file}: {exc.strerror}", file=sys.stderr)
        return 2
    params = a.param or ["materials.sand.kinematic_viscosity"]
    for p in params:
        if not rows or p not in rows[0]:
            print(f"error: {a.csv_file}: no column {p!r}", file=sys.stderr)
            return 2
    times = sorted({m.group(1) for k in rows[0] for m in [re.fullmatch(r"disp_a_m_t=(.+)", k)] if m}, key=float)
    cols = [("disp_a_m", "disp. A (m)"), ("plateau_m", "plateau (m)"), ("slope_deg", "slope (deg)")]
    head = ([p.split(".")[-1] for p in params] + [f"{lab} {t} s" for q, lab in cols for t in times]
            + (["max / 99th-percentile speed at the end (mm/s)",
                "max / 99th-percentile mean velocity over the last rest_window at the end (mm/s)"] if a.speed else [])
            + ["status", "wall (s)"])
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    def key(r):
        return tuple(float(r[p]) if r[p] else float("inf") for p in params)

    for r in sorted(rows, key=key):
        vals = []
        for q, _ in cols:
            for t in times:
                v = r.get(f"{q}_t={t}", "")
                vals.append("-" if v == "" else (f"{float(v):.3f}" if q.endswith("_m") else f"{float(v):.1f}"))
        if a.speed:
            v, v99 = r.get("max_material_speed_m_s_end") or "", r.get("p99_material_speed_m_s_end") or ""
            vals.append((f"{1e3 * float(v):.1f}" if v else "-") + " / " + (f"{1e3 * float(v99):.1f}" if v99 else "-"))
            v, v99 = r.get("max_material_rate_m_s_end") or "", r.get("p99_material_rate_m_s_end") or ""
            vals.append((f"{1e3 * float(v):.2f}" if v else "-") + " / " + (f"{1e3 * float(v99):.2f}" if v99 else "-"))
        wall = r.get("wall_seconds") or ""
        print("| " + " | ".join([*(r[p] for p in params), *vals, r.get("status", ""),
                                 f"{float(wall):.0f}" if wall else "-"]) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
