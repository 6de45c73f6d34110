"""SPHERIC Test 2, the MARIN 3D dam break with a box (Kleefsman et al. 2005): the comparison of
mps_cli/validation/spheric_test2.py (the runs against the experiment are the benchmark, `mps validate
spheric_test2`; its quick tier, l0 = 0.05 m to 0.6 s, in tests/test_validate.py)."""

import numpy as np
import pytest

from mps_cli.probes import FILE
from mps_cli.validation import spheric_test2 as s2


def test_the_experiment_compared_with_itself_has_no_error(tmp_path):
    """A probes.csv that holds the experiment's own series: every height error, arrival difference, peak and mean
    difference is zero, over the compared span (0-2 s)."""
    exp = s2.read_experiment()
    names = [*s2.GAUGES, *s2.SENSORS]
    keep = exp["t"] <= 2.5
    rows = np.column_stack([exp["t"][keep]] + [exp[n][keep] for n in names])
    np.savetxt(tmp_path / FILE, rows, delimiter=",", header="t," + ",".join(names), comments="", fmt="%.17g")
    c = s2.compare(tmp_path)
    assert c["span"] == pytest.approx(s2.END)
    for g in s2.GAUGES:
        assert c["heights"][g]["mae_m"] == pytest.approx(0.0, abs=1e-12)
    for s in s2.SENSORS:
        p = c["pressures"][s]
        assert p["arrival_diff_s"] == 0.0 and p["peak_rel"] == pytest.approx(0.0, abs=1e-12)
        assert p["mean_rel"] == pytest.approx(0.0, abs=1e-12)
    assert "H2: mean absolute height error 0.0000 m" in s2.report(c)
