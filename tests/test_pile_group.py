"""cases/pile_group.toml (the example of a 2 x 2 pile group towed through a Bingham soil, plan view; its measure is
mps_cli/validation/pile_group.py, a demonstration, not a benchmark): a short run gives a force file per pile, every
pile is dragged back (the soil resists the motion), and the forces keep the mirror symmetry of the set-up about
y = 0.5 m (the tank, the lattice and the group are symmetric): mirror piles have the same in-line force and opposite
cross-flow forces. Full figures: docs/validation/spheric-test6.md."""

import math

from mps_cli.case import load_case
from mps_cli.run import run_case
from mps_cli.validation import pile_group

from .helpers import CASES

# the mirror forces agree to round-off at first; the tolerance allows for the particle noise that round-off grows
# into over the steps (measured: equal to 4 digits after 600 steps)
MIRROR_TOLERANCE = 0.01


def test_pile_group_forces_are_mirror_symmetric(tmp_path):
    case = load_case(CASES / "pile_group.toml", ["time.end_time=0.5", "time.output_interval=0.5", "output.vtu=false"])
    run_case(case, tmp_path / "run", quiet=True)
    s = pile_group.summarise(tmp_path / "run")  # forces over the last half of the run, / (tau_y D)
    f = {m["name"]: m for m in s["piles"]}
    assert set(f) == {"trailing_left", "trailing_right", "leading_left", "leading_right"}
    for row in ("trailing", "leading"):
        left, right = f[f"{row}_left"], f[f"{row}_right"]
        assert all(math.isfinite(m[k]) for m in (left, right) for k in ("total", "cross_flow"))
        assert left["total"] > 0 and right["total"] > 0  # towed in +x: the soil pushes back (-F_x > 0)
        assert abs(left["total"] - right["total"]) <= MIRROR_TOLERANCE * left["total"]
        assert abs(left["cross_flow"] + right["cross_flow"]) <= MIRROR_TOLERANCE * left["total"]
    assert math.isfinite(s["group_factor"]) and s["group_factor"] > 0
