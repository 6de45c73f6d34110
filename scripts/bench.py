#!/usr/bin/env python
"""The project's benchmark: time per step of the MPS solver, per phase, with memory.

Dam-break set-ups of growing size (a water column 0.25 m x 0.5 m in a tank
1 m x 0.6 m, the spacing l0 chosen to give the particle count), fixed steps:

    python scripts/bench.py                       # the 7k case of issue "The core", dt = 2.5e-4 s
    python scripts/bench.py --sizes 2k 8k 32k 128k
    python scripts/bench.py --sizes 1M --steps 20 # the million-particle memory check
    python scripts/bench.py --dim 3 --sizes 30k 100k 1M --steps 10   # the 3D dam break (issue "Three dimensions")
    python scripts/bench.py --hamada              # `mps run cases/hamada1998.toml` at l0 = 0.01 m to 2.0 s, wall time
    python scripts/bench.py --sizes 7k --sim-time 0.5   # fixed simulated time instead of fixed steps
    python scripts/bench.py --json > bench.json   # machine-readable, to compare runs
    python scripts/bench.py --cold-cache          # empty numba cache: measures true compile time
    python scripts/bench.py --liquefied 1e-10 1e-8 1e-6   # the implicit viscous path at these viscous tolerances
    python scripts/bench.py --case-scaling hamada1998 hamada1998_liquefied   # cost against size, 8k-128k particles
    python scripts/bench.py --bandwidth           # memory bandwidth, and the pressure SpMV against it

Every set-up runs in its own process, so peak memory (RSS high-water mark)
is per set-up. Reported per set-up:

* particles, dt, steps; ms per step, total and per phase (the stepper's
  timers: neighbours, explicit, collision, density, assembly, solve,
  correction); output ms per snapshot (one HDF5 snapshot + one VTU file);
* pressure-solver iterations (mean, max), AMG set-ups;
* wall seconds per simulated second;
* peak RSS, and bytes per particle above the baseline of an interpreter
  that has loaded every kernel (the baseline is reported too);
* warm-up seconds, wall and CPU: the first steps of a tiny case, i.e. numba
  compilation (``--cold-cache``) or loading the on-disk cache (default);
  ``--hamada`` reports the CPU seconds of `mps run` too. On a shared machine
  CPU seconds are the steadier measure of compile time (wall time there
  depends on the other processes).

dt is 2.5e-4 s for the 7k set-up and scales with l0 (same Courant number).

``--liquefied TOL ...``: the implicit viscous path (viscous.py) of
cases/hamada1998_liquefied.toml in the state of a late run, the sand drained
(``initial_pore_pressure_ratio = 0``: Mohr-Coulomb viscosities up to the cap
from the first step), ``--steps`` steps of dt = 1e-3 s after ``--warmup`` (20) untimed ones,
once per ``solver.viscous_tolerance``: ms per step and per phase, the viscous
solve's iterations per step (both components), and the largest difference of
the sand velocity after the timed steps from the run at the first (tightest)
tolerance (m/s); then the viscous system of one more step solved 20 times
with one AMG hierarchy, both velocity components together
(``solve_columns``) against one after the other: ms per solve, and whether
the two agree bit for bit.

``--bandwidth``: the machine's memory bandwidth (a STREAM triad on the numba
threads, out of main memory and out of the last-level cache) and, against it,
the sparse passes of the pressure solve: the SpMV of hamada1998's pressure
matrix at l0 = 0.005 m in the flow (200 steps from the start), its bytes and
GB/s, and the AMG-CG iteration's time in SpMVs of that matrix.

``--case-scaling CASE ...``: cost against size of a case file of cases/ (the
two-material hamada1998, the implicit-viscosity hamada1998_liquefied, the
latter drained as for ``--liquefied``) at the spacings ``--case-spacings``
(default 0.01, 0.005, 0.0025 m: 8.5k, 32k and 128k particles), ``--steps``
(default 20 here) steps of dt = 1e-3 s x l0 / 0.01 m (the same Courant
number at every spacing) after ``--warmup`` untimed ones from the case's
start: ms per step, per phase, the pressure iterations, and the exponent k of
time per step ~ N^k between the smallest and the largest set-up. With
``--sim-time T`` instead: the case's own run (its adaptive step, no output)
from its start to T s, with its AMG set-ups, e.g. ``--case-scaling hamada1998
--case-spacings 0.01 --sim-time 2``.

``--amg-theta`` and ``--amg-setup-cost`` set the AMG solver's strength
threshold and setup cost (``linsolve.AMGCG``) in the in-process set-ups, to
compare hierarchies: ``--amg-theta 0 --amg-setup-cost 50`` is the hierarchy
before 2026-12-21.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SIZES = {"2k": 2000, "7k": 7000, "8k": 8000, "30k": 30000, "32k": 32000, "100k": 100000, "128k": 128000,
         "300k": 300000, "512k": 512000, "1M": 1000000}


def solver_options(pairs: list[str]) -> dict:
    """{"key": value} of the [solver] table from KEY=VALUE strings (values as TOML, read by case.apply_overrides)."""
    from mps_cli.case import apply_overrides

    return apply_overrides({}, [f"solver.{p}" for p in pairs], "--solver-option").get("solver", {})


def dambreak_case(l0: float, solver: str, dt: float, tolerance: float | None = None, options: dict | None = None,
                  dim: int = 2):
    """The dam break of the benchmark; in 3D the same column 0.25 m wide across a tank 0.25 m wide."""
    from mps_cli.case import parse_case

    def v(x, z, y=0.25):
        return [x, z] if dim == 2 else [x, y, z]

    return parse_case(
        {
            "case": {"name": "bench_dambreak", "dimension": dim},
            "particles": {"spacing": l0},
            "physics": {"gravity": v(0.0, -9.81, 0.0)},
            "materials": {"water": {"density": 1000.0, "kinematic_viscosity": 1e-6}},
            "fluid": [{"material": "water", "min": v(0.0, 0.0, 0.0), "max": v(0.25, 0.5)}],
            "tank": {"min": v(0.0, 0.0, 0.0), "max": v(1.0, 0.6)},
            "time": {"end_time": 10.0, "step": dt, "output_interval": 10.0},
            "solver": {"linear_solver": solver, **({} if tolerance is None else {"tolerance": tolerance}),
                       **(options or {})},
        },
        "bench",
    )


def spacing_for(n_target: int, dim: int = 2) -> float:
    """l0 (m) whose dam break has about n_target particles (bisection on the count from the geometry)."""
    from mps_cli.info import estimate_particle_count

    lo, hi = 1e-5, 0.05
    for _ in range(60):
        mid = (lo * hi) ** 0.5
        if estimate_particle_count(dambreak_case(mid, "amg", 1e-4, dim=dim)) > n_target:
            lo = mid
        else:
            hi = mid
    return hi


def _rss_mb() -> tuple[float, float]:
    """(current RSS, peak RSS) in MB, from /proc/self/status."""
    cur = peak = 0.0
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                cur = float(line.split()[1]) / 1024
            elif line.startswith("VmHWM:"):
                peak = float(line.split()[1]) / 1024
    return cur, peak


def run_one(l0: float, steps: int, sim_time: float | None, solver: str, tolerance: float | None = None,
            options: dict | None = None, dim: int = 2) -> dict:
    """One set-up, in this process: warm-up on a tiny case, then the timed steps."""
    import numpy as np

    from mps_cli.output.hdf5 import HDF5Writer
    from mps_cli.output.vtu import write_vtu
    from mps_cli.particles import build_particles
    from mps_cli.stepper import Stepper

    dt = 2.5e-4 * l0 / spacing_for(SIZES["7k"])
    # warm-up: every kernel compiled or loaded from the cache, on a tiny case
    t0, c0 = time.perf_counter(), time.process_time()
    small = dambreak_case(0.02 if dim == 2 else 0.05, solver, 2.5e-4 * 4, options=options, dim=dim)
    ps = build_particles(small)
    st = Stepper(small, ps)
    for _ in range(3):
        st.step(ps, small.time.step)
    warm, warm_cpu = time.perf_counter() - t0, time.process_time() - c0
    base_mb, _ = _rss_mb()

    case = dambreak_case(l0, solver, dt, tolerance, options, dim=dim)
    p = build_particles(case)
    st = Stepper(case, p)
    st.step(p, dt)  # first step: AMG set-up and list build, not timed
    st.timers.clear()
    n_steps = steps if sim_time is None else max(1, int(round(sim_time / dt)))
    iters = []
    t0 = time.perf_counter()
    for _ in range(n_steps):
        iters.append(st.step(p, dt).iterations)
    total = time.perf_counter() - t0

    with tempfile.TemporaryDirectory() as tmp:  # output: one snapshot each way
        t1 = time.perf_counter()
        h5 = HDF5Writer(Path(tmp) / "p.h5", p, ["water"])
        h5.write(p, 0.0, 0)
        h5.close()
        t2 = time.perf_counter()
        write_vtu(Path(tmp) / "p.vtu", p.position, {"pressure": p.pressure, "velocity": p.velocity, "material": p.material})
        t3 = time.perf_counter()
    _, peak_mb = _rss_mb()
    setups = getattr(st.solver, "setups", None)
    return {
        "dimension": dim,
        "particles": int(p.n),
        "fluid_particles": int(p.counts()["fluid"]),
        "spacing": l0,
        "dt": dt,
        "solver": solver,
        "tolerance": case.solver.tolerance,
        "steps": n_steps,
        "ms_per_step": 1e3 * total / n_steps,
        "ms_per_phase": {k: 1e3 * v / n_steps for k, v in st.timers.items()},
        "output_ms_per_snapshot": {"hdf5": 1e3 * (t2 - t1), "vtu": 1e3 * (t3 - t2)},
        "solver_iterations_mean": float(np.mean(iters)),
        "solver_iterations_max": int(np.max(iters)),
        "amg_setups": setups,
        "warmup_seconds": warm,
        "warmup_cpu_seconds": warm_cpu,  # all threads; steadier than wall on a shared machine
        "wall_seconds_per_simulated_second": total / (n_steps * dt),
        "baseline_rss_mb": base_mb,
        "peak_rss_mb": peak_mb,
        "bytes_per_particle_above_baseline": (peak_mb - base_mb) * 2**20 / p.n,
        "bytes_per_particle_total": peak_mb * 2**20 / p.n,
        "numba_threads": int(os.environ.get("NUMBA_NUM_THREADS", os.cpu_count() or 1)),
    }


def run_liquefied(tolerance: float, steps: int, warmup: int = 20) -> dict:
    """One --liquefied set-up, in this process (module docstring); returns its figures and the final velocity."""
    import numpy as np

    from mps_cli.case import load_case
    from mps_cli.particles import build_particles
    from mps_cli.stepper import Stepper

    case = load_case(ROOT / "cases" / "hamada1998_liquefied.toml",
                     ["materials.sand.rheology.initial_pore_pressure_ratio=0.0", f"solver.viscous_tolerance={tolerance!r}"])
    p = build_particles(case)
    st = Stepper(case, p)
    dt = 1e-3
    for _ in range(warmup):  # compile or cache load, AMG set-up, pressure and viscosity built up
        st.step(p, dt)
    st.timers.clear()
    iters = []
    t0 = time.perf_counter()
    for _ in range(steps):
        st.step(p, dt)
        iters.append(st.viscous.iterations)
    total = time.perf_counter() - t0
    columns = _viscous_columns(st, p, dt)
    sand = p.material == case.material_index("sand")
    return {"case": "hamada1998_liquefied (drained)", "viscous_tolerance": tolerance, "particles": int(p.n), "dt": dt,
            "steps": steps, "ms_per_step": 1e3 * total / steps,
            "ms_per_phase": {k: 1e3 * v / steps for k, v in st.timers.items()},
            "viscous_iterations_mean": float(np.mean(iters)), "viscous_iterations_max": int(np.max(iters)),
            "direct_fallbacks": st.viscous.direct_fallbacks, **columns,
            "sand_velocity": p.velocity[sand].tolist()}


def _viscous_columns(st, p, dt, repeats: int = 20) -> dict:
    """The viscous system of one more step, solved `repeats` times with one AMG hierarchy: both velocity components
    together (solve_columns) against one after the other, ms per solve, and whether the two agree bit for bit."""
    import numpy as np

    solver = st.viscous.solver
    seen = {}
    together = solver.solve_columns

    def grab(A, B, X0):
        seen["system"] = (A, B.copy(), X0.copy())
        return together(A, B, X0)

    solver.solve_columns = grab
    st.step(p, dt)
    del solver.solve_columns  # the bound method again
    A, B, X0 = seen["system"]
    keep = solver.setup_cost_iterations
    solver.setup_cost_iterations = 10**9  # one hierarchy for every solve below
    solver.solve_columns(A, B, X0)
    t0 = time.perf_counter()
    for _ in range(repeats):
        X, _, _ = solver.solve_columns(A, B, X0)
    t_together = (time.perf_counter() - t0) / repeats
    t0 = time.perf_counter()
    for _ in range(repeats):
        alone = [solver.solve(A, np.ascontiguousarray(B[:, c]), np.ascontiguousarray(X0[:, c]))[0]
                 for c in range(B.shape[1])]
    t_alone = (time.perf_counter() - t0) / repeats
    solver.setup_cost_iterations = keep
    return {"viscous_solve_ms_together": 1e3 * t_together, "viscous_solve_ms_one_by_one": 1e3 * t_alone,
            "viscous_unknowns": int(A.shape[0]), "viscous_nonzeros": int(A.nnz),
            "viscous_columns_bitwise_equal": all(np.array_equal(X[:, c], alone[c]) for c in range(B.shape[1]))}


def run_case_size(name: str, l0: float, steps: int, warmup: int, sim_time: float | None = None) -> dict:
    """One --case-scaling set-up, in this process: the case at spacing l0, `steps` timed steps of a fixed dt after
    `warmup`; or, with `sim_time`, the case's own (adaptive) run from its start to `sim_time` s, no output."""
    import numpy as np

    from mps_cli.case import load_case
    from mps_cli.particles import build_particles
    from mps_cli.simulation import Simulation
    from mps_cli.stepper import Stepper

    sets = [f"particles.spacing={l0!r}"]
    if name == "hamada1998_liquefied" and sim_time is None:  # drained: the Mohr-Coulomb viscosities of a late run
        sets.append("materials.sand.rheology.initial_pore_pressure_ratio=0.0")
    case = load_case(ROOT / "cases" / f"{name}.toml", sets)
    p = build_particles(case)
    viscous = []  # viscous iterations per step (both components), of the implicit viscous step
    if sim_time is not None:
        def count(sim):
            if sim.stepper.viscous is not None:
                viscous.append(sim.stepper.viscous.iterations)

        sim = Simulation(case, p, on_step=count)
        t0 = time.perf_counter()
        stats = sim.run(end_time=sim_time, initial_output=False)
        total, st, iters, dt = time.perf_counter() - t0, sim.stepper, stats.iterations, None
        steps = stats.steps
    else:
        st = Stepper(case, p)
        dt = 1e-3 * l0 / 0.01
        for _ in range(warmup):
            st.step(p, dt)
        st.timers.clear()
        iters = []
        t0 = time.perf_counter()
        for _ in range(steps):
            iters.append(st.step(p, dt).iterations)
            if st.viscous is not None:
                viscous.append(st.viscous.iterations)
        total = time.perf_counter() - t0
    return {"case": f"scaling {name}", "particles": int(p.n), "spacing": l0, "dt": dt, "steps": steps,
            "sim_time": sim_time, "wall_seconds": total,
            "ms_per_step": 1e3 * total / steps, "ms_per_phase": {k: 1e3 * v / steps for k, v in st.timers.items()},
            "solver_iterations_mean": float(np.mean(iters)), "amg_setups": getattr(st.solver, "setups", None),
            "viscous_iterations_mean": float(np.mean(viscous)) if viscous else None,
            "viscous_amg_setups": None if st.viscous is None else getattr(st.viscous.solver, "setups", None)}


def amg_options(theta: float | None, setup_cost: int | None) -> None:
    """--amg-theta / --amg-setup-cost: the AMG solver's strength threshold and setup cost (linsolve.AMGCG), for
    comparing hierarchies; in-process set-ups only."""
    from mps_cli.linsolve import AMGCG

    if theta is not None:
        AMGCG.strength_theta = theta
    if setup_cost is not None:
        AMGCG.setup_cost_iterations = setup_cost


def run_hamada(env) -> dict:
    """`mps run cases/hamada1998.toml` in a fresh process: wall time with compilation or cache load."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        t0, ru0 = time.perf_counter(), resource.getrusage(resource.RUSAGE_CHILDREN)
        subprocess.run([str(Path(sys.executable).parent / "mps"), "run", str(ROOT / "cases" / "hamada1998.toml"),
                        "--out", str(out), "-q", "--set", "particles.spacing=0.01"], check=True, env=env)
        wall = time.perf_counter() - t0
        ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime)
        man = json.loads((out / "run.json").read_text())
    return {
        "case": "hamada1998",
        "wall_seconds_total": wall,
        "cpu_seconds_total": cpu,  # user + sys of `mps run`, all threads
        "wall_seconds_solver_loop": man.get("wall_seconds"),
        "steps": man.get("steps"),
        "particles": man.get("particles", {}).get("total") if isinstance(man.get("particles"), dict) else man.get("particles"),
        "ms_per_step": 1e3 * man["wall_seconds"] / man["steps"] if man.get("steps") else None,
        "seconds_per_phase": man.get("seconds_per_phase"),
        "pressure_iterations": man.get("pressure_iterations"),
    }


def _print(res: dict):
    if res.get("case", "").startswith("scaling "):
        how = (f"dt = {res['dt']:.3g} s" if res["dt"] is not None else
               f"its own run to {res['sim_time']:g} s: {res['wall_seconds']:.1f} s wall, {res['amg_setups']} AMG set-ups")
        print(f"{res['case'][8:]} {res['particles']} particles (l0 = {res['spacing']:g} m, {how}): "
              f"{res['ms_per_step']:.1f} ms/step over {res['steps']} steps, pressure iterations mean "
              f"{res['solver_iterations_mean']:.1f}"
              + ("" if res["viscous_iterations_mean"] is None else
                 f", viscous iterations per step mean {res['viscous_iterations_mean']:.1f} (both components), "
                 f"viscous AMG set-ups {res['viscous_amg_setups']}"))
        print("  per phase (ms): " + ", ".join(f"{k} {v:.2f}" for k, v in res["ms_per_phase"].items()))
        return
    if res.get("case", "").startswith("hamada1998_liquefied"):
        print(f"{res['case']}, viscous_tolerance {res['viscous_tolerance']:g}: {res['ms_per_step']:.1f} ms/step over "
              f"{res['steps']} steps (dt {res['dt']:g} s, {res['particles']} particles); viscous iterations per step mean "
              f"{res['viscous_iterations_mean']:.1f} max {res['viscous_iterations_max']}, direct fallbacks "
              f"{res['direct_fallbacks']}; sand velocity differs from the first tolerance's by up to "
              f"{res['velocity_difference_m_s']:.2e} m/s")
        print("  per phase (ms): " + ", ".join(f"{k} {v:.2f}" for k, v in res["ms_per_phase"].items()))
        print(f"  one viscous system ({res['viscous_unknowns']} unknowns, {res['viscous_nonzeros']} nonzeros, one AMG "
              f"hierarchy): components together {res['viscous_solve_ms_together']:.1f} ms, one after the other "
              f"{res['viscous_solve_ms_one_by_one']:.1f} ms, bit for bit equal: {res['viscous_columns_bitwise_equal']}")
        return
    if res.get("case") == "hamada1998":
        print(f"hamada1998: {res['wall_seconds_total']:.1f} s wall ({res['cpu_seconds_total']:.1f} s CPU) for `mps run` "
              f"(compile/cache load and output included), {res['steps']} steps, {res['ms_per_step']:.1f} ms per step in the loop")
        if res.get("seconds_per_phase"):
            print("  seconds per phase: " + ", ".join(f"{k} {v:.1f}" for k, v in res["seconds_per_phase"].items()))
        return
    print(f"{res.get('dimension', 2)}D dam break {res['particles']} particles (l0 = {res['spacing']:.3g} m, dt = {res['dt']:.3g} s, {res['solver']} to {res['tolerance']:g}, "
          f"{res['numba_threads']} threads): {res['ms_per_step']:.2f} ms/step over {res['steps']} steps, "
          f"{res['wall_seconds_per_simulated_second']:.1f} s wall per simulated s")
    print("  per phase (ms): " + ", ".join(f"{k} {v:.2f}" for k, v in res["ms_per_phase"].items()))
    o = res["output_ms_per_snapshot"]
    print(f"  output per snapshot (ms): hdf5 {o['hdf5']:.1f}, vtu {o['vtu']:.1f}")
    print(f"  solver iterations mean {res['solver_iterations_mean']:.1f} max {res['solver_iterations_max']}, "
          f"AMG set-ups {res['amg_setups']}")
    print(f"  peak RSS {res['peak_rss_mb']:.0f} MB (baseline {res['baseline_rss_mb']:.0f} MB): "
          f"{res['bytes_per_particle_above_baseline']:.0f} B/particle above baseline, {res['bytes_per_particle_total']:.0f} B total; "
          f"warm-up {res['warmup_seconds']:.1f} s ({res['warmup_cpu_seconds']:.1f} s CPU)")


def run_bandwidth(l0: float = 0.005) -> dict:
    """--bandwidth, in this process: the machine's memory bandwidth (a STREAM triad a = b + s c on the numba
    threads, 24 bytes per element; 1.2 GB of arrays for main memory, 6 MB for the last-level cache) and the
    pressure matrix of hamada1998 at spacing `l0` in a flow (after 200 steps of the case from its start): the SpMV's
    time and bytes (12 per non-zero, 8 per row pointer, a read of x and a write of y per row) and the AMG solve's
    time per iteration, so that the solve's distance to the bandwidth limit is a number (docs/performance.md)."""
    import numpy as np
    from numba import njit, prange

    from mps_cli.case import load_case
    from mps_cli.linsolve import _csr_axpy, unsigned_csr
    from mps_cli.particles import build_particles
    from mps_cli.simulation import Simulation

    @njit(parallel=True)
    def triad(a, b, c, s):
        for i in prange(a.shape[0]):
            a[i] = b[i] + s * c[i]

    def best(f, repeats):
        f()
        ts = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            f()
            ts.append(time.perf_counter() - t0)
        return min(ts)

    import numba

    out = {"case": "bandwidth", "threads": numba.get_num_threads()}
    for label, n, reps in (("dram", 50_000_000, 5), ("cache", 250_000, 400)):
        a, b, c = np.zeros(n), np.random.rand(n), np.random.rand(n)
        sec = best(lambda: triad(a, b, c, 3.0), reps)
        out[f"triad_{label}_gb_s"] = 24 * n / sec / 1e9
        del a, b, c
    case = load_case(ROOT / "cases" / "hamada1998.toml", [f"particles.spacing={l0!r}"])
    p = build_particles(case)
    sim = Simulation(case, p)
    seen = {}
    solve = sim.stepper.solver.solve

    def grab(A, b, x0):
        seen["system"] = (A, b, x0)
        return solve(A, b, x0)

    sim.stepper.solver.solve = grab
    t = 0.0
    for _ in range(200):
        dt = sim.stable_dt(sim.speed)
        sim.speed = sim.stepper.step(p, dt, t, t + dt).max_speed
        t += dt
    A, b, x0 = seen["system"]
    ptr, idx, val = unsigned_csr(A)
    m = A.shape[0]
    x, zero, y = np.random.rand(m, 1), np.zeros((m, 1)), np.empty((m, 1))
    sec = best(lambda: _csr_axpy(ptr, idx, val, 1.0, x, zero, y), 200)
    nbytes = 12 * A.nnz + 8 * (m + 1) + 8 * 3 * m
    solver = sim.stepper.solver
    solver.setup_cost_iterations = 10**9  # one hierarchy for the timed solves
    keep = solver.max_iterations
    per_iteration = []
    for its in (2, 10):
        solver.max_iterations = its
        solver.tolerance, tol = 0.0, solver.tolerance
        per_iteration.append(best(lambda: solver.solve(A, b, x0), 20))
        solver.tolerance = tol
    solver.max_iterations = keep
    it_sec = (per_iteration[1] - per_iteration[0]) / 8
    out.update(particles=int(p.n), spacing=l0, rows=int(m), nonzeros=int(A.nnz), spmv_ms=1e3 * sec,
               spmv_mb=nbytes / 1e6, spmv_gb_s=nbytes / sec / 1e9, amg_ms_per_iteration=1e3 * it_sec,
               amg_iteration_in_spmvs=it_sec / sec)
    return out


def _print_bandwidth(r: dict) -> None:
    print(f"memory bandwidth (STREAM triad, {r.get('threads', '?')} threads): main memory {r['triad_dram_gb_s']:.1f} GB/s, "
          f"cache-resident (6 MB) {r['triad_cache_gb_s']:.1f} GB/s")
    print(f"hamada1998 pressure matrix at l0 = {r['spacing']} m after 200 steps ({r['particles']} particles): "
          f"{r['rows']} rows, {r['nonzeros']} non-zeros ({r['spmv_mb']:.1f} MB per SpMV)")
    print(f"  SpMV {r['spmv_ms']:.3f} ms = {r['spmv_gb_s']:.1f} GB/s "
          f"({r['spmv_gb_s'] / r['triad_dram_gb_s']:.2f} x main memory, {r['spmv_gb_s'] / r['triad_cache_gb_s']:.2f} x cache)")
    print(f"  AMG-CG iteration {r['amg_ms_per_iteration']:.3f} ms = {r['amg_iteration_in_spmvs']:.1f} SpMVs of the fine matrix")


def _print_scaling(r0: dict, r1: dict, label: str = "") -> None:
    """The exponent k of time per step ~ N^k between two set-ups."""
    import math

    k = math.log(r1["ms_per_step"] / r0["ms_per_step"]) / math.log(r1["particles"] / r0["particles"])
    print(f"scaling: {label}time per step ~ N^{k:.2f} from {r0['particles']} to {r1['particles']} particles")


def _child(cmd: list[str], env=None) -> dict:
    """Run one set-up in a child process (its own peak memory and numba state); its last stdout line, as JSON."""
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, env=env)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", nargs="*", default=["7k"], help=f"set-ups by particle count: {', '.join(SIZES)} (default 7k)")
    ap.add_argument("--spacing", type=float, default=None, help="one set-up at this l0 (m) instead of --sizes")
    ap.add_argument("--dim", type=int, choices=(2, 3), default=2,
                    help="dimension of the dam break (3: the column 0.25 m wide across a 0.25 m tank)")
    ap.add_argument("--steps", type=int, default=None,
                    help="timed steps per set-up (default 100; 20 with --case-scaling)")
    ap.add_argument("--sim-time", type=float, default=None, help="simulated seconds per set-up instead of --steps")
    ap.add_argument("--solver", default="amg", help="linear solver: amg (default), cg, bicgstab, direct")
    ap.add_argument("--tolerance", type=float, default=None, help="solver.tolerance (default: the case-file default)")
    ap.add_argument("--solver-option", action="append", default=[], metavar="KEY=VALUE",
                    help="a [solver] key of the dam-break set-ups, repeatable (e.g. gradient_correction=false)")
    ap.add_argument("--hamada", action="store_true", help="also time `mps run cases/hamada1998.toml`")
    ap.add_argument("--cold-cache", action="store_true", help="an empty numba cache for every set-up (true compile time)")
    ap.add_argument("--json", action="store_true", help="print one JSON list instead of text")
    ap.add_argument("--liquefied", nargs="+", type=float, default=None, metavar="TOL",
                    help="only the implicit viscous path, at these solver.viscous_tolerance values (module docstring)")
    ap.add_argument("--warmup", type=int, default=20, help="--liquefied, --case-scaling: untimed steps before the timed ones (default 20)")
    ap.add_argument("--case-scaling", nargs="+", default=None, metavar="CASE",
                    help="only cost against size of these cases/ files (module docstring)")
    ap.add_argument("--case-spacings", nargs="+", type=float, default=[0.01, 0.005, 0.0025], metavar="L0",
                    help="--case-scaling: the spacings, m (default 0.01 0.005 0.0025)")
    ap.add_argument("--amg-theta", type=float, default=None,
                    help="AMG strength threshold (linsolve.AMGCG.strength_theta) of the in-process set-ups")
    ap.add_argument("--amg-setup-cost", type=int, default=None,
                    help="AMG setup cost in iterations (linsolve.AMGCG.setup_cost_iterations) of the in-process set-ups")
    ap.add_argument("--bandwidth", action="store_true",
                    help="only the memory bandwidth probe and the pressure matrix's SpMV against it (module docstring)")
    ap.add_argument("--one", type=float, default=None, help=argparse.SUPPRESS)  # child process: one l0
    ap.add_argument("--one-case", nargs=2, default=None, help=argparse.SUPPRESS)  # child: one case, one l0
    ap.add_argument("--one-liquefied", type=float, default=None, help=argparse.SUPPRESS)  # child: one tolerance
    a = ap.parse_args(argv)
    if a.steps is None:
        a.steps = 20 if a.case_scaling else 100
    for name in a.case_scaling or []:
        if not (ROOT / "cases" / f"{name}.toml").is_file():
            ap.error(f"--case-scaling: no case cases/{name}.toml")
    results = []

    def add(res: dict):
        """Keep a set-up's figures, printed at once unless --json (then all together at the end)."""
        results.append(res)
        if not a.json:
            _print(res)

    if a.one_case is not None or a.one_liquefied is not None or a.one is not None:
        # children only: importing the kernels in the parent would leave its mps-cli marker, and every child would
        # then wait passively (mps_cli/threads.py)
        amg_options(a.amg_theta, a.amg_setup_cost)
    amg = [f for flag, v in (("--amg-theta", a.amg_theta), ("--amg-setup-cost", a.amg_setup_cost)) if v is not None
           for f in (flag, repr(v))]  # passed on to the child processes
    if a.bandwidth:
        res = run_bandwidth()
        print(json.dumps(res, indent=2)) if a.json else _print_bandwidth(res)
        return 0
    if a.one_case is not None:
        print(json.dumps(run_case_size(a.one_case[0], float(a.one_case[1]), a.steps, a.warmup, a.sim_time)))
        return 0
    if a.case_scaling:
        for name in a.case_scaling:
            first = None
            for l0 in a.case_spacings:
                res = _child([sys.executable, str(Path(__file__).resolve()), "--one-case", name, repr(l0),
                              "--steps", str(a.steps), "--warmup", str(a.warmup), *amg]
                             + ([] if a.sim_time is None else ["--sim-time", repr(a.sim_time)]))
                add(res)
                first = first or res
            if len(a.case_spacings) > 1 and not a.json:
                _print_scaling(first, res, f"{name} ")
        if a.json:
            print(json.dumps(results, indent=2))
        return 0
    if a.one_liquefied is not None:
        print(json.dumps(run_liquefied(a.one_liquefied, a.steps, a.warmup)))
        return 0
    if a.liquefied:
        import numpy as np

        ref = None
        for tol in a.liquefied:
            cmd = [sys.executable, str(Path(__file__).resolve()), "--one-liquefied", repr(tol), "--steps", str(a.steps),
                   "--warmup", str(a.warmup), *amg]
            res = _child(cmd)
            vel = np.array(res.pop("sand_velocity"))
            ref = vel if ref is None else ref
            res["velocity_difference_m_s"] = float(np.abs(vel - ref).max())
            add(res)
        if a.json:
            print(json.dumps(results, indent=2))
        return 0
    if a.one is not None:
        print(json.dumps(run_one(a.one, a.steps, a.sim_time, a.solver, a.tolerance, solver_options(a.solver_option),
                                 a.dim)))
        return 0

    caches = []

    def child_env():
        """The environment of one child process: with --cold-cache, its own empty numba cache."""
        env = dict(os.environ)
        if a.cold_cache:
            caches.append(tempfile.TemporaryDirectory())
            env["NUMBA_CACHE_DIR"] = caches[-1].name
        return env
    spacings = [a.spacing] if a.spacing else [spacing_for(SIZES[s], a.dim) for s in a.sizes]
    for l0 in spacings:
        cmd = [sys.executable, str(Path(__file__).resolve()), "--one", repr(l0), "--steps", str(a.steps), "--solver", a.solver,
               "--dim", str(a.dim), *amg]
        if a.sim_time is not None:
            cmd += ["--sim-time", repr(a.sim_time)]
        if a.tolerance is not None:
            cmd += ["--tolerance", repr(a.tolerance)]
        for pair in a.solver_option:
            cmd += ["--solver-option", pair]
        add(_child(cmd, child_env()))
    if len(results) > 1 and not a.json:
        _print_scaling(results[0], results[-1])
    if a.hamada:
        add(run_hamada(child_env()))
    if a.json:
        print(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
