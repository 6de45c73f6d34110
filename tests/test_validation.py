"""Validation against analytic results and published data (coarse, runs in seconds).

* Hydrostatic tank: bottom pressure against rho g h.
* Dam break: surge front against Martin & Moyce (1952), n^2 = 2 (mps_cli/data/martin_moyce_1952_n2_2.csv,
  set "lethe", digitized; source in the file), and the Koshizuka & Oka (1996) MPS curve. The run is written to a
  run directory and its front is the one `mps postprocess` reports (mps_cli/postprocess/front.py).
"""

import math

import numpy as np
import pytest

from mps_cli.case import load_case
from mps_cli.operators import FLUID
from mps_cli.particles import build_particles
from mps_cli.postprocess.front import DAMBREAK_REFERENCES, dambreak_errors, front_error, generic_curves, reference_curve
from mps_cli.postprocess.rundir import load_run
from mps_cli.postprocess.surface import surface_height
from mps_cli.simulation import Simulation

from .helpers import CASES, DAMBREAK_VALIDATION, cached_run


def run_recording(case, record, every=1):
    p = build_particles(case)
    out = []

    def cb(parts, t, step):
        out.append(record(parts, t))

    Simulation(case, p, on_output=cb).run()
    return p, out


RHO, G, H, W = 1000.0, 9.81, 0.3, 0.4  # the hydrostatic case: water 0.3 m deep in a tank 0.4 m wide
PAPER_SCHEME = ("solver.gradient_correction=false", "solver.collision_distance=0.5")  # the reference paper's eq. 1


def _hydrostatic(overrides):
    # dense sampling (every 5 ms, 300 samples over 0.5-2 s): the pressure of single particles is noisy, and a
    # handful of snapshots gives a mean that depends on when they fall (+-2%)
    case = load_case(CASES / "hydrostatic.toml", ["time.end_time=2.0", "time.output_interval=0.005", *overrides])
    l0 = case.spacing

    def record(parts, t):
        f = parts.kind == FLUID
        x, y = parts.position[f, 0], parts.position[f, 1]
        ys = surface_height(x, y, l0)
        # fluid particles next to the bottom, 3 l0 away from the side walls
        bottom = (y < 1.5 * l0) & (x > 3 * l0) & (x < W - 3 * l0)
        speed = np.sqrt((parts.velocity[f] ** 2).sum(axis=1))
        inside = np.all((parts.position[f] > -1e-9) & (parts.position[f] < [W + 1e-9, 0.4]), axis=1).all()
        # rho g h with h the depth of the particle's centre below the water surface H: each particle carries
        # l0^2 of water, so the weight above a particle per unit width is rho g (H - y) with H = N l0^2 / W
        # = 0.3 m, whatever the particles' packing (the top row's centre lies l0/2 below H)
        return (t, parts.pressure[f][bottom].mean(), (RHO * G * (H - y[bottom])).mean(),
                np.sqrt((speed**2).mean()), inside, ys, speed.max())

    _, rec = run_recording(case, record)
    return l0, [r for r in rec if r[0] >= 0.5]  # after the start-up transient


@pytest.fixture(scope="module")
def hydrostatic():
    """The shipped case: the default scheme (corrected gradient, collision at 0.9 l0)."""
    return _hydrostatic([])


@pytest.fixture(scope="module")
def hydrostatic_paper():
    """The same tank with the reference paper's scheme: the standard MPS gradient, collision at 0.5 l0."""
    return _hydrostatic(list(PAPER_SCHEME))


@pytest.mark.parametrize("which", [
    "hydrostatic",
    pytest.param("hydrostatic_paper", marks=pytest.mark.xfail(
        reason="realisation-dependent with the standard gradient: the noise (next tests) moves the mean by a few "
               "per cent with the thread count or the averaging window; docs/limitations.md", strict=False)),
])
def test_hydrostatic_pressure(which, request):
    l0, rec = request.getfixturevalue(which)
    p_mean = np.mean([r[1] for r in rec])
    p_exact = np.mean([r[2] for r in rec])
    print(f"{which}: time-averaged bottom pressure {p_mean:.1f} Pa vs rho g h {p_exact:.1f} Pa "
          f"({100 * (p_mean / p_exact - 1):+.2f}%)")
    assert abs(p_mean / p_exact - 1) < 0.03, (p_mean, p_exact)  # issue "The core": within 3%


def _check_still(rec, l0):
    c = math.sqrt(G * H)  # gravity-wave speed, 1.72 m/s
    rms, vmax = max(r[3] for r in rec), max(r[6] for r in rec)
    move = max(abs(r[5] - (H - 0.5 * l0)) for r in rec) / l0
    print(f"max rms speed {rms:.4f} m/s, max particle speed {vmax:.3f} m/s ({vmax / c:.3f} sqrt(gH)), "
          f"surface moves {move:.2f} l0")
    assert all(r[4] for r in rec), "a particle left the tank"
    assert move < 1.0  # the surface stays within l0 of its initial row
    assert rms < 0.03 * c  # rms fluid speed below 3% of sqrt(g H)
    assert vmax < 0.10 * c  # issue "The core": every particle below 10% of sqrt(g H) = 0.17 m/s


def test_hydrostatic_surface_still(hydrostatic):
    """After the start-up transient the tank stays still: no particle leaves it, the surface stays within l0 of its
    initial row, rms speed below 3% and every particle below 10% of sqrt(g H) (measured: rms at most 0.022 m/s, max 0.094
    m/s = 5.5% of sqrt(g H))."""
    l0, rec = hydrostatic
    _check_still(rec, l0)


@pytest.mark.xfail(reason="known defect of the paper's standard gradient: particle-scale noise (rms 0.06-0.09 m/s, "
                   "single particles 0.4-1.5 m/s at the surface); the default scheme passes (test above); docs/limitations.md", strict=False)
def test_hydrostatic_surface_still_paper_scheme(hydrostatic_paper):
    l0, rec = hydrostatic_paper
    _check_still(rec, l0)


def test_dambreak_front_against_martin_moyce(tmp_path_factory):
    run = load_run(cached_run(tmp_path_factory, CASES / "dambreak.toml", DAMBREAK_VALIDATION))
    l0, L = run.l0, run.case.reference["column_width"]
    c = generic_curves(run)  # front: attached particle furthest along the floor, + l0/2 (the fluid edge)
    T, Z = c["T"], c["Z"]
    assert T[-1] > 2.5  # the run covers the error window
    assert np.all(np.diff(Z) >= -0.5 * l0 / L), "front must not retreat"
    e = dambreak_errors(T, Z)  # mean |dZ|/Z over T in [0.4, 2.5]
    print(f"dam break l0 = L/20: mean |dZ|/Z vs Martin & Moyce {e['error_martin_moyce']:.3f} "
          f"(T shifted +0.175: {e['error_martin_moyce_shifted']:.3f}), vs Koshizuka & Oka MPS {e['error_koshizuka_oka']:.3f}")
    # The published MPS front of Koshizuka & Oka (1996) is itself 13% ahead of Martin & Moyce without a shift (5%
    # with it): an inviscid simulation runs ahead of the experiment early on because the gate took time to lift
    # (MPS-NOTES, "Measuring the dam break fairly"). So the experiment is compared with the usual +0.175 shift in T
    # and both figures are reported; unshifted, the front must be no further from the experiment than that MPS curve.
    ko = reference_curve(*DAMBREAK_REFERENCES["koshizuka_oka"][:2])
    ko_vs_mm = front_error(ko[:, 0], ko[:, 1], reference_curve(*DAMBREAK_REFERENCES["martin_moyce"][:2]))
    print(f"  (the Koshizuka & Oka MPS curve itself vs Martin & Moyce, unshifted: {ko_vs_mm:.3f})")
    assert e["error_martin_moyce_shifted"] <= 0.10  # issue "The core": at most 10% over T in [0.4, 2.5]
    assert e["error_martin_moyce"] <= ko_vs_mm
    assert e["error_koshizuka_oka"] <= 0.05  # MPS against MPS on the same set-up
