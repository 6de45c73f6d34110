"""The interfacial wave's theory and measure (mps_cli/validation/interfacial_wave.py; its run against Lamb's period
is the benchmark's quick tier, tests/test_validate.py): the two-layer frequency's limits and the amplitude of a
cosine profile."""

import math

import numpy as np
import pytest

from mps_cli.validation import interfacial_wave as iw


def test_theory_limits():
    """Lamb's two-layer frequency reduces to the deep-water interfacial wave, omega^2 = g k (rho1 - rho2) / (rho1 +
    rho2), when both layers are deep, and to the surface wave of one layer, omega^2 = g k tanh(k h), when the upper
    fluid is weightless."""
    k = math.pi / 0.4
    deep = 2 * math.pi / math.sqrt(9.8 * k * 900 / 2900)
    assert iw.theory_period(h1=10.0, h2=10.0) == pytest.approx(deep, rel=1e-9)
    surface = 2 * math.pi / math.sqrt(9.8 * k * math.tanh(k * 0.1))
    assert iw.theory_period(rho2=0.0) == pytest.approx(surface, rel=1e-9)


def test_amplitude_of_a_cosine_profile():
    x = np.linspace(0.005, 0.395, 40)
    assert iw.amplitude_of(x, 0.1 + 0.013 * np.cos(math.pi / 0.4 * x)) == pytest.approx(0.013, rel=1e-9)


def test_damped_cosine_fit_recovers_its_parameters():
    t = np.linspace(0.0, 4.0, 400)
    a = iw.damped_cosine(t, 0.02, 0.3, 2 * math.pi / 1.6, 0.1, 0.001)
    fit = iw.fit_damped_cosine(t, a, 1.5)
    assert fit["period"] == pytest.approx(1.6, rel=1e-6) and fit["damping"] == pytest.approx(0.3, rel=1e-6)
    assert fit["rms_misfit"] < 1e-9
