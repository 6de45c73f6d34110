"""docs/case-reference.md is generated from the case format in mps_cli/case/keys.py and must match it."""

from __future__ import annotations

from mps_cli import case as c
from mps_cli import casedoc

from .helpers import ROOT

PAGE = ROOT / "docs" / "case-reference.md"


def test_generated_page_is_up_to_date():
    assert PAGE.read_text() == casedoc.render(), "regenerate: python -m mps_cli.casedoc > docs/case-reference.md"
    assert casedoc.main(["--check", str(PAGE)]) == 0


def test_every_schema_key_is_on_the_page_with_a_description():
    text = PAGE.read_text()
    tables = [k for _, _, k, _ in casedoc.TABLES]
    for keys in tables:
        for name, key in keys.items():
            assert f"| `{name}` |" in text
            assert key.doc, f"{name}: the schema key has no description"
    # every table of the schema is on the page
    covered = {id(k) for k in tables}
    for keys in [*c.SCHEMA.values(), c.MATERIAL_KEYS, c.RHEOLOGY_KEYS, c.BLOCK_KEYS, c.POSTPROCESS_KEYS,
                 c.BODY_KEYS, c.REFERENCE_KEYS, c.EXPERIMENT_KEYS, c.PAPER_MPS_KEYS]:
        assert id(keys) in covered


def test_check_fails_on_a_stale_page(tmp_path):
    stale = tmp_path / "case-reference.md"
    stale.write_text(casedoc.render().replace("| `spacing` |", "| `spacng` |"))
    assert casedoc.main(["--check", str(stale)]) == 1


def test_documented_defaults_of_the_postprocess_windows_match_the_code():
    from mps_cli.postprocess import surface as sf

    keys = c.POSTPROCESS_KEYS
    assert keys["slope_window"].default_doc == f"[{sf.SLOPE_WINDOW[0]}, {sf.SLOPE_WINDOW[1]}]"
    assert keys["plateau_window"].default_doc.startswith(f"[{sf.PLATEAU_START}, extent - {sf.PLATEAU_END_MARGIN}]")
    assert keys["rest_window"].default_doc == f"{c.DEFAULT_REST_WINDOW}"
    assert keys["a_window"].default_doc == f"[{sf.A_WINDOW[0]}, {sf.A_WINDOW[1]}]"
    assert keys["profile_bin"].default_doc == f"{sf.PROFILE_BIN}"
