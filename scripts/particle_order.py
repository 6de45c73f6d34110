#!/usr/bin/env python
"""Does the particles' order in memory cost time? (docs/performance.md, "Particle order")

Runs the dam break of ``scripts/bench.py`` (``--size``, e.g. 7k or 32k) for ``--time`` simulated seconds, so that
the flow has mixed the particles of the build's lattice order, then times ``--steps`` steps from that state three
ways, each in a fresh stepper (new neighbour lists and AMG hierarchy): the order as it is ("none"), the fluid
particles sorted by cells of 2 l0 along rows ("cells", what a re-sort at each neighbour-list rebuild would keep),
and a random permutation of them ("random", the worst case). Walls keep their place (the pressure equation's rows
are the fluid and wall particles, in that order). Alternated ``--repeat`` times, since the VM's speed drifts.

    python scripts/particle_order.py --size 7k --time 1.0
    python scripts/particle_order.py --size 32k --time 0.5 --repeat 2
"""

from __future__ import annotations

import argparse
import copy
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))

from bench import dambreak_case, spacing_for  # noqa: E402
from mps_cli.operators import FLUID  # noqa: E402
from mps_cli.particles import build_particles  # noqa: E402
from mps_cli.stepper import Stepper  # noqa: E402

PER_PARTICLE = ["position", "velocity", "pressure", "number_density", "material", "kind", "density", "viscosity",
                "free_surface", "body"]


def reordered(p, mode: str, l0: float):
    """A copy of the particles with the fluid ones in `mode` order ("none", "cells" or "random")."""
    q = copy.deepcopy(p)
    if mode == "none":
        return q
    nf = int(np.count_nonzero(p.kind == FLUID))  # the fluid particles come first (particles.py)
    if mode == "random":
        perm = np.random.default_rng(1).permutation(nf)
    else:
        c = np.floor((p.position[:nf] - p.position[:nf].min(axis=0)) / (2.0 * l0)).astype(np.int64)
        perm = np.argsort(c[:, -1] * (c[:, 0].max() + 1) + c[:, 0], kind="stable")
    perm = np.concatenate([perm, np.arange(nf, p.n)])
    for name in PER_PARTICLE:
        setattr(q, name, np.ascontiguousarray(getattr(p, name)[perm]))
    return q


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="7k", help="dam-break size as in bench.py --sizes (default 7k)")
    ap.add_argument("--time", type=float, default=1.0, help="simulated time before the timing, s (default 1.0)")
    ap.add_argument("--steps", type=int, default=40, help="timed steps per variant (default 40)")
    ap.add_argument("--repeat", type=int, default=2, help="alternations of the variants (default 2)")
    a = ap.parse_args(argv)
    l0 = spacing_for(int(float(a.size.rstrip("kK")) * 1000))
    dt = 2.5e-4 * l0 / spacing_for(7000)  # bench.py's step, scaled with l0
    case = dambreak_case(l0, "amg", dt)
    p = build_particles(case)
    st = Stepper(case, p)
    t0 = time.perf_counter()
    for _ in range(int(round(a.time / dt))):
        st.step(p, dt)
    print(f"{p.n} particles, l0 = {l0:.5f} m, dt = {dt:.3g} s: ran to {a.time} s in {time.perf_counter() - t0:.1f} s")
    for _ in range(a.repeat):
        for mode in ("none", "cells", "random"):
            q = reordered(p, mode, l0)
            s = Stepper(case, q)
            for _ in range(3):  # lists, AMG set-up
                s.step(q, dt)
            s.timers.clear()
            t1 = time.perf_counter()
            its = [s.step(q, dt).iterations for _ in range(a.steps)]
            ms = 1e3 * (time.perf_counter() - t1) / a.steps
            phases = " ".join(f"{k} {1e3 * v / a.steps:.2f}" for k, v in s.timers.items())
            print(f"{mode:7s} {ms:7.2f} ms/step, {np.mean(its):.1f} iterations; {phases}", flush=True)


if __name__ == "__main__":
    main()
