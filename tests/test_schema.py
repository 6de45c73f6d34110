"""`mps schema`: the case format as JSON Schema, generated from the parser's key tables (mps_cli/schema.py). Every
shipped case validates against it; a misspelt key, a string where a number belongs, a value out of range and a key
of another sand model are refused, as the parser refuses them."""

from __future__ import annotations

import json
import tomllib

import jsonschema
import pytest
from click.testing import CliRunner

from mps_cli.cli import main
from mps_cli.schema import json_schema

from .helpers import CASES

SHIPPED = sorted(CASES.glob("*.toml"))


@pytest.fixture(scope="module")
def validator():
    s = json_schema()
    jsonschema.Draft202012Validator.check_schema(s)  # a well-formed schema document
    return jsonschema.Draft202012Validator(s)


def _load(name):
    with open(CASES / name, "rb") as fh:
        return tomllib.load(fh)


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_every_shipped_case_is_valid(path, validator):
    with open(path, "rb") as fh:
        raw = tomllib.load(fh)
    errors = [f"{list(e.path)}: {e.message}" for e in validator.iter_errors(raw)]
    assert not errors, errors


@pytest.mark.parametrize("edit, where", [
    (lambda r: r["time"].__setitem__("ste", 1e-3), "ste"),  # a misspelt key
    (lambda r: r["particles"].__setitem__("spacing", "0.01"), "spacing"),  # a string where a number belongs
    (lambda r: r["particles"].__setitem__("spacing", -0.01), "spacing"),  # out of range (> 0)
    (lambda r: r["solver"].__setitem__("linear_solver", "gmres"), "linear_solver"),  # not one of the choices
    (lambda r: r["materials"]["sand"].__setitem__("rheology", {"model": "bingham", "friction_angle": 30.0}),
     "rheology"),  # a key of another model
])
def test_refused(edit, where, validator):
    raw = _load("hamada1998.toml")
    edit(raw)
    errors = list(validator.iter_errors(raw))
    assert errors
    assert any(where in "/".join(map(str, e.path)) + e.message for e in errors), [e.message for e in errors]


def test_every_key_of_the_parser_is_in_the_schema():
    from mps_cli import case as c

    s = json_schema()["properties"]
    for table, keys in c.SCHEMA.items():
        assert set(s[table]["properties"]) == set(keys), table
    rheo = s["materials"]["additionalProperties"]["properties"]["rheology"]["properties"]
    assert set(rheo) == set(c.RHEOLOGY_KEYS)


def test_command_writes_and_validates(tmp_path):
    out = tmp_path / "case.schema.json"
    r = CliRunner().invoke(main, ["schema", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert json.loads(out.read_text())["title"] == "mps-cli case file"
    r = CliRunner().invoke(main, ["schema", "--validate", str(CASES / "dambreak.toml")])
    assert r.exit_code == 0, r.output
    bad = tmp_path / "bad.toml"
    bad.write_text((CASES / "dambreak.toml").read_text().replace("[time]", "[time]\nstepp = 1.0", 1))
    r = CliRunner().invoke(main, ["schema", "--validate", str(bad)])
    assert r.exit_code == 1 and "stepp" in r.output
