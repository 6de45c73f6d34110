#!/usr/bin/env python
"""Compare a hamada1998 run directory with the reference paper's figures (a thin wrapper of `mps postprocess`).

    mps run cases/hamada1998.toml && python scripts/hamada_check.py [runs/hamada1998]

Prints the postprocess table (displacement at A, plateau, slope behind A at
1.0, 1.5, 2.0 s beside the paper's MPS and the experiment; definitions in
mps_cli/postprocess/surface.py) without writing figures, then checks the
issue's acceptance bands: displacement at A within +-35% of the paper's at each
time, slope behind A 10-25 degrees at 1.0 s. Exit status 1 if a band is missed.
"""

import sys

from mps_cli.postprocess.report import postprocess_run
from mps_cli.postprocess.rundir import PostprocessError


def main(run_dir):
    try:
        s = postprocess_run(run_dir, out=f"{run_dir}/post", plots=False)
    except PostprocessError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    ok = True
    for m in s["lateral"]["metrics"]:
        if m["disp_a_paper"] is not None:
            lo, hi = 0.65 * m["disp_a_paper"], 1.35 * m["disp_a_paper"]
            inside = lo <= m["disp_a"] <= hi
            ok &= inside
            print(f"t = {m['time']:.2f} s: displacement at A {m['disp_a']:.3f} m, band [{lo:.3f}, {hi:.3f}]"
                  + ("" if inside else "  <- outside"))
        if abs(m["time"] - 1.0) < 1e-9:
            inside = 10.0 <= m["slope"] <= 25.0
            ok &= inside
            print(f"t = 1.00 s: slope behind A {m['slope']:.1f} deg, band [10, 25]" + ("" if inside else "  <- outside"))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "runs/hamada1998"))
