"""Two materials: liquefied sand (1900 kg/m^3, nu = 1e-2 m^2/s) and water (1000 kg/m^3, nu = 1e-6 m^2/s). The two
layers at rest are the benchmark mps_cli/validation/two_layer.py (its quick tier: tests/test_validate.py); here the
sand lock released into water."""

import numpy as np

from mps_cli.case import parse_case
from mps_cli.operators import FLUID
from mps_cli.particles import build_particles
from mps_cli.postprocess.front import front_position
from mps_cli.simulation import Simulation

SAND = {"density": 1900.0, "kinematic_viscosity": 1.0e-2}
WATER = {"density": 1000.0, "kinematic_viscosity": 1.0e-6}


def two_material_case(name, blocks, tank_max, end_time, l0=0.01, **solver):
    return parse_case(
        {
            "case": {"name": name},
            "particles": {"spacing": l0},
            "physics": {"gravity": [0.0, -9.8]},
            "materials": {"sand": SAND, "water": WATER},
            "fluid": [{"material": m, "min": lo, "max": hi} for m, lo, hi in blocks],
            "tank": {"min": [0.0, 0.0], "max": tank_max},
            "time": {"end_time": end_time, "step": 2e-3, "adaptive": True, "output_interval": 0.05},
            "solver": {"linear_solver": "cg", **solver},
        },
        name,
    )


def test_heavy_fluid_release_conserves_and_advances():
    l0 = 0.01
    case = two_material_case(
        "sand_lock", [("sand", [0, 0], [0.1, 0.1]), ("water", [0.1, 0], [0.5, 0.2]), ("water", [0, 0.1], [0.1, 0.2])],
        [0.5, 0.3], 0.6,
    )
    p = build_particles(case)
    mat0, kind0, n0 = p.material.copy(), p.kind.copy(), p.n
    fronts = []

    def cb(parts, t, step):
        s = parts.material == 0
        fronts.append(front_position(parts.position[s, 0], parts.position[s, 1], l0))

    sim = Simulation(case, p, on_output=cb)
    sim.run()
    assert p.n == n0 and np.array_equal(p.material, mat0) and np.array_equal(p.kind, kind0)
    f = np.array(fronts)
    print("sand-lock front (m):", np.round(f[::2], 3))
    assert np.all(np.diff(f) >= -0.25 * l0)  # the front advances monotonically (a quarter spacing of noise)
    assert f[-1] - f[0] > 5 * l0  # and really moves (not a vacuous pass of the monotonic check)
    assert np.all(p.position[p.kind == FLUID, 1] > -l0)  # nothing leaks through the floor
