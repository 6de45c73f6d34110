"""The elasto-plastic sand (``rheology.model = "elastoplastic"``, mps_cli/rheology/elastoplastic.py): its return mapping and
objective stress rate against their closed forms, its stress divergence against a linear field, its case keys, its
state in the output and on resume, and a 3D block that keeps its K0 state. The block at rest in 2D, the strip footing,
the drained slope, the incline and the dry collapses are benchmarks (mps_cli/validation/elastoplastic_*.py, run by
tests/test_validate.py; docs/validation/elastoplastic.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mps_cli.rheology import elastoplastic as ep
from mps_cli.case import CaseError, case_to_dict, load_case, parse_case
from mps_cli.operators import FLUID, WALL
from mps_cli.particles import build_particles
from mps_cli.stepper import Stepper
from mps_cli.validation.elastoplastic_at_rest import K_REL, k0

from .helpers import ROOT

AT_REST = ROOT / "cases" / "elastoplastic_at_rest.toml"


def _one(dim, s, p_eff, phi=30.0, c=0.0, tension=0.0, psi=0.0, g=1e6):
    """return_map for one elasto-plastic particle."""
    trial = np.asarray(s, dtype=np.float64).reshape(1, dim, dim)
    args = (np.zeros(1, dtype=np.int8), np.zeros(1, dtype=np.int64), np.array([True]), np.array([g]),
            np.array([math.sin(math.radians(phi))]), np.array([c * math.cos(math.radians(phi))]), np.array([tension]),
            np.array([math.sin(math.radians(psi))]))
    out, ratio, dgam, deps = ep.return_map(trial, np.array([p_eff]), *args)
    return out[0], ratio[0], dgam[0], deps[0]


def test_return_map_inside_is_unchanged():
    s = [[100.0, 30.0], [30.0, -100.0]]  # sqrt(J2) = 104.4 < sin 30 x 1000 = 500
    out, r, dg, _ = _one(2, s, 1000.0)
    assert np.allclose(out, s) and r == 1.0 and dg == 0.0


def test_return_map_plane_strain_mohr_coulomb():
    """2D: sqrt(J2) with s_zz = 0 is the radius of Mohr's circle, so the returned state has radius
    p' sin(phi) + c cos(phi) exactly (Mohr-Coulomb in plane strain), in the trial's direction, with the plastic shear
    strain (sqrt(J2_trial) - R) / G and the plastic volume change sin(psi) times it."""
    s = np.array([[800.0, 600.0], [600.0, -800.0]])  # radius 1000
    phi, c, p, g, psi = 30.0, 200.0, 1000.0, 2e6, 10.0
    out, r, dg, de = _one(2, s, p, phi=phi, c=c, g=g, psi=psi)
    radius = p * math.sin(math.radians(phi)) + c * math.cos(math.radians(phi))
    mohr = math.hypot(0.5 * (out[0, 0] - out[1, 1]), out[0, 1])
    assert mohr == pytest.approx(radius, rel=1e-12)
    assert np.allclose(out / radius, s / 1000.0)
    assert r == pytest.approx(radius / 1000.0)
    assert dg == pytest.approx((1000.0 - radius) / g)
    assert de == pytest.approx(math.sin(math.radians(psi)) * dg)


def test_return_map_3d_drucker_prager_and_cutoffs():
    s = np.diag([600.0, 200.0, -800.0])
    out, r, _, _ = _one(3, s, 500.0, phi=30.0)
    assert math.sqrt(0.5 * (out * out).sum()) == pytest.approx(0.5 * 500.0)  # sqrt(J2) = sin(phi) p'
    assert abs(np.trace(out)) < 1e-12
    # cohesionless at p' <= 0: no skeleton, r = 0 (only the pore water's viscosity remains)
    out, r, _, _ = _one(3, s, -1.0)
    assert not out.any() and r == 0.0
    # tension cut-off: a cohesive soil keeps c cos(phi) down to p' = -tension_cutoff, nothing below
    out, r, _, _ = _one(2, [[10.0, 0.0], [0.0, -10.0]], -50.0, phi=0.0, c=100.0, tension=100.0)
    assert r == 1.0
    out, r, _, _ = _one(2, [[10.0, 0.0], [0.0, -10.0]], -150.0, phi=0.0, c=100.0, tension=100.0)
    assert not out.any() and r == 0.0


def test_jaumann_rate_is_objective():
    """A rigid rotation (L = [[0, -w], [w, 0]]) turns s and leaves its invariant; a pure shear adds 2 G dt D."""
    s = np.zeros((1, 2, 2))
    s[0] = [[300.0, 50.0], [50.0, -300.0]]
    w, dt, g = 0.7, 1e-4, 1e6
    grad = np.array([[[0.0, -w], [w, 0.0]]])
    args = (np.zeros(1, dtype=np.int8), np.zeros(1, dtype=np.int64), np.array([True]), np.array([g]))
    x = s.copy()
    for _ in range(1000):  # rotate by w * 0.1 s
        x = x + ep.trial_increment(x, grad, *args, dt)
    angle = w * 1000 * dt
    rot = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    assert np.allclose(x[0], rot @ s[0] @ rot.T, atol=0.1)  # forward Euler: O(dt) per unit angle
    assert (x[0] ** 2).sum() == pytest.approx((s[0] ** 2).sum(), rel=1e-3)
    shear = np.array([[[1e-3, 2e-3], [2e-3, -1e-3]]])  # symmetric, traceless: D = L
    ds = ep.trial_increment(np.zeros((1, 2, 2)), shear, *args, dt)
    assert np.allclose(ds[0], 2 * g * dt * shear[0])


@pytest.fixture(scope="module")
def at_rest_coarse():
    """The at-rest case at l0 = 2 cm (200 grains), built, not run."""
    case = load_case(AT_REST, ["particles.spacing=0.02"])
    return case, build_particles(case)


def test_initial_state_is_k0(at_rest_coarse):
    """The K0 procedure: sigma'_h = nu / (1 - nu) sigma'_v with sigma'_v the weight above, on the lattice."""
    case, p = at_rest_coarse
    sand = (p.material == 0) & (p.kind == FLUID)
    sv = p.effective_pressure - p.stress[:, 1, 1]
    sh = p.effective_pressure - p.stress[:, 0, 0]
    depth = 0.2 - p.position[:, 1]
    assert np.allclose(sv[sand], 1600.0 * 9.81 * depth[sand], rtol=1e-12)
    assert np.allclose(sh[sand] / sv[sand], 0.3 / 0.7, rtol=1e-12)
    assert np.all(p.yield_ratio[sand] == 1.0)  # inside the yield: (1 - K0)/(1 + K0) = 0.4 < sin 30 deg


def test_initial_pressure_holds_the_initial_state(at_rest_coarse):
    """The pressure at t = 0 is the initial state's mean total stress, P = p' - rho g l0 / 2 (the pressure equation's
    P = 0 at the surface particles' centres, elastoplastic.ElastoPlastic.initial_pressure), not 0."""
    case, p = at_rest_coarse
    sand = (p.material == 0) & (p.kind == FLUID)
    expected = np.maximum(p.effective_pressure[sand] - 0.5 * 1600.0 * 9.81 * 0.02, 0.0)
    assert np.allclose(p.pressure[sand], expected, rtol=1e-12)
    deep = p.position[sand, 1] < 0.1
    assert np.all(p.pressure[sand][deep] > 0.5 * 1600.0 * 9.81 * (0.2 - p.position[sand, 1][deep]))
    assert np.all(p.pressure[~sand] == 0.0)


@pytest.mark.parametrize("initial", ["k0", "slope"])
def test_initial_state_on_an_incline(at_rest_coarse, initial):
    """On a floor tilted by theta (gravity g (sin theta, -cos theta)) the initial state is an infinite layer's
    equilibrium: sigma'_n = rho g cos(theta) depth, the shear s_xy = tan(theta) sigma'_n that
    d s_xy / dy + rho g_x = 0 asks for; "k0" puts K0 sigma'_n along the floor, "slope" K = 1 + 2 tan^2(theta), whose
    Mohr circle has sqrt(J2) / p' = sin(theta) (the least-mobilised state: inside the yield for theta < phi = 30
    deg, on it above)."""
    for angle, inside in ((25.0, initial == "slope"), (33.0, False)):
        th = math.radians(angle)
        case = load_case(AT_REST, ["particles.spacing=0.02", f"physics.gravity=[{9.81 * math.sin(th)}, "
                                   f"{-9.81 * math.cos(th)}]", f'materials.sand.rheology.initial_stress="{initial}"'])
        p = build_particles(case)
        sand = (p.material == 0) & (p.kind == FLUID)
        depth = 0.2 - p.position[sand, 1]
        s, pe = p.stress[sand], p.effective_pressure[sand]
        ratio = p.yield_ratio[sand]
        if inside:
            sv, sh = pe - s[:, 1, 1], pe - s[:, 0, 0]
            assert np.allclose(sv, 1600.0 * 9.81 * math.cos(th) * depth, rtol=1e-12)
            assert np.allclose(s[:, 0, 1], math.tan(th) * sv, rtol=1e-12)
            assert np.allclose(sh / sv, 1.0 + 2.0 * math.tan(th) ** 2, rtol=1e-12)
            q = np.sqrt(0.5 * np.einsum("nij,nij->n", s, s))
            assert np.allclose(q / pe, math.sin(th), rtol=1e-12)
            assert np.all(ratio == 1.0)
        else:  # k0 at 25 deg: sqrt((1 - K0)^2 / 4 + tan^2) / ((1 + K0) / 2) = 0.67 > sin 30; both at 33 deg
            assert np.all(ratio < 1.0)


def test_stress_divergence_of_a_linear_field(at_rest_coarse):
    """div s exact for a linear field at every sand particle away from the free surface, also beside the walls
    (which hold the stress of the sand next to them: mps_cli/rheology/elastoplastic.py, wall_stress)."""
    case, p = at_rest_coarse
    st = Stepper(case, p)
    start, index, ns, ni = st._neighbors(p.position)
    x, z = p.position[:, 0], p.position[:, 1]
    s = np.zeros((p.n, 2, 2))
    s[:, 0, 0] = 300.0 * x + 500.0 * z
    s[:, 1, 1] = -s[:, 0, 0]
    s[:, 0, 1] = s[:, 1, 0] = 200.0 * z - 100.0 * x
    a = st.stress.elastoplastic.acceleration(p.position, s, np.ones(p.n), p.kind, p.material, np.zeros(p.n, bool), ns, ni)
    sand = (p.material == 0) & (p.kind == FLUID)
    inner = sand & (x > 0.05) & (x < 0.35) & (z > 0.05) & (z < 0.15)  # no wall within re = 2.1 l0
    expect = np.array([300.0 + 200.0, -100.0 - 500.0]) / 1600.0  # (ds_xx/dx + ds_xz/dz, ds_zx/dx + ds_zz/dz) / rho
    assert np.abs(a[inner] - expect).max() < 1e-9
    # beside the floor and the side walls the walls' stress is the Shepard mean of the sand next to them (a
    # constant extrapolation): within 60% there, exact in the interior
    edge = sand & ~inner & (z < 0.15)
    assert np.abs(a[edge] - expect).max() < 0.6 * np.abs(expect).max()
    assert not a[p.kind == WALL].any()


def _raw(**rheology):
    raw = load_case.__globals__["load_raw"](AT_REST)
    raw["materials"]["sand"]["rheology"].update(rheology)
    return raw


@pytest.mark.parametrize("key, value, message", [
    ("shear_modulus", -1.0, "shear_modulus: must be > 0"),
    ("poisson_ratio", 0.5, "poisson_ratio: must lie in [0, 0.5)"),
    ("dilatancy_angle", 35.0, "dilatancy_angle: must be <= friction_angle"),
    ("initial_stress", "gravity", "initial_stress"),
    ("consolidation_coefficient", 0.01, "only used with pore_fluid = \"water\""),
    ("yield_stress", 10.0, "only used with model = \"bingham\""),
])
def test_bad_values_are_refused(key, value, message):
    with pytest.raises(CaseError, match=message.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[")):
        parse_case(_raw(**{key: value}), "case.toml")


def test_missing_modulus_and_solver_rules():
    raw = _raw()
    del raw["materials"]["sand"]["rheology"]["shear_modulus"]
    with pytest.raises(CaseError, match="shear_modulus: missing required key"):
        parse_case(raw, "case.toml")
    raw = _raw()
    raw["solver"]["viscosity_average"] = "arithmetic"
    with pytest.raises(CaseError, match="viscosity_average"):
        parse_case(raw, "case.toml")
    raw = _raw(friction_angle=0.0)
    with pytest.raises(CaseError, match="cohesion: must be > 0"):
        parse_case(raw, "case.toml")


def test_case_round_trip():
    case = load_case(AT_REST)
    again = parse_case(case_to_dict(case), "case.toml")
    assert again.materials == case.materials
    wet = load_case(ROOT / "cases" / "elastoplastic_drained_slope.toml")
    assert parse_case(case_to_dict(wet), "case.toml").materials == wet.materials
    assert wet.materials[0].rheology.water_level == pytest.approx(0.25)


def test_dilatancy_is_a_pore_pressure_source():
    """Wet sand: the plastic volume change sin(psi) d gamma_p lowers u_e by E_oed times it, E_oed = 2 G (1 - nu) /
    (1 - 2 nu) (mps_cli/rheology/elastoplastic.py, 4.); dry sand and other materials keep theirs."""
    case = load_case(ROOT / "cases" / "elastoplastic_drained_slope.toml", ["materials.sand.rheology.dilatancy_angle=10.0"])
    e = ep.ElastoPlastic(case, 0.021, 6.5)
    material = np.array([0, 0, 1])
    u = np.array([100.0, 100.0, 100.0])
    deps = np.array([1e-4, 0.0, 1e-4])
    e_oed = 2 * 2e6 * 0.7 / 0.4
    assert np.allclose(e.dilatancy(u, deps, material), [100.0 - e_oed * 1e-4, 100.0, 100.0])


def test_stress_state_is_written_and_a_resumed_run_is_exact(tmp_path):
    """deviatoric_stress, yield_ratio, plastic_strain (state), yielded and p' (the filtered p', state) are in the HDF5
    snapshots and the VTU files; a run to T/2 resumed to T equals a run to T bit for bit (the wet drained slope at
    l0 = 2 cm: pore water, consolidation, yielding at the face)."""
    import h5py
    import meshio

    from mps_cli.run import resume_run, run_case

    def case(t, vtu):
        return load_case(ROOT / "cases" / "elastoplastic_drained_slope.toml",
                         ["particles.spacing=0.02", f"time.end_time={t}", "time.output_interval=0.02",
                          f"output.vtu={'true' if vtu else 'false'}"])

    run_case(case(0.08, True), tmp_path / "full", quiet=True)
    run_case(case(0.04, False), tmp_path / "half", quiet=True)
    assert resume_run(tmp_path / "half", ["time.end_time=0.08"], quiet=True)["completed"]
    keys = ("position", "velocity", "pressure", "pore_pressure", "deviatoric_stress", "yield_ratio", "plastic_strain",
            "yielded", "effective_pressure")
    with h5py.File(tmp_path / "full" / "particles.h5") as a, h5py.File(tmp_path / "half" / "particles.h5") as b:
        for name in a["snapshots"]:
            for k in keys:
                assert np.array_equal(a["snapshots"][name][k][()], b["snapshots"][name][k][()]), (name, k)
        last = a["snapshots"][sorted(a["snapshots"])[-1]]
        assert last["deviatoric_stress"].shape[1:] == (2, 2)
        assert last["yielded"][()].any() and last["plastic_strain"][()].max() > 0.0  # the face yields
    mesh = meshio.read(sorted((tmp_path / "full" / "vtu").glob("*.vtu"))[-1])
    for k in ("deviatoric_stress", "yield_ratio", "plastic_strain", "yielded", "effective_pressure"):
        assert k in mesh.point_data, k
    assert mesh.point_data["deviatoric_stress"].shape[1] == 9  # the 3 x 3 tensor ParaView reads


def test_three_d_block_keeps_k0():
    """The same code path in 3D (the Drucker-Prager cone matched to Mohr-Coulomb, the 3 x 3 Jaumann rate): a dry block
    0.2 x 0.2 x 0.12 m at l0 = 2 cm, 0.2 s from its K0 state, keeps sigma'_h / sigma'_v of its interior within 10% of
    K0 (measured 0.455; 0.471 at 1 s) and s traceless. With solver.linear_solver = "cg": the AMG-preconditioned
    viscous solve breaks down on the 3D elasto-plastic system and falls back to the direct solver every step
    (docs/limitations.md)."""
    from mps_cli.case import load_raw

    raw = load_raw(AT_REST)
    raw["case"]["dimension"] = 3
    raw["particles"]["spacing"] = 0.02
    raw["physics"]["gravity"] = [0.0, 0.0, -9.81]
    raw["fluid"][0]["min"], raw["fluid"][0]["max"] = [0.0, 0.0, 0.0], [0.2, 0.2, 0.12]
    raw["tank"]["min"], raw["tank"]["max"] = [0.0, 0.0, 0.0], [0.2, 0.2, 0.2]
    raw["solver"]["linear_solver"] = "cg"
    case = parse_case(raw, "case.toml")
    p = build_particles(case)
    st = Stepper(case, p)
    for _ in range(200):
        st.step(p, 1e-3)
    x = p.position
    inner = (p.material == 0) & (p.kind == FLUID) & np.all((x[:, :2] > 0.05) & (x[:, :2] < 0.15), axis=1) & \
        (x[:, 2] > 0.04) & (x[:, 2] < 0.08)
    s, pe = p.stress, p.effective_pressure
    k = (pe - 0.5 * (s[:, 0, 0] + s[:, 1, 1]))[inner].sum() / (pe - s[:, 2, 2])[inner].sum()
    assert k == pytest.approx(k0(0.3), rel=K_REL)  # the 2D benchmark's tolerance
    assert np.abs(np.trace(s, axis1=1, axis2=2)).max() < 1e-9
    assert st.viscous.direct_fallbacks == 0


def test_a_k0_state_outside_the_yield_is_warned():
    """The beads' K0 = 0.43 (nu = 0.3) lies outside the yield of phi = 20.9 deg ((1 - K0) / (1 + K0) = 0.40 > sin phi
    = 0.357): the case loads with one warning naming the key and the Poisson ratio that keeps K0 inside (K0 = Ka =
    (1 - sin phi) / (1 + sin phi), nu = Ka / (1 + Ka) = 0.322); the sand at rest (phi = 30 deg) loads without one."""
    beads = load_case(ROOT / "cases" / "elastoplastic_collapse.toml")
    assert len(beads.warnings) == 1 and "poisson_ratio" in beads.warnings[0] and "0.322" in beads.warnings[0]
    assert not load_case(ROOT / "cases" / "elastoplastic_collapse.toml",
                         ["materials.beads.rheology.poisson_ratio=0.33"]).warnings
    assert not load_case(AT_REST).warnings


def test_incline_layer_toe_free_or_held():
    """The incline benchmark's layer (validation/granular_incline.make_case): the tilted gravity, the layer's extent,
    and the toe free (the tank 1.75 times the layer's length) or held by the tank's wall (toe_wall)."""
    from mps_cli.validation.granular_incline import make_case

    free = make_case(17.9, l0=0.005, rows=6, end_time=0.1, case_file="elastoplastic_collapse.toml")
    held = make_case(17.9, l0=0.005, rows=6, end_time=0.1, case_file="elastoplastic_collapse.toml", toe_wall=True)
    th = math.radians(17.9)
    assert np.allclose(free.gravity, [9.81 * math.sin(th), -9.81 * math.cos(th)])
    assert math.isclose(free.tank.max[0], 0.7) and math.isclose(held.tank.max[0], 0.4)
    assert math.isclose(held.blocks[0].max[0], held.tank.max[0])
