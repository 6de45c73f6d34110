"""Robustness: every bad input is one clear line (exit 2), a failing run keeps its data, a stopped run resumes exactly."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import tomllib

import h5py
import numpy as np
import pytest
import tomli_w
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mps_cli.case import load_case
from mps_cli.cli import main
from mps_cli.output.hdf5 import read_snapshots
from mps_cli.particles import build_particles
from mps_cli.run import resume_run, run_case

from .helpers import CASES, ROOT

DAMBREAK = CASES / "dambreak.toml"
# a tiny dam break: 10 x 20 fluid particles (518 in all), dt = 1 ms, a few ms of wall time per step
TINY = ["particles.spacing=0.0146", "time.step=1e-3", "time.output_interval=0.01"]


def tiny_args(end_time: float) -> list[str]:
    return [a for kv in TINY for a in ("--set", kv)] + ["--end-time", str(end_time)]


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def assert_clean_error(res, *needles, code=2):
    """Exit `code`, one line starting 'error:', naming every needle, no traceback."""
    out = res.output
    assert res.exit_code == code, out
    assert isinstance(res.exception, (SystemExit, type(None))), repr(res.exception)
    assert "Traceback" not in out
    lines = [ln for ln in out.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), out
    for n in needles:
        assert n in out, f"{n!r} not in {out!r}"


# --------------------------------------------------------------------------
# Bad input: one line naming the key, exit 2, before any work (no run directory)
# --------------------------------------------------------------------------
def _text(edit):
    def make(tmp_path):
        f = tmp_path / "bad.toml"
        f.write_text(edit(DAMBREAK.read_text()))
        return f, []

    return make


def _raw(edit):
    def make(tmp_path):
        raw = tomllib.loads(DAMBREAK.read_text())
        edit(raw)
        f = tmp_path / "bad.toml"
        f.write_text(tomli_w.dumps(raw))
        return f, []

    return make


def _sets(*kv):
    def make(tmp_path):
        return DAMBREAK, [a for x in kv for a in ("--set", x)]

    return make


def _second_block(raw):
    raw["fluid"].append({"material": "water", "min": [0.1, 0.2], "max": [0.2, 0.3]})


def _no_physics(raw):
    del raw["physics"]


def _bytes(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_bytes(b"[case]\nname = \"\xff\xfe\"\n")
    return f, []


BAD = {
    # TOML syntax, with line and column
    "syntax_unclosed_table": (_text(lambda s: s.replace("[particles]", "[particles")), ["line 11, column 11"]),
    "syntax_duplicate_key": (_text(lambda s: s.replace("spacing = 0.0073", "spacing = 0.0073\nspacing = 0.01")),
                             ["line 13", "TOML syntax error"]),
    "syntax_unterminated_string": (_text(lambda s: s.replace('name = "dambreak"', 'name = "dambreak')), ["line 7, column"]),
    "not_utf8": (_bytes, ["UTF-8"]),
    # unknown keys and tables, with the closest valid name
    "unknown_key": (_sets("solver.restitusion=0.3"), ["solver.restitusion", "did you mean 'restitution'"]),
    "unknown_table": (_text(lambda s: s + "\n[tiem]\nstep = 1.0\n"), ["tiem", "did you mean 'time'"]),
    "unknown_material_key": (_sets("materials.water.viscosity=1e-6"), ["materials.water.viscosity", "kinematic_viscosity"]),
    # wrong types
    "type_float": (_sets('time.end_time="long"'), ["time.end_time", "expected a number"]),
    "type_int": (_sets("tank.wall_rows=3.5"), ["tank.wall_rows", "expected an integer"]),
    "type_bool": (_sets('tank.open_top="yes"'), ["tank.open_top", "true or false"]),
    "type_choice": (_sets('solver.linear_solver="gmres"'), ["solver.linear_solver", "amg"]),
    "type_table": (_sets("time=3"), ["time", "expected a table"]),
    "not_finite": (_sets("particles.spacing=nan"), ["particles.spacing", "finite"]),
    # missing required keys
    "missing_spacing": (_raw(lambda r: r["particles"].pop("spacing")), ["particles.spacing", "missing required key"]),
    "missing_table": (_raw(_no_physics), ["physics.gravity", "missing required key"]),
    "missing_density": (_raw(lambda r: r["materials"]["water"].pop("density")), ["materials.water.density", "missing"]),
    "missing_block_min": (_raw(lambda r: r["fluid"][0].pop("min")), ["fluid[0].min", "missing"]),
    # non-physical values
    "zero_density": (_sets("materials.water.density=0"), ["materials.water.density", "> 0"]),
    "negative_spacing": (_sets("particles.spacing=-0.01"), ["particles.spacing", "> 0"]),
    "zero_end_time": (_sets("time.end_time=0"), ["time.end_time", "> 0"]),
    "zero_output_interval": (_sets("time.output_interval=0"), ["time.output_interval", "> 0"]),
    "negative_viscosity": (_sets("materials.water.kinematic_viscosity=-1e-6"), ["materials.water.kinematic_viscosity", ">= 0"]),
    "gravity_3d_in_2d": (_sets("physics.gravity=[0.0, 0.0, -9.81]"), ["physics.gravity", "2 numbers"]),
    "gravity_not_numbers": (_sets('physics.gravity=["down", -9.81]'), ["physics.gravity", "2 numbers"]),
    "dimension_4": (_sets("case.dimension=4"), ["case.dimension", "2 or 3"]),
    "dimension_3_with_2d_vectors": (_sets("case.dimension=3"), ["physics.gravity", "3 numbers"]),
    "bad_case_name": (_sets('case.name="../elsewhere"'), ["case.name", "file name"]),
    "relaxation_range": (_sets("solver.relaxation=2.0"), ["solver.relaxation", "[0.0, 1.0]"]),
    # geometry
    "block_outside_tank_max": (_sets("fluid[0].max=[0.7, 0.292]"), ["fluid[0].max", "outside the tank", "tank.max"]),
    "block_outside_tank_min": (_sets("fluid[0].min=[-0.1, 0.0]"), ["fluid[0].min", "outside the tank"]),
    "blocks_overlap": (_raw(_second_block), ["fluid[1]", "overlaps fluid[0]"]),
    "block_too_thin": (_sets("fluid[0].max=[0.002, 0.292]"), ["fluid[0].max", "holds no particles"]),
    "block_inverted": (_sets("fluid[0].max=[0.0, 0.292]"), ["fluid[0].max", "larger than min"]),
    "material_undefined": (_sets('fluid[0].material="sand"'), ["fluid[0].material", "not defined", "water"]),
    "too_few_wall_rows": (_sets("tank.wall_rows=2"), ["tank.wall_rows", "at least 3"]),
    "pressure_rows_above_wall_rows": (_sets("tank.pressure_rows=4"), ["tank.pressure_rows", "<= tank.wall_rows"]),
    "radii_order": (_sets("solver.re_laplacian=2.0"), ["solver.re_laplacian", ">= solver.re_number_density"]),
    # stability
    "courant_limit": (_sets("time.adaptive=false", "time.step=0.01", "time.output_interval=0.01"),
                      ["time.step", "Courant limit", "--force"]),
    "viscous_limit": (_sets("time.adaptive=false", "materials.water.kinematic_viscosity=1.0"),
                      ["time.step", "viscous limit", "--force"]),
    "output_interval_below_step": (_sets("time.output_interval=1e-4"), ["time.output_interval", ">= time.step"]),
    # size
    "memory": (_sets("particles.spacing=1e-7"), ["particles.spacing", "memory estimate", "GB", "exceeds the limit"]),
    # the command line itself
    "set_without_equals": (_sets("time.end_time"), ["expected KEY=VALUE"]),
    "set_bad_block_index": (_sets("fluid[x].min=[0.0, 0.0]"), ["fluid[x]", "integer index"]),
    "set_missing_block": (_sets("fluid[3].min=[0.0, 0.0]"), ["fluid[3]", "does not exist"]),
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_input_is_one_clear_line(name, tmp_path):
    make, needles = BAD[name]
    case_file, extra = make(tmp_path)
    out = tmp_path / "out"
    res = invoke("run", case_file, "--out", out, "-q", *extra)
    assert_clean_error(res, *needles)
    if case_file != DAMBREAK:
        assert str(case_file) in res.output  # the message names the file
    assert not out.exists()  # refused before any work


def test_missing_case_file_and_real_process_output(tmp_path):
    res = invoke("run", tmp_path / "nope.toml", "-q")
    assert_clean_error(res, "nope.toml", "cannot read case file")
    # a real process: stderr only, no traceback, exit 2
    proc = subprocess.run([sys.executable, "-m", "mps_cli.cli", "info", str(DAMBREAK), "--set", "tank.wall_rows=1"],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and "tank.wall_rows" in proc.stderr


def test_memory_refusal_also_in_info():
    res = invoke("info", DAMBREAK, "--set", "particles.spacing=1e-300")
    assert_clean_error(res, "particles.spacing", "memory estimate")
    res = invoke("info", DAMBREAK)
    assert res.exit_code == 0 and "limit" in res.output


# --------------------------------------------------------------------------
# Property: mutated case files never end in a traceback
# --------------------------------------------------------------------------
VALUES = st.one_of(
    st.integers(-3, 12),
    st.sampled_from([0.0, -1.0, 1e-300, 1e300, float("nan"), float("inf"), 0.5, 1e-3, 2.0, 0.0073]),
    st.booleans(),
    st.sampled_from(["", "water", "amg", "x", "mixed"]),
    st.lists(st.sampled_from([0.0, 1.0, -1.0, 0.1, 1e300, "a"]), max_size=4),
    st.just({}),
    st.just([{}]),
)
BASES = {name: tomllib.loads((CASES / f"{name}.toml").read_text()) for name in ("dambreak", "hydrostatic")}


def _fuzz_module():
    """tests/fuzz_cli.py, whose raw-TOML path helpers this property test shares."""
    from . import fuzz_cli

    return fuzz_cli


_paths, _get = _fuzz_module().paths, _fuzz_module().get  # every (key or index) path of a raw TOML document


@st.composite
def mutated_case(draw):
    import copy

    raw = copy.deepcopy(BASES[draw(st.sampled_from(sorted(BASES)))])
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(raw)
        if not paths:
            break
        leaves = [q for q in paths if not isinstance(_get(raw, q), (dict, list))]
        path = draw(st.sampled_from(leaves if leaves and draw(st.integers(0, 4)) else paths))  # mostly values
        parent = _get(raw, path[:-1])
        key = path[-1]
        op = draw(st.sampled_from(["replace", "delete", "rename", "add"]))
        if op == "replace":
            parent[key] = draw(VALUES)
        elif op == "delete":
            del parent[key]
        elif op == "rename" and isinstance(parent, dict):
            parent[key + draw(st.sampled_from(["s", "_", "x"]))] = parent.pop(key)
        elif op == "add" and isinstance(parent, dict):
            parent[draw(st.sampled_from(["extra", "spacng", "step", "min"]))] = draw(VALUES)
    text = tomli_w.dumps(raw)
    if draw(st.integers(0, 3)) == 0 and text:  # and sometimes a broken character somewhere
        i = draw(st.integers(0, len(text) - 1))
        text = text[:i] + draw(st.sampled_from(["", "[", "=", '"', "\n", "]]"])) + text[i + 1:]
    return text


@settings(max_examples=100, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(text=mutated_case())
def test_mutated_case_files_never_end_in_a_traceback(text, tmp_path_factory):
    f = tmp_path_factory.mktemp("prop") / "case.toml"
    f.write_text(text)
    res = CliRunner().invoke(main, ["info", str(f)])
    assert isinstance(res.exception, (SystemExit, type(None))), f"{res.exception!r} for\n{text}"
    assert "Traceback" not in res.output
    assert res.exit_code in (0, 2), res.output
    if res.exit_code == 2:
        lines = [ln for ln in res.output.splitlines() if ln.strip()]
        assert len(lines) == 1 and lines[0].startswith(f"error: {f}"), res.output


# --------------------------------------------------------------------------
# Runtime guards: a failing run stops with the reason and keeps its data
# --------------------------------------------------------------------------
def _statuses(h5path):
    with h5py.File(h5path) as f:
        return [str(f["snapshots"][n].attrs["status"]) for n in sorted(f["snapshots"])]


def test_planted_blow_up_stops_with_reason_and_keeps_snapshots(tmp_path):
    out = tmp_path / "run"
    res = invoke("run", DAMBREAK, "--out", out, "-q", "--force", "--set", "time.adaptive=false",
                 "--set", "time.step=0.01", "--set", "time.output_interval=0.01", "--end-time", "1.0")
    assert_clean_error(res, "run stopped at step", "blew up", str(out), code=1)
    m = json.loads((out / "run.json").read_text())
    assert m["status"] == "failed" and m["completed"] is False
    assert "blew up" in m["failure"]["reason"] and m["failure"]["step"] >= 2 and m["failure"]["time"] > 0
    status = _statuses(out / "particles.h5")
    assert status[-1] == "failed" and status[:-1] == ["ok"] * (len(status) - 1) and len(status) >= 3
    _, snaps = read_snapshots(out / "particles.h5")
    assert all(np.isfinite(s[2]["position"]).all() for s in snaps[:-1])  # earlier snapshots intact
    assert (out / "vtu" / "dambreak.pvd").read_text().count("<DataSet") == len(status)
    # a failed run is not resumed: it would fail again
    assert_clean_error(invoke("run", "--resume", out, "-q", "--end-time", "2.0"), "failed", "start a new run")


def test_pressure_solve_not_converging_stops_the_run(tmp_path):
    out = tmp_path / "run"
    res = invoke("run", DAMBREAK, "--out", out, "-q", "--set", "solver.max_iterations=3", *tiny_args(0.02))
    assert_clean_error(res, "pressure solve did not converge", "solver.max_iterations = 3", code=1)
    m = json.loads((out / "run.json").read_text())
    assert m["failure"]["step"] == 1 and "did not converge" in m["failure"]["reason"]
    assert _statuses(out / "particles.h5") == ["ok", "failed"]


def test_particles_leaving_the_domain_are_frozen_and_counted(tmp_path):
    case = load_case(DAMBREAK, TINY + ["time.end_time=0.03"])
    p = build_particles(case)
    i = int(np.flatnonzero(p.kind == 0)[-1])  # a fluid particle, sent up out of the open top
    p.position[i] = [0.07, 0.85]  # the domain ends one tank height (0.438 m) above the walls: y = 0.876 m
    p.velocity[i] = [0.0, 3.0]
    logs = []
    m = run_case(case, tmp_path / "run", quiet=True, particles=p, log=logs.append)
    assert m["completed"] and m["frozen_particles"] == 1
    assert len(logs) == 1 and "1 particle(s) left the domain" in logs[0] and f"index {i}" in logs[0]
    _, snaps = read_snapshots(tmp_path / "run" / "particles.h5")
    frozen_at = [s for s in snaps if s[2]["frozen"][i]]
    assert frozen_at and frozen_at[0][2]["position"][i, 1] > 0.876
    assert all(np.array_equal(s[2]["position"][i], frozen_at[0][2]["position"][i]) for s in frozen_at)
    assert int(snaps[-1][2]["frozen"].sum()) == 1


# --------------------------------------------------------------------------
# Checkpoint and resume
# --------------------------------------------------------------------------
def _positions(run_dir):
    _, snaps = read_snapshots(run_dir / "particles.h5")
    return {round(t, 9): s for t, _, s in snaps}


@pytest.mark.parametrize("solver", ["amg", "cg"])
def test_resumed_run_matches_an_uninterrupted_one(solver, tmp_path):
    """A run to T and a run to T/2 resumed to T give the same positions, velocities and pressures, bit for bit.

    Every scheduled snapshot is a full checkpoint (particle arrays, wall densities, last dt, max speed,
    frozen particles, the neighbour list's reference positions) and both runs start a fresh linear solver
    (AMG: a new hierarchy) and re-seed numpy's RNG at each snapshot. Tolerance 0: the numba reductions are
    deterministic for a fixed thread count and the AMG rebuild rule counts iterations, not seconds (with
    the earlier wall-clock rule two AMG runs differed by up to 3e-12 m here).
    """
    over = TINY + [f"solver.linear_solver='{solver}'"]
    full = load_case(DAMBREAK, over + ["time.end_time=0.06"])
    half = load_case(DAMBREAK, over + ["time.end_time=0.03"])
    run_case(full, tmp_path / "full", quiet=True)
    run_case(half, tmp_path / "half", quiet=True)
    m = resume_run(tmp_path / "half", ["time.end_time=0.06"], quiet=True)
    assert m["completed"] and m["resumes"][0]["from_time"] == pytest.approx(0.03)
    a, b = _positions(tmp_path / "full"), _positions(tmp_path / "half")
    assert sorted(a) == sorted(b) == [0.0, 0.01, 0.02, 0.03, 0.04, 0.05, 0.06]
    for t in a:
        for k in ("position", "velocity", "pressure"):
            diff = np.abs(a[t][k] - b[t][k]).max()
            assert diff == 0.0, f"{k} at t = {t}: max difference {diff:.3g}"
    ma = json.loads((tmp_path / "full" / "run.json").read_text())
    assert m["steps"] == ma["steps"] and m["neighbour_rebuilds"] == ma["neighbour_rebuilds"]
    assert (tmp_path / "half" / "vtu" / "dambreak.pvd").read_text().count("<DataSet") == 7
    if solver == "amg":  # the resumed run sets a hierarchy up again at the resume: its count is the two parts'
        assert ma["amg_setups"]["pressure"] >= 1 and m["amg_setups"]["pressure"] >= ma["amg_setups"]["pressure"]
    else:
        assert "pressure" not in ma["amg_setups"]
    assert "viscous_iterations" not in ma  # explicit viscosity: no viscous solve


def test_run_json_reports_the_viscous_solve(tmp_path):
    """With the implicit viscosity, run.json reports the viscous solve's mean iterations per step and its AMG
    set-ups beside the pressure solve's (what the phase table alone does not tell)."""
    over = TINY + ["time.end_time=0.02", "solver.viscosity_scheme='implicit'", "solver.linear_solver='amg'"]
    m = run_case(load_case(DAMBREAK, over), tmp_path / "run", quiet=True)
    vis = m["viscous_iterations"]
    assert vis["count"] == m["steps"] and vis["mean"] >= 1.0
    assert m["amg_setups"]["pressure"] >= 1 and m["amg_setups"]["viscous"] >= 1


def test_resumed_run_with_a_moving_body_matches_an_uninterrupted_one(tmp_path):
    """The same with a rigid body in prescribed motion (cases/spheric_test6.toml, coarse): its position is a pure
    function of time, so the resumed run is bit for bit the uninterrupted one, and its force file continues
    without a duplicated or a missing row (bodies.ForceLog)."""
    spheric = CASES / "spheric_test6.toml"
    over = ["particles.spacing=0.125", "time.step=0.02", "time.output_interval=0.25", "output.vtu=false"]
    run_case(load_case(spheric, over + ["time.end_time=1.0"]), tmp_path / "full", quiet=True)
    run_case(load_case(spheric, over + ["time.end_time=0.5"]), tmp_path / "half", quiet=True)
    m = resume_run(tmp_path / "half", ["time.end_time=1.0"], quiet=True)
    assert m["completed"] and m["resumes"][0]["from_time"] == pytest.approx(0.5)
    a, b = _positions(tmp_path / "full"), _positions(tmp_path / "half")
    assert sorted(a) == sorted(b) == [0.0, 0.25, 0.5, 0.75, 1.0]
    for t in a:
        for k in ("position", "velocity", "pressure"):
            diff = np.abs(a[t][k] - b[t][k]).max()
            assert diff == 0.0, f"{k} at t = {t}: max difference {diff:.3g}"
    full, half = ((d / "forces_square.csv").read_text() for d in (tmp_path / "full", tmp_path / "half"))
    assert full == half and len(full.splitlines()) == m["steps"] + 1


def test_resume_refuses_a_changed_case_and_a_finished_run(tmp_path):
    out = tmp_path / "run"
    assert invoke("run", DAMBREAK, "--out", out, "-q", *tiny_args(0.01)).exit_code == 0
    assert_clean_error(invoke("run", "--resume", out, "-q"), "time.end_time", "completed to t = 0.01")
    assert_clean_error(invoke("run", "--resume", out, "-q", "--end-time", "0.02", "--set", "solver.tolerance=1e-6"),
                       "solver.tolerance", "only time.end_time may change")
    assert_clean_error(invoke("run", DAMBREAK, "--resume", out, "-q", "--end-time", "0.02"),
                       "particles.spacing", "only time.end_time may change")  # the original file differs from the run's
    assert_clean_error(invoke("run", "--resume", tmp_path / "nothing", "-q"), "not a run directory")
    res = invoke("run", DAMBREAK, "--out", out, "-q", *tiny_args(0.01))
    assert_clean_error(res, "--overwrite", "--resume")
    # extending the end time of a completed run is allowed
    res = invoke("run", "--resume", out, "-q", "--end-time", "0.02")
    assert res.exit_code == 0, res.output
    assert _statuses(out / "particles.h5") == ["ok", "ok", "ok"]


# one numba thread in the subprocesses: steady speed even when the machine is busy (threads oversubscribed)
ENV = {**os.environ, "PYTHONUNBUFFERED": "1", "NUMBA_NUM_THREADS": "1"}


def _start(out, end_time, *extra):
    cmd = [sys.executable, "-m", "mps_cli.cli", "run", str(DAMBREAK), "--out", str(out), "-q", *tiny_args(end_time),
           "--set", "time.output_interval=0.005", *extra]
    return subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)


def _wait_for_snapshots(proc, out, n, timeout=60.0):
    t0 = time.time()
    while time.time() - t0 < timeout:
        try:
            if json.loads((out / "run.json").read_text()).get("snapshots", 0) >= n:
                return
        except (OSError, ValueError):
            pass
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.01)
    raise AssertionError("no snapshots in time")


def test_sigkill_leaves_readable_snapshots_and_resume_finishes(tmp_path):
    out = tmp_path / "run"
    proc = _start(out, 0.3)
    _wait_for_snapshots(proc, out, 3)
    proc.send_signal(signal.SIGKILL)
    proc.communicate()
    assert proc.returncode == -signal.SIGKILL
    m = json.loads((out / "run.json").read_text())
    assert m["status"] == "running" and m["completed"] is False
    static, snaps = read_snapshots(out / "particles.h5")
    assert 3 <= len(snaps) < 61
    n = len(static["kind"])
    for k, (t, step, s) in enumerate(snaps):
        assert t == pytest.approx(0.005 * k, abs=1e-12)
        assert s["position"].shape == (n, 2) and np.isfinite(s["position"]).all() and np.isfinite(s["pressure"]).all()
    res = subprocess.run([sys.executable, "-m", "mps_cli.cli", "run", "--resume", str(out), "-q"],
                         capture_output=True, text=True, cwd=ROOT, env=ENV)
    assert res.returncode == 0, res.stderr
    m = json.loads((out / "run.json").read_text())
    assert m["completed"] and m["simulated_time"] == pytest.approx(0.3) and m["resumes"][0]["previous_status"] == "running"
    _, snaps = read_snapshots(out / "particles.h5")
    assert [round(t, 9) for t, _, _ in snaps] == [round(0.005 * k, 9) for k in range(61)]
    assert (out / "vtu" / "dambreak.pvd").read_text().count("<DataSet") == 61


def test_sigterm_writes_a_snapshot_and_says_how_to_resume(tmp_path):
    out = tmp_path / "run"
    proc = _start(out, 0.3)
    _wait_for_snapshots(proc, out, 2)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert "Traceback" not in err and f"mps run --resume {out}" in err and "SIGTERM" in err
    m = json.loads((out / "run.json").read_text())
    assert m["status"] == "interrupted" and m["interrupted"]["reason"] == "SIGTERM"
    assert _statuses(out / "particles.h5")[-1] == "interrupted"
    t_stop = m["interrupted"]["time"]
    res = invoke("run", "--resume", out, "-q", "--end-time", "0.05")
    assert res.exit_code == 0, res.output
    m = json.loads((out / "run.json").read_text())
    assert m["completed"] and m["resumes"][0]["from_time"] == pytest.approx(t_stop)


def test_resume_from_an_interrupted_snapshot_is_exact(tmp_path, monkeypatch):
    """A stop between scheduled snapshots (as SIGINT/SIGTERM make it) resumes bit for bit (Jacobi-CG)."""
    from mps_cli.simulation import Simulation, SimulationInterrupted

    case = load_case(DAMBREAK, TINY + ["solver.linear_solver='cg'", "time.end_time=0.04"])
    run_case(case, tmp_path / "straight", quiet=True)
    guard = Simulation._guard

    def stop_at_17(self, info):
        guard(self, info)
        if self.step_count == 17:
            self.stop_requested = "SIGTERM"

    monkeypatch.setattr(Simulation, "_guard", stop_at_17)
    with pytest.raises(SimulationInterrupted):
        run_case(case, tmp_path / "stopped", quiet=True)
    monkeypatch.setattr(Simulation, "_guard", guard)
    assert _statuses(tmp_path / "stopped" / "particles.h5")[-1] == "interrupted"
    m = resume_run(tmp_path / "stopped", quiet=True)
    assert m["completed"] and m["resumes"][0]["from_step"] == 17
    a, b = _positions(tmp_path / "straight"), _positions(tmp_path / "stopped")
    assert set(a) <= set(b) and 0.017 in b
    for t in a:
        assert np.array_equal(a[t]["position"], b[t]["position"]), t


def test_courant_speed_flow_drops_the_gravity_wave_speed():
    """time.courant_speed = "flow": the adaptive Courant limit counts the flow speed alone (the classic MPS limit);
    the default adds sqrt(g H) over the fluid height (simulation.Simulation.stable_dt)."""
    import math

    from mps_cli.simulation import Simulation
    from mps_cli.stepper import Constants

    over = ["time.adaptive=true", "time.step=0.01"]
    wave = load_case(CASES / "hamada1998.toml", over)
    flow = load_case(CASES / "hamada1998.toml", over + ['time.courant_speed="flow"'])
    sw, sf = (Simulation(c, build_particles(c)) for c in (wave, flow))
    c = Constants.from_case(wave)
    assert sw.wave_speed == pytest.approx(math.sqrt(9.8 * 0.45)) and sf.wave_speed == 0.0
    u = 0.5  # m/s, the fastest particle
    assert sw.stable_dt(u) == pytest.approx(min(c.courant_dt_limit(u + sw.wave_speed, 0.2), c.viscous_dt_limit(0.01, 0.5)))
    assert sf.stable_dt(u) == pytest.approx(min(c.courant_dt_limit(u, 0.2), c.viscous_dt_limit(0.01, 0.5)))
    assert sf.stable_dt(u) > sw.stable_dt(u)
