"""Excess pore-pressure consolidation of a liquefied material (mps_cli/consolidation.py): the discrete operator,
the initial states, the case keys, output and resume, and the undrained overburden response. The validation against
Terzaghi's one-dimensional consolidation is the benchmark ``terzaghi`` (mps_cli/validation/terzaghi.py, run by
tests/test_validate.py); its layer is the one these tests use."""

from __future__ import annotations

import dataclasses
import os
import platform
import subprocess
import sys

import h5py
import meshio
import numpy as np
import pytest

from mps_cli import consolidation as cons
from mps_cli.case import CaseError, load_case, parse_case
from mps_cli.neighbors import neighbor_list
from mps_cli.particles import build_particles
from mps_cli.run import resume_run, run_case
from mps_cli.stepper import Constants, Stepper
from mps_cli.validation.terzaghi import RHO_SAT, H, W, layer_case, terzaghi_u

from .helpers import CASES, ROOT


def test_terzaghi_series_has_its_short_and_long_time_limits():
    """mps_cli/validation/terzaghi.terzaghi_u: early on the layer drains like a half-space, U = 2 sqrt(T_v / pi); late
    the first term of the series is all that is left, U = 1 - 8 / pi^2 exp(-pi^2 T_v / 4) (Terzaghi 1943)."""
    assert terzaghi_u(0.05)[0] == pytest.approx(2.0 * np.sqrt(0.05 / np.pi), abs=1e-8)
    assert terzaghi_u(1.0)[0] == pytest.approx(1.0 - 8.0 / np.pi**2 * np.exp(-np.pi**2 / 4.0), abs=1e-9)
    assert np.all(np.diff(terzaghi_u(np.linspace(0.01, 2.0, 50))) > 0)


# ------------------------------------------------------------------ the discrete operator
def test_backward_euler_keeps_a_uniform_field_without_drainage():
    """No drained particle: walls and other materials are impervious, so a uniform u_e stays uniform (and the
    matrix is symmetric with unit row sums)."""
    case = layer_case(0.01, 1.0)
    p = build_particles(case)
    c = Constants.from_case(case)
    start, index = neighbor_list(p.position, c.re_lap)
    cn = cons.Consolidation(case, c.n0_lap, c.lam, c.re_lap)
    u = np.where(p.material == 0, 1234.5, 0.0)
    no_surface = np.zeros(p.n, dtype=bool)
    A, rows, _ = cn.matrix(p.position, p.material, p.kind, no_surface, start, index, 0.01)
    assert rows.size == np.count_nonzero(p.material == 0) and abs(A - A.T).max() < 1e-12
    assert np.allclose(A @ np.ones(rows.size), 1.0, atol=1e-12)
    out = cn.step(p.position, p.material, p.kind, u, no_surface, start, index, 0.01)
    assert np.allclose(out[p.material == 0], 1234.5, rtol=1e-9)


def test_geostatic_initial_state_and_drainage_at_the_sand_water_interface():
    """Geostatic u_e0 = ratio (rho_sat - rho_w) g z below the sand surface; water carries none; under water
    the top sand row is drained by the interface (not by the free surface)."""
    l0 = 0.01
    case = layer_case(l0, 1e-3, profile="geostatic", water=0.05, ratio=0.8)
    p = build_particles(case)
    sand, water = p.material == 0, p.material == 1
    depth = H - p.position[sand, 1]
    assert np.allclose(p.effective_stress0[sand], (RHO_SAT - 1000.0) * 9.81 * depth, rtol=1e-12)
    assert np.allclose(p.pore_pressure[sand], 0.8 * p.effective_stress0[sand], rtol=1e-12)
    assert np.all(p.pore_pressure[~sand] == 0.0) and np.all(p.effective_stress0[water] == 0.0)
    assert np.allclose(cons.pore_pressure_ratio(p.pore_pressure, p.effective_stress0)[sand], 0.8)
    c = Constants.from_case(case)
    start, index = neighbor_list(p.position, c.re_lap)
    cn = cons.Consolidation(case, c.n0_lap, c.lam, c.re_lap)
    _, rows, row_of = cn.matrix(p.position, p.material, p.kind, np.zeros(p.n, dtype=bool), start, index, 1e-3)
    drained = sand & (row_of < 0)
    assert np.allclose(p.position[drained, 1], H - l0 / 2)  # exactly the top sand row, drained by the water
    assert drained.sum() == round(W / l0)


@pytest.mark.parametrize("rheology, message", [
    ({"model": "liquefied"}, "rheology.consolidation_coefficient: missing required key"),
    ({"model": "liquefied", "consolidation_coefficient": 0.0}, "rheology.consolidation_coefficient: must be > 0"),
    ({"model": "liquefied", "consolidation_coefficient": 1e-3, "initial_pore_pressure_ratio": 1.2},
     "rheology.initial_pore_pressure_ratio: must lie in [0.0, 1.0]"),
    ({"model": "newtonian", "consolidation_coefficient": 1e-3}, "only used with model = \"liquefied\""),
    ({"model": "herschel"}, "rheology.model: got 'herschel'; allowed: newtonian, liquefied, bingham"),
    ({"model": "liquefied", "consolidation_coeficient": 1e-3}, "did you mean 'consolidation_coefficient'"),
    ({"model": "liquefied", "consolidation_coefficient": 1e-3, "initial_pore_pressure": "linear"},
     "allowed: geostatic, uniform"),
])
def test_rheology_keys_are_validated(rheology, message):
    with pytest.raises(CaseError) as exc:
        load_case(CASES / "hamada1998.toml", [f"materials.sand.rheology={_inline(rheology)}"])
    assert "materials.sand.rheology" in str(exc.value) and message in str(exc.value), str(exc.value)
    assert "\n" not in str(exc.value)


def _inline(d):
    return "{" + ", ".join(f"{k} = {v!r}".replace("'", '"') for k, v in d.items()) + "}"


def test_liquefied_water_is_refused():
    with pytest.raises(CaseError, match=r"materials\.water\.density: 1000 kg/m\^3: model = \"liquefied\" needs"):
        load_case(CASES / "hamada1998.toml", ['materials.water.rheology={model = "liquefied", consolidation_coefficient = 1e-3}'])


# ------------------------------------------------------------------ output, resume
def test_pore_pressure_is_written_and_a_resumed_run_is_exact(tmp_path):
    """HDF5 and VTU carry pore_pressure and pore_pressure_ratio; `mps export` writes them too; a run to T/2
    resumed to T equals a run to T bit for bit (u_e is part of the checkpoint)."""
    from mps_cli.export import export_vtu

    full = layer_case(0.01, 0.02, end_time=0.04, profile="geostatic", output_interval=0.002, vtu=True)
    half = layer_case(0.01, 0.02, end_time=0.02, profile="geostatic", output_interval=0.002, vtu=True)
    run_case(full, tmp_path / "full", quiet=True)
    run_case(half, tmp_path / "half", quiet=True)
    m = resume_run(tmp_path / "half", ["time.end_time=0.04"], quiet=True)
    assert m["completed"] and "consolidation" in m["seconds_per_phase"]
    with h5py.File(tmp_path / "full" / "particles.h5") as a, h5py.File(tmp_path / "half" / "particles.h5") as b:
        assert len(a["snapshots"]) == len(b["snapshots"]) == 21
        for name in a["snapshots"]:
            for k in ("position", "pore_pressure", "pore_pressure_ratio"):
                assert np.array_equal(a["snapshots"][name][k][()], b["snapshots"][name][k][()]), (name, k)
        last = a["snapshots"]["000020"]
        u, ratio, kind = last["pore_pressure"][()], last["pore_pressure_ratio"][()], a["particles/kind"][()]
    assert u.max() > 0 and np.all(u[kind != 0] == 0.0) and 0.0 < ratio.max() <= 1.0 + 1e-12
    mesh = meshio.read(tmp_path / "full" / "vtu" / "consolidation_000020.vtu")
    assert np.array_equal(mesh.point_data["pore_pressure"], u)
    assert np.array_equal(mesh.point_data["pore_pressure_ratio"], ratio)
    export_vtu(tmp_path / "full", tmp_path / "exported")
    again = meshio.read(tmp_path / "exported" / "consolidation_000020.vtu")
    assert set(again.point_data) == set(mesh.point_data)
    assert np.array_equal(again.point_data["pore_pressure"], u)


# ------------------------------------------------------------------ newtonian: nothing changes
def test_newtonian_cases_never_enter_the_consolidation_phase(monkeypatch):
    def boom(*a, **k):
        raise AssertionError("consolidation entered for a newtonian case")

    monkeypatch.setattr(cons.Consolidation, "step", boom)
    monkeypatch.setattr(cons.Consolidation, "__init__", boom)
    explicit = load_case(CASES / "dambreak.toml", ['materials.water.rheology={model = "newtonian"}'])
    assert explicit == load_case(CASES / "dambreak.toml")  # an explicit newtonian table is the default
    p = build_particles(explicit)
    st = Stepper(explicit, p)
    for _ in range(3):
        st.step(p, 5e-4)
    assert st.consolidation is None and p.pore_pressure is None and "consolidation" not in st.timers


REFERENCE = ROOT / "tests" / "data" / "dambreak_20_steps.npz"
_SCRIPT = """
import sys, platform
import numpy as np, numba, llvmlite.binding as llvm
from mps_cli.case import load_case
from mps_cli.particles import build_particles
from mps_cli.stepper import Stepper
case = load_case(sys.argv[1], ["solver.gradient_correction=false", "solver.collision_distance=0.5"])  # the scheme of the stored run
p = build_particles(case)
st = Stepper(case, p)
for _ in range(20):
    st.step(p, 5e-4)
ref = np.load(sys.argv[2])
fp = f"{platform.machine()} {llvm.get_host_cpu_name()} numba {numba.__version__} numpy {np.__version__}"
d = max(float(np.abs(p.position - ref["position"]).max()), float(np.abs(p.velocity - ref["velocity"]).max()),
        float(np.abs(p.pressure - ref["pressure"]).max()) / 1e4)
print(d, int(fp == str(ref["fingerprint"])), st.consolidation is None)
"""


def test_dambreak_is_bit_identical_to_the_run_before_consolidation_existed():
    """cases/dambreak.toml with the paper's scheme (the default before the corrected gradient), 20 steps of 5e-4 s, one numba thread, against tests/data/dambreak_20_steps.npz (made
    with the code before this module, and remade when the pressure gradient's density-jump form changed its
    round-off by 3e-17 m; both commits in the file). Exact on the machine type that made it (same CPU
    model, numba and numpy); elsewhere the compiled kernels may round differently, so there within 1e-9."""
    env = {**os.environ, "NUMBA_NUM_THREADS": "1"}
    out = subprocess.run([sys.executable, "-c", _SCRIPT, str(CASES / "dambreak.toml"), str(REFERENCE)], env=env,
                         capture_output=True, text=True, check=True, cwd=ROOT).stdout.split()
    diff, same_machine, no_phase = float(out[0]), out[1] == "1", out[2] == "True"
    print(f"dam break, 20 steps: max difference from the stored run {diff:.3g} (same machine type: {same_machine}, "
          f"{platform.machine()})")
    assert no_phase
    assert diff == 0.0 if same_machine else diff < 1e-9


# ------------------------------------------------------------------ undrained response to the overburden (B = 1)
def test_overburden_of_the_initial_lattice_is_the_geostatic_stress_and_moves_with_the_particles():
    """overburden_stress at the initial positions is sigma'_v0 (rho_sat - rho_w) g z to round-off; moving the top
    particle of one column onto the top of another unloads the first column by rho' g l0 and loads the second by
    the same (the undrained change of u_e with overburden_response = "undrained", Skempton's B = 1)."""
    l0 = 0.01
    case = layer_case(l0, 1e-3, profile="geostatic", water=0.05)
    case = dataclasses.replace(case, materials=tuple(
        dataclasses.replace(m, rheology=dataclasses.replace(m.rheology, overburden_response="undrained"))
        if m.rheology.liquefied else m for m in case.materials))
    p = build_particles(case)
    c = Constants.from_case(case)
    cn = cons.Consolidation(case, c.n0_lap, c.lam, c.re_lap)
    sand = p.material == 0
    s = cons.overburden_stress(p.position, p.material, p.kind, cn.undrained, cn.buoyant_weight, l0)
    assert np.allclose(s[sand], p.effective_stress0[sand], rtol=1e-12, atol=1e-9)
    assert np.all(s[~sand] == 0.0)
    x = p.position.copy()
    col = lambda k: sand & (np.floor(x[:, 0] / l0) == k)  # noqa: E731
    top3 = np.flatnonzero(col(3))[np.argmax(x[col(3), 1])]
    moved = x.copy()
    moved[top3] = [5.5 * l0, H + 0.5 * l0]  # onto column 5
    du = cn.loading(x, moved, p.material, p.kind)
    rho_g_l0 = (RHO_SAT - 1000.0) * 9.81 * l0
    rest3 = col(3) & (np.arange(p.n) != top3)
    assert np.allclose(du[rest3], -rho_g_l0, rtol=1e-12)
    assert np.allclose(du[col(5)], rho_g_l0, rtol=1e-12)
    assert du[top3] == pytest.approx(0.0, abs=1e-9)  # the top of column 3 before, the top of column 5 after
    others = sand & ~col(3) & ~col(5)
    assert np.all(du[others] == 0.0) and np.all(du[~sand] == 0.0)


def _collapsing_block(response, end_time=0.3, dt=5e-4):
    """A fully liquefied 0.1 m x 0.1 m sand block (no friction angle: it flows with nu = 1e-2 m^2/s) against the wall
    of a 0.3 m tank, c_v so small (1e-6 m^2/s: c_v t / l0^2 = 0.003) that the block is undrained inside; fixed steps
    of dt (s). Returns (u_e / overburden stress at the end, particles) over the sand particles never drained
    (u_e = 0 after some step: on the free surface, which also flickers inside the spreading block)."""
    raw = {"case": {"name": "block"}, "particles": {"spacing": 0.01}, "physics": {"gravity": [0.0, -9.81]},
           "materials": {"sand": {"density": RHO_SAT, "kinematic_viscosity": 1e-2, "rheology": {
               "model": "liquefied", "consolidation_coefficient": 1e-6, "overburden_response": response}}},
           "fluid": [{"material": "sand", "min": [0.0, 0.0], "max": [0.1, 0.1]}],
           "tank": {"min": [0.0, 0.0], "max": [0.3, 0.15]},
           "time": {"end_time": end_time, "step": dt, "output_interval": end_time},
           "solver": {"linear_solver": "cg"}, "output": {"vtu": False}}
    case = parse_case(raw, "block")
    p = build_particles(case)
    st = Stepper(case, p)
    sand = (p.material == 0) & (p.kind == 0)
    never = sand & (p.pore_pressure > 0.0)
    for _ in range(round(end_time / dt)):
        st.step(p, dt)
        never &= p.pore_pressure != 0.0
    weight_ = (RHO_SAT - 1000.0) * 9.81
    s = cons.overburden_stress(p.position, p.material, p.kind, np.array([True]), np.array([weight_]), 0.01)
    return p.pore_pressure[never] / s[never], p


def test_undrained_response_keeps_flowing_liquefied_sand_at_the_pore_pressure_of_its_current_depth():
    """The block spreads to about 2/3 of its height in 0.3 s. With overburden_response = "undrained" (B = 1) its
    never-drained sand stays fully liquefied with respect to the overburden where it now is: u_e / sigma_v(current)
    = 1 within 3% (measured 0.991-1.000: the c_v diffusion); with "none" that sand keeps the excess pore pressure of
    its old depth, above the total overburden it now has (measured: u_e / sigma_v 1.35-7, median 2.0)."""
    r_undrained, p = _collapsing_block("undrained")
    height = p.position[p.material == 0, 1].max()
    r_none, _ = _collapsing_block("none")
    print(f"block height {height:.3f} m; u_e / sigma_v: undrained {np.percentile(r_undrained, [1, 50, 99])}, "
          f"none {np.percentile(r_none, [1, 50, 99])}")
    assert height < 0.075 and r_undrained.size > 30  # it has flowed; 55 of its 100 particles were never drained
    assert np.all(np.abs(r_undrained - 1.0) <= 0.03)
    assert np.percentile(r_none, 99) > 1.3
