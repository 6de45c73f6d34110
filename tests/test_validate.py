"""`mps validate`: every registered benchmark's quick tier passes (the tolerances live in the benchmark modules,
mps_cli/validation/), and the registry and the command behave: --list, a bad name, a failing tolerance."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from mps_cli.cli import main
from mps_cli.validation import TIERS, benchmarks, run_benchmark

NAMES = list(benchmarks())


@pytest.mark.parametrize("name", NAMES)
def test_quick_tier(name, tmp_path):
    """The quick tier of each benchmark, as CI runs it: every check within its tolerance."""
    res = run_benchmark(name, "quick", tmp_path / name, catch=False)
    for row in res.rows():
        print(row)
    assert res.checks, "a benchmark with no checks checks nothing"
    assert res.passed, "\n".join(res.rows())
    rec = json.loads((tmp_path / name / "result.json").read_text())
    assert rec["passed"] is True and rec["tier"] == "quick"
    assert res.figures, "each benchmark writes its figure"


def test_registry_metadata():
    for b in benchmarks().values():
        assert b.checks and b.source and b.tolerance, b.name
        assert all(b.minutes[t] > 0 for t in TIERS), b.name


def test_list_names_every_benchmark():
    r = CliRunner().invoke(main, ["validate", "--list"])
    assert r.exit_code == 0, r.output
    for n in NAMES:
        assert f"| {n} |" in r.output


def test_unknown_benchmark_is_one_line_error():
    r = CliRunner().invoke(main, ["validate", "no_such_benchmark"])
    assert r.exit_code == 2
    assert "unknown benchmark 'no_such_benchmark'" in r.output and "Traceback" not in r.output


def test_broken_tolerance_fails_with_its_row(tmp_path, monkeypatch):
    """A deliberately impossible tolerance makes `mps validate` exit non-zero and print the failing row."""
    from mps_cli.validation import hydrostatic

    monkeypatch.setattr(hydrostatic, "PRESSURE_REL", 1e-9)
    r = CliRunner().invoke(main, ["validate", "hydrostatic", "--out", str(tmp_path), "-q"])
    assert r.exit_code == 1, r.output
    failing = [line for line in r.output.splitlines() if "FAIL" in line and "bottom pressure" in line]
    assert failing, r.output
    assert "0 of 1 passed" in r.output
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["passed"] is False


def test_a_benchmark_that_raises_is_a_failed_row(tmp_path, monkeypatch):
    from mps_cli.validation import registry

    def broken(tier, out):
        raise RuntimeError("the run blew up at step 12")

    b = registry.get("dambreak")
    monkeypatch.setitem(registry._REGISTRY, "dambreak", registry.Benchmark(**{**b.__dict__, "run": broken}))
    r = CliRunner().invoke(main, ["validate", "dambreak", "--out", str(tmp_path), "-q"])
    assert r.exit_code == 1
    assert "did not finish" in r.output and "the run blew up at step 12" in r.output


def test_benchmarks_page_is_up_to_date():
    """docs/validation/benchmarks.md is generated from the registry (python -m mps_cli.validation.page)."""
    from mps_cli.validation import page

    from .helpers import ROOT

    assert page.main(["--check", str(ROOT / "docs" / "validation" / "benchmarks.md")]) == 0, (
        "regenerate: python -m mps_cli.validation.page > docs/validation/benchmarks.md")
