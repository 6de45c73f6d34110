"""Case parsing: defaults, round trip, and clear errors that name the key."""

import tomllib

import pytest
import tomli_w

from mps_cli.case import CaseError, apply_overrides, case_to_dict, load_case, load_raw, parse_case

from .helpers import CASES


def raw(name="dambreak"):
    return load_raw(CASES / f"{name}.toml")


@pytest.mark.parametrize("name", ["dambreak", "hydrostatic"])
def test_cases_parse_and_round_trip(name):
    case = load_case(CASES / f"{name}.toml")
    d = case_to_dict(case)
    again = parse_case(tomllib.loads(tomli_w.dumps(d)), "resolved")
    assert again == case
    # every default is written out
    assert "relaxation" in d["solver"] and d["solver"]["relaxation"] is not None


def error_of(r):
    with pytest.raises(CaseError) as exc:
        parse_case(r, "case.toml")
    return str(exc.value)


def test_unknown_key_suggests_the_closest():
    r = raw()
    r.setdefault("solver", {})["restitusion"] = 0.2
    msg = error_of(r)
    assert "solver.restitusion" in msg and "did you mean 'restitution'" in msg


def test_wrong_type_names_key():
    r = raw()
    r["time"]["end_time"] = "long"
    assert "time.end_time" in error_of(r)


def test_negative_viscosity_is_rejected():
    r = raw()
    r["materials"]["water"]["kinematic_viscosity"] = -1.0
    assert "materials.water.kinematic_viscosity" in error_of(r)


def test_missing_required_key():
    r = raw()
    del r["particles"]["spacing"]
    assert "particles.spacing" in error_of(r)


def test_undefined_material():
    r = raw()
    r["fluid"][0]["material"] = "sand"
    assert "fluid[0].material" in error_of(r)


def test_gravity_must_match_dimension():
    r = raw()
    r["physics"]["gravity"] = [0.0, 0.0, -9.81]
    assert "physics.gravity" in error_of(r)


def test_too_few_wall_rows():
    r = raw()
    r["tank"]["wall_rows"] = 2
    msg = error_of(r)
    assert "tank.wall_rows" in msg and "at least 3" in msg


def test_bad_choice_lists_the_allowed():
    r = raw()
    r["solver"]["linear_solver"] = "gmres"
    msg = error_of(r)
    assert "solver.linear_solver" in msg and "amg" in msg


def test_overrides_by_dotted_path():
    r = apply_overrides(raw(), ["materials.water.kinematic_viscosity=3e-3", "solver.linear_solver=cg", "fluid[0].max=[0.1, 0.2]"])
    case = parse_case(r, "x")
    assert case.materials[0].kinematic_viscosity == 3e-3
    assert case.solver.linear_solver == "cg"
    assert case.blocks[0].max == (0.1, 0.2)


@pytest.mark.parametrize("name", ["dambreak", "hydrostatic", "hamada1998"])
def test_particle_count_estimate_matches_the_built_particles(name):
    """The memory check counts particles from the geometry alone; for lattice-aligned cases it is exact."""
    from mps_cli.info import estimate_particle_count
    from mps_cli.particles import build_particles

    case = load_case(CASES / f"{name}.toml")
    assert estimate_particle_count(case) == build_particles(case).n


def test_blocks_may_touch_but_not_overlap():
    r = raw()
    r["fluid"] = [{"material": "water", "min": [0.0, 0.0], "max": [0.146, 0.146]},
                  {"material": "water", "min": [0.0, 0.146], "max": [0.146, 0.292]}]
    assert len(parse_case(r, "x").blocks) == 2
    r["fluid"][1]["min"] = [0.0, 0.1]
    msg = error_of(r)
    assert "fluid[1]" in msg and "overlaps fluid[0]" in msg


def test_resolved_case_of_a_case_without_description_reads_back():
    """The resolved case.toml (what --resume reads) must parse again even when the case had no description."""
    import tomllib

    import tomli_w

    from mps_cli.case import case_to_dict, parse_case

    r = raw()
    r["case"].pop("description", None)
    case = parse_case(r, "x.toml")
    again = parse_case(tomllib.loads(tomli_w.dumps(case_to_dict(case))), "case.toml")
    assert again == case
