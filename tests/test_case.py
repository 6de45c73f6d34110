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


def test_overrides_reach_bodies_and_probes():
    case = load_case(CASES / "spheric_dambreak_3d.toml", ["probe[1].position=[1.0, 0.5, 0.1]", "body[0].motion='fixed'"])
    assert case.probes[1].position == (1.0, 0.5, 0.1)
    with pytest.raises(CaseError, match=r"probe\[99\].*probe 99 does not exist"):
        load_case(CASES / "spheric_dambreak_3d.toml", ["probe[99].radius=0.1"])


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


# --------------------------------------------------------------------------
# [postprocess] and [reference]: the same schema as every other table (issue: every table checked before any work)
# --------------------------------------------------------------------------
POSTPROCESS_BAD = {  # override on hamada1998 -> words the one-line error must hold
    "postprocess.times=-7": ("postprocess.times", "list of one or more numbers"),
    "postprocess.times=[1.0, -1.0]": ("postprocess.times", ">= 0"),
    "postprocess.times=[1.0, nan]": ("postprocess.times", "finite"),
    "postprocess.boundary_a=5.0": ("postprocess.boundary_a", "outside the tank", "0 .. 1.7"),
    "postprocess.flow_direction=0": ("postprocess.flow_direction", "+1 or -1"),
    "postprocess.flow_direction=true": ("postprocess.flow_direction", "+1 or -1"),
    'postprocess.material="gravel"': ("postprocess.material", "'gravel' is not defined", "sand, water"),
    "postprocess.material=nan": ("postprocess.material", "non-empty string"),
    "postprocess.upstream_end=0.1": ("postprocess.upstream_end", "not upstream of boundary_a", "above 0.3"),
    "postprocess.upstream_end=9.0": ("postprocess.upstream_end", "outside the tank"),
    "postprocess.slope_window=[0.0, 2.0]": ("postprocess.slope_window", "reaches past the upstream end", "1.4"),
    "postprocess.slope_window=[0.3, 0.1]": ("postprocess.slope_window", "0 <= d0 < d1"),
    "postprocess.plateau_window=[0.5]": ("postprocess.plateau_window", "list of 2 numbers"),
    "postprocess.rest_window=0": ("postprocess.rest_window", "> 0"),
    "postprocess.tims=[1.0]": ("postprocess.tims", "did you mean 'times'"),
    "postprocess=3": ("postprocess", "expected a table"),
    "reference.column_width={a = 1}": ("reference.column_width", "expected a number"),
    "reference.column_width=-0.1": ("reference.column_width", "> 0"),
    "reference.paper_mps.times=true": ("reference.paper_mps.times", "list of one or more numbers"),
    "reference.experiment.residual_slope_deg=[]": ("reference.experiment.residual_slope_deg", "expected a number"),
    "reference.experiment.residual_slope_deg=95": ("reference.experiment.residual_slope_deg", "(-90, 90)"),
    "reference.experiment.slope_lenght=0.3": ("reference.experiment.slope_lenght", "did you mean 'slope_length'"),
    "reference.paper_mps.displacement_at_boundary_a=[0.1, 0.2]": ("reference.paper_mps.displacement_at_boundary_a",
                                                                   "list of 3 numbers"),
    'reference.paper_mps.slope_deg_at_1s="15"': ("reference.paper_mps.slope_deg_at_1s", "expected a number"),
    "reference.paper_mps.slope_at_1s=15": ("reference.paper_mps.slope_at_1s", "unknown key", "slope_deg_at_<T>s"),
    "reference.paper_mps=[1]": ("reference.paper_mps", "expected a table"),
    "reference.experimnt.slope_length=0.3": ("reference.experimnt", "did you mean 'experiment'"),
}


@pytest.mark.parametrize("override", sorted(POSTPROCESS_BAD))
def test_postprocess_and_reference_tables_are_checked(override):
    with pytest.raises(CaseError) as exc:
        load_case(CASES / "hamada1998.toml", [override])
    msg = str(exc.value)
    assert msg.startswith(f"{CASES / 'hamada1998.toml'}: ") and "\n" not in msg
    for needle in POSTPROCESS_BAD[override]:
        assert needle in msg, msg


def test_lateral_keys_need_boundary_a_and_boundary_a_needs_a_material():
    r = raw("hamada1998")
    del r["postprocess"]["boundary_a"]
    assert "postprocess.upstream_end" in error_of(r) and "only used with postprocess.boundary_a" in error_of(r)
    r = raw("hamada1998")
    del r["postprocess"]["material"]
    assert "postprocess.boundary_a" in error_of(r) and "needs postprocess.material" in error_of(r)


def test_times_past_the_end_are_a_warning_that_names_them():
    case = load_case(CASES / "hamada1998_liquefied.toml", ["time.end_time=2.0"])
    assert len(case.warnings) == 1
    assert "postprocess.times" in case.warnings[0] and "4, 10 s" in case.warnings[0]
    assert load_case(CASES / "hamada1998_liquefied.toml").warnings == ()


def test_flow_direction_default_is_one_rule_for_every_measure():
    from mps_cli.case import flow_direction

    assert flow_direction({}) == 1 and flow_direction({"boundary_a": 0.3}) == -1
    assert flow_direction({"boundary_a": 0.3, "flow_direction": 1}) == 1


@pytest.mark.parametrize("name", ["hamada1998", "hamada1998_liquefied", "dambreak", "liquefied_still_bed"])
def test_postprocess_and_reference_round_trip(name):
    case = load_case(CASES / f"{name}.toml")
    again = parse_case(tomllib.loads(tomli_w.dumps(case_to_dict(case))), "resolved")
    assert again.postprocess == case.postprocess and again.reference == case.reference
    if name.startswith("hamada1998"):
        assert case.reference["paper_mps"]["displacement_at_boundary_a"] == [0.13, 0.20, 0.24]
        assert case.postprocess["flow_direction"] == -1
