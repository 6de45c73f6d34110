"""scripts/bench.py keeps working (a smoke run, not a timing test: the figures live in docs/performance.md)."""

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


def test_bench_liquefied_reports_the_implicit_viscous_path():
    """--liquefied: one set-up per viscous tolerance, the first its own reference (difference 0)."""
    out = subprocess.run([sys.executable, str(BENCH), "--liquefied", "1e-10", "1e-6", "--steps", "2", "--warmup", "1",
                          "--json"],
                         check=True, capture_output=True, text=True, timeout=600)
    ref, loose = json.loads(out.stdout)
    assert ref["viscous_tolerance"] == 1e-10 and loose["viscous_tolerance"] == 1e-6
    assert ref["velocity_difference_m_s"] == 0.0 and loose["velocity_difference_m_s"] < 1e-3
    assert ref["viscous_iterations_mean"] >= loose["viscous_iterations_mean"] > 0
    assert "explicit" in ref["ms_per_phase"] and ref["ms_per_step"] > 0 and ref["direct_fallbacks"] == 0
    # the velocity components solved together are those solved one by one, bit for bit (linsolve.solve_columns)
    assert ref["viscous_columns_bitwise_equal"] and ref["viscous_solve_ms_together"] > 0


def test_bench_case_scaling_reports_each_spacing():
    """--case-scaling: one set-up per case and spacing, with the time per step and its phases."""
    out = subprocess.run([sys.executable, str(BENCH), "--case-scaling", "hamada1998", "--case-spacings", "0.04", "0.02",
                          "--steps", "2", "--warmup", "1", "--json"], check=True, capture_output=True, text=True,
                         timeout=600)
    res = json.loads(out.stdout)
    assert [r["spacing"] for r in res] == [0.04, 0.02]
    assert res[1]["particles"] > 3 * res[0]["particles"]
    for r in res:
        assert r["case"] == "scaling hamada1998" and r["steps"] == 2 and r["ms_per_step"] > 0
        assert r["dt"] == 1e-3 * r["spacing"] / 0.01 and r["solver_iterations_mean"] > 0
        assert set(r["ms_per_phase"]) >= {"neighbours", "explicit", "assembly", "solve", "correction"}
