"""SPHERIC Test 2, the MARIN 3D dam break with a box (Kleefsman et al. 2005), at a CI-sized resolution.

cases/spheric_dambreak_3d.toml at l0 = 0.05 m (5,500 water and 22,000 particles in all, 11 particles in the water's
depth) to 0.6 s: the surge reaches the gauge H2 (0.36 s in the experiment) and hits the box (0.40 s); the reservoir
gauge H4 has fallen to 0.39 m. Compared with the experiment (tests/data/kleefsman2005_spheric_test2_exp.csv) by the comparison
of scripts/spheric_test2.py (its docstring has the definitions). The benchmark-resolution run (l0 = 0.025 m, to 2 s)
and its figures are in docs/validation/spheric-test2.md.

Bounds at this resolution (looser than the issue's targets for the benchmark run, where stated): the gauges H2 and
H4 within 0.03 m mean absolute error (the target itself; measured 0.0066 and 0.0048 m); the impact on P1 (z = 0.021
m) arrives within 0.08 s of the measured one (target 0.02 s: at l0 = 0.05 m the front is a particle layer 5 cm
thick and arrives late; measured +0.063 s) and its peak is at least half the measured one (measured -37%). The
peak is not resolved at this spacing: the sensor lies below the first particle row's centre, and the estimate
moves with the sensor's radius (-4% with a radius of 2.1 l0, -37% with the default 1.5 l0, probes.py), so the
25% target is judged on the benchmark run only.
"""

import sys

import pytest

from mps_cli.case import load_case
from mps_cli.run import run_case

from .helpers import CASES, ROOT

sys.path.insert(0, str(ROOT / "scripts"))
import spheric_test2  # noqa: E402


@pytest.fixture(scope="module")
def coarse(tmp_path_factory):
    out = tmp_path_factory.mktemp("spheric3d") / "run"
    case = load_case(CASES / "spheric_dambreak_3d.toml",
                     ["particles.spacing=0.05", "time.end_time=0.6", "time.output_interval=0.1", "output.vtu=false"])
    run_case(case, out, quiet=True)
    return spheric_test2.compare(out)


def test_gauges_h2_h4_against_the_experiment(coarse):
    print(spheric_test2.report(coarse))
    assert coarse["span"] == pytest.approx(0.6)
    for g in ("H2", "H4"):
        assert coarse["heights"][g]["mae_m"] < 0.03, g


def test_impact_on_p1_against_the_experiment(coarse):
    p1 = coarse["pressures"]["P1"]
    assert abs(p1["arrival_diff_s"]) < 0.08
    assert p1["peak_rel"] > -0.5
