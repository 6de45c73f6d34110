"""The coupled pressure-velocity step (solver.viscous_pressure = "coupled", mps_cli/coupled.py)."""

from pathlib import Path

import numpy as np
import pytest

from mps_cli import coupled as cp
from mps_cli.case import CaseError, load_case, load_raw, parse_case
from mps_cli.neighbors import neighbor_lists
from mps_cli.operators import FLUID, lattice_constants
from mps_cli.particles import build_particles
from mps_cli.simulation import Simulation

CASES = Path(__file__).resolve().parent.parent / "cases"


def _lattice(n=14, l0=0.01):
    g = np.arange(n) * l0
    x, y = np.meshgrid(g, g, indexing="ij")
    return np.ascontiguousarray(np.stack([x.ravel(), y.ravel()], axis=1)), l0


def test_the_gradient_divergence_and_stabilisation_are_exact_for_linear_fields_on_a_lattice():
    """On a full square lattice the MPS gradient of a linear pressure and the divergence of a linear velocity are
    exact (the weights' second moment is n0 / d times the identity by the lattice's symmetry; Koshizuka & Oka 1996,
    eq. 11), and the Rhie-Chow term L - D G vanishes for a linear pressure (both parts are zero): checked at the
    particles whose whole neighbourhood (within re_lap + re_n) lies in the lattice."""
    pos, l0 = _lattice(n=20)
    n = pos.shape[0]
    re, re_lap = 2.1 * l0, 3.1 * l0
    n0, _, _ = lattice_constants(re, l0, 2)
    n0_lap, lam, _ = lattice_constants(re_lap, l0, 2)
    kind = np.zeros(n, dtype=np.int8)
    start, index, s_start, s_index, _ = neighbor_lists(pos, re_lap, re)
    row_of = np.arange(n, dtype=np.int64)
    pcol = np.arange(n, dtype=np.int64)
    near = cp.pairs(pos, kind, s_start, s_index, re)
    G = cp.gradient_matrix(near, re, n0, row_of, pcol, n, n)
    D = cp.divergence_matrix(near, re, n0, row_of, pcol, n, n)
    L = cp.laplacian_matrix(cp.pairs(pos, kind, start, index, re_lap), re_lap, n0_lap, lam, pcol, n)
    inner = np.all((pos > 5.5 * l0) & (pos < pos.max() - 5.5 * l0), axis=1)
    P = 3.0 * pos[:, 0] - 2.0 * pos[:, 1]
    grad = (G @ P).reshape(n, 2)
    assert np.allclose(grad[inner], [3.0, -2.0], rtol=0, atol=1e-9)
    u = np.stack([0.5 * pos[:, 0] + pos[:, 1], -0.25 * pos[:, 1]], axis=1)  # div u = 0.25
    assert np.allclose((D @ u.reshape(-1))[inner], 0.25, rtol=0, atol=1e-9)
    assert np.allclose(((L - D @ G) @ P)[inner], 0.0, rtol=0, atol=1e-9)
    # and it does see the pressure that alternates row by row, which the gradient does not
    Q = np.where(np.round(pos[:, 1] / l0).astype(int) % 2 == 0, 1.0, -1.0)
    assert np.abs((G @ Q).reshape(n, 2)[inner]).max() < 1e-9 / l0
    assert np.abs(((L - D @ G) @ Q)[inner]).min() > 1.0 / l0 ** 2


def test_the_corrected_gradient_is_exact_for_a_linear_pressure_under_the_free_surface():
    """The corrective matrix on every row (coupled.py) makes the one-sided gradient of a truncated neighbourhood
    (the top rows of a layer) exact for a linear pressure, the weight of a layer at rest."""
    pos, l0 = _lattice(n=16)
    n = pos.shape[0]
    re = 2.1 * l0
    n0, _, _ = lattice_constants(re, l0, 2)
    kind = np.zeros(n, dtype=np.int8)
    _, _, s_start, s_index, _ = neighbor_lists(pos, re, re)
    from mps_cli.operators import gradient_correction
    minv = gradient_correction(pos, kind, np.zeros(n, dtype=np.bool_), s_start, s_index, re, n0,
                               cp.SURFACE_MIN_EIGEN)
    ar = np.arange(n, dtype=np.int64)
    G = cp.gradient_matrix(cp.pairs(pos, kind, s_start, s_index, re), re, n0, ar, ar, n, n, minv)
    top = (pos[:, 1] > pos[:, 1].max() - 1.5 * l0) & (pos[:, 0] > 3.5 * l0) & (pos[:, 0] < pos[:, 0].max() - 3.5 * l0)
    grad = (G @ (1000.0 * 9.81 * (pos[:, 1].max() - pos[:, 1]))).reshape(n, 2)
    assert top.sum() >= 8
    assert np.allclose(grad[top], [0.0, -9810.0], rtol=1e-9, atol=1e-6)


def _layer(nu, l0=0.005, rows=8, length=0.2, end_time=0.3):
    """A Newtonian layer `rows` spacings deep and `length` m long at rest on the floor of a wider tank (free toe),
    with the beads' density (cases/granular_collapse.toml's material without its friction law), coupled step."""
    raw = load_raw(CASES / "granular_collapse.toml")
    raw["materials"]["beads"].pop("rheology")
    raw["materials"]["beads"]["kinematic_viscosity"] = nu
    raw["particles"]["spacing"] = l0
    raw["fluid"][0]["max"] = [length, rows * l0]
    raw["tank"]["max"] = [1.75 * length, 2 * rows * l0]
    raw["time"]["end_time"] = end_time
    raw["time"]["output_interval"] = 0.05
    raw["solver"]["viscosity_scheme"] = "implicit"
    raw["solver"].pop("shear_rate_filter")
    raw["solver"]["viscous_pressure"] = "coupled"
    return parse_case(raw, str(CASES / "granular_collapse.toml"))


def test_the_coupled_step_holds_a_very_viscous_layer_at_its_overburden_row_by_row():
    """A layer of nu = 50 m^2/s at rest (nu dt / h^2 about 50 over its depth) carries its weight by its pressure
    (Pascal: a fluid at rest has no viscous stress, so P = rho g (y_top - y), y_top the top row's centre where
    P = 0): each row's mean pressure over the layer's mid part within 0.5 rho g l0 (7 Pa) of it at every
    snapshot from 0.1 to 0.3 s, and the layer at rest. Row by row, because a pressure that alternates row by row
    keeps a correct mean. The split step lets the lower half's mean swing between 0 and 2.6 times the overburden
    (docs/limitations.md, "Granular deposits creep")."""
    rows, length = 8, 0.2
    case = _layer(50.0, rows=rows, length=length)
    p = build_particles(case)
    fluid = np.flatnonzero(p.kind == FLUID)
    x0 = p.position[fluid]
    mid = fluid[(x0[:, 0] > 0.25 * length) & (x0[:, 0] < 0.75 * length)]
    row = np.floor(x0[(x0[:, 0] > 0.25 * length) & (x0[:, 0] < 0.75 * length), 1] / case.spacing).astype(int)
    rho_g = case.materials[0].density * 9.81
    worst, speeds = [], []

    def cb(parts, t, step):
        if t < 0.1 - 1e-9:
            return
        y, pr = parts.position[mid, 1], parts.pressure[mid]
        y_top = y[row == rows - 1].mean()
        worst.append(max(abs(pr[row == r].mean() - rho_g * (y_top - y[row == r].mean())) for r in range(rows)))
        speeds.append(float(np.linalg.norm(parts.velocity[mid], axis=1).max()))

    Simulation(case, p, on_output=cb).run()
    print(f"\ncoupled, nu = 50: largest row error (Pa) {np.round(worst, 2)}, max speed {max(speeds):.2e} m/s")
    assert len(worst) >= 4
    assert max(worst) <= 0.5 * rho_g * case.spacing
    assert max(speeds) < 1e-3  # m/s


def test_the_coupled_step_keeps_a_still_water_tank_hydrostatic():
    """The inviscid limit: the still water of cases/hydrostatic.toml (coarse, l0 = 0.02 m) with the coupled step
    keeps the mean pressure of its bottom row within 5% of rho g (H - y) (Pascal, H = 0.3 m) averaged over
    0.2-0.6 s (docs/validation/hydrostatic.md: single snapshots are noisy), every particle below 10% of the
    gravity-wave speed sqrt(g H) (the stillness bound of the hydrostatic validation) and its surface within
    l0 / 2 of where it started (the volume kept)."""
    case = load_case(CASES / "hydrostatic.toml", ["particles.spacing=0.02", "solver.viscosity_scheme=\"implicit\"",
                                                  "solver.viscosity_average=\"harmonic\"",
                                                  "solver.viscous_pressure=\"coupled\"", "time.end_time=0.6",
                                                  "time.output_interval=0.02", "output.vtu=false"])
    p = build_particles(case)
    fluid = p.kind == FLUID
    top0 = np.sort(p.position[fluid, 1])[-20:].mean()
    ratios, speeds, tops = [], [], []

    def cb(parts, t, step):
        if t < 0.2 - 1e-9:
            return
        bottom = fluid & (parts.position[:, 1] < 0.02 + 1e-3)
        ratios.append(parts.pressure[bottom].mean() / (1000.0 * 9.81 * (0.3 - parts.position[bottom, 1].mean())))
        speeds.append(float(np.linalg.norm(parts.velocity[fluid], axis=1).max()))
        tops.append(float(np.sort(parts.position[fluid, 1])[-20:].mean()))

    Simulation(case, p, on_output=cb).run()
    print(f"\ncoupled, still water: bottom pressure / rho g h {np.mean(ratios):.4f} (snapshots "
          f"{min(ratios):.3f}-{max(ratios):.3f}), max speed {max(speeds):.3f} m/s, surface moved "
          f"{max(abs(np.array(tops) - top0)) / 0.02:.2f} l0")
    assert len(ratios) >= 15
    assert abs(np.mean(ratios) - 1.0) <= 0.05
    assert max(speeds) < 0.1 * np.sqrt(9.81 * 0.3)
    assert max(abs(np.array(tops) - top0)) < 0.5 * 0.02


@pytest.mark.parametrize("change, message", [
    ({"viscosity_scheme": "explicit"}, "needs solver.viscosity_scheme"),
    ({"viscosity_average": "particle"}, "needs solver.viscosity_average"),
])
def test_the_coupled_step_names_what_it_needs(change, message):
    raw = load_raw(CASES / "hydrostatic.toml")
    raw["solver"].update({"viscosity_scheme": "implicit", "viscous_pressure": "coupled", **change})
    with pytest.raises(CaseError, match=message):
        parse_case(raw, "hydrostatic.toml")


def test_the_coupled_step_refuses_bodies():
    raw = load_raw(CASES / "spheric_test6.toml")
    raw["solver"].update({"viscosity_scheme": "implicit", "viscous_pressure": "coupled"})
    with pytest.raises(CaseError, match="does not support"):
        parse_case(raw, "spheric_test6.toml")


def test_the_drained_slope_runs_with_the_coupled_step_and_its_pressures_are_read(tmp_path):
    """A smoke run of cases/granular_drained_slope.toml through the coupled step (coarse, l0 = 0.025 m, 0.05 s)
    and the slope's pressure measures on it (mps_cli/validation/granular_drained_slope.series; docs/limitations.md,
    "Granular deposits creep"). At rest after a few steps the free water's pressure is hydrostatic within 25% (the
    snapshot is early and coarse: a smoke bound, not the validation)."""
    from mps_cli.run import run_case
    from mps_cli.validation.granular_drained_slope import series, slope_table

    run = tmp_path / "slope"
    run_case(load_case(CASES / "granular_drained_slope.toml",
                       ["particles.spacing=0.025", "solver.viscous_pressure=\"coupled\"", "time.output_interval=0.025",
                        "time.end_time=0.05", "output.vtu=false"]), run, quiet=True)
    rows = series(run, every=0.025, pressure=True)
    assert rows[-1]["t"] == pytest.approx(0.05)
    assert abs(rows[-1]["water"] - 1.0) < 0.25
    assert "p' / buoyant weight" in slope_table(run, every=0.025, pressure=True)


def test_the_dry_collapse_deposit_stops_in_the_published_time_with_the_coupled_step():
    """The dry a = 0.5 glass-bead collapse (cases/granular_collapse.toml's mu(I) beads, coarse: L0 = 20 l0 at l0 =
    0.01 m, to 2 s) through the coupled step, without the shear-rate filter (its lag slows the collapse: with
    T_f = 0.03 s the deposit stops from 0.90 s): the issue's figures (mps_cli/data/granular_collapse.md) for the
    run-out (1.2 a - 2.3 a), the surviving top (H0 within one spacing), the steepest slope (the repose angle
    atan(mu_s) + 2 deg) and the stop (the 99th percentile of the grains' mean speed over [t, t + 1 s] below 1 mm/s
    and the front within 2 mm, mps_cli/validation/granular_collapse.py) within 2.5-5 sqrt(H0/g) ("flow stops after about 3
    sqrt(H0/g)", Lube et al. 2005). Measured: stopped from 0.50 s (snapshots every 0.05 s), 4.95 sqrt(H0/g), r = 1.80
    a, H_inf = 0.996 H0, steepest 19.0 deg. The split step creeps
    at 2.5 mm/s at this spacing and does not stop (docs/limitations.md, "Granular deposits creep")."""
    from mps_cli.postprocess.deposit import STOP_SPEED
    from mps_cli.validation import granular_collapse as gc

    m = gc.measure(0.5, cells=20, l0=0.01, end_time=2.0,
                   overrides=["solver.viscous_pressure=\"coupled\"", "solver.shear_rate_filter=0"])
    print(f"\ncoupled, dry a = 0.5 at l0 = 0.01 m: stopped at {m['t_stop']} s ({m['t_stop_over_t_ref']} sqrt(H0/g)), "
          f"p99 mean speed last 1 s {1e3 * m['p99_mean_speed_last']:.3f} mm/s, r/a {m['runout_over_a']:.2f}, "
          f"H_inf/H0 {m['H_inf'] / m['H0']:.3f}, steepest {m['max_slope_deg']:.1f} deg")
    failed = [c for c in gc.checks(m, stop=True) if not c.passed]  # the benchmark's bands (granular_collapse.py)
    assert not failed, failed
    assert m["p99_mean_speed_last"] < STOP_SPEED


def test_the_coupled_step_runs_through_the_fast_phase_of_a_tall_collapse():
    """The dry a = 2 glass-bead collapse (coarse: L0 = 20 l0 at l0 = 0.01 m, H0 = 0.4 m) through the coupled step to
    0.36 s, the fastest phase (grains at 1-2 m/s, close pairs at 0.6 l0): no particle may move faster than twice
    the free-fall speed from H0, sqrt(2 g H0) = 2.8 m/s. With the Rhie-Chow coefficient read from rho (1 + nu dt /
    l0^2) instead of the momentum matrix's diagonal it blew up at 0.30 s (+-150 kPa beside close pairs, speeds to
    84 m/s; coupled.py). Measured: the fastest particle at 2.3 m/s."""
    from mps_cli.validation.granular_collapse import make_case

    case = make_case(2.0, cells=20, l0=0.01, end_time=0.36, overrides=["solver.viscous_pressure=\"coupled\""])
    p = build_particles(case)
    grains = p.kind == FLUID
    h0 = float(p.position[grains, 1].max() + 0.5 * case.spacing)
    fastest = [0.0]

    def on_step(sim):
        fastest[0] = max(fastest[0], float(np.sqrt((p.velocity[grains] ** 2).sum(axis=1)).max()))

    sim = Simulation(case, p)
    sim.on_step = on_step
    sim.run()
    print(f"\ncoupled, dry a = 2 at l0 = 0.01 m, to 0.36 s: fastest particle {fastest[0]:.2f} m/s")
    assert fastest[0] < 2.0 * np.sqrt(2.0 * 9.81 * h0)
