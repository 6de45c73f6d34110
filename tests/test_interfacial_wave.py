"""The two-fluid validation: a standing interfacial wave between a heavy (1900 kg/m^3) and a light (1000 kg/m^3)
fluid in a closed box, its period against linear theory (Lamb 1932, Hydrodynamics, art. 231). The density ratio is
the sand-water one of hamada1998; the script is scripts/interfacial_wave.py (finer spacings, other schemes)."""

import math

import pytest

from .helpers import load_script


def _script():
    return load_script("interfacial_wave")


def test_theory_limits():
    """Lamb's two-layer frequency reduces to the deep-water interfacial wave, omega^2 = g k (rho1 - rho2) / (rho1 +
    rho2), when both layers are deep, and to the surface wave of one layer, omega^2 = g k tanh(k h), when the upper
    fluid is weightless."""
    iw = _script()
    k = math.pi / 0.4
    deep = 2 * math.pi / math.sqrt(9.8 * k * 900 / 2900)
    assert iw.theory_period(h1=10.0, h2=10.0) == pytest.approx(deep, rel=1e-9)
    surface = 2 * math.pi / math.sqrt(9.8 * k * math.tanh(k * 0.1))
    assert iw.theory_period(rho2=0.0) == pytest.approx(surface, rel=1e-9)


def test_amplitude_of_a_cosine_profile():
    import numpy as np

    iw = _script()
    x = np.linspace(0.005, 0.395, 40)
    assert iw.amplitude_of(x, 0.1 + 0.013 * np.cos(math.pi / 0.4 * x)) == pytest.approx(0.013, rel=1e-9)


def test_interfacial_wave_period_default_scheme():
    """The default scheme (corrected gradient, pairwise density, harmonic viscosity) at l0 = 0.01 m: the period
    within 5% of Lamb's (issue "hamada1998, converged": the two-fluid validation within 5%). Measured +0.5% (the
    paper's standard gradient gives -19%, docs/validation/interfacial-wave.md)."""
    iw = _script()
    m = iw.measure(0.01, periods=2.5)
    print(f"interfacial wave l0 = 0.01: T = {m['period']:.4f} s against {m['theory_period']:.4f} s "
          f"({100 * m['period_error']:+.1f}%), damping {m['damping']:.3f} 1/s, rms misfit {m['rms_misfit']:.5f} m")
    assert abs(m["period_error"]) < 0.05  # Lamb 1932 art. 231, rigid-lid two-layer standing wave
    # the damped cosine describes the signal (measured rms misfit 0.0006 m, 3% of the initial amplitude), so the
    # period is that of a wave and not of a fit to noise
    assert m["rms_misfit"] < 0.1 * iw.AMP
