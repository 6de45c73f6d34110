"""cases/pile_group.toml (the example of a 2 x 2 pile group towed through a Bingham soil, plan view): a short run
gives a force file per pile, every pile is dragged back (the soil resists the motion), and the forces keep the
mirror symmetry of the set-up about y = 0.5 m (the tank, the lattice and the group are symmetric): mirror piles
have the same in-line force and opposite cross-flow forces. Full figures: docs/validation/spheric-test6.md."""

import numpy as np

from mps_cli.bodies import force_file, read_forces
from mps_cli.case import load_case
from mps_cli.run import run_case

from .helpers import CASES

# the mirror forces agree to round-off at first; the tolerance allows for the particle noise that round-off grows
# into over the steps (measured: equal to 4 digits after 600 steps)
MIRROR_TOLERANCE = 0.01


def test_pile_group_forces_are_mirror_symmetric(tmp_path):
    case = load_case(CASES / "pile_group.toml", ["time.end_time=0.5", "time.output_interval=0.5", "output.vtu=false"])
    run_case(case, tmp_path / "run", quiet=True)
    f = {b.name: read_forces(force_file(tmp_path / "run", b.name)) for b in case.bodies}
    assert set(f) == {"trailing_left", "trailing_right", "leading_left", "leading_right"}
    for row in ("trailing", "leading"):
        left, right = f[f"{row}_left"], f[f"{row}_right"]
        late = left["t"] >= 0.25
        fx_l = (left["fx_p"] + left["fx_v"])[late].mean()
        fx_r = (right["fx_p"] + right["fx_v"])[late].mean()
        fy_l = (left["fy_p"] + left["fy_v"])[late].mean()
        fy_r = (right["fy_p"] + right["fy_v"])[late].mean()
        assert fx_l < 0 and fx_r < 0  # towed in +x: the soil pushes back
        assert abs(fx_l - fx_r) <= MIRROR_TOLERANCE * abs(fx_l)
        assert abs(fy_l + fy_r) <= MIRROR_TOLERANCE * abs(fx_l)
        assert np.all(np.isfinite(left["fx_p"])) and np.all(np.isfinite(right["fx_p"]))
