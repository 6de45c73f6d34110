"""`mps validate`: run benchmarks (one after the other in this process, or `jobs` at a time in child processes),
print one table row per check as each finishes, end with the summary table, and write ``summary.json`` and
``summary.md`` into the output folder."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from .common import OPTIONS
from .registry import TABLE_HEAD, Result, benchmarks, run_benchmark


def list_table(tier: str | None = None) -> str:
    """The registry as a Markdown table: name, what it checks, source, tolerance, minutes per tier."""
    lines = ["| benchmark | checks | published source | tolerance | quick (min) | full (min) |",
             "|---|---|---|---|---|---|"]
    for b in benchmarks().values():
        lines.append(f"| {b.name} | {b.checks} | {b.source} | {b.tolerance} | {b.minutes['quick']:g} | "
                     f"{b.minutes['full']:g} |")
    return "\n".join(lines)


def _child(name: str, tier: str, out: Path, threads: int, reuse: bool) -> Result:
    env = dict(os.environ, NUMBA_NUM_THREADS=str(threads))
    cmd = [sys.executable, "-m", "mps_cli.cli", "validate", name, "--tier", tier, "--out", str(out.parent),
           "--child"] + (["--reuse"] if reuse else [])
    r = subprocess.run(cmd, env=env, capture_output=True, text=True)
    rec = out / "result.json"
    if rec.is_file():
        try:
            return Result.from_json(json.loads(rec.read_text()))
        except (ValueError, TypeError):
            pass
    tail = (r.stderr or r.stdout).strip().splitlines()
    return Result(name, tier, error=f"child exited {r.returncode}: {tail[-1] if tail else ''}", out=str(out))


def validate(names: list[str], tier: str, out: Path, jobs: int = 1, reuse: bool = False, progress: bool = True,
             echo=print, summary: bool = True) -> list[Result]:
    """Run `names` at `tier` under `out` (one folder per benchmark); returns their results in `names` order."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    OPTIONS.reuse, OPTIONS.quiet = reuse, not progress
    reg = benchmarks()
    t0 = time.perf_counter()
    results: dict[str, Result] = {}
    echo(f"mps validate: {len(names)} benchmark(s), tier {tier}, about "
         f"{sum(reg[n].minutes[tier] for n in names):.0f} min on 2 cores; output in {out}")
    echo(TABLE_HEAD)

    def done(res: Result):
        results[res.name] = res
        for row in res.rows():
            echo(row)

    if jobs <= 1 or len(names) == 1:
        for n in names:
            done(run_benchmark(n, tier, out / n))
    else:
        threads = max(1, (os.cpu_count() or 1) // jobs)
        with ThreadPoolExecutor(max_workers=jobs) as pool:  # each job is a child process
            futs = [pool.submit(_child, n, tier, out / n, threads, reuse) for n in names]
            for f in futs:
                done(f.result())
    ordered = [results[n] for n in names]
    wall = time.perf_counter() - t0
    write_summary(ordered, out, tier, wall)
    if summary:
        echo("")
        echo(summary_table(ordered, wall))
    return ordered


def summary_table(results: list[Result], wall: float) -> str:
    lines = ["| benchmark | checks passed | result | wall (s) |", "|---|---|---|---|"]
    for r in results:
        n_ok = sum(c.passed for c in r.checks)
        lines.append(f"| {r.name} | {n_ok} / {len(r.checks)} | {'pass' if r.passed else '**FAIL**'} | "
                     f"{r.wall_seconds:.0f} |")
    n_fail = sum(not r.passed for r in results)
    lines.append("")
    lines.append(f"{len(results) - n_fail} of {len(results)} passed" + (f", {n_fail} FAILED" if n_fail else "")
                 + f" in {wall:.0f} s")
    return "\n".join(lines)


def write_summary(results: list[Result], out: Path, tier: str, wall: float) -> None:
    (out / "summary.json").write_text(json.dumps(
        {"tier": tier, "date": time.strftime("%Y-%m-%d %H:%M:%S"), "wall_seconds": wall,
         "passed": all(r.passed for r in results), "results": [r.to_json() for r in results]},
        indent=2, default=float) + "\n")
    rows = [row for r in results for row in r.rows()]
    (out / "summary.md").write_text(TABLE_HEAD + "\n" + "\n".join(rows) + "\n\n" + summary_table(results, wall) + "\n")
