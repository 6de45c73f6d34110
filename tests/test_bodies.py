"""Rigid bodies ([[body]], mps_cli/bodies.py): the schema and its one-line errors, the particles, the exact motion,
the force against analytic results (Archimedes' buoyancy, plane Couette shear), the force file, the HDF5 series and
the post-processing."""

from __future__ import annotations

import copy
import json
import math
import tomllib

import numpy as np
import pytest
import tomli_w
from click.testing import CliRunner

from mps_cli.bodies import CSV_COLUMNS, read_forces
from mps_cli.case import Body, CaseError, case_to_dict, load_case, load_raw, parse_case
from mps_cli.cli import main
from mps_cli.operators import DUMMY, FLUID, WALL
from mps_cli.output.hdf5 import read_bodies, read_snapshots
from mps_cli.particles import build_particles, outline_depth
from mps_cli.run import run_case
from mps_cli.simulation import Simulation

from .helpers import CASES

SPHERIC = CASES / "spheric_test6.toml"


def spheric_raw() -> dict:
    return load_raw(SPHERIC)


def error_of(raw: dict) -> str:
    with pytest.raises(CaseError) as exc:
        parse_case(raw, "case.toml")
    return str(exc.value)


# --------------------------------------------------------------------------
# The schema
# --------------------------------------------------------------------------
def test_body_case_parses_and_round_trips():
    case = load_case(SPHERIC)
    (b,) = case.bodies
    assert (b.name, b.shape, b.motion) == ("square", "box", "prescribed")
    assert b.wall_rows == 3 and b.pressure_rows == 1  # the tank's default: pressure_rows + floor(2.1)
    d = case_to_dict(case)
    assert d["body"][0]["wall_rows"] == 3 and "centre" not in d["body"][0]
    again = parse_case(tomllib.loads(tomli_w.dumps(d)), "resolved")
    assert again == case and again.bodies == case.bodies


def _cylinder(raw, **kw):
    body = {"name": "pile", "shape": "cylinder", "centre": [5.0, 1.0], "radius": 0.25, **kw}
    raw.setdefault("body", []).append(body)
    return raw


def _set(path, value):
    def edit(raw):
        node = raw
        *parents, last = path
        for k in parents:
            node = node[k]
        node[last] = value
        return raw
    return edit


BAD = {  # mutation of cases/spheric_test6.toml -> (text the one-line error must hold)
    "outside the tank": (_set(("body", 0, "min"), [-0.5, 2.0]), ["body[0].min", "outside the tank"]),
    "moves out of the tank": (lambda r: _set(("time", "end_time"), 12.0)(_set(("body", 0, "motion_time", -1), 20.0)(r)),
                              ["body[0].motion_velocity", "moves outside the tank", "tank.max"]),
    "table does not cover the run": (_set(("body", 0, "motion_time", -1), 6.0), ["body[0].motion_time", "does not cover"]),
    "table starts late": (_set(("body", 0, "motion_time", 0), 0.01), ["body[0].motion_time", "does not cover"]),
    "times not increasing": (_set(("body", 0, "motion_time", 2), 0.0), ["body[0].motion_time", "strictly increasing"]),
    "one velocity short": (lambda r: (r["body"][0]["motion_velocity"].pop(), r)[1],
                           ["body[0].motion_velocity", "velocities for"]),
    "velocity of the wrong dimension": (_set(("body", 0, "motion_velocity", 3), [1.0]), ["body[0].motion_velocity[3]"]),
    "cylinder radius below 2 l0": (lambda r: _cylinder(r, radius=0.09), ["body[1].radius", "below 2"]),
    "cylinder with a box key": (lambda r: _cylinder(r, min=[1.0, 1.0]), ["body[1].min", "only used with shape = \"box\""]),
    "box without max": (lambda r: (r["body"][0].pop("max"), r)[1], ["body[0].max", "missing required key"]),
    "fixed body with a motion table": (_set(("body", 0, "motion"), "fixed"), ["body[0].motion_time", "prescribed"]),
    "overlapping bodies": (lambda r: _cylinder(r, centre=[2.1, 2.5]), ["body[1]", "overlaps body[0]"]),
    "a body in the path of a moving one": (lambda r: _cylinder(r, centre=[5.0, 2.5]),
                                           ["body[0].motion_velocity", "brings body[1] ('pile') into body[0]",
                                            "t = 3."]),
    "duplicate name": (lambda r: _cylinder(r, name="square"), ["body[1].name", "unique"]),
    "too few wall rows": (_set(("body", 0, "wall_rows"), 2), ["body[0].wall_rows", "too few"]),
    "thin box": (_set(("body", 0, "max"), [2.0, 2.04]), ["body[0].max", "thick"]),
    "block inside a body": (lambda r: (r["fluid"][0].__setitem__("max", [10.0, 2.0]),
                                       r["fluid"].append({"material": "fluid", "min": [1.2, 2.2], "max": [1.8, 2.8]}),
                                       r)[-1], ["fluid[1]", "inside body[0]"]),
    "misspelt key": (lambda r: (r["body"][0].__setitem__("radiuss", 1.0), r)[1], ["body[0].radiuss", "unknown key"]),
    "not an array of tables": (_set(("body",), {"name": "x"}), ["body", "[[body]]"]),
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_body_input_is_one_line_naming_the_key(name):
    edit, needles = BAD[name]
    msg = error_of(edit(copy.deepcopy(spheric_raw())))
    assert msg.startswith("case.toml: ") and "\n" not in msg
    for n in needles:
        assert n in msg, f"{n!r} not in {msg!r}"


def test_bad_body_on_the_command_line_is_exit_2_one_line(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text(tomli_w.dumps(BAD["outside the tank"][0](spheric_raw())))
    res = CliRunner().invoke(main, ["info", str(f)])
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert res.exit_code == 2 and len(lines) == 1 and lines[0].startswith(f"error: {f}: body[0].min: "), res.output
    res = CliRunner().invoke(main, ["info", str(SPHERIC), "--set", "body[0].radius=1.0"])
    assert res.exit_code == 2 and "body[0].radius: only used with shape = \"cylinder\"" in res.output
    res = CliRunner().invoke(main, ["info", str(SPHERIC), "--set", "body[4].radius=1.0"])
    assert res.exit_code == 2 and "body 4 does not exist" in res.output


# --------------------------------------------------------------------------
# The motion: the exact integral of the piecewise-linear velocity, a pure function of time
# --------------------------------------------------------------------------
def test_position_is_the_exact_integral_of_the_velocity_table():
    b = Body("b", "box", 3, 1, "prescribed", (0.0, 0.0), (1.0, 1.0), motion_time=(-1.0, 0.0, 2.0, 10.0),
             motion_velocity=((0.0, 0.0), (0.0, 0.0), (1.0, -0.5), (1.0, -0.5)))
    # analytic: constant acceleration (0.5, -0.25) m/s^2 to t = 2 s, then constant velocity
    for t in (0.0, 0.3, 1.0, 2.0, 2.5, 7.75):
        ax, ay = 0.5, -0.25
        if t <= 2.0:
            expect = (0.5 * ax * t * t, 0.5 * ay * t * t)
            v = (ax * t, ay * t)
        else:
            expect = (1.0 + (t - 2.0), -0.5 - 0.5 * (t - 2.0))
            v = (1.0, -0.5)
        assert b.displacement(t) == pytest.approx(expect, abs=1e-13)
        assert b.velocity(t) == pytest.approx(v, abs=1e-13)
    # the SPHERIC table: the centre follows the file's x_centre column (thinned table: within 1.5e-3 D, its header)
    (s,) = load_case(SPHERIC).bodies
    lines = [ln for ln in open(CASES.parent / "tests" / "data" / "spheric_test6_moving_square_motion.csv")
             if not ln.startswith("#")][1:]
    rows = np.array([[float(x) for x in ln.split(",")] for ln in lines])
    x = np.array([s.initial_centre[0] + s.displacement(t)[0] for t in rows[:, 0]])
    assert np.abs(x - rows[:, 3]).max() < 1.5e-3


def test_the_step_moves_body_particles_to_the_exact_position():
    """After n steps the body particles sit at x(0) + X(t_n) to round-off, whatever the steps were (a pure function
    of time), carry the table's velocity, and the stable step respects the body's speed (Courant)."""
    case = load_case(SPHERIC, ["particles.spacing=0.25", "time.end_time=1.2", "time.output_interval=0.6"])
    p = build_particles(case)
    sim = Simulation(case, p)
    sim.run()
    b, bodies = case.bodies[0], sim.stepper.bodies
    idx = np.flatnonzero(p.body == 0)
    assert np.array_equal(p.position[idx], bodies.origin + np.array(b.displacement(sim.t)))
    assert np.allclose(p.velocity[idx], b.velocity(sim.t), atol=0, rtol=0)
    assert sim.stats.dt_max <= case.time.courant * case.spacing / bodies.max_speed * (1 + 1e-12)


# --------------------------------------------------------------------------
# The particles
# --------------------------------------------------------------------------
def test_body_particles_rows_and_the_carved_fluid():
    case = load_case(SPHERIC)
    p = build_particles(case)
    l0 = case.spacing
    box = p.body == 0
    # a 20 x 20 cell box, 3 rows inwards: 20^2 - 14^2 particles, the outer 76 (row 1) in the pressure equation
    assert box.sum() == 20 * 20 - 14 * 14
    assert (p.kind[box] == WALL).sum() == 20 * 20 - 18 * 18 and (p.kind[box] == DUMMY).sum() == 18 * 18 - 14 * 14
    assert (p.material[box] == -1).all() and (p.body[~box] == -1).all()
    # no fluid particle inside the outline; the first fluid row l0/2 outside it (the lattices continue each other)
    fluid = p.kind == FLUID
    depth = outline_depth(p.position[fluid], case.bodies[0])
    assert depth.max() == pytest.approx(-0.5 * l0)
    assert fluid.sum() == 200 * 100 - 400
    # order: fluid, then the walls (tank first), then the dummies
    assert (np.diff(p.kind.astype(int)) >= 0).all()
    assert np.array_equal(p.body_origin, p.position[p.body >= 0])
    # a cylinder: on the lattice with a node at its centre, symmetric about it
    raw = _cylinder(spheric_raw(), centre=[5.0, 1.0], radius=0.4)
    case = parse_case(raw, "case.toml")
    p = build_particles(case)
    cyl = p.body == 1
    rel = p.position[cyl] - [5.0, 1.0]
    assert np.abs(rel.sum(axis=0)).max() < 1e-9 and np.hypot(*rel.T).max() < 0.4
    assert (p.kind[cyl] == WALL).any() and (p.kind[cyl] == DUMMY).any()
    inside = np.hypot(*(p.position[p.kind == FLUID] - [5.0, 1.0]).T) < 0.4
    assert not inside.any()
    # its rows close up: each row's particles have two neighbours l0 away (no diagonal gap a fluid particle could
    # slip through; particles.body_positions)
    from scipy.spatial import cKDTree

    ring = p.position[cyl & (p.kind == WALL)]
    d, _ = cKDTree(ring).query(ring, k=3)
    assert d[:, 2].max() == pytest.approx(0.05)


def test_without_bodies_the_particles_are_unchanged():
    case = load_case(CASES / "dambreak.toml")
    p = build_particles(case)
    assert (p.body == -1).all() and p.body_origin.shape == (0, 2) and p.counts() == {"fluid": 800, "wall": 202,
                                                                                      "dummy": 416}


# --------------------------------------------------------------------------
# The force against analytic results
# --------------------------------------------------------------------------
def _record(case, t_from):
    """Per-step forces of every body from t_from (s): {name: (pressure (k, 2), viscous (k, 2), moment (k,))}."""
    p = build_particles(case)
    rec = []

    def on_step(sim):
        if sim.t >= t_from:
            b = sim.stepper.bodies
            rec.append((b.force_pressure.copy(), b.force_viscous.copy(), b.moment.copy()))

    Simulation(case, p, on_step=on_step).run()
    return {b.name: tuple(np.array([r[k][i] for r in rec]) for k in range(3)) for i, b in enumerate(case.bodies)}


ARCHIMEDES = {
    "case": {"name": "archimedes"}, "particles": {"spacing": 0.02}, "physics": {"gravity": [0.0, -9.81]},
    "materials": {"water": {"density": 1000.0, "kinematic_viscosity": 1e-6}},
    "fluid": [{"material": "water", "min": [0.0, 0.0], "max": [0.6, 0.46]}],
    "tank": {"min": [0.0, 0.0], "max": [0.6, 0.5]},
    "body": [{"name": "box", "shape": "box", "min": [0.2, 0.14], "max": [0.4, 0.26]}],
    "time": {"end_time": 2.0, "step": 1e-3, "adaptive": True, "output_interval": 0.5},
    "solver": {"linear_solver": "cg"}, "output": {"vtu": False},
}


@pytest.mark.parametrize("shape", ["box", "cylinder"])
def test_buoyancy_of_a_submerged_body_is_archimedes(shape):
    """A fixed 0.2 m x 0.12 m box, or a cylinder of radius 0.08 m (4 l0, on the lattice: its staircase outline), in
    still water: the pressure force is rho g A upwards (Archimedes), no net x force, no moment.

    Tolerance 5%: the still-water pressure of this scheme is 2-3% above hydrostatic (the hydrostatic validation,
    docs/validation/hydrostatic.md), and the force of single steps carries the particle pressure noise (std ~40% of
    it), so the mean over 1.5 s (~800 steps) has a sampling error of a few per cent. The time-mean is taken after the
    start-up transient (0.5 s). Measured: box -3.1% at l0 = 0.02 m (-3.3% for a 0.2 m x 0.1 m box at l0 = 0.01 m,
    where the operator's own pair terms, P_j - P^_i with the local minimum, gave -27 N/m instead of +196 N/m:
    bodies.py); cylinder +3.1% (radius 4 l0; +2.0% at radius 6 l0, l0 = 0.01 m)."""
    raw = copy.deepcopy(ARCHIMEDES)
    if shape == "cylinder":
        raw["body"] = [{"name": "box", "shape": "cylinder", "centre": [0.3, 0.2], "radius": 0.08}]
    case = parse_case(raw, "archimedes")
    fp, fv, moment = _record(case, 0.5)["box"]
    buoyancy = 1000.0 * 9.81 * (0.2 * 0.12 if shape == "box" else math.pi * 0.08 ** 2)  # rho g A, N/m
    print(f"\nbuoyancy {fp[:, 1].mean():.2f} N/m vs rho g A = {buoyancy:.2f} N/m ({fp[:, 1].mean() / buoyancy - 1:+.2%}); "
          f"x {fp[:, 0].mean():.3f} N/m, per-step std {fp[:, 1].std():.1f} N/m")
    assert fp[:, 1].mean() == pytest.approx(buoyancy, rel=0.05)
    assert abs(fp[:, 0].mean()) < 0.01 * buoyancy
    assert abs(moment.mean()) < 0.01 * buoyancy * 0.1  # N m/m, against the buoyancy times a tenth of the box
    assert np.abs(fv).max() < 1e-3 * buoyancy  # still water: no viscous force


def test_a_box_on_the_floor_carries_the_water_above_it():
    """A fixed 0.2 m x 0.12 m box standing on the floor of the still tank (it touches the tank, so its force keeps
    the pressure level: bodies.touches_tank): the pressure force is the weight of the water above its top face,
    rho g (H - h) w downwards (no water under it), no net x force. Tolerance 5%, as the buoyancy test above (the
    same noise and scheme), at l0 = 0.01 m, to 1.5 s: measured -1.1%. At l0 = 0.02 m it is -4.95%: the fluid next to
    the foot of each side face has body particles above it and none below, so the side pressure there pushes the box
    up; that corner term shrinks with l0. (Before bodies.touches_tank the body's mean pressure was taken out here
    too, which is wrong for a body the fluid does not surround.)"""
    raw = copy.deepcopy(ARCHIMEDES)
    raw["particles"]["spacing"] = 0.01
    raw["time"]["end_time"] = 1.5
    raw["body"] = [{"name": "box", "shape": "box", "min": [0.2, 0.0], "max": [0.4, 0.12]}]
    case = parse_case(raw, "box on the floor")
    fp, fv, _ = _record(case, 0.5)["box"]
    weight = -1000.0 * 9.81 * (0.46 - 0.12) * 0.2  # N/m, the water column above the top face
    print(f"\nbox on the floor: {fp[:, 1].mean():.2f} N/m vs -rho g (H - h) w = {weight:.2f} N/m "
          f"({fp[:, 1].mean() / weight - 1:+.2%}); x {fp[:, 0].mean():.3f} N/m")
    assert fp[:, 1].mean() == pytest.approx(weight, rel=0.05)
    assert abs(fp[:, 0].mean()) < 0.01 * abs(weight)


def couette_case(scheme: str, end_time: float) -> dict:
    """Two plates 1.0 m long, 0.05 m thick, moving at +-U = 0.01 m/s in a closed box, gaps h = 0.1 m between the
    floor, the plates and the lid. The displacements of the plates cancel, so no pressure gradient drives a flow:
    each gap is plane Couette flow (upper plate: -U over h above it to the lid, relative 2U over h below it)."""
    return {
        "case": {"name": f"couette_{scheme}"}, "particles": {"spacing": 0.01}, "physics": {"gravity": [0.0, 0.0]},
        "materials": {"oil": {"density": 1000.0, "kinematic_viscosity": 0.01}},
        "fluid": [{"material": "oil", "min": [0.0, 0.0], "max": [1.4, 0.4]}],
        "tank": {"min": [0.0, 0.0], "max": [1.4, 0.4], "open_top": False},
        "body": [{"name": name, "shape": "box", "min": [0.2, y0], "max": [1.2, y0 + 0.05], "motion": "prescribed",
                  "motion_time": [0.0, 10.0], "motion_velocity": [[u, 0.0], [u, 0.0]]}
                 for name, y0, u in (("lower", 0.1, -0.01), ("upper", 0.25, 0.01))],
        "time": {"end_time": end_time, "step": 0.01 if scheme == "implicit" else 2e-3, "adaptive": True,
                 "output_interval": end_time},
        "solver": {"viscosity_scheme": scheme, "clip_negative_pressure": False, "free_surface_threshold": 0.0},
        "output": {"vtu": False},
    }


@pytest.mark.parametrize("scheme,end_time", [("implicit", 2.0), ("explicit", 1.2)])
def test_viscous_force_of_plane_couette_flow(scheme, end_time):
    """The viscous force on each plate is the Couette shear mu U / h on its two faces: upper plate
    F = -mu U L (1/h + 2/h_rel) with L = 1 m against the lid and the overlap L(t) = 1 - 2 U t against the other plate
    (relative speed 2U); the lower plate the opposite. Both viscous schemes (the explicit and the implicit path of the
    force). The flow is steady after a few h^2 / (pi^2 nu) = 0.1 s; the mean is over t >= 1 s.

    Tolerance 3%: the open ends of the gaps (h / L = 0.1), where the Couette profile forms, with no pressure-driven
    flow (the plates' displacements cancel). Measured at l0 = h/10: -0.2% (explicit), +1.5% (implicit)."""
    case = parse_case(couette_case(scheme, end_time), "couette")
    forces = _record(case, 1.0)
    mu, u, h = 10.0, 0.01, 0.1
    t_mid = 0.5 * (1.0 + end_time)
    expect = -mu * u * (1.0 / h + 2.0 * (1.0 - 2.0 * u * t_mid) / h)
    fv_up, fv_lo = forces["upper"][1][:, 0].mean(), forces["lower"][1][:, 0].mean()
    print(f"\n{scheme}: upper plate F_v = {fv_up:.4f} N/m, lower {fv_lo:.4f} N/m; Couette {expect:.4f} N/m "
          f"({fv_up / expect - 1:+.2%})")
    assert fv_up == pytest.approx(expect, rel=0.03)
    assert fv_lo == pytest.approx(-expect, rel=0.03)



# --------------------------------------------------------------------------
# Outputs: the force file, the HDF5 series, the VTU field, mps postprocess
# --------------------------------------------------------------------------
COARSE = ["particles.spacing=0.125", "time.end_time=2.0", "time.output_interval=0.5", "output.vtu=true",
          "time.step=0.02"]


@pytest.fixture(scope="module")
def coarse_run(tmp_path_factory):
    case = load_case(SPHERIC, COARSE)
    out = tmp_path_factory.mktemp("spheric") / "run"
    m = run_case(case, out, quiet=True)
    return case, out, m


def test_force_file_has_a_row_per_step_and_hdf5_the_snapshot_rows(coarse_run):
    case, out, m = coarse_run
    f = read_forces(out / "forces_square.csv")
    assert (out / "forces_square.csv").read_text().splitlines()[0] == ",".join(CSV_COLUMNS)
    assert len(f["t"]) == m["steps"] and f["t"][-1] == pytest.approx(2.0) and (np.diff(f["t"]) > 0).all()
    b = case.bodies[0]
    for k in (0, len(f["t"]) // 2, -1):
        t = f["t"][k]
        assert f["x"][k] == pytest.approx(b.initial_centre[0] + b.displacement(t)[0], abs=1e-9)
        assert f["u"][k] == pytest.approx(b.velocity(t)[0], abs=1e-9)
    series = read_bodies(out / "particles.h5")["square"]
    _, snaps = read_snapshots(out / "particles.h5", fields=())
    assert len(series["time"]) == len(snaps) == 5 and series["time"][-1] == pytest.approx(2.0)
    last = f["t"] == series["time"][-1]
    assert series["force_pressure"][-1][0] == pytest.approx(f["fx_p"][last][0], rel=1e-9)
    assert series["force_viscous"][-1][0] == pytest.approx(f["fx_v"][last][0], rel=1e-9)
    assert series["centre"][-1][0] == pytest.approx(f["x"][last][0], rel=1e-9)
    assert series["force_pressure"][0].tolist() == [0.0, 0.0]  # t = 0: no step yet
    import meshio

    mesh = meshio.read(out / "vtu" / "spheric_test6_000004.vtu")
    assert set(np.unique(mesh.point_data["body"])) == {-1, 0}


def test_postprocess_plots_the_forces_and_summarises_the_last_half(coarse_run, tmp_path):
    _, out, _ = coarse_run
    res = CliRunner().invoke(main, ["postprocess", str(out), "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "forces_square.png").is_file()
    s = json.loads((tmp_path / "summary.json").read_text())["bodies"]["square"]
    f = read_forces(out / "forces_square.csv")
    late = f["t"] >= 0.5 * f["t"][-1]
    assert s["fx_p_mean_N_per_m"] == pytest.approx(f["fx_p"][late].mean(), rel=1e-9)
    assert s["window_s"] == [pytest.approx(1.0), pytest.approx(2.0)]
    assert "square" in res.output


def test_resume_drops_force_rows_past_the_snapshot(coarse_run, tmp_path):
    """A resumed run first cuts the force file back to its snapshot (rows written after it, and a line cut off), then
    continues it: the same rows as an uninterrupted run, none twice."""
    import shutil

    from mps_cli.run import resume_run

    case, out, _ = coarse_run
    half = tmp_path / "half"
    run_case(load_case(SPHERIC, COARSE + ["time.end_time=1.0"]), half, quiet=True)
    with open(half / "forces_square.csv", "a") as fh:  # as a kill between snapshots leaves it
        fh.write("1.01,1,2,3,4,5,6,7,8,9\n1.02,1,2")
    m = resume_run(half, ["time.end_time=2.0"], quiet=True)
    assert m["completed"]
    assert (half / "forces_square.csv").read_text() == (out / "forces_square.csv").read_text()
    shutil.rmtree(half)


# --------------------------------------------------------------------------
# SPHERIC Test 6: the measure (the run against the reference is the benchmark, mps_cli/validation/spheric_test6.py,
# its quick tier in tests/test_validate.py)
# --------------------------------------------------------------------------
def test_spheric_test6_reference_and_its_moving_average():
    """The reference reads as t, c_D,p, c_D,v (and their sum), and the centred moving average keeps a linear series
    where the window fits inside it and leaves the reference within 2% of itself over t U/D in [1, 8] (the width's
    choice, mps_cli/validation/spheric_test6.py)."""
    from mps_cli.validation import spheric_test6 as s6

    ref = s6.read_reference()
    assert len(ref["t"]) > 2000 and np.allclose(ref["cd"], ref["cd_p"] + ref["cd_v"])
    t = np.linspace(0.0, 8.0, 801)
    inner = (t > 0.2) & (t < 7.8)
    assert np.allclose(s6.moving_average(t, 3.0 * t + 1.0, s6.SMOOTH)[inner], (3.0 * t + 1.0)[inner])
    w = (ref["t"] >= s6.WINDOW[0]) & (ref["t"] <= s6.WINDOW[1])
    low = s6.moving_average(ref["t"], ref["cd"], s6.SMOOTH)
    assert np.mean(np.abs(low[w] - ref["cd"][w]) / ref["cd"][w]) < 0.02
