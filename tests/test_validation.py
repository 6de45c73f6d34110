"""Validation with the reference paper's scheme (the standard MPS gradient, collision at 0.5 l0), for comparison
with the default scheme whose benchmarks `mps validate` runs (mps_cli/validation/hydrostatic.py and dambreak.py;
their quick tier is tests/test_validate.py). These are expected failures: known defects of the paper's scheme,
measured on docs/limitations.md."""

import pytest

from mps_cli.validation import hydrostatic


@pytest.fixture(scope="module")
def hydrostatic_paper():
    return hydrostatic.checks(*hydrostatic.record(hydrostatic.PAPER_SCHEME))


def _report(checks):
    for c in checks:
        print(c.row("hydrostatic, paper's scheme"))


@pytest.mark.xfail(reason="realisation-dependent with the standard gradient: the noise moves the mean by a few per "
                   "cent with the thread count or the averaging window; docs/limitations.md", strict=False)
def test_hydrostatic_pressure_paper_scheme(hydrostatic_paper):
    _report(hydrostatic_paper)
    assert hydrostatic_paper[0].passed  # the benchmark's tolerance: within 3% of rho g h


@pytest.mark.xfail(reason="known defect of the paper's standard gradient: particle-scale noise (rms 0.06-0.09 m/s, "
                   "single particles 0.4-1.5 m/s at the surface); the default scheme passes (mps validate "
                   "hydrostatic); docs/limitations.md", strict=False)
def test_hydrostatic_surface_still_paper_scheme(hydrostatic_paper):
    _report(hydrostatic_paper)
    assert all(c.passed for c in hydrostatic_paper[1:])
