"""The validation pages' numbers from the records of `mps validate` runs, so a page cannot disagree with a run.

A record is the ``result.json`` one benchmark wrote, kept in ``docs/figures/validate/NAME_TIER.json`` with the
machine paths taken out. A page quotes it between two markers, and the lines between them are generated::

    <!-- validate-record: spheric_test6 full -->
    (the record's date, wall time and checks passed, and its table of checks)
    <!-- /validate-record -->

    python -m mps_cli.validation.records --record OUT_DIR   # keep every result.json under OUT_DIR, rewrite the pages
    python -m mps_cli.validation.records --pages            # rewrite the pages' marked blocks from the records
    python -m mps_cli.validation.records --check            # exit 1 if a page is out of date or a record is missing

A quick-tier run of every benchmark (``--record`` of an ``mps validate --all --tier quick`` folder) also becomes
docs/figures/validate_quick.json, the record the benchmark table (page.py) reads.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

from .registry import ROOT, TABLE_HEAD, Result

RECORDS = ROOT / "docs" / "figures" / "validate"
PAGES = ROOT / "docs" / "validation"
QUICK = ROOT / "docs" / "figures" / "validate_quick.json"
BLOCK = re.compile(r"(<!-- validate-record: (?P<name>\w+) (?P<tier>quick|full) -->\n)(?P<body>.*?)"
                   r"(<!-- /validate-record -->)", re.S)


def record_path(name: str, tier: str, records: Path = RECORDS) -> Path:
    return records / f"{name}_{tier}.json"


def _portable(d: dict) -> dict:
    """A result.json without the machine's paths: the output folder and figures by their names only."""
    d = dict(d)
    d["out"] = Path(d.get("out") or "").name
    d["figures"] = [Path(f).name for f in d.get("figures", [])]
    return d


def record(out_dir: Path, records: Path = RECORDS, quick: Path = QUICK) -> list[Path]:
    """Keep every ``*/result.json`` under `out_dir` (an ``mps validate --out`` folder) as a record; an
    ``--all --tier quick`` summary.json also becomes `quick`. Returns the records written."""
    out_dir = Path(out_dir)
    records.mkdir(parents=True, exist_ok=True)
    written = []
    for rj in sorted(out_dir.glob("*/result.json")):
        d = _portable(json.loads(rj.read_text()))
        p = record_path(d["name"], d["tier"], records)
        p.write_text(json.dumps(d, indent=2) + "\n")
        written.append(p)
    summary = out_dir / "summary.json"
    if summary.is_file():
        s = json.loads(summary.read_text())
        from .registry import benchmarks

        if s.get("tier") == "quick" and {r["name"] for r in s.get("results", [])} >= set(benchmarks()):
            s["results"] = [_portable(r) for r in s["results"]]
            quick.write_text(json.dumps(s, indent=2) + "\n")
            written.append(quick)
    return written


def block(name: str, tier: str, records: Path = RECORDS) -> str:
    """The generated lines of one marked block: a line on the run, then its table of checks."""
    p = record_path(name, tier, records)
    if not p.is_file():
        return f"(no record: run `mps validate {name} --tier {tier}` and keep it with " \
               "`python -m mps_cli.validation.records --record OUT_DIR`)\n"
    raw = json.loads(p.read_text())
    res = Result.from_json(raw)
    commit = f", commit {raw['commit'][:7]}" if raw.get("commit") else ""
    n_ok = sum(c.passed for c in res.checks)
    verdict = "passed" if res.passed else "**failed**"
    head = (f"`mps validate {name} --tier {tier}`, {res.started[:10] or 'undated'}{commit}, "
            f"{res.wall_seconds / 60:.1f} min on the 2-core machine: {verdict}, {n_ok} of {len(res.checks)} "
            f"checks within their tolerance (record: `docs/figures/validate/{p.name}`).\n")
    return head + "\n" + TABLE_HEAD + "\n" + "\n".join(res.rows()) + "\n"


def render_page(text: str, records: Path = RECORDS) -> str:
    return BLOCK.sub(lambda m: m.group(1) + "\n" + block(m["name"], m["tier"], records) + "\n" + m.group(5), text)


def pages(root: Path = PAGES) -> list[Path]:
    return sorted(p for p in Path(root).glob("*.md") if BLOCK.search(p.read_text()))


def stale(root: Path = PAGES, records: Path = RECORDS) -> list[str]:
    """What is out of date: a page whose blocks differ from its records, or a block with no record."""
    bad = []
    for p in pages(root):
        text = p.read_text()
        if render_page(text, records) != text:
            bad.append(f"{p}: out of date; regenerate with: python -m mps_cli.validation.records --pages")
        for m in BLOCK.finditer(text):
            if not record_path(m["name"], m["tier"], records).is_file():
                bad.append(f"{p}: no record {record_path(m['name'], m['tier'], records).name}")
    return bad


def rewrite(root: Path = PAGES, records: Path = RECORDS) -> list[Path]:
    changed = []
    for p in pages(root):
        text = p.read_text()
        new = render_page(text, records)
        if new != text:
            p.write_text(new)
            changed.append(p)
    return changed


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--record"] and len(argv) == 2:
        for p in record(Path(argv[1])):
            print(f"kept {p.relative_to(ROOT)}")
        argv = ["--pages"]
    if argv == ["--pages"]:
        for p in rewrite():
            print(f"rewrote {p.relative_to(ROOT)}")
        from . import page

        (PAGES / "benchmarks.md").write_text(page.render())
        return 0
    if argv == ["--check"]:
        bad = stale()
        for b in bad:
            print(b, file=sys.stderr)
        return 1 if bad else 0
    print("usage: python -m mps_cli.validation.records --record OUT_DIR | --pages | --check", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
