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


def test_the_gradient_and_divergence_matrices_are_exact_for_linear_fields_on_a_lattice():
    """On a full square lattice the MPS gradient of a linear pressure and divergence of a linear velocity are exact
    (the weights' second moment is n0 / d times the identity by the lattice's symmetry; Koshizuka & Oka 1996,
    eq. 11): checked at the particles whose whole neighbourhood is in the lattice."""
    pos, l0 = _lattice()
    n = pos.shape[0]
    re = 2.1 * l0
    n0, _, _ = lattice_constants(re, l0, 2)
    kind = np.zeros(n, dtype=np.int8)
    start, index, _, _, _ = neighbor_lists(pos, re, re)
    row_of = np.arange(n, dtype=np.int64)
    pcol = np.arange(n, dtype=np.int64)
    G = cp.gradient_matrix(pos, kind, start, index, re, n0, row_of, pcol, n, n)
    D = cp.divergence_matrix(pos, kind, start, index, re, n0, row_of, pcol, n, n)
    inner = np.all((pos > 2.5 * l0) & (pos < pos.max() - 2.5 * l0), axis=1)
    grad = (G @ (3.0 * pos[:, 0] - 2.0 * pos[:, 1])).reshape(n, 2)
    assert np.allclose(grad[inner], [3.0, -2.0], rtol=0, atol=1e-9)
    u = np.stack([0.5 * pos[:, 0] + pos[:, 1], -0.25 * pos[:, 1]], axis=1)  # div u = 0.25
    assert np.allclose((D @ u.reshape(-1))[inner], 0.25, rtol=0, atol=1e-9)
    # the transpose pairing: -G^T is the "sum" divergence, equal to D wherever the neighbourhood is symmetric
    assert np.allclose((-(G.T) @ u.reshape(-1))[inner], 0.25, rtol=0, atol=1e-9)


def _layer(nu, l0=0.005, rows=8, length=0.2, end_time=0.3, coupled=True):
    """A Newtonian layer `rows` spacings deep and `length` m long at rest on the floor of a wider tank (free toe),
    with the beads' density (cases/granular_collapse.toml's material without its friction law)."""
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
    if coupled:
        raw["solver"]["viscous_pressure"] = "coupled"
    return parse_case(raw, str(CASES / "granular_collapse.toml"))


def _pressure_ratios(case, rows, length):
    """Per snapshot after 0.1 s: the mean pressure of the lower half of the layer's mid part over its overburden
    rho g (top - y) (top: the top row's centre plus l0 / 2), and the mid part's largest speed (m/s)."""
    p = build_particles(case)
    fluid = np.flatnonzero(p.kind == FLUID)
    x0 = p.position[fluid]
    mid = fluid[(x0[:, 0] > 0.25 * length) & (x0[:, 0] < 0.75 * length)]
    l0, rho_g = case.spacing, case.materials[0].density * 9.81
    out = []

    def cb(parts, t, step):
        if t < 0.1 - 1e-9:
            return
        x = parts.position[mid]
        top = float(np.percentile(x[:, 1], 99.5)) + 0.5 * l0
        low = x[:, 1] < 0.5 * rows * l0
        ratio = parts.pressure[mid][low].mean() / (rho_g * (top - x[low, 1])).mean()
        out.append((float(ratio), float(np.linalg.norm(parts.velocity[mid], axis=1).max())))

    Simulation(case, p, on_output=cb).run()
    return np.array(out)


def test_the_coupled_step_holds_a_very_viscous_layer_at_its_overburden():
    """A layer of nu = 50 m^2/s at rest (nu dt / h^2 about 50 over its depth) carries its weight by its pressure
    (Pascal: a fluid at rest has no viscous stress, so P = rho g depth): within 10% at every snapshot from 0.1 to
    0.3 s, and it stays at rest. The split step lets this pressure swing between 0 and 2.6 times the overburden
    (docs/limitations.md, "Granular deposits creep"; python scripts/coupled_layer.py)."""
    rows, length = 8, 0.2
    res = _pressure_ratios(_layer(50.0, rows=rows, length=length), rows, length)
    print(f"\ncoupled, nu = 50: pressure / overburden {res[:, 0].round(3)}, max speed {res[:, 1].max():.2e} m/s")
    assert len(res) >= 4
    assert np.all(np.abs(res[:, 0] - 1.0) <= 0.10)
    assert res[:, 1].max() < 1e-3  # m/s


def test_the_coupled_step_keeps_a_still_water_tank_hydrostatic():
    """The inviscid limit: the still water of cases/hydrostatic.toml (coarse, l0 = 0.02 m) with the coupled step
    keeps its bottom pressure within 5% of rho g h (hydrostatics) to 0.5 s."""
    case = load_case(CASES / "hydrostatic.toml", ["particles.spacing=0.02", "solver.viscosity_scheme=\"implicit\"",
                                                  "solver.viscous_pressure=\"coupled\"", "time.end_time=0.5",
                                                  "time.output_interval=0.05", "output.vtu=false"])
    p = build_particles(case)
    fluid = p.kind == FLUID
    ratios = []

    def cb(parts, t, step):
        if t < 0.1 - 1e-9:
            return
        bottom = fluid & (parts.position[:, 1] < 0.02 + 1e-3)
        # reference: the weight of the water above the bottom row's centres (H = 0.3 m)
        ratios.append(parts.pressure[bottom].mean() / (1000.0 * 9.81 * (0.3 - parts.position[bottom, 1].mean())))

    Simulation(case, p, on_output=cb).run()
    print(f"\ncoupled, still water: bottom pressure / rho g h {np.round(ratios, 3)}")
    assert len(ratios) >= 8 and np.all(np.abs(np.array(ratios) - 1.0) <= 0.05)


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
