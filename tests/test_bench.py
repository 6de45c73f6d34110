"""scripts/bench.py keeps working (a smoke run, not a timing test: the figures live in the README)."""

import json
import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parent.parent / "scripts" / "bench.py"


def test_bench_runs_and_reports_every_figure():
    out = subprocess.run([sys.executable, str(BENCH), "--sizes", "2k", "--steps", "3", "--json"],
                         check=True, capture_output=True, text=True, timeout=600)
    (res,) = json.loads(out.stdout)
    assert 1500 < res["particles"] < 2500 and res["steps"] == 3
    assert set(res["ms_per_phase"]) >= {"neighbours", "explicit", "assembly", "solve", "correction"}
    assert res["ms_per_step"] > 0 and res["solver_iterations_mean"] > 0
    assert res["peak_rss_mb"] >= res["baseline_rss_mb"] > 0
    assert set(res["output_ms_per_snapshot"]) == {"hdf5", "vtu"}
    assert res["warmup_seconds"] > 0 and res["warmup_cpu_seconds"] > 0
