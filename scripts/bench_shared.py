#!/usr/bin/env python
"""Two `mps run`s sharing the machine: each one's wall time against its time alone.

    python scripts/bench_shared.py                          # cases/dambreak.toml, the issue's set-up
    python scripts/bench_shared.py --case cases/hamada1998.toml --end-time 0.5
    python scripts/bench_shared.py --env OMP_WAIT_POLICY=PASSIVE   # force a policy on every run

Three scenarios, each run with its default thread count (numba: the core count):

1. ``alone``: one run, nothing else (the reference time);
2. ``together``: two runs started at the same instant;
3. ``second after``: a second run started ``--delay`` seconds after the first
   (the first has chosen its wait policy on an idle machine).

It prints every run's wall time, its ratio to the time alone and the wait policy
each run chose (run.json "threads"). The targets of issue "Performance where the
science now waits": together, each run within 2.5 times its time alone; a run
that a second one joins no more than 10 times slower. The figures are in
docs/performance.md, "A shared machine".
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _start(case, end_time, out, env):
    cmd = [sys.executable, "-m", "mps_cli.cli", "run", str(case), "--out", str(out), "--quiet", "--overwrite"]
    if end_time is not None:
        cmd += ["--end-time", str(end_time)]
    return subprocess.Popen(cmd, env=env, cwd=ROOT), time.perf_counter()


def _finish(proc, t0, out):
    rc = proc.wait()
    wall = time.perf_counter() - t0
    if rc != 0:
        sys.exit(f"bench_shared: run in {out} failed with exit status {rc}")
    threads = json.loads((out / "run.json").read_text()).get("threads", {})
    return wall, threads


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--case", default=str(ROOT / "cases" / "dambreak.toml"))
    ap.add_argument("--end-time", type=float, default=None, help="override time.end_time (s)")
    ap.add_argument("--delay", type=float, default=5.0, help="start of the second run in scenario 3 (s)")
    ap.add_argument("--env", action="append", default=[], metavar="KEY=VALUE", help="set for every run")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = ap.parse_args(argv)
    env = dict(os.environ)
    for kv in args.env:
        k, _, v = kv.partition("=")
        env[k] = v
    rows = []
    with tempfile.TemporaryDirectory(prefix="mps-bench-shared-") as tmp:
        tmp = Path(tmp)
        # warm the numba cache, so that no scenario measures compilation
        p, t = _start(args.case, 0.002 if args.end_time is None else min(args.end_time, 0.002), tmp / "warm", env)
        _finish(p, t, tmp / "warm")

        p, t = _start(args.case, args.end_time, tmp / "alone", env)
        alone, th = _finish(p, t, tmp / "alone")
        rows.append(("alone", "run", alone, th))

        (p1, t1), (p2, t2) = _start(args.case, args.end_time, tmp / "a", env), _start(args.case, args.end_time, tmp / "b", env)
        for name, p, t in (("a", p1, t1), ("b", p2, t2)):
            wall, th = _finish(p, t, tmp / name)
            rows.append(("together", f"run {name}", wall, th))

        p1, t1 = _start(args.case, args.end_time, tmp / "first", env)
        time.sleep(args.delay)
        p2, t2 = _start(args.case, args.end_time, tmp / "second", env)
        for name, p, t in (("first", p1, t1), ("second", p2, t2)):
            wall, th = _finish(p, t, tmp / name)
            rows.append((f"second after {args.delay:g} s", f"{name}", wall, th))

    if args.json:
        print(json.dumps([{"scenario": s, "run": r, "wall_s": w, "ratio": w / alone, "threads": th}
                          for s, r, w, th in rows], indent=1))
        return
    print(f"{Path(args.case).name}" + (f" to {args.end_time:g} s" if args.end_time is not None else "")
          + f", {os.cpu_count()} cores")
    print(f"{'scenario':<20} {'run':<8} {'wall (s)':>9} {'x alone':>8}  wait policy (why)")
    for s, r, w, th in rows:
        print(f"{s:<20} {r:<8} {w:9.1f} {w / alone:8.2f}  {th.get('wait_policy')} ({th.get('why')}), "
              f"{th.get('numba')} threads")


if __name__ == "__main__":
    main()
