"""The manual and the README.

* `mkdocs build --strict` succeeds: every link, anchor and image inside docs/ resolves and every page is in the nav
  (mkdocs.yml sets `validation:` so that unrecognised links and anchors warn, and --strict makes warnings errors).
* README.md, which mkdocs does not see: every relative link and image points to an existing file, and every
  `#anchor` into a Markdown page is one of that page's headings (slugified as MkDocs' toc extension does).
* README.md is at most 300 lines, and its set-up commands are the ones `.ci/run` runs.
"""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
import unicodedata
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"

INSTALL_AND_RUN = "pip install -e . && mps run cases/hamada1998.toml"
INSTALL_AND_TEST = 'pip install -e ".[test]" && python -m pytest -q'

_FENCE = re.compile(r"^\s*(```|~~~)")
_HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")
# [text](target) and ![alt](target); the target ends at the first space (an optional "title" may follow)
_LINK = re.compile(r"!?\[(?:[^\]\[]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_HTML_SRC = re.compile(r"""<(?:img|a)\b[^>]*?\b(?:src|href)\s*=\s*["']([^"']+)["']""", re.IGNORECASE)


def _prose_lines(text: str) -> list[str]:
    """The lines of a Markdown text outside fenced code blocks."""
    out, fenced = [], False
    for line in text.splitlines():
        if _FENCE.match(line):
            fenced = not fenced
            continue
        if not fenced:
            out.append(line)
    return out


def _strip_code_spans(line: str) -> str:
    return re.sub(r"(`+).*?\1", "", line)


def slugify(heading: str) -> str:
    """Python-Markdown's toc slugify (markdown.extensions.toc.slugify, separator '-'), after the heading's inline
    markup is rendered to text: NFKD to ASCII, drop everything but word characters, spaces and hyphens, lowercase,
    runs of spaces and hyphens to one '-'."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # links and images: their text
    text = re.sub(r"<[^>]+>", "", text)  # inline HTML tags
    text = text.replace("`", "")  # code spans keep their text
    text = re.sub(r"(\*\*|__|\*|_)(\S.*?\S|\S)\1", r"\2", text)  # emphasis
    text = unicodedata.normalize("NFKD", text).encode("ascii", "ignore").decode("ascii")
    text = re.sub(r"[^\w\s-]", "", text).strip().lower()
    return re.sub(r"[-\s]+", "-", text)


def anchors(page: Path) -> set[str]:
    """The ids MkDocs gives the headings of a page (duplicates get _1, _2, ... as in the toc extension)."""
    seen: dict[str, int] = {}
    ids = set()
    for line in _prose_lines(page.read_text(encoding="utf-8")):
        m = _HEADING.match(line)
        if not m:
            continue
        slug = slugify(m.group(2))
        if slug in seen:
            seen[slug] += 1
            slug = f"{slug}_{seen[slug]}"
        else:
            seen[slug] = 0
        ids.add(slug)
    return ids


def links(page: Path) -> list[tuple[int, str]]:
    """(line number, target) of every Markdown or HTML link and image of a page, code excluded."""
    out = []
    fenced = False
    for n, line in enumerate(page.read_text(encoding="utf-8").splitlines(), 1):
        if _FENCE.match(line):
            fenced = not fenced
            continue
        if fenced:
            continue
        prose = _strip_code_spans(line)
        out += [(n, t) for t in _LINK.findall(prose) + _HTML_SRC.findall(prose)]
    return out


def _is_external(target: str) -> bool:
    return bool(re.match(r"^[a-zA-Z][a-zA-Z0-9+.-]*:", target))  # http:, https:, mailto:, ...


def test_slugify_matches_the_toc_extension():
    assert slugify("Stop and resume") == "stop-and-resume"
    assert slugify("The paper's standard scheme is noisy") == "the-papers-standard-scheme-is-noisy"
    assert slugify("What changes the 1.0 s figure") == "what-changes-the-10-s-figure"
    assert slugify("Bottom pressures are 1-3% high") == "bottom-pressures-are-1-3-high"
    assert slugify("mps run --resume") == "mps-run-resume"
    assert slugify("`particles.h5`") == "particlesh5"
    if importlib.util.find_spec("markdown") is not None:  # the real thing, where it is installed (with mkdocs)
        from markdown.extensions.toc import slugify as toc_slugify

        for h in ("Stop and resume", "The paper's standard scheme is noisy", "What changes the 1.0 s figure",
                  "Bottom pressures are 1-3% high", "mps run --resume", "Liquefied sand does not stop below 1 mm/s"):
            assert slugify(h) == toc_slugify(h, "-"), h


@pytest.mark.skipif(importlib.util.find_spec("mkdocs") is None,
                    reason="mkdocs is not installed (it comes with the test extra: pip install -e \".[test]\")")
def test_mkdocs_build_strict(tmp_path):
    placeholder = DOCS / "case-reference.md"  # generated from the schema; stand in for it only if it is missing
    made = not placeholder.exists()
    if made:
        placeholder.write_text("# Case reference\n\nGenerated from the case schema (placeholder).\n", encoding="utf-8")
    try:
        res = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
                             cwd=ROOT, capture_output=True, text=True, timeout=120)
    finally:
        if made:
            placeholder.unlink()
    assert res.returncode == 0, res.stdout + res.stderr
    assert (tmp_path / "site" / "index.html").exists()


def test_readme_links_and_images_resolve():
    problems = []
    found = links(README)
    assert len(found) > 10  # the parser sees the README's links at all
    for n, target in found:
        if _is_external(target):
            continue
        path, _, anchor = target.partition("#")
        dest = (README.parent / path).resolve() if path else README
        if not dest.exists():
            problems.append(f"README.md:{n}: {target}: no such file")
            continue
        if anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            problems.append(f"README.md:{n}: {target}: no heading '#{anchor}' in {dest.relative_to(ROOT)}")
    assert not problems, "\n".join(problems)


def test_readme_images_live_under_docs():
    images = [t for n, t in links(README) if not _is_external(t) and re.search(r"\.(png|gif|jpe?g|svg)$", t, re.I)]
    assert images, "the README opens with a figure"
    assert all((README.parent / t).resolve().is_relative_to(DOCS) for t in images), images


def test_readme_is_at_most_300_lines():
    n = len(README.read_text(encoding="utf-8").splitlines())
    assert n <= 300, f"README.md has {n} lines; the detail belongs in docs/"


def test_readme_setup_commands_are_the_ones_ci_runs():
    lines = [line.strip() for line in README.read_text(encoding="utf-8").splitlines()]
    assert any(line.startswith(INSTALL_AND_RUN) for line in lines), INSTALL_AND_RUN
    assert any(line.startswith(INSTALL_AND_TEST) for line in lines), INSTALL_AND_TEST
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    # .ci/run: a fresh venv, the project with its test extra, then the README's test command
    assert any(re.search(r'pip install\b.*-e "\.\[test\]"', line) for line in ci), ".ci/run no longer installs .[test]"
    assert "python -m pytest -q" in [line.strip() for line in ci], ".ci/run no longer runs python -m pytest -q"


def test_every_image_in_the_docs_is_made_by_make_figures():
    """No figure in the docs without the command that made it: every image README.md and docs/ show is one that
    scripts/make_figures.sh lists (and regenerates), and every one it lists is in docs/figures/."""
    listed = set(re.findall(r"^# FIGURE (\S+)$", (ROOT / "scripts" / "make_figures.sh").read_text(), re.M))
    pages = [ROOT / "README.md", *sorted(DOCS.rglob("*.md"))]
    shown = {m for p in pages for m in re.findall(r"figures/([A-Za-z0-9_.\-]+\.(?:png|gif))", p.read_text())}
    assert shown and shown <= listed, sorted(shown - listed)
    assert all((DOCS / "figures" / f).is_file() for f in listed), sorted(listed)
