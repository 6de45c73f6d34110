"""The granular (mu(I)) rheology: the law itself, the dilatancy's pore-pressure source, the case keys, the coupled
viscous term, the deposit measures and the granular state in the output. The dry collapse, the incline, the drained
slope and the immersed columns against their published figures are benchmarks (mps_cli/validation/granular_*.py and
immersed_collapse.py, run by tests/test_validate.py; docs/validation/granular-collapse.md)."""

import math
from pathlib import Path

import numpy as np
import pytest

from mps_cli.rheology import granular as rg
from mps_cli.rheology import rate
from mps_cli.case import CaseError, load_raw, parse_case

ROOT = Path(__file__).resolve().parent.parent
GRANULAR = rg.GRANULAR


def _kernel_args(**kw):
    """Per-material arrays of one granular material (index 0) for the kernels."""
    p = {"nu_base": 1e-5, "mu_s": 0.38, "dmu": 0.26, "x0": 0.3, "inertial": False, "d": 5e-4, "rho_s": 2450.0,
         "eta_f": 1e-3, "big_k": 0.0, "phi_c": 0.585, "m": 1000.0, "nu_max": 1e9, "rho": 1900.0, **kw}
    return {k: np.array([v]) for k, v in p.items()}


def _viscosity(gamma, p_eff, phi, **kw):
    a = _kernel_args(**kw)
    n = len(gamma)
    return rg.granular_viscosity(np.asarray(gamma, float), np.asarray(p_eff, float), np.asarray(phi, float),
                                 np.zeros(n, np.int32), np.zeros(n, np.int8), np.zeros(n), np.array([GRANULAR]),
                                 a["nu_base"], a["mu_s"], a["dmu"], a["x0"], a["inertial"], a["d"], a["rho_s"],
                                 a["eta_f"], a["big_k"], a["phi_c"], a["m"], a["nu_max"], a["rho"])


@pytest.mark.parametrize("inertial", [False, True])
def test_the_viscosity_carries_the_mu_of_I_stress(inertial):
    """Yielded (m gamma >> 1): rho (nu - nu_base) gamma = mu(I) p', mu(I) = mu_s + dmu I / (I0 + I), with I =
    gamma d sqrt(rho_s/p') or J = eta_f gamma / p' (Jop et al. 2006; Boyer et al. 2011), to round-off."""
    gamma = np.array([0.5, 5.0, 50.0, 500.0])
    p = np.array([100.0, 1000.0, 300.0, 2000.0])
    nu, number, tan_psi = _viscosity(gamma, p, np.full(4, 0.585), inertial=inertial)
    c = 5e-4 * np.sqrt(2450.0 / p) if inertial else 1e-3 / p
    i = c * gamma
    np.testing.assert_allclose(number, i, rtol=1e-12)
    mu = 0.38 + 0.26 * i / (0.3 + i)
    np.testing.assert_allclose(1900.0 * (nu - 1e-5) * gamma, mu * p, rtol=1e-9)
    assert np.all(tan_psi == 0.0)  # K = 0


def test_the_viscosity_is_finite_at_rest_and_the_base_one_without_contact_stress():
    """gamma -> 0: nu -> nu_base + (mu_s m + dmu c / I0) p' / rho (the regularised plug); p' = 0: nu_base."""
    nu, number, _ = _viscosity([0.0, 0.0], [500.0, 0.0], [0.58, 0.58])
    assert nu[0] == pytest.approx(1e-5 + (0.38 * 1000.0 + 0.26 * (1e-3 / 500.0) / 0.3) * 500.0 / 1900.0, rel=1e-12)
    assert nu[1] == 1e-5
    assert number[1] == rg.NUMBER_AT_ZERO_PRESSURE


def test_dilatancy_angle_sign_and_friction():
    """tan psi = K (phi - phi_c / (1 + sqrt(J))) (Pailha & Pouliquen 2009): dense dilates (> 0) and is stronger,
    loose contracts (< 0) and is weaker, by tan psi p' in the static part."""
    gamma, p = np.array([1.0, 1.0]), np.array([1000.0, 1000.0])
    phi = np.array([0.62, 0.55])
    nu, number, tan_psi = _viscosity(gamma, p, phi, big_k=4.0, m=1e6)
    phi_eq = 0.585 / (1 + np.sqrt(number))
    np.testing.assert_allclose(tan_psi, 4.0 * (phi - phi_eq), rtol=1e-12)
    assert tan_psi[0] > 0 > tan_psi[1]
    base, _, _ = _viscosity(gamma, p, phi, big_k=0.0, m=1e6)
    np.testing.assert_allclose(1900.0 * (nu - base) * gamma, tan_psi * p, rtol=1e-6)


def _dilatancy(u, stress, gamma, phi, modulus=1e6, dt=1e-3, big_k=4.0):
    a = _kernel_args(big_k=big_k)
    n = len(u)
    return rg.dilatancy_pore_pressure(np.asarray(u, float), np.asarray(stress, float), np.asarray(gamma, float),
                                      np.asarray(phi, float), np.zeros(n, np.int32), np.zeros(n, np.int8),
                                      np.array([True]), a["big_k"], np.array([modulus]), a["phi_c"], a["inertial"],
                                      a["d"], a["rho_s"], a["eta_f"], dt)


def test_the_pore_pressure_source_is_solved_backward_euler():
    """u_new = u + dt (-E_oed gamma K (phi - phi_eq(J(stress - u_new)))) to round-off; dense sand sucks (u falls),
    loose sand under load gains pore pressure; a stiff skeleton (E_oed dt gamma K >> p') drives tan psi to zero."""
    u = np.array([0.0, 0.0, 0.0])
    stress = np.array([1000.0, 1000.0, 1000.0])
    gamma = np.array([2.0, 2.0, 2.0])
    phi = np.array([0.62, 0.55, 0.57])
    e, dt = np.array([1e6, 1e6, 1e12]), 1e-3
    new = np.array([_dilatancy(u[i:i + 1], stress[i:i + 1], gamma[i:i + 1], phi[i:i + 1], e[i], dt)[0]
                    for i in range(3)])
    j = 1e-3 * gamma / np.maximum(stress - new, 1e-300)
    tan_psi = 4.0 * (phi - 0.585 / (1 + np.sqrt(j)))
    np.testing.assert_allclose(new[:2], (u - dt * e * gamma * tan_psi)[:2], rtol=1e-9, atol=1e-9)
    assert new[0] < 0 < new[1]
    assert abs(tan_psi[2]) < 1e-6


def test_volume_fraction_follows_the_dilation_rate():
    phi = np.array([0.6, 0.6])
    out = rg.dilate(phi, np.array([2.0, 2.0]), np.array([0.1, -0.1]), np.zeros(2, np.int32), np.zeros(2, np.int8),
                    np.array([GRANULAR]), 0.01)
    np.testing.assert_allclose(out, 0.6 * np.exp(-0.01 * 2.0 * np.array([0.1, -0.1])), rtol=1e-14)


def test_granular_pair_viscosity_takes_the_mean_pressure():
    """Between granular particles nu_ij = ((s_i + s_j)/2) H(nu_i/s_i, nu_j/s_j) (operators.granular_pair_viscosity):
    the harmonic mode's value where the pressures are equal; for the free-surface row (p' = rho g l0/2) and the row
    under it (3/2 rho g l0) at the same rate factor, the pressure between them, rho g l0, where the harmonic mean of
    the viscosities would give 3/4 of it."""
    from mps_cli.operators import granular_pair_viscosity, pair_viscosity
    assert granular_pair_viscosity(2.0, 3.0, 1900.0, 1900.0, 500.0, 500.0) == pytest.approx(
        pair_viscosity(2.0, 3.0, 1900.0, 1900.0, 2), rel=1e-14)
    f = 0.01  # nu / p', m^2/(s Pa)
    s_top, s_below = 0.5, 1.5
    nij = granular_pair_viscosity(f * s_top, f * s_below, 1470.0, 1470.0, s_top, s_below)
    assert nij == pytest.approx(f * 1.0, rel=1e-14)
    assert pair_viscosity(f * s_top, f * s_below, 1470.0, 1470.0, 2) == pytest.approx(f * 0.75, rel=1e-14)


# ------------------------------------------------------------------ case keys
def _case(**rheology):
    raw = load_raw(ROOT / "cases" / "granular_collapse.toml")
    raw["materials"]["beads"]["rheology"].update(rheology)
    for k in [k for k, v in rheology.items() if v is None]:
        del raw["materials"]["beads"]["rheology"][k]
    return parse_case(raw, "granular_collapse.toml")


@pytest.mark.parametrize("change, message", [
    ({"limit_friction_angle": 20.0}, "limit_friction_angle: must be > friction_angle"),
    ({"reference_number": None}, "reference_number: missing required key"),
    ({"grain_diameter": None}, "grain_diameter: missing required key (flow_number = \"inertial\""),
    ({"consolidation_coefficient": 0.01}, "consolidation_coefficient: only used with pore_fluid = \"water\""),
    ({"dilatancy": -1.0}, "dilatancy: must be >= 0"),
    ({"volume_fraction": 0.9}, "volume_fraction: must lie in [0.3, 0.74]"),
    ({"yield_stress": 10.0}, "yield_stress: only used with model = \"bingham\""),
    ({"pore_fluid": "water"}, "consolidation_coefficient: missing required key"),
    ({"effective_pressure": "weight"}, "effective_pressure: got 'weight'; allowed: pressure, overburden"),
    ({"overburden_response": "undrained"}, "overburden_response: only used with pore_fluid = \"water\""),
])
def test_bad_granular_keys_name_the_key(change, message):
    with pytest.raises(CaseError) as exc:
        _case(**change)
    assert message in str(exc.value)


@pytest.mark.parametrize("name", ["granular_collapse", "granular_drained_slope", "immersed_collapse",
                                  "hamada1998_granular"])
def test_the_granular_cases_round_trip_through_case_toml(name):
    """What a run writes as case.toml (every key resolved) parses back to the same case."""
    import tomllib

    import tomli_w

    from mps_cli.case import case_to_dict, load_case
    case = load_case(ROOT / "cases" / f"{name}.toml")
    again = parse_case(tomllib.loads(tomli_w.dumps(case_to_dict(case))), "case.toml")
    assert again == case


def _wet_case(*overrides):
    from mps_cli.case import load_case
    return load_case(ROOT / "cases" / "granular_drained_slope.toml", ["particles.spacing=0.01", *overrides])


def test_the_overburden_needs_no_water_level():
    with pytest.raises(CaseError) as exc:
        _wet_case('materials.sand.rheology.effective_pressure="overburden"', "materials.sand.rheology.water_level=0.25")
    assert "water_level: only used with effective_pressure = \"pressure\"" in str(exc.value)


def test_a_case_with_the_overburden_round_trips_through_case_toml():
    import tomllib

    import tomli_w

    from mps_cli.case import case_to_dict
    case = _wet_case('materials.sand.rheology.effective_pressure="overburden"',
                     'materials.sand.rheology.overburden_response="undrained"')
    assert case.materials[0].rheology.water_level is None
    assert parse_case(tomllib.loads(tomli_w.dumps(case_to_dict(case))), "case.toml") == case


@pytest.mark.parametrize("wet", [True, False])
def test_the_overburden_effective_pressure_is_the_buoyant_weight_above(wet):
    """effective_pressure = "overburden": p' + u_e of a grain is the weight of the grains above it in its l0-wide
    column, (rho - rho_w) |g| (top - z) for wet sand and rho |g| (top - z) for dry grains (top: the block's top, half a
    spacing over its highest particle), whatever the pressure field: checked to round-off on the initial lattice
    of the drained block with a pressure field that is not hydrostatic; the default reads that pressure instead."""
    from mps_cli.neighbors import neighbor_list
    from mps_cli.particles import build_particles
    from mps_cli.stepper import Constants
    if not wet:  # dry grains of the inertial law (the wet keys removed)
        from mps_cli.case import apply_overrides, load_raw
        raw = load_raw(ROOT / "cases" / "granular_drained_slope.toml")
        r = raw["materials"]["sand"]["rheology"]
        for k in ("consolidation_coefficient", "initial_pore_pressure_ratio", "fluid_viscosity"):
            r.pop(k)
        r.update(pore_fluid="none", flow_number="inertial", grain_diameter=5e-4, grain_density=2650.0)
        raw = apply_overrides(raw, ["particles.spacing=0.01"])
    cases = {}
    for mode in ("pressure", "overburden"):
        if wet:
            cases[mode] = _wet_case(f'materials.sand.rheology.effective_pressure="{mode}"')
        else:
            raw["materials"]["sand"]["rheology"]["effective_pressure"] = mode
            cases[mode] = parse_case(raw, "dry")
    case = cases["overburden"]
    p = build_particles(case)
    c = Constants.from_case(case)
    start, index = neighbor_list(p.position, c.re_lap)
    pressure = 3000.0 + 500.0 * np.sin(40.0 * p.position[:, 0])  # Pa, anything but hydrostatic
    sand = (p.material == 0) & (p.kind == 0)
    rho = case.materials[0].density - (1000.0 if wet else 0.0)
    expected = rho * 9.81 * (0.15 - p.position[:, 1])
    got = rate.Rheology(case, c.re_n, c.n0, c.re_lap).granular_stress(p.position, p.kind, p.material, start, index,
                                                                     pressure)
    np.testing.assert_allclose(got[sand], expected[sand], rtol=1e-12)
    assert np.all(got[~sand] == 0.0)
    first = rate.Rheology(case, c.re_n, c.n0, c.re_lap).granular_stress(p.position, p.kind, p.material, start, index,
                                                                       None)  # the first step: no pressure yet
    np.testing.assert_allclose(first[sand], expected[sand], rtol=1e-12)
    default = rate.Rheology(cases["pressure"], c.re_n, c.n0, c.re_lap).granular_stress(
        p.position, p.kind, p.material, start, index, pressure)
    assert np.abs(default[sand] - expected[sand]).max() > 100.0  # the default follows the pressure field


def test_the_yield_slope_of_a_stress_state():
    """mps_cli/validation/granular_drained_slope.yield_slope: the steepest slope a state K = S / N holds at the yield q <= mu (S + N) / 2.
    Simple shear (K = 1) holds atan mu (the inclined plane's repose angle); the best state, K = (1 + mu^2) / (1 -
    mu^2), holds asin mu = atan(mu / sqrt(1 - mu^2)), the Mohr-Coulomb angle of this plane-strain yield (sin phi =
    mu), and no state holds more; the active state of a spreading face holds less (K = 0.5, mu = tan 30 deg: 19.5
    deg, by hand)."""
    from mps_cli.validation.granular_drained_slope import yield_slope as ys
    mu = math.tan(math.radians(30.0))
    assert ys(mu, 1.0) == pytest.approx(30.0, abs=1e-9)
    best = (1 + mu * mu) / (1 - mu * mu)
    assert ys(mu, best) == pytest.approx(math.degrees(math.asin(mu)), abs=1e-9)
    assert max(ys(mu, k) for k in np.linspace(0.2, 3.0, 2801)) == pytest.approx(math.degrees(math.asin(mu)), abs=1e-3)
    assert ys(mu, 0.5) == pytest.approx(math.degrees(math.atan(math.sqrt(mu * mu * 0.5625 - 0.0625))), abs=1e-12)
    assert ys(mu, 0.5) == pytest.approx(19.47, abs=0.01)
    assert ys(mu, 0.1) == 0.0  # q > mu p' for any T: no state at rest


def test_the_face_slope_of_a_wedge():
    """mps_cli/validation/granular_drained_slope.face_slope: a lattice wedge with a 30 deg face reads 30 deg to the
    column tops' rounding (the face fit between 10% and 90% of the height)."""
    from mps_cli.validation.granular_drained_slope import face_slope
    l0, h0 = 0.005, 0.15
    g = (np.arange(200) + 0.5) * l0
    x, y = (a.ravel() for a in np.meshgrid(g[:120], g[:30], indexing="ij"))
    top = h0 - np.tan(np.radians(30.0)) * np.maximum(x - 0.05, 0.0)  # flat to x = 0.05 m, then the face
    keep = y < top
    assert face_slope(x[keep], y[keep], l0, h0) == pytest.approx(30.0, abs=0.5)


# ------------------------------------------------------------------ the coupled (central) viscous term
def _lattice(n=12, l0=0.01):
    from mps_cli.neighbors import neighbor_lists
    g = (np.arange(n) + 0.5) * l0
    pos = np.ascontiguousarray(np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2))
    start, index, *_ = neighbor_lists(pos, 3.1 * l0 + 1e-9, 2.1 * l0 + 1e-9, (0, 0))
    return pos, start, index


def _viscous(l0=0.01):
    from mps_cli.operators import lattice_constants
    from mps_cli.viscous import ImplicitViscosity
    n0, lam, _ = lattice_constants(3.1 * l0, l0, 2)
    return ImplicitViscosity(2, n0, lam, 3.1 * l0, 2, 2000, "cg", 1e-12, coupled=True)


def test_the_coupled_system_is_symmetric_and_without_granular_pairs_is_the_componentwise_one():
    """The coupled matrix (viscous._fill_coupled) is symmetric; with no granular pair (effective pressure 0) its
    solution is the per-component solve's (the Laplacian pair form), to the solver tolerance."""
    pos, start, index = _lattice()
    n = len(pos)
    rng = np.random.default_rng(1)
    kind = np.zeros(n, np.int8)
    nu = 10.0 ** rng.uniform(-2, 1, n)
    rho = np.full(n, 1900.0)
    vel = rng.normal(size=(n, 2))
    g = np.array([0.0, -9.8])
    v = _viscous()
    A, *_ = v.coupled_system(pos, vel, kind, nu, rho, start, index, g, 1e-3, None, rng.uniform(10, 1000, n))
    assert abs(A - A.T).max() <= 1e-12 * abs(A).max()
    coupled = v.velocity(pos, vel, kind, nu, rho, start, index, g, 1e-3, None, np.zeros(n))
    v.coupled = False
    plain = v.velocity(pos, vel, kind, nu, rho, start, index, g, 1e-3, None, np.zeros(n))
    np.testing.assert_allclose(coupled, plain, rtol=0, atol=1e-9 * abs(plain).max())


def test_the_central_term_has_no_force_for_a_rigid_rotation_and_gives_the_laplacian_of_a_solenoidal_field():
    """Central pair term (d + 2) c nu ((u_j - u_i) . e) e w: zero for u = Omega x r (objective); for the
    divergence-free u = (y^2, 0) at an interior particle of a square lattice nu lap u = (2 nu, 0) within 10% (the
    lattice's fourth moments are not isotropic)."""
    l0 = 0.01
    pos, start, index = _lattice(l0=l0)
    n = len(pos)
    kind = np.zeros(n, np.int8)
    nu, rho, stress = np.ones(n), np.full(n, 1000.0), np.full(n, 100.0)
    v = _viscous(l0)
    dt = 1.0
    centre = np.argmin(np.linalg.norm(pos - pos.mean(0), axis=1))
    for field, expected in (((lambda x, y: np.stack([-y, x], 1)), (0.0, 0.0)),
                            ((lambda x, y: np.stack([y * y, 0 * x], 1)), (2.0, 0.0))):
        u = field(pos[:, 0] - pos[centre, 0], pos[:, 1] - pos[centre, 1])
        A, *_ = v.coupled_system(pos, np.zeros((n, 2)), kind, nu, rho, start, index, np.zeros(2), dt, None, stress)
        # row block of the centre: (A u)_i / rho_i = u_i - dt (viscous term)_i
        au = (A @ u.reshape(-1)).reshape(-1, 2)[centre] / 1000.0
        term = (u[centre] - au) / dt
        np.testing.assert_allclose(term, expected, rtol=0.1, atol=1e-9)


def test_the_immersed_columns_hold_the_same_grain_volume():
    """mps_cli/validation/immersed_collapse.make_case: Rondon et al.'s loose (phi0 0.55, H0 4.8 cm) and dense (0.60, 4.2 cm) columns of
    one grain volume, with their mixture densities phi rho_p + (1 - phi) rho_f."""
    from mps_cli.validation import immersed_collapse as mod
    vol = {}
    for col in ("loose", "dense"):
        case = mod.make_case(col)
        r = case.materials[0].rheology
        blk = case.blocks[0]
        vol[col] = r.volume_fraction * (blk.max[0] - blk.min[0]) * (blk.max[1] - blk.min[1])
        assert case.materials[0].density == pytest.approx(r.volume_fraction * 2500 + (1 - r.volume_fraction) * 1000)
    assert vol["dense"] == pytest.approx(vol["loose"], rel=0.05)
    assert mod.make_case("dense", dilatancy=0.0).materials[0].rheology.dilatancy == 0.0


def test_the_deposit_front_leaves_out_grains_carried_off_ahead():
    """mps_cli.postprocess.deposit.deposit_front: the end of the unbroken run of occupied columns (one empty column
    bridged), not the farthest grain."""
    from mps_cli.postprocess.deposit import deposit_front as front
    assert front(np.array([0.005, 0.015, 0.025, 0.045, 0.055, 0.2]), 0.01) == pytest.approx(0.06)
    assert front(np.array([0.005, 0.015, 0.045]), 0.01) == pytest.approx(0.02)


def test_granular_state_is_written_and_a_resumed_run_is_exact(tmp_path):
    """volume_fraction (state), effective_pressure and flow_number are in the HDF5 snapshots and the VTU files; a run
    to T/2 resumed to T equals a run to T bit for bit (the immersed column: dilatancy, pore pressure)."""
    import h5py
    import meshio

    from mps_cli.case import load_case
    from mps_cli.run import resume_run, run_case

    def case(t, vtu):
        return load_case(ROOT / "cases" / "immersed_collapse.toml",
                         [f"time.end_time={t}", "time.output_interval=0.01", f"output.vtu={'true' if vtu else 'false'}"])

    run_case(case(0.04, True), tmp_path / "full", quiet=True)
    run_case(case(0.02, False), tmp_path / "half", quiet=True)
    assert resume_run(tmp_path / "half", ["time.end_time=0.04"], quiet=True)["completed"]
    keys = ("position", "velocity", "pore_pressure", "volume_fraction", "effective_pressure", "flow_number")
    with h5py.File(tmp_path / "full" / "particles.h5") as a, h5py.File(tmp_path / "half" / "particles.h5") as b:
        for name in a["snapshots"]:
            for k in keys:
                assert np.array_equal(a["snapshots"][name][k][()], b["snapshots"][name][k][()]), (name, k)
        phi = a["snapshots/000004/volume_fraction"][()]
        grains = (a["particles/kind"][()] == 0) & (a["particles/material"][()] == 0)
        assert np.all((phi[grains] > 0.0) & (phi[grains] < 0.74)) and not np.all(phi[grains] == 0.55)  # evolves from phi0
    mesh = meshio.read(sorted((tmp_path / "full" / "vtu").glob("*.vtu"))[-1])
    for k in ("volume_fraction", "effective_pressure", "flow_number", "pore_pressure", "effective_viscosity"):
        assert k in mesh.point_data, k


def test_the_stop_measure_takes_the_99th_percentile_of_the_mean_speed_over_one_second():
    """mps_cli.postprocess.deposit.stop_time: the project's "stopped" (issue 19): the 99th percentile of the grains'
    mean speed over 1 s below 1 mm/s and the edge moving less than 2 mm. 100 grains, two of them jiggling by 5 mm
    (fast at an instant, no mean motion) and one creeping: the creep sets the measure, not the jiggle."""
    from mps_cli.postprocess.deposit import p99_mean_speed, stop_time, value_at
    times = np.round(np.arange(0.0, 4.01, 0.1), 10)
    creep = np.where(times < 2.0, 5e-3 * times, 1e-2 + 5e-4 * (times - 2.0))  # 5 mm/s until 2 s, then 0.5 mm/s
    positions = []
    for k, t in enumerate(times):
        x = np.zeros((100, 2))
        x[:2, 0] = 5e-3 * (-1) ** k  # jiggle
        x[2:, 0] = creep[k]
        positions.append(x)
    v99 = p99_mean_speed(times, positions)
    assert np.isnan(v99[:10]).all() and v99[10] == pytest.approx(5e-3)
    assert v99[-1] == pytest.approx(5e-4)
    assert value_at(times, v99, 1.0) == pytest.approx(5e-3) and value_at(times, v99, 0.5) is None  # no window yet
    t_stop, last = stop_time(times, positions, np.zeros_like(times))
    # over [t, t + 1] the creep's mean speed is 5 (2 - t) + 0.5 (t - 1) mm/s for t < 2: below 1 mm/s from t = 1.889
    assert t_stop == pytest.approx(1.9) and last == pytest.approx(5e-4)
    assert stop_time(times, positions, np.linspace(0.0, 0.04, times.size))[0] is None  # the edge moves 10 mm/s
