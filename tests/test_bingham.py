"""Regularised Bingham rheology (mps_cli/rheology/) and the implicit viscous solve (mps_cli/viscous.py).

Validation: the 2D viscoplastic slump of cases/bingham_slump.toml against the final shallow-layer profile of
Liu & Mei (1989, J. Fluid Mech. 207:505), h(x) = sqrt(2 tau_y (x_N - x) / (rho g)).
"""

from __future__ import annotations

import math

import h5py
import meshio
import numpy as np
import pytest

from mps_cli import operators as op
from mps_cli import rheology as rheo
from mps_cli.rheology import kinematics, rate, stress, viscoplastic
from mps_cli.case import CaseError, case_to_dict, load_case, parse_case
from mps_cli.neighbors import neighbor_list
from mps_cli.output.hdf5 import read_snapshots
from mps_cli.particles import build_particles
from mps_cli.run import resume_run, run_case
from mps_cli.simulation import Simulation
from mps_cli.stepper import VISCOSITY_MODES, Constants, predict
from mps_cli.viscous import ImplicitViscosity

from .helpers import CASES

L0 = 0.01


def lattice(nx, ny, l0=L0):
    x, y = np.meshgrid(np.arange(nx) * l0, np.arange(ny) * l0, indexing="ij")
    return np.ascontiguousarray(np.stack([x.ravel(), y.ravel()], axis=1))


def interior(pos, margin):
    lo, hi = pos.min(0), pos.max(0)
    return np.all((pos > lo + margin) & (pos < hi - margin), axis=1)


# ------------------------------------------------------------------ strain rate
@pytest.mark.parametrize("field, exact", [
    (lambda x, y: (3.0 * y, 0.0 * x), 3.0),  # simple shear u = (s y, 0): gamma_dot = s
    (lambda x, y: (2.0 * x, -2.0 * y), 4.0),  # pure extension (e x, -e y): sqrt(2 D:D) = 2 e
    (lambda x, y: (1.0 * y + 0.5, -1.0 * x), 0.0),  # rigid rotation and translation: no strain rate
])
def test_shear_rate_of_linear_fields_is_exact_in_the_interior(field, exact):
    """On a full lattice sum (d/n0) w r (x) r / r^2 = I, so the MPS velocity gradient of a linear field is exact
    (analytic value; round-off tolerance)."""
    pos = lattice(21, 21)
    re = 2.1 * L0
    n0, _, _ = op.lattice_constants(re, L0, 2)
    vel = np.stack(field(pos[:, 0], pos[:, 1]), axis=1).astype(np.float64)
    kind = np.zeros(len(pos), dtype=np.int8)
    start, index = neighbor_list(pos, re)
    inner = interior(pos, re)
    for min_eigen in (0.0, kinematics.CORRECTION_MIN_EIGEN):  # plain and corrected gradient agree on a full lattice
        g = kinematics.shear_rate(pos, vel, kind, start, index, re, n0, min_eigen)
        assert np.allclose(g[inner], exact, rtol=1e-10, atol=1e-10)


def test_corrected_shear_rate_is_exact_on_a_disordered_lattice():
    """With the corrective matrix the gradient of a linear field is exact on any arrangement (Khayyer & Gotoh 2011);
    the plain MPS sum is not (it is the reason for the correction)."""
    rng = np.random.default_rng(1)
    pos = np.ascontiguousarray(lattice(21, 21) + rng.uniform(-0.2, 0.2, (441, 2)) * L0)
    re = 2.1 * L0
    n0, _, _ = op.lattice_constants(re, L0, 2)
    vel = np.stack([3.0 * pos[:, 1], np.zeros(len(pos))], axis=1)
    kind = np.zeros(len(pos), dtype=np.int8)
    start, index = neighbor_list(pos, re)
    inner = interior(pos, re)
    g = kinematics.shear_rate(pos, vel, kind, start, index, re, n0, kinematics.CORRECTION_MIN_EIGEN)
    plain = kinematics.shear_rate(pos, vel, kind, start, index, re, n0, 0.0)
    assert np.allclose(g[inner], 3.0, rtol=1e-9)
    assert np.abs(plain[inner] - 3.0).max() > 0.05


# ------------------------------------------------------------------ effective viscosity
def test_papanastasiou_limits():
    """nu_eff = nu_p + tau_y/(rho gamma) (1 - exp(-m gamma)) (Papanastasiou 1987): tau_y = 0 gives nu_p; gamma -> 0
    gives nu_p + tau_y m / rho; large gamma gives the Bingham law nu_p + tau_y/(rho gamma); the cap holds."""
    gam = np.array([0.0, 1e-12, 1e-6, 1e-3, 0.1, 1.0, 10.0, 1e3, 1e6])
    n = gam.size
    material, kind = np.zeros(n, dtype=np.int32), np.zeros(n, dtype=np.int8)
    model = np.array([viscoplastic.BINGHAM])
    nu0 = np.full(n, -1.0)
    NO_STRAIN, NO_GAMMA_C = np.zeros(n), np.array([np.inf])  # no solidification

    def nu(tau_over_rho, nu_p=0.01, m=100.0, cap=np.inf):
        return viscoplastic.effective_viscosity(gam, material, kind, nu0, model, np.array([nu_p]), np.array([tau_over_rho]),
                                        np.array([m]), np.array([cap]), np.zeros(n), NO_STRAIN, NO_GAMMA_C)

    assert np.array_equal(nu(0.0), np.full(n, 0.01))
    v = nu(0.05)
    assert v[0] == pytest.approx(0.01 + 0.05 * 100.0, rel=1e-12) and v[1] == pytest.approx(v[0], rel=1e-9)
    exact = 0.01 + 0.05 * -np.expm1(-100.0 * gam[2:]) / gam[2:]
    assert np.allclose(v[2:], exact, rtol=1e-12)
    assert v[-1] == pytest.approx(0.01 + 0.05 / 1e6, rel=1e-9)  # m gamma >> 1: Bingham
    assert np.all(np.diff(v) <= 0)  # shear thinning
    capped = nu(0.05, cap=1.0)
    assert capped.max() == 1.0 and np.array_equal(capped, np.minimum(v, 1.0))
    # walls (kind != 0) and other materials keep the viscosity they had
    kind[0], material[1] = 1, -1
    other = viscoplastic.effective_viscosity(gam, material, kind, nu0, model, np.array([0.01]), np.array([0.05]),
                                     np.array([100.0]), np.array([np.inf]), np.zeros(n), NO_STRAIN, NO_GAMMA_C)
    assert other[0] == -1.0 and other[1] == -1.0
    # a per-particle yield stress (liquefied) adds to the material's
    per = viscoplastic.effective_viscosity(gam, np.zeros(n, dtype=np.int32), np.zeros(n, dtype=np.int8), nu0, model,
                                   np.array([0.01]), np.array([0.0]), np.array([100.0]), np.array([np.inf]),
                                   np.full(n, 0.05), NO_STRAIN, NO_GAMMA_C)
    assert np.array_equal(per, v)
    # a particle whose accumulated strain has reached the critical strain is solid: the cap, whatever its rate
    strain = np.where(np.arange(n) % 2 == 0, 0.5, 0.1)
    solid = viscoplastic.effective_viscosity(gam, np.zeros(n, dtype=np.int32), np.zeros(n, dtype=np.int8), nu0, model,
                                     np.array([0.01]), np.array([0.05]), np.array([100.0]), np.array([7.0]),
                                     np.zeros(n), strain, np.array([0.3]))
    assert np.array_equal(solid, np.where(strain >= 0.3, 7.0, np.minimum(v, 7.0)))


# ------------------------------------------------------------------ implicit viscous solve
def _box(nx, ny, ring):
    """A full lattice; the outer `ring` rows are wall particles (kind 1), the rest fluid."""
    pos = lattice(nx, ny)
    kind = np.where(interior(pos, (ring - 0.5) * L0), 0, 1).astype(np.int8)
    order = np.argsort(kind, kind="stable")  # fluid first, as the project orders particles
    return np.ascontiguousarray(pos[order]), kind[order]


def test_implicit_solve_is_backward_euler_of_the_mps_laplacian_for_a_sine_mode():
    """u = sin(k x) is an eigenvector of the MPS Laplacian on a full lattice, with eigenvalue -k_h^2,
    k_h^2 = (2d/(n0 lambda)) sum_j w_j (1 - cos(k x_j)). With the walls (4 rows, more than re_lap) held at the
    new exact value, one backward-Euler step of dt gives u* = sin(k x) / (1 + nu dt k_h^2) at every fluid particle
    (reference: the discrete equations themselves; tolerance: the solve's 1e-10), at 50x the explicit limit. And
    k_h^2 is the continuous k^2 to 1% at 40 l0 per wavelength (consistency of the MPS Laplacian: the error is
    second order in k l0, -0.57% here)."""
    re = 3.1 * L0
    n0, lam, _ = op.lattice_constants(re, L0, 2)
    pos, kind = _box(40, 12, 4)
    k = 2 * np.pi / (40 * L0)
    off = lattice(9, 9) - 4 * L0
    r = np.linalg.norm(off, axis=1)
    w = np.where((r > 0) & (r < re), re / np.where(r > 0, r, 1) - 1, 0.0)
    kh2 = 4.0 / (n0 * lam) * np.sum(w * (1 - np.cos(k * off[:, 0])))
    assert kh2 == pytest.approx(k * k, rel=0.01)
    nu = 0.05
    dt = 50 * lam / (4 * nu)  # 50x the forward-Euler limit lambda / (2 d nu)
    decay = 1.0 / (1.0 + nu * dt * kh2)
    vel = np.zeros_like(pos)
    vel[:, 0] = np.sin(k * pos[:, 0])
    vel[kind != 0, 0] *= decay  # Dirichlet walls at the new value
    start, index = neighbor_list(pos, re)
    rho = np.full(len(pos), 1000.0)
    for mode in VISCOSITY_MODES.values():
        iv = ImplicitViscosity(2, n0, lam, re, mode)
        u, x = iv.predict(pos, vel, kind, np.full(len(pos), nu), rho, start, index, np.zeros(2), dt)
        fluid = kind == 0
        assert np.allclose(u[fluid, 0], np.sin(k * pos[fluid, 0]) * decay, rtol=0, atol=1e-8)
        assert np.abs(u[fluid, 1]).max() < 1e-12
        assert np.array_equal(u[~fluid], vel[~fluid]) and np.array_equal(x[~fluid], pos[~fluid])


@pytest.mark.parametrize("mode", list(VISCOSITY_MODES))
def test_implicit_equals_explicit_for_small_dt(mode):
    """Backward and forward Euler of the same operator (operators.viscous_acceleration, same pair viscosity and
    walls) differ by O(dt^2) per step: their difference, relative to the viscous change dt |a|, is O(dt nu / lambda)."""
    rng = np.random.default_rng(3)
    re = 3.1 * L0
    n0, lam, _ = op.lattice_constants(re, L0, 2)
    pos, kind = _box(20, 20, 4)
    pos = np.ascontiguousarray(pos + np.where(kind[:, None] == 0, rng.uniform(-0.1, 0.1, pos.shape) * L0, 0.0))
    vel = np.where(kind[:, None] == 0, rng.normal(size=pos.shape), 0.0)
    nu = np.where(kind == 0, rng.uniform(0.01, 0.1, len(pos)), 0.0)
    rho = np.where(kind == 0, rng.uniform(1000, 2000, len(pos)), 1500.0)
    g = np.array([0.0, -9.81])
    start, index = neighbor_list(pos, re)
    m = VISCOSITY_MODES[mode]
    iv = ImplicitViscosity(2, n0, lam, re, m)
    errs = []
    for frac in (1e-3, 1e-4):
        dt = frac * lam / (4 * 0.1)
        acc = op.viscous_acceleration(pos, vel, kind, nu, rho, start, index, re, n0, lam, m)
        ue, xe = predict(pos, vel, acc, kind, g, dt)
        ui, xi = iv.predict(pos, vel, kind, nu, rho, start, index, g, dt)
        errs.append(np.abs(ui - ue).max() / (dt * np.abs(acc).max()))
    assert errs[0] < 1e-2 and errs[1] < 1e-3 and errs[1] < 0.2 * errs[0]  # first order in dt, as O(dt^2)/dt


def test_smoothed_acceleration_keeps_a_uniform_field_and_averages_noise():
    """viscous.smoothed_acceleration: a uniform field (the weight, -g) is kept exactly, a particle-scale random
    field is damped (the mean of about 13 neighbours within re = 2.1 l0), walls get zero."""
    from mps_cli.viscous import smoothed_acceleration

    pos, kind = _box(20, 20, 3)
    re = 2.1 * L0
    start, index = neighbor_list(pos, re)
    uniform = np.tile([0.0, 9.81], (len(pos), 1))
    out = smoothed_acceleration(pos, uniform, kind, start, index, re)
    fluid = kind == 0
    assert np.allclose(out[fluid], uniform[fluid], rtol=0, atol=1e-12) and not out[~fluid].any()
    noise = np.random.default_rng(1).normal(size=pos.shape)
    sm = smoothed_acceleration(pos, noise, kind, start, index, re)
    inner = fluid & interior(pos, 3 * L0)
    assert sm[inner].std() < 0.5 * noise[inner].std()


def _viscous_column_bottom_pressure(tmp_path, viscous_pressure):
    """Mean bottom-row pressure / rho g (H - y) of the still 0.3 m column of cases/hydrostatic.toml with a
    kinematic viscosity of 10 m^2/s (nu dt / l0^2 = 100) and the implicit viscous solve, over 0.75-1.0 s."""
    case = load_case(CASES / "hydrostatic.toml", ["materials.water.kinematic_viscosity=10.0",
                                                  "solver.viscosity_scheme=\"implicit\"", "time.end_time=1.0",
                                                  "time.output_interval=0.05", "output.vtu=false",
                                                  f"solver.viscous_pressure=\"{viscous_pressure}\""])
    out = tmp_path / viscous_pressure
    m = run_case(case, out, quiet=True)
    static, snaps = read_snapshots(out / "particles.h5", fields=("position", "pressure", "velocity"))
    fluid = static["kind"] == 0
    rho, g, l0 = case.materials[0].density, abs(case.gravity[1]), case.spacing
    ratios, speeds = [], []
    for t, _, s in snaps:
        if t < 0.75 - 1e-9:
            continue
        bottom = fluid & (s["position"][:, 1] < l0 + 1e-3)
        # reference: the weight of the water above the bottom row's centres (H = 0.3 m, mass-based as in
        # test_validation's hydrostatic test)
        ratios.append(s["pressure"][bottom].mean() / (rho * g * (0.3 - s["position"][bottom, 1].mean())))
        speeds.append(np.linalg.norm(s["velocity"][fluid], axis=1).max())
    assert m["completed"]
    return float(np.mean(ratios)), max(speeds)


def test_a_very_viscous_still_column_carries_its_weight_by_pressure(tmp_path):
    """The implicit viscous solve with the last step's pressure gradient (viscous.py, "Pressure in the viscous
    solve") leaves a still column of a very viscous fluid at hydrostatic pressure (Pascal: rho g h at depth h,
    the viscous stress of a fluid at rest is zero), within 2%. Without it (viscous_pressure = "none"), the split
    viscous step diffuses the weight into the no-slip walls before the projection: the bottom pressure is too
    low by more than 10% (at nu = 100 m^2/s it was 8% of rho g h)."""
    ratio, speed = _viscous_column_bottom_pressure(tmp_path, "previous")
    ratio_inc, speed_inc = _viscous_column_bottom_pressure(tmp_path, "incremental")
    ratio_none, _ = _viscous_column_bottom_pressure(tmp_path, "none")
    print(f"\nviscous still column (nu = 10 m^2/s): bottom pressure / rho g h = {ratio:.4f} with the previous "
          f"pressure gradient in the viscous solve (averaged), {ratio_inc:.4f} with the raw one (incremental), "
          f"{ratio_none:.4f} without; max speed {speed:.2e} / {speed_inc:.2e} m/s")
    assert abs(ratio - 1.0) <= 0.02 and abs(ratio_inc - 1.0) <= 0.02
    assert speed < 1e-3 and speed_inc < 1e-3  # m/s: at rest
    assert ratio_none < 0.9  # the split without it: the walls carry part of the weight


# ------------------------------------------------------------------ case keys
def _slump_raw(**rheology):
    from mps_cli.case import load_raw

    raw = load_raw(CASES / "bingham_slump.toml")
    raw["materials"]["mud"]["rheology"] = {"model": "bingham", "yield_stress": 50.0, **rheology}
    return raw


@pytest.mark.parametrize("rheology, message", [
    ({"model": "bingham"}, "rheology.yield_stress: missing required key"),
    ({"model": "bingham", "yield_stress": -1.0}, "rheology.yield_stress: must be >= 0"),
    ({"model": "bingham", "yield_stress": 10.0, "regularization": 0.0}, "rheology.regularization: must be > 0"),
    ({"model": "bingham", "yield_stress": 10.0, "max_viscosity": 1e-3}, "rheology.max_viscosity: must be >= the plastic"),
    ({"model": "bingham", "yield_stress": 10.0, "consolidation_coefficient": 1e-3},
     "rheology.consolidation_coefficient: only used with model = \"liquefied\" or model = \"granular\" or model = \"elastoplastic\" (model is 'bingham')"),
    ({"model": "newtonian", "yield_stress": 10.0}, "rheology.yield_stress: only used with model = \"bingham\""),
    ({"model": "liquefied", "consolidation_coefficient": 1e-3, "max_viscosity": 10.0},
     "rheology.max_viscosity: only used with a friction_angle"),
    ({"model": "bingham", "yield_stress": 10.0, "friction_angle": 30.0},
     "rheology.friction_angle: only used with model = \"liquefied\" or model = \"granular\" or model = \"elastoplastic\" (model is 'bingham')"),
    ({"model": "newtonian", "regularization": 10.0},
     "rheology.regularization: only used with model = \"liquefied\" or model = \"bingham\" or model = \"granular\" (model is 'newtonian')"),
    ({"model": "liquefied", "consolidation_coefficient": 1e-3, "friction_angle": 90.0},
     "rheology.friction_angle: must lie in [0, 90) degrees"),
    ({"model": "bingham", "yield_stres": 10.0}, "did you mean 'yield_stress'"),
    ({"model": "liquefied", "consolidation_coefficient": 1e-3, "critical_shear_strain": 0.5},
     "rheology.critical_shear_strain: only used with a friction_angle"),
    ({"model": "liquefied", "consolidation_coefficient": 1e-3, "friction_angle": 30.0, "critical_shear_strain": 0.0},
     "rheology.critical_shear_strain: must be > 0"),
    ({"model": "bingham", "yield_stress": 10.0, "critical_shear_strain": 0.5},
     "rheology.critical_shear_strain: only used with model = \"liquefied\" (model is 'bingham')"),
])
def test_bingham_keys_are_validated(rheology, message):
    inline = "{" + ", ".join(f"{k} = {v!r}".replace("'", '"') for k, v in rheology.items()) + "}"
    with pytest.raises(CaseError) as exc:
        load_case(CASES / "hamada1998.toml", [f"materials.sand.rheology={inline}"])
    assert "materials.sand.rheology" in str(exc.value) and message in str(exc.value), str(exc.value)
    assert "\n" not in str(exc.value)


def test_viscosity_scheme_defaults_and_bingham_needs_implicit():
    assert load_case(CASES / "hamada1998.toml").solver.viscosity_scheme == "explicit"
    assert load_case(CASES / "hamada1998.toml", ["solver.viscosity_scheme=\"implicit\""]).solver.viscosity_scheme == "implicit"
    raw = _slump_raw()
    del raw["solver"]["viscosity_scheme"]
    case = parse_case(raw, "slump")
    assert case.solver.viscosity_scheme == "implicit"  # switched on by the bingham material
    r = case.materials[0].rheology
    assert (r.yield_stress, r.plastic_viscosity, r.regularization, r.max_viscosity) == (50.0, 0.02, 1000.0, 1000.0)
    assert parse_case(case_to_dict(case), "again") == case  # the resolved case reads back the same
    raw["solver"]["viscosity_scheme"] = "explicit"
    with pytest.raises(CaseError, match=r"solver\.viscosity_scheme: \"explicit\" cannot carry .* 'mud'"):
        parse_case(raw, "slump")
    with pytest.raises(CaseError, match=r"solver\.viscosity_scheme: got 'semi'; allowed: explicit, implicit"):
        load_case(CASES / "hamada1998.toml", ["solver.viscosity_scheme=\"semi\""])


def test_implicit_scheme_drops_the_viscous_time_step_limit():
    from mps_cli.info import stability_report

    stiff = ["time.adaptive=true", "time.step=0.01", "materials.sand.kinematic_viscosity=0.1"]  # viscous limit binds
    explicit = load_case(CASES / "hamada1998.toml", stiff)
    implicit = load_case(CASES / "hamada1998.toml", stiff + ["solver.viscosity_scheme=\"implicit\""])
    se, si = (Simulation(c, build_particles(c)) for c in (explicit, implicit))
    c = Constants.from_case(explicit)
    assert se.stable_dt(0.0) == pytest.approx(min(explicit.time.step, c.viscous_dt_limit(0.1, 0.5),
                                                  c.courant_dt_limit(se.wave_speed, 0.2)))
    assert si.stable_dt(0.0) == pytest.approx(min(implicit.time.step, c.courant_dt_limit(si.wave_speed, 0.2)))
    assert si.stable_dt(0.0) > se.stable_dt(0.0)
    rep = stability_report(load_case(CASES / "hamada1998.toml", ["time.step=0.01", "solver.viscosity_scheme=\"implicit\""]))
    assert rep["viscous"] == math.inf and not any("viscous" in v for v in rep["violations"])


# ------------------------------------------------------------------ output and resume
def _tiny(end_time, vtu=True, solver="cg", **solver_keys):
    raw = _slump_raw()
    raw["solver"]["linear_solver"] = solver
    raw["solver"].update(solver_keys)
    raw["fluid"][0]["max"] = [0.05, 0.08]
    raw["tank"]["max"] = [0.2, 0.1]
    raw["time"].update(end_time=end_time, output_interval=0.01)
    raw["output"]["vtu"] = vtu
    return parse_case(raw, "tiny")


@pytest.mark.parametrize("solver", ["cg", "amg"])
def test_effective_viscosity_is_written_and_a_resumed_run_is_exact(tmp_path, solver):
    """HDF5 and VTU (and `mps export`) carry effective_viscosity (m^2/s); a run to T/2 resumed to T equals a run to
    T bit for bit."""
    run_case(_tiny(0.04, solver=solver), tmp_path / "full", quiet=True)  # amg: the viscous solve's hierarchy too
    run_case(_tiny(0.02, solver=solver), tmp_path / "half", quiet=True)
    assert resume_run(tmp_path / "half", ["time.end_time=0.04"], quiet=True)["completed"]
    with h5py.File(tmp_path / "full" / "particles.h5") as a, h5py.File(tmp_path / "half" / "particles.h5") as b:
        assert len(a["snapshots"]) == len(b["snapshots"]) == 5
        for name in a["snapshots"]:
            for k in ("position", "velocity", "effective_viscosity", "shear_strain"):
                assert np.array_equal(a["snapshots"][name][k][()], b["snapshots"][name][k][()]), (name, k)
        nu = a["snapshots/000004/effective_viscosity"][()]
        kind = a["particles/kind"][()]
        strain = a["snapshots/000004/shear_strain"][()]
    fluid = kind == 0
    assert np.all(nu[fluid] >= 0.005) and np.all(nu[fluid] <= 0.005 + 50.0)  # nu_p .. nu_p + tau_y m / rho
    assert np.all((nu[~fluid] == 0.0) | ((nu[~fluid] >= 0.005) & (nu[~fluid] <= 0.005 + 50.0)))  # walls: the fluid's
    assert np.any(nu[~fluid] > 0.0)
    assert np.all(strain[~fluid] == 0.0) and np.all(strain[fluid] >= 0.0) and strain.max() > 0.0
    mesh = meshio.read(tmp_path / "full" / "vtu" / "bingham_slump_000004.vtu")
    assert np.array_equal(mesh.point_data["effective_viscosity"], nu)
    assert np.array_equal(mesh.point_data["shear_strain"], strain)
    from mps_cli.export import export_vtu

    export_vtu(tmp_path / "full", tmp_path / "exported")  # `mps export` writes it too
    assert np.array_equal(meshio.read(tmp_path / "exported" / "bingham_slump_000004.vtu").point_data["effective_viscosity"], nu)


def test_filtered_velocity_is_an_exact_exponential_low_pass():
    """rheology.filter_velocity (solver.shear_rate_filter): a steady velocity is reached as 1 - exp(-t/T_f) whatever
    the steps; a velocity that flips sign every step (the particle jiggle of MPS) is cut to a / (2 - a) of its
    amplitude, a = 1 - exp(-dt/T_f): 1% at T_f = 50 dt."""
    u = np.array([[2.0, -1.0]])
    one = kinematics.filter_velocity(np.zeros_like(u), u, 0.3, 0.5)
    two = kinematics.filter_velocity(kinematics.filter_velocity(np.zeros_like(u), u, 0.1, 0.5), u, 0.2, 0.5)
    assert np.allclose(one, u * (1.0 - math.exp(-0.6)), rtol=1e-14) and np.allclose(two, one, rtol=1e-14)
    dt, t_f = 1e-3, 0.05
    ub = np.zeros((1, 2))
    for k in range(2000):
        ub = kinematics.filter_velocity(ub, (-1.0) ** k * u, dt, t_f)
    a = -math.expm1(-dt / t_f)
    assert np.allclose(np.abs(ub), a / (2.0 - a) * np.abs(u), rtol=1e-6)
    assert np.all(np.abs(ub) < 0.011 * np.abs(u))


def test_filtered_velocity_is_written_and_a_resumed_run_is_exact(tmp_path):
    """With solver.shear_rate_filter the filtered velocity is state: written to the HDF5 snapshots, restored by
    --resume (a run to T/2 resumed to T equals a run to T bit for bit), and the viscosity follows it (it differs
    from the unfiltered run's)."""
    run_case(_tiny(0.04, vtu=False, shear_rate_filter=0.01), tmp_path / "full", quiet=True)
    run_case(_tiny(0.02, vtu=False, shear_rate_filter=0.01), tmp_path / "half", quiet=True)
    run_case(_tiny(0.04, vtu=False), tmp_path / "plain", quiet=True)
    assert resume_run(tmp_path / "half", ["time.end_time=0.04"], quiet=True)["completed"]
    with h5py.File(tmp_path / "full" / "particles.h5") as a, h5py.File(tmp_path / "half" / "particles.h5") as b, \
            h5py.File(tmp_path / "plain" / "particles.h5") as c:
        for name in a["snapshots"]:
            for k in ("position", "velocity", "effective_viscosity", "filtered_velocity"):
                assert np.array_equal(a["snapshots"][name][k][()], b["snapshots"][name][k][()]), (name, k)
        assert "filtered_velocity" not in c["snapshots/000004"]
        ub, u = a["snapshots/000004/filtered_velocity"][()], a["snapshots/000004/velocity"][()]
        assert np.abs(ub).max() > 0.0 and not np.array_equal(ub, u)
        assert not np.array_equal(a["snapshots/000004/effective_viscosity"][()], c["snapshots/000004/effective_viscosity"][()])


def test_newtonian_runs_write_no_effective_viscosity(tmp_path):
    case = load_case(CASES / "dambreak.toml", ["time.end_time=0.002", "time.output_interval=0.002", "output.vtu=false"])
    run_case(case, tmp_path / "run", quiet=True)
    _, snaps = read_snapshots(tmp_path / "run" / "particles.h5")
    assert "effective_viscosity" not in snaps[-1][2]


# ------------------------------------------------------------------ validation: Liu & Mei (1989) slump
# cases/bingham_slump.toml against Liu & Mei's deposit is the benchmark mps_cli/validation/bingham_slump.py (its quick
# tier in tests/test_validate.py, the filtered shear rate in its full tier); here its measure on a built deposit.
def test_deposit_profile_reads_a_liu_mei_heap():
    """Particles stacked in l0-wide columns up to the Liu & Mei profile: the deposit's columns, front and heights
    come back (to l0/2 of a column's top particle) and the measure's front is the last column's right edge."""
    from mps_cli.validation.bingham_slump import deposit_profile, liu_mei

    l0, x_n, tau, rho, g = 0.01, 0.8, 78.48, 1000.0, 9.81
    cols = (np.arange(int(x_n / l0)) + 0.5) * l0
    h = liu_mei(cols, x_n, tau, rho, g)
    pos = np.array([(x, (k + 0.5) * l0) for x, hx in zip(cols, h) for k in range(max(int(hx / l0), 1))])
    pos = np.vstack([pos, [[1.1, 0.005]]])  # a detached particle beyond an empty column: not in the deposit
    xc, top, front, tip = deposit_profile(pos, l0)
    assert front == pytest.approx(x_n) and tip == pytest.approx(cols[-1]) and len(xc) == len(cols)
    assert np.all(np.abs(top - h) <= l0 + 1e-12)
    assert liu_mei(0.0, x_n, tau, rho, g) == pytest.approx(np.sqrt(2 * 0.008 * x_n), rel=1e-3)


# ------------------------------------------------------------------ liquefied: Mohr-Coulomb yield from effective stress
def _sand_block(ratio, cv=1e-6, phi=30.0, end_time=0.6, **extra):
    """A 0.1 m x 0.1 m liquefied sand block (1900 kg/m^3, nu = 1e-2 m^2/s) against the wall, phi = 30 degrees."""
    raw = {"case": {"name": "sand_block"}, "particles": {"spacing": L0}, "physics": {"gravity": [0.0, -9.81]},
           "materials": {"sand": {"density": 1900.0, "kinematic_viscosity": 1e-2, "rheology": {
               "model": "liquefied", "consolidation_coefficient": cv, "initial_pore_pressure_ratio": ratio,
               "friction_angle": phi, **extra}}},
           "fluid": [{"material": "sand", "min": [0.0, 0.0], "max": [0.1, 0.1]}],
           "tank": {"min": [0.0, 0.0], "max": [0.4, 0.15]},
           "time": {"end_time": end_time, "step": 2e-3, "adaptive": True, "output_interval": end_time},
           "solver": {"linear_solver": "cg", "viscosity_average": "harmonic"}, "output": {"vtu": False}}
    return parse_case(raw, "sand_block")


def test_liquefied_yield_stress_is_mohr_coulomb_of_the_effective_stress():
    """tau_y = max(sigma'_v0 - u_e, 0) tan(phi): none while fully liquefied, tan(phi) sigma'_v0 once drained."""
    case = _sand_block(1.0)
    assert case.solver.viscosity_scheme == "implicit" and rheo.active(case)
    r = case.materials[0].rheology
    assert (r.friction_angle, r.regularization, r.max_viscosity) == (30.0, 1000.0, 1000.0)
    assert parse_case(case_to_dict(case), "again") == case
    p = build_particles(case)
    c = Constants.from_case(case)
    rh = rate.Rheology(case, c.re_n, c.n0, c.re_lap)
    fluid = p.kind == 0
    assert np.array_equal(rh.yield_stress(p.material, p.kind, p.pore_pressure, p.effective_stress0), np.zeros(p.n))
    half = p.pore_pressure * 0.5
    tau = rh.yield_stress(p.material, p.kind, half, p.effective_stress0)
    assert np.allclose(tau[fluid], 0.5 * p.effective_stress0[fluid] * math.tan(math.radians(30.0)), rtol=1e-12)
    assert np.all(tau[~fluid] == 0.0) and tau.max() > 0
    # at rest and fully liquefied the viscosity is the kinematic viscosity (no strength), not the regularised plateau
    start, index = neighbor_list(p.position, c.re_lap)
    nu = rh.viscosity(p.position, p.velocity, p.kind, p.material, p.viscosity, start, index, start, index,
                      p.pore_pressure, p.effective_stress0)
    assert np.allclose(nu[fluid], 1e-2, rtol=1e-12)
    nu = rh.viscosity(p.position, p.velocity, p.kind, p.material, p.viscosity, start, index, start, index,
                      np.zeros(p.n), p.effective_stress0)  # drained: nu_p + tau_y m / rho
    assert np.allclose(nu[fluid], np.minimum(1e-2 + p.effective_stress0[fluid] * math.tan(math.radians(30.0)) * 1000.0
                                             / 1900.0, 1000.0), rtol=1e-12)
    with pytest.raises(CaseError, match=r"solver\.viscosity_scheme: \"explicit\" cannot carry"):
        raw = case_to_dict(case)
        raw["solver"]["viscosity_scheme"] = "explicit"
        parse_case(raw, "sand_block")


def test_current_effective_stress_is_the_mean_pressure_less_the_hydrostatic_pore_water():
    """effective_stress = "pressure": sigma' = Pbar - rho_w |g| (water_level - z) - u_e. For a linear pressure field the
    w-weighted neighbour mean Pbar of a full lattice is the particle's own value (exact); the water level defaults to
    the top of the other material's block, and the geostatic form stays the default."""
    case = _sand_block(0.5, effective_stress="pressure")
    r = case.materials[0].rheology
    assert (r.effective_stress, r.water_level) == ("pressure", 0.1)  # no water block: the sand's own top
    assert parse_case(case_to_dict(case), "again") == case
    assert _sand_block(0.5).materials[0].rheology.effective_stress == "geostatic"
    with pytest.raises(CaseError, match=r"rheology\.water_level: only used with effective_stress"):
        _sand_block(0.5, water_level=0.2)
    p = build_particles(case)
    c = Constants.from_case(case)
    rh = rate.Rheology(case, c.re_n, c.n0, c.re_lap)
    z = p.position[:, 1]
    pressure = 1900.0 * 9.81 * (0.1 - z)  # a linear field, continued into the walls
    start, index = neighbor_list(p.position, c.re_n)
    levels = np.full(p.n, 0.1)
    current = stress.current_effective_stress(p.position, pressure, p.kind, start, index, c.re_n, levels, rh.rho_w_g)
    x = p.position[:, 0]
    inner = (p.kind == 0) & (x > 3 * L0) & (x < 0.1 - 3 * L0) & (z > 3 * L0) & (z < 0.1 - 3 * L0)
    assert inner.sum() >= 9
    assert np.allclose(current[inner], (1900.0 - 1000.0) * 9.81 * (0.1 - z[inner]), rtol=1e-12)
    tau = rh.yield_stress(p.material, p.kind, p.pore_pressure, p.effective_stress0, current)
    expect = np.maximum(current - p.pore_pressure, 0.0) * math.tan(math.radians(30.0))
    assert np.allclose(tau[inner], expect[inner], rtol=1e-12) and tau[inner].max() > 0


def test_consolidated_sand_holds_a_steeper_slope_than_liquefied_sand():
    """The same block released fully liquefied (ratio 1, c_v so small nothing dissipates inside) and with its
    effective stress recovered (ratio 0): the strong block spreads less and stays higher after 0.6 s (measured:
    front 0.171 vs 0.200 m, top 0.084 vs 0.065 m)."""
    out = {}
    for ratio in (0.0, 1.0):
        case = _sand_block(ratio)
        p = build_particles(case)
        Simulation(case, p).run()
        f = p.kind == 0
        out[ratio] = (p.position[f, 0].max(), p.position[f, 1].max())
    print(f"\nsand block after 0.6 s: consolidated front {out[0.0][0]:.3f} m, top {out[0.0][1]:.3f} m; "
          f"liquefied front {out[1.0][0]:.3f} m, top {out[1.0][1]:.3f} m")
    assert out[0.0][0] < out[1.0][0] - 2 * L0 and out[0.0][1] > out[1.0][1] + L0


def _submerged_sand_block(effective_stress):
    """A drained (ratio 0) 0.1 m x 0.1 m sand block against the wall under 0.1 m of water, phi = 30 degrees."""
    raw = {"case": {"name": "submerged_block"}, "particles": {"spacing": L0}, "physics": {"gravity": [0.0, -9.81]},
           "materials": {"sand": {"density": 1900.0, "kinematic_viscosity": 1e-2, "rheology": {
               "model": "liquefied", "consolidation_coefficient": 1e-6, "initial_pore_pressure_ratio": 0.0,
               "friction_angle": 30.0, "effective_stress": effective_stress}},
               "water": {"density": 1000.0, "kinematic_viscosity": 1e-6}},
           "fluid": [{"material": "sand", "min": [0.0, 0.0], "max": [0.1, 0.1]},
                     {"material": "water", "min": [0.1, 0.0], "max": [0.4, 0.2]},
                     {"material": "water", "min": [0.0, 0.1], "max": [0.1, 0.2]}],
           "tank": {"min": [0.0, 0.0], "max": [0.4, 0.25]},
           "time": {"end_time": 1.0, "step": 2e-3, "adaptive": True, "output_interval": 0.25},
           "solver": {"linear_solver": "cg", "viscosity_average": "harmonic", "gradient_correction": False,
                      "collision_distance": 0.9}, "output": {"vtu": False}}
    return parse_case(raw, "submerged_block")


def test_a_drained_face_is_weaker_with_the_current_effective_stress():
    """Rankine: a vertical face of cohesionless soil cannot stand, while a cohesion c holds it up to H_c = 4 c / gamma'
    (Terzaghi 1943). With the geostatic sigma'_v0 the drained block's strength acts as a cohesion growing with depth,
    tau_y = gamma' z tan(phi) = 0.58 gamma' z against the gamma' z / 2 a vertical face needs: the face should stand,
    with a margin of only 1.15, and the regularised law creeps (front +0.015 m in 1 s; +0.008 m before the
    pressure in the viscous solve, viscous.py, when part of the weight hung on the wall). With the current effective
    stress the block creeps out at its foot (+0.032 m in 1 s) but does not collapse as Rankine has it (docs/limitations.md,
    Known limitations). What is tested is the direction: the face is weaker with the current effective stress, by
    more than a particle spacing in 1 s."""
    out = {}
    for mode in ("geostatic", "pressure"):
        case = _submerged_sand_block(mode)
        assert case.materials[0].rheology.water_level == (0.2 if mode == "pressure" else None)  # the water's top
        p = build_particles(case)
        sand = (p.kind == 0) & (p.material == 0)
        x0 = p.position[sand, 0].max()
        base = []  # mean pressure of the sand's bottom row near the wall (Pa), every 0.25 s

        def record(parts, t, step):
            b = sand & (parts.position[:, 1] < 1.5 * L0) & (parts.position[:, 0] < 0.05)
            if t > 0:
                base.append(parts.pressure[b].mean())

        Simulation(case, p, on_output=record).run()
        out[mode] = p.position[sand, 0].max() - x0
        print(f"\n{mode}: base pressure {min(base):.0f}-{max(base):.0f} Pa (hydrostatic water {1000 * 9.81 * 0.195:.0f}, "
              f"full overburden {1000 * 9.81 * 0.2 + 900 * 9.81 * 0.095:.0f})", end="")
    print(f"\nsubmerged drained block after 1 s: front +{out['geostatic']:.3f} m with the geostatic strength, "
          f"+{out['pressure']:.3f} m with the current effective stress")
    assert out["pressure"] > out["geostatic"] + L0  # weaker: it creeps out by more than a particle spacing more


# ------------------------------------------------------------------ liquefied: solidification at a critical strain
def test_shear_strain_accumulates_the_shear_rate_and_solidifies_at_the_critical_strain():
    """Simple shear u = (s y, 0) on the initial lattice: the interior's shear rate is s (exact, see above), so after
    k steps of dt its strain is k s dt to round-off; particles reach gamma_c = 0.05 after 5 steps of s dt = 0.01 and
    from then on keep max_viscosity, whatever their shear rate."""
    case = _sand_block(1.0, critical_shear_strain=0.05)
    assert case.materials[0].rheology.critical_shear_strain == 0.05
    assert parse_case(case_to_dict(case), "again") == case
    p = build_particles(case)
    assert p.shear_strain is not None and np.all(p.shear_strain == 0.0)
    c = Constants.from_case(case)
    rh = rate.Rheology(case, c.re_n, c.n0, c.re_lap)
    fluid = p.kind == 0
    x = p.position
    interior = fluid & (x[:, 0] > 3 * L0) & (x[:, 0] < 0.1 - 3 * L0) & (x[:, 1] > 3 * L0) & (x[:, 1] < 0.1 - 3 * L0)
    s_rate, dt = 2.0, 0.005  # 1/s, s: s dt = 0.01 per step
    vel = np.zeros_like(x)
    vel[fluid, 0] = s_rate * x[fluid, 1]
    start, index = neighbor_list(x, c.re_lap)
    strain = p.shear_strain
    for k in range(1, 8):
        nu = rh.viscosity(x, vel, p.kind, p.material, p.viscosity, start, index, start, index,
                          p.pore_pressure, p.effective_stress0, strain)
        solid = nu[interior] == 1000.0
        assert solid.all() == (k > 5) and (solid.any() == solid.all())  # solid from the step after gamma_c is reached
        strain = rh.strain(strain, p.material, p.kind, dt)
        assert np.allclose(strain[interior], k * s_rate * dt, rtol=1e-9)
    assert np.all(strain[~fluid] == 0.0)


def test_solidification_stops_liquefied_sand_earlier():
    """The fully liquefied block of the test above released with and without a critical strain: with gamma_c = 1
    the sand that has sheared that much solidifies, so the block spreads less (measured front after 0.6 s: 0.215 m
    without, 0.130 m with; median strain without 1.9)."""
    fronts = {}
    for gamma_c in (None, 1.0):
        case = _sand_block(1.0, **({} if gamma_c is None else {"critical_shear_strain": gamma_c}))
        p = build_particles(case)
        Simulation(case, p).run()
        f = p.kind == 0
        fronts[gamma_c] = p.position[f, 0].max()
        if gamma_c is not None:
            solid = p.shear_strain[f] >= gamma_c
            assert solid.any() and not solid.all()  # some sand solidified, not all of it
    print(f"\nliquefied block after 0.6 s: front {fronts[None]:.3f} m without, {fronts[1.0]:.3f} m with gamma_c = 1")
    assert fronts[1.0] < fronts[None] - 2 * L0


def test_dilatant_solidification_drains_the_sheared_sand():
    """solidification = "dilatant": past gamma_c a particle's excess pore pressure is zero from then on (it is
    drained, consolidation.py) and its viscosity still follows the Mohr-Coulomb law (no max_viscosity). The fully
    liquefied block released with gamma_c = 1 and c_v = 1e-6 m^2/s (so that besides its surface only the dilated
    sand drains): the sheared sand regains its strength, so the block spreads less than without (measured front
    after 0.6 s: 0.215 m without, 0.188 m with; rigid solidification at the same gamma_c: 0.130 m)."""
    case = _sand_block(1.0, critical_shear_strain=1.0, solidification="dilatant")
    assert case.materials[0].rheology.solidification == "dilatant"
    assert parse_case(case_to_dict(case), "again") == case
    with pytest.raises(CaseError, match=r"rheology\.solidification: only used with a critical_shear_strain"):
        _sand_block(1.0, solidification="dilatant")
    fronts = {}
    for extra in ({}, {"critical_shear_strain": 1.0, "solidification": "dilatant"}):
        case = _sand_block(1.0, **extra)
        p = build_particles(case)
        Simulation(case, p).run()
        f = p.kind == 0
        fronts[bool(extra)] = p.position[f, 0].max()
        if extra:
            dilated = f & (p.shear_strain >= 1.0)
            assert dilated.any() and not dilated[f].all()
            assert np.all(p.pore_pressure[dilated] == 0.0)  # drained from the step it reached gamma_c
            assert np.all(p.viscosity[dilated] < 1000.0)  # not made rigid
    print(f"\nliquefied block after 0.6 s: front {fronts[False]:.3f} m without, {fronts[True]:.3f} m with dilatant "
          f"gamma_c = 1")
    assert fronts[True] < fronts[False] - L0
