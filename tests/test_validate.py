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


def test_pages_agree_with_their_records():
    """Every `<!-- validate-record: NAME TIER -->` block of docs/validation/ is what its record renders, and every
    block has a record (python -m mps_cli.validation.records --pages regenerates them)."""
    from mps_cli.validation import records

    assert records.pages(), "no page quotes a record"
    assert records.stale() == [], "\n".join(records.stale())


def test_a_changed_record_makes_its_page_stale(tmp_path):
    """The check can fail: a record whose measured figure changes no longer matches the page rendered from it,
    and a block without a record is reported."""
    from mps_cli.validation import records

    out = tmp_path / "out" / "hydrostatic"
    out.mkdir(parents=True)
    rec = {"name": "hydrostatic", "tier": "quick", "started": "2026-12-24 00:00:00", "wall_seconds": 30.0,
           "out": str(out), "figures": [str(out / "hydrostatic.png")], "commit": "abcdef0",
           "checks": [{"quantity": "bottom pressure", "measured": 4400.0, "reference": 4414.5,
                       "tolerance": "within 3%", "passed": True, "unit": "Pa"}]}
    (out / "result.json").write_text(json.dumps(rec))
    rdir, pdir = tmp_path / "records", tmp_path / "pages"
    pdir.mkdir()
    written = records.record(tmp_path / "out", records=rdir, quick=tmp_path / "quick.json")
    kept = json.loads(written[0].read_text())
    assert kept["out"] == "hydrostatic" and kept["figures"] == ["hydrostatic.png"], "machine paths kept"
    page = pdir / "p.md"
    page.write_text("# P\n\n<!-- validate-record: hydrostatic quick -->\n<!-- /validate-record -->\n")
    assert records.stale(pdir, rdir), "an unrendered block passed"
    records.rewrite(pdir, rdir)
    assert records.stale(pdir, rdir) == []
    text = page.read_text()
    assert "| hydrostatic | bottom pressure | 4400 Pa | 4414 Pa | within 3% | pass |" in text, text
    assert "commit abcdef0" in text and "1 of 1 checks" in text
    rec["checks"][0]["measured"] = 4300.0
    (out / "result.json").write_text(json.dumps(rec))
    records.record(tmp_path / "out", records=rdir, quick=tmp_path / "quick.json")
    assert records.stale(pdir, rdir), "a changed record left its page passing"
    page.write_text(text + "\n<!-- validate-record: dambreak full -->\n<!-- /validate-record -->\n")
    assert any("no record dambreak_full.json" in s for s in records.stale(pdir, rdir))
