"""`mps postprocess`: synthetic run directories with known answers, the dam-break front, bad run directories."""

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
import tomli_w
from click.testing import CliRunner

from mps_cli.case import case_to_dict, parse_case
from mps_cli.cli import main
from mps_cli.operators import FLUID
from mps_cli.particles import build_particles
from mps_cli.postprocess.front import dambreak_errors, generic_curves, window_rates
from mps_cli.postprocess.report import compare_runs, postprocess_run
from mps_cli.postprocess.rundir import PostprocessError, load_run

from .helpers import CASES, DAMBREAK_VALIDATION, cached_run

L0 = 0.01
XA = 0.3  # boundary A (m)


def lateral_raw(name="synthetic", nu=1e-2, times=(0.5,)):
    """A small lateral-spreading case: sand from A (x = 0.3 m) to the upstream end (x = 1.0 m), 0.2 m thick."""
    return {
        "case": {"name": name, "description": "synthetic lateral spreading"},
        "particles": {"spacing": L0},
        "physics": {"gravity": [0.0, -9.8]},
        "materials": {"sand": {"density": 1900.0, "kinematic_viscosity": nu}},
        "fluid": [{"material": "sand", "min": [XA, 0.0], "max": [1.0, 0.2]}],
        "tank": {"min": [0.0, 0.0], "max": [1.0, 0.4]},
        "time": {"end_time": max(times), "step": 1e-3, "output_interval": 0.1},
        "postprocess": {"times": list(times), "boundary_a": XA, "upstream_end": 1.0, "flow_direction": -1, "material": "sand"},
        "reference": {"paper_mps": {"times": [0.5], "displacement_at_boundary_a": [0.05]},
                      "experiment": {"displacement_at_boundary_a": 0.1, "displacement_far_field": 0.02,
                                     "slope_length": 0.3, "residual_slope_deg": 25.0}},
    }


def write_run(path: Path, raw: dict, snapshots, command=None, completed=True):
    """A run directory laid out as `mps run` writes it (docs/user-guide/outputs.md), written directly with h5py;
    snapshots: [(time s, position (N, dim) m, velocity (N, dim) m/s or None)]."""
    case = parse_case(raw, "synthetic")
    p = build_particles(case)
    path.mkdir(parents=True)
    (path / "case.toml").write_text(tomli_w.dumps(case_to_dict(case)))
    (path / "run.json").write_text(json.dumps({"completed": completed, "status": "completed" if completed else "failed",
                                               "command": command or ["mps", "run", "x.toml"], "wall_seconds": 1.0}))
    with h5py.File(path / "particles.h5", "w") as f:
        f["particles/material"] = p.material.astype(np.int32)
        f["particles/kind"] = p.kind.astype(np.int8)
        f["particles"].attrs["material_names"] = np.array(case.material_names, dtype=h5py.string_dtype())
        for k, (t, pos, vel) in enumerate(snapshots):
            g = f.create_group(f"snapshots/{k:06d}")
            g.attrs.update({"time": t, "step": k, "status": "ok"})
            g["position"] = pos
            g["velocity"] = np.zeros_like(pos) if vel is None else vel
            g["pressure"] = np.zeros(p.n)
    return p


def translated_run(path, shift, raw=None, command=None):
    """The sand block translated towards B (-x) by `shift` m at t = 0.5 s."""
    raw = raw or lateral_raw()
    p = build_particles(parse_case(raw, "synthetic"))
    moved = p.position.copy()
    moved[p.kind == FLUID, 0] -= shift
    write_run(path, raw, [(0.0, p.position, None), (0.5, moved, None)], command=command)


def test_rigid_translation_gives_exactly_that_displacement(tmp_path):
    translated_run(tmp_path / "run", 0.037)
    summary = postprocess_run(tmp_path / "run", echo=None)
    m = summary["lateral"]["metrics"][0]
    assert m["time"] == 0.5
    assert m["disp_a"] == pytest.approx(0.037, abs=1e-12)
    assert m["plateau"] == pytest.approx(0.037, abs=1e-12)
    assert m["disp_a_paper"] == 0.05 and m["disp_a_diff_paper"] == pytest.approx(-0.013)
    assert m["disp_a_experiment"] == 0.1 and m["plateau_experiment"] == 0.02
    with open(tmp_path / "run" / "post" / "displacement.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 70  # the top row of a 0.7 m wide block
    assert all(abs(float(r["displacement_m_t=0.5"]) - 0.037) < 1e-6 for r in rows)
    assert float(rows[0]["distance_from_upstream_m"]) == pytest.approx(0.695)  # the particle at A, 1.0 - 0.305 m
    for f in ("displacement.png", "profile.png", "profile.csv", "curves.csv", "curves.png", "particles_t0.5_material.png"):
        assert (tmp_path / "run" / "post" / f).is_file(), f


def test_planted_20_degree_slope_is_found(tmp_path):
    raw = lateral_raw()
    p = build_particles(parse_case(raw, "synthetic"))
    sand = p.kind == FLUID
    x, y = p.position[sand, 0], p.position[sand, 1]
    y_top = y.max()
    # surface: flat at y_top far behind A, falling at 20 degrees over the 0.3 m behind A
    target = y_top - math.tan(math.radians(20.0)) * np.clip(XA + 0.3 - x, 0.0, None)
    moved = p.position.copy()
    moved[sand, 1] = y - (y_top - target) * (y / y_top)  # columns squeezed so their top particle is on the surface
    lone = np.argmin(np.hypot(moved[:, 0] - 0.455, moved[:, 1] - 0.3) + 10 * (p.kind != FLUID))
    moved[lone, 1] += 0.05  # a sand particle thrown up into the water: not part of the surface
    write_run(tmp_path / "run", raw, [(0.0, p.position, None), (0.5, moved, None)])
    summary = postprocess_run(tmp_path / "run", out=tmp_path / "post", echo=None, plots=False)
    m = summary["lateral"]["metrics"][0]
    print(f"planted 20 deg slope: measured {m['slope']:.2f} deg")
    assert abs(m["slope"] - 20.0) <= 1.0
    assert m["slope_experiment"] == 25.0 and m["slope_diff_experiment"] == pytest.approx(m["slope"] - 25.0)
    assert abs(m["disp_a"]) < 1e-12  # nothing moved horizontally


def test_window_rate_separates_oscillation_from_drift():
    # Two particles sampled every 0.1 s: one oscillates about a fixed place at 0.1 m/s (the particle noise of MPS:
    # fast at every instant, nowhere in the mean), one drifts at 2 mm/s. Over a 1 s window the first has a mean
    # velocity of zero (it is back where it was), the second exactly 2 mm/s; none before t = 1 s.
    times = np.round(np.arange(0.0, 2.01, 0.1), 10)
    osc = np.stack([0.5 + 0.01 * np.sin(2.0 * np.pi * times / 0.5), np.full_like(times, 0.1)], axis=1)  # period 0.5 s
    drift = np.stack([0.2 + 2e-3 * times, np.full_like(times, 0.1)], axis=1)
    frozen_one = np.stack([0.9 - 0.05 * times, np.full_like(times, 0.1)], axis=1)  # fast, but frozen from 1.5 s on
    position = np.stack([osc, drift, frozen_one], axis=1)  # (S, N, 2)
    frozen = np.zeros((len(times), 3), dtype=bool)
    frozen[times >= 1.5, 2] = True
    vmax, v99, span = window_rates(times, position, np.ones(3, dtype=bool), frozen, 1.0)
    assert np.isnan(vmax[times < 1.0 - 1e-9]).all()
    late = times >= 1.5
    assert vmax[late] == pytest.approx(2e-3, rel=1e-9)  # the drift; the oscillation averages out, the frozen one is left out
    assert span[late] == pytest.approx(1.0)
    assert vmax[np.isclose(times, 1.2)] == pytest.approx(0.05)  # still counted before it froze


def test_front_of_a_planted_block_is_found(tmp_path):
    raw = {
        "case": {"name": "block", "description": "planted block"}, "particles": {"spacing": L0}, "physics": {"gravity": [0.0, -9.81]},
        "materials": {"water": {"density": 1000.0, "kinematic_viscosity": 1e-6}},
        "fluid": [{"material": "water", "min": [0.0, 0.0], "max": [0.2, 0.1]}],
        "tank": {"min": [0.0, 0.0], "max": [0.6, 0.3]},
        "time": {"end_time": 0.1, "step": 1e-3, "output_interval": 0.1},
    }
    p = build_particles(parse_case(raw, "block"))
    f = np.nonzero(p.kind == FLUID)[0]
    moved = p.position.copy()
    moved[f, 0] += 0.1  # the block slides 0.1 m: its edge from 0.2 to 0.3 m
    moved[f[-1]] = [0.45, 0.005]  # a lone spray particle ahead of the front (the top-right one) is ignored
    vel = np.zeros_like(moved)
    vel[f, 0] = 2.0
    write_run(tmp_path / "run", raw, [(0.0, p.position, None), (0.1, moved, vel)])
    run = load_run(tmp_path / "run")
    c = generic_curves(run)
    assert c["front"] == pytest.approx([0.2, 0.3], abs=1e-12)
    assert c["column_height"] == pytest.approx([0.1, 0.0], abs=1e-12)  # nothing left at the wall after the slide
    assert c["kinetic_energy"][1] == pytest.approx(0.5 * 1000 * L0**2 * 4.0 * len(f))  # J/m
    assert c["max_speed"][1] == pytest.approx(2.0)
    assert c["p99_speed_material"] == pytest.approx([0.0, 2.0])  # every particle at 2 m/s: its 99th percentile too
    res = CliRunner().invoke(main, ["postprocess", str(tmp_path / "run"), "--times", "0.1", "--colour", "speed"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "run" / "post" / "particles_t0.1_speed.png").is_file()
    with open(tmp_path / "run" / "post" / "curves.csv") as fh:
        assert [float(r["front_m"]) for r in csv.DictReader(fh)] == pytest.approx([0.2, 0.3])


def test_dambreak_front_is_the_validation_one(tmp_path_factory, tmp_path):
    """`mps postprocess` reports exactly the front curve and errors that test_validation checks."""
    run_dir = cached_run(tmp_path_factory, CASES / "dambreak.toml", DAMBREAK_VALIDATION)
    res = CliRunner().invoke(main, ["postprocess", str(run_dir), "--out", str(tmp_path), "--times", "0,0.24"])
    assert res.exit_code == 0, res.output
    assert "Martin & Moyce" in res.output
    c = generic_curves(load_run(run_dir))
    with open(tmp_path / "curves.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert np.allclose([float(r["Z"]) for r in rows], c["Z"], rtol=1e-5)
    assert np.allclose([float(r["T"]) for r in rows], c["T"], rtol=1e-5)
    summary = json.loads((tmp_path / "summary.json").read_text())
    for k, v in dambreak_errors(c["T"], c["Z"]).items():
        assert summary["dambreak"][k] == pytest.approx(v)
    assert (tmp_path / "dambreak.png").is_file() and (tmp_path / "particles_t0.24_material.png").is_file()


def test_compare_writes_one_row_per_run_with_its_varied_parameter(tmp_path):
    for k, (nu, shift) in enumerate([(1e-2, 0.02), (3e-3, 0.05)]):
        translated_run(tmp_path / f"nu{k}", shift, raw=lateral_raw(nu=nu),
                       command=["mps", "run", "x.toml", "--set", f"materials.sand.kinematic_viscosity={nu}"])
    warnings = []
    rows = compare_runs([tmp_path / "nu0", tmp_path / "nu1", tmp_path / "never_ran"], out=tmp_path / "cmp", echo=None,
                        warn=warnings.append)
    assert len(rows) == 3 and len(warnings) == 1
    with open(tmp_path / "cmp" / "compare.csv") as fh:
        table = list(csv.DictReader(fh))
    assert [r["run"] for r in table] == ["nu0", "nu1", "never_ran"]
    assert [float(r["materials.sand.kinematic_viscosity"]) for r in table[:2]] == [1e-2, 3e-3]
    assert [float(r["disp_a_m_t=0.5"]) for r in table[:2]] == pytest.approx([0.02, 0.05])
    assert [r["completed"] for r in table] == ["true", "true", "false"]  # an unreadable member is a row, not an abort
    assert "does not exist" in table[2]["error"]
    assert "plateau_m_t=0.5" in table[0] and "slope_deg_t=0.5" in table[0]
    assert (tmp_path / "cmp" / "compare_lateral.png").is_file() and (tmp_path / "cmp" / "compare_curves.png").is_file()
    res = CliRunner().invoke(main, ["postprocess", "--compare", str(tmp_path / "nu0"), str(tmp_path / "nu1"), "--no-plots"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "compare" / "compare.csv").is_file()  # default: beside the runs


@pytest.fixture
def good_run(tmp_path):
    translated_run(tmp_path / "run", 0.01)
    return tmp_path / "run"


def _error_line(args):
    res = CliRunner().invoke(main, ["postprocess", *args])
    assert res.exit_code != 0
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    return lines[0]


def test_missing_file_is_a_clear_error(good_run):
    (good_run / "run.json").unlink()
    assert "run.json is missing" in _error_line([str(good_run)])
    assert "does not exist" in _error_line([str(good_run.parent / "nowhere")])


def test_truncated_hdf5_is_a_clear_error(good_run):
    h5 = good_run / "particles.h5"
    h5.write_bytes(h5.read_bytes()[: h5.stat().st_size // 2])
    assert "particles.h5" in _error_line([str(good_run)])
    with pytest.raises(PostprocessError):
        load_run(good_run)


def test_time_past_the_end_is_a_clear_error(good_run):
    assert "past the end of the run" in _error_line([str(good_run), "--times", "0.5,3"])


def test_bad_run_directory_prints_no_traceback(good_run):
    (good_run / "particles.h5").write_bytes(b"not an hdf5 file")
    proc = subprocess.run([sys.executable, "-m", "mps_cli.cli", "postprocess", str(good_run)], capture_output=True, text=True)
    assert proc.returncode != 0
    assert "Traceback" not in proc.stderr
    assert proc.stderr.startswith("error: ") and len(proc.stderr.strip().splitlines()) == 1


def test_incomplete_last_snapshot_is_skipped(good_run):
    """A run killed while writing a snapshot: the writer marks finished ones complete; readers skip the rest."""
    with h5py.File(good_run / "particles.h5", "a") as f:
        for name in f["snapshots"]:
            f["snapshots"][name].attrs["complete"] = 1
        g = f.create_group("snapshots/000002")
        g.attrs.update({"time": 1.0, "step": 2, "status": "ok"})
        g["position"] = f["snapshots/000001/position"][()]
    run = load_run(good_run)
    assert list(run.times) == [0.0, 0.5] and run.skipped == ["000002"]


# --------------------------------------------------------------------------
# Resolution-independent measures: fixed windows of ground, not particle counts
# --------------------------------------------------------------------------
def _top_row(l0, disp, x_a=XA, x_end=1.7):
    """Synthetic top row of sand (y = 0.3 m) from A to the upstream end on the lattice of spacing l0, each particle
    moved by disp(b) towards -x (b: its initial distance behind A, m); returns (p0, p, idx)."""
    x0 = np.arange(x_a + 0.5 * l0, x_end, l0)
    p0 = np.column_stack([x0, np.full_like(x0, 0.3)])
    p = p0.copy()
    p[:, 0] -= disp(x0 - x_a)
    return p0, p, np.arange(len(x0))


def test_displacement_at_a_measures_the_same_ground_at_every_spacing():
    """A displacement falling linearly behind A, d(b) = 0.2 - 2 b (m): the median over the default 0-3 cm window is
    d(1.5 cm) = 0.17 m at every spacing whose lattice is symmetric in the window; the former three-particle rule
    took d(1.5 l0): 0.17 m at l0 = 0.01 but 0.185 m at 0.005 (the issue's spacing-dependent measure)."""
    from mps_cli.postprocess import surface as sf

    for l0 in (0.01, 0.005, 0.0025):
        p0, p, idx = _top_row(l0, lambda b: 0.2 - 2.0 * b)
        assert sf.displacement_at(p0, p, idx, XA, sf.A_WINDOW, -1.0) == pytest.approx(0.17, abs=1e-12)
        three = np.median((p0[:3, 0] - p[:3, 0]))
        assert three == pytest.approx(0.2 - 2.0 * 1.5 * l0, abs=1e-12)
    # a spacing coarser than the window: the particle nearest A
    p0, p, idx = _top_row(0.05, lambda b: 0.2 - 2.0 * b)
    assert sf.displacement_at(p0, p, idx, XA, sf.A_WINDOW, -1.0) == pytest.approx(0.2 - 2.0 * 0.025, abs=1e-12)


def test_slope_of_a_rough_surface_is_the_same_at_two_spacings():
    """A 20 deg surface over 0.3 m behind A with particle-scale roughness (every other column 0.4 l0 lower): with
    the profile's bins fixed in metres the fitted slope is 20 deg within 0.5 deg at l0 = 0.01 and 0.005 m, and the
    plateau (a rigid 0.05 m shift behind 0.4 m) is exact."""
    from mps_cli.postprocess import surface as sf

    slopes = []
    for l0 in (0.01, 0.005):
        xs, ys = [], []
        for k, x in enumerate(np.arange(0.3 + 0.5 * l0, 1.2, l0)):
            top = 0.1 + min(x - 0.3, 0.3) * math.tan(math.radians(20.0)) - (0.4 * l0 if k % 2 else 0.0)
            for y in np.arange(0.5 * l0, top, l0):
                xs.append(x)
                ys.append(y)
        xs, ys = np.array(xs), np.array(ys)
        c, h = sf.surface_profile(xs, ys, l0, 0.0, 1.7, keep_empty=True, width=sf.PROFILE_BIN)
        assert np.nanmin(np.diff(c)) == pytest.approx(max(sf.PROFILE_BIN, 2 * l0))
        slopes.append(sf.slope_angle(c, h, 0.3, (0.03, 0.27), flow_direction=-1.0))
    assert slopes[0] == pytest.approx(20.0, abs=0.5) and slopes[1] == pytest.approx(20.0, abs=0.5), slopes
    assert abs(slopes[0] - slopes[1]) < 0.5
    p0, p, idx = _top_row(0.005, lambda b: np.where(b > 0.4, 0.05, 0.1))
    assert sf.plateau_displacement(p0, p, idx, XA, (0.4, 1.2), -1.0) == pytest.approx(0.05, abs=1e-12)


def test_summary_states_the_windows_and_definitions(tmp_path):
    """summary.json carries the windows in metres (the case's a_window and profile_bin honoured) and the definition
    of every lateral measure."""
    raw = lateral_raw()
    raw["postprocess"].update(a_window=[0.0, 0.05], near_a_window=[0.05, 0.12], profile_bin=0.04)
    translated_run(tmp_path / "run", 0.02, raw=raw)
    postprocess_run(tmp_path / "run", echo=None, plots=False)
    lat = json.loads((tmp_path / "run" / "post" / "summary.json").read_text())["lateral"]
    cfg = lat["config"]
    assert cfg["a_window_m_behind_a"] == [0.0, 0.05] and cfg["profile_bin_m"] == 0.04
    assert cfg["near_a_window_m_behind_a"] == [0.05, 0.12]
    assert cfg["slope_window_m_behind_a"] == [0.0, 0.3]
    assert set(cfg["definitions"]) == {"displacement", "disp_a", "disp_near_a", "plateau", "profile", "slope"}
    assert set(lat["definitions"]) == {"disp_a", "disp_near_a", "plateau", "slope"}
    assert all(m["disp_near_a"] is not None for m in lat["metrics"])


ROOT_DIR = Path(__file__).resolve().parent.parent


def test_convergence_order_and_richardson_estimate():
    """f(h) = 0.2 - 3 h^1.5 sampled at three spacings: the observed order is 1.5 and the estimate 0.2."""
    from mps_cli.validation import hamada1998 as conv

    h = [0.01, 0.00625, 0.005]
    p, f_inf = conv.observed_order(h, [0.2 - 3.0 * x ** 1.5 for x in h])
    assert p == pytest.approx(1.5, abs=1e-6) and f_inf == pytest.approx(0.2, abs=1e-9)
    assert all(math.isnan(v) for v in conv.observed_order(h, [0.1, 0.2, 0.1]))  # not monotone: no estimate


def test_convergence_profile_difference_removes_the_initial_offset():
    """Two synthetic profiles on different bins whose initial heights differ by l0/2 (as at two spacings) and whose
    elevation changes differ by 3 mm at x = 0.5 m only: the difference is 3 mm there, the offset taken out."""
    from mps_cli.validation import hamada1998 as conv

    x1, x2 = np.linspace(0.0, 1.0, 51), np.linspace(0.0, 1.0, 101)
    change = lambda x: 0.05 * np.sin(np.pi * x)  # noqa: E731
    r1 = {"profile_x": x1, "profile": [np.full(51, 0.295), 0.295 + change(x1) + 0.003 * (np.abs(x1 - 0.5) < 1e-9)]}
    r2 = {"profile_x": x2, "profile": [np.full(101, 0.2975), 0.2975 + change(x2)]}
    d, at = conv.profile_difference(r1, r2, 0)
    assert d == pytest.approx(0.003, abs=1e-9) and at == pytest.approx(0.5)


def test_convergence_study_on_the_tiny_spreading_case(tmp_path):
    """hamada1998.convergence_study runs the tiny case at two spacings and writes its table, figure and checks."""
    from mps_cli.validation.hamada1998 import convergence_study

    out = tmp_path / "conv"
    summary = convergence_study(out, ROOT_DIR / "tests" / "data" / "spreading_tiny.toml", (0.02, 0.01), times=[0.2])
    for f in ("convergence.csv", "convergence.md", "convergence.json", "convergence.png"):
        assert (out / f).is_file(), f
    saved = json.loads((out / "convergence.json").read_text())
    assert [r["l0_m"] for r in saved["rows"]] == [0.02, 0.01] == [c[0] for c in summary["curves"]]
    pair = saved["finest_pair"][0]
    assert pair["time"] == 0.2 and {"curve_max_diff_m", "curve_max_diff_behind_corner_m",
                                    "profile_change_max_diff_m"} <= set(pair)
