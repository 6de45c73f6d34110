"""The time loop: time-step choice, output schedule, blow-up guard, progress.

The simulation owns the loop; output writers are callbacks on a schedule of
output times (every ``output_interval`` s, and the end time). The time step is
shortened so that snapshots land exactly on output times: the interval to the
next output is split into equal steps no larger than the stable step.

Guards run after every step: non-finite values, a blow-up speed and a pressure
solve that did not converge stop the run (:class:`SimulationFailed`); fluid
particles that leave the domain (:func:`domain_bounds`) are frozen where they
left it and counted. A stop request (SIGINT/SIGTERM, set by the caller) ends
the run after the current step (:class:`SimulationInterrupted`).

Resume is exact: the state between two steps is the particle arrays plus
:meth:`Simulation.checkpoint_state` (time, step, last dt, max speed, frozen
particles and the reference positions of the neighbour list). At every
scheduled snapshot the linear solver is replaced by a fresh one and numpy's
global random generator (used by pyamg's setup) is re-seeded from the step
count, so a resumed run continues bit for bit like an uninterrupted one.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .case import Case
from .operators import FLUID
from .particles import Particles, reference_speed, wave_speed
from .stepper import Stepper


class SimulationFailed(RuntimeError):
    """The run cannot go on (blow-up, non-convergence); `reason`, `step`, `time` (s) say where and why."""

    def __init__(self, reason: str, step: int, time: float):
        super().__init__(f"run stopped at step {step} (t = {time:.6g} s): {reason}")
        self.reason, self.step, self.time = reason, step, time


class SimulationInterrupted(RuntimeError):
    """A stop was requested (`reason`, e.g. "SIGTERM"); the state after `step` at `time` (s) is consistent."""

    def __init__(self, reason: str, step: int, time: float):
        super().__init__(f"interrupted by {reason} at step {step} (t = {time:.6g} s)")
        self.reason, self.step, self.time = reason, step, time


def domain_bounds(case: Case) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) in m: the tank with its wall rows; with an open top, one tank height above the walls.

    A fluid particle outside this box has passed through a wall or flown far
    above the tank; it is frozen there.
    """
    tk, top = case.tank, case.dimension - 1
    margin = tk.wall_rows * case.spacing
    lo = np.asarray(tk.min, dtype=np.float64) - margin
    hi = np.asarray(tk.max, dtype=np.float64) + margin
    if tk.open_top:
        hi[top] = tk.max[top] + (tk.max[top] - tk.min[top])
    return lo, hi


@dataclass
class RunStats:
    steps: int = 0
    time: float = 0.0
    iterations: list[int] = field(default_factory=list)
    dt_min: float = math.inf
    dt_max: float = 0.0
    wall_seconds: float = 0.0


def output_times(end_time: float, interval: float) -> list[float]:
    """Output times k * interval up to end_time, and end_time itself."""
    n = int(math.floor(end_time / interval + 1e-9))
    times = [k * interval for k in range(1, n + 1)]
    if not times or end_time - times[-1] > 1e-9 * end_time:
        times.append(end_time)
    return times


class Progress:
    """A one-line progress bar with simulated time, steps/s and ETA on a terminal; log lines otherwise."""

    def __init__(self, end_time: float, quiet: bool = False, stream=None, start_time: float = 0.0, start_step: int = 0):
        self.end = end_time
        self.start_step = start_step
        self.start = start_time  # s, where this run (or resumed part of it) began: rate and ETA count from here
        self.quiet = quiet
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t0 = time.perf_counter()
        self.last = -math.inf
        self.next_log_fraction = 0.1
        self.last_logged_step = -1

    def update(self, t: float, steps: int, dt: float, extra: str = "", force: bool = False):
        if self.quiet:
            return
        now = time.perf_counter()
        elapsed = now - self.t0
        frac = min(t / self.end, 1.0) if self.end > 0 else 1.0
        span = self.end - self.start
        done = min((t - self.start) / span, 1.0) if span > 0 else 1.0
        eta = elapsed * (1 - done) / done if done > 0 else math.inf
        rate = (steps - self.start_step) / elapsed if elapsed > 0 else 0.0
        msg = f"t = {t:.4f}/{self.end:g} s  step {steps}  dt = {dt:.2e} s  {rate:.0f} steps/s  ETA {_fmt(eta)}  {extra}"
        if self.tty:
            if now - self.last > 0.2 or force:
                width = 24
                fill = int(round(frac * width))
                self.stream.write("\r[" + "#" * fill + "-" * (width - fill) + f"] {100 * frac:5.1f}% " + msg + "\033[K")
                self.stream.flush()
                self.last = now
        elif frac >= self.next_log_fraction or (force and steps != self.last_logged_step):
            self.stream.write(f"[{100 * frac:5.1f}%] {msg}\n")
            self.stream.flush()
            self.last_logged_step = steps
            while self.next_log_fraction <= frac:
                self.next_log_fraction += 0.1

    def close(self):
        if self.tty and not self.quiet:
            self.stream.write("\n")
            self.stream.flush()


def _fmt(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "--:--"
    m, s = divmod(int(seconds + 0.5), 60)
    h, m = divmod(m, 60)
    return f"{h:d}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


class Simulation:
    """Runs a case from its particles to `end_time`, calling `on_output(particles, time, step)` at each output time."""

    def __init__(self, case: Case, particles: Particles, on_output: Callable | None = None, progress: Progress | None = None,
                 log: Callable[[str], None] | None = None, on_step: Callable | None = None):
        self.case = case
        self.p = particles
        self.stepper = Stepper(case, particles)
        self.on_output = on_output
        self.on_step = on_step  # on_step(simulation) after every accepted step (the force files of the bodies, run.py)
        self.progress = progress
        self.log = log
        self.stats = RunStats()
        self.t = 0.0
        self.step_count = 0
        self.dt = case.time.step  # s, the last step taken
        self.speed = 0.0  # m/s, max speed of the moving fluid particles after the last step
        self.fluid = particles.kind == FLUID
        self.frozen = np.zeros(particles.n, dtype=bool)  # fluid particles that left the domain
        self.frozen_position = particles.position.copy()
        self.lo, self.hi = domain_bounds(case)
        self.stop_requested: str | None = None  # set (e.g. by a signal handler) to stop after the current step
        nu = [m.kinematic_viscosity for m in case.materials]
        # the explicit viscous limit; none with the implicit (backward Euler, viscous.py) viscous solve
        self.nu_max = (max(nu) if nu else 0.0) if case.solver.viscosity_scheme == "explicit" else 0.0
        # a particle faster than this is taken as a blow-up (no flow in a tank gets near it)
        self.speed_limit = 50.0 * reference_speed(case)
        # gravity-wave speed sqrt(g H): the free surface is explicit in time, so the Courant
        # condition must hold for surface waves too, not only for the flow speed
        self.wave_speed = wave_speed(case) if case.time.courant_speed == "flow_and_wave" else 0.0
        # the fastest a rigid body moves (m/s): the Courant condition holds for its particles too (bodies.py)
        self.body_speed = 0.0 if self.stepper.bodies is None else self.stepper.bodies.max_speed

    def stable_dt(self, speed: float) -> float:
        """Largest time step (s) allowed now: dt <= courant l0 / (max|u| + sqrt(g H)) (without sqrt(g H) with
        time.courant_speed = "flow") and, with the explicit viscous scheme, the viscous limit; max|u| is at least the
        fastest speed of a body's motion table."""
        tm = self.case.time
        if not tm.adaptive:
            return tm.step
        c = self.stepper.c
        return min(
            tm.step,
            c.courant_dt_limit(max(speed, self.body_speed) + self.wave_speed, tm.courant),
            c.viscous_dt_limit(self.nu_max, tm.diffusion_number),
        )

    # ------------------------------------------------------------ checkpoint state
    def checkpoint_state(self) -> dict:
        """Everything besides the particle arrays that the next step depends on (written into each snapshot)."""
        ref = self.stepper.neighbour_reference()  # positions of the last neighbour-list build
        return {
            "time": self.t, "step": self.step_count, "dt": self.dt, "max_speed": self.speed,
            "frozen": self.frozen.copy(),
            "neighbour_reference": ref,
        }

    def restore(self, state: dict) -> None:
        """Continue from a snapshot: `state` as from :meth:`checkpoint_state` (particle arrays already set)."""
        self.t, self.step_count = float(state["time"]), int(state["step"])
        self.dt, self.speed = float(state["dt"]), float(state["max_speed"])
        self.frozen = np.asarray(state["frozen"], dtype=bool).copy()
        self.frozen_position = self.p.position.copy()
        ref = state.get("neighbour_reference")
        if ref is not None:  # rebuild the lists exactly as they were: same reference positions, same build
            self.stepper.restore_neighbours(ref)
        self._reset_solver()

    def _reset_solver(self) -> None:
        """A linear solver without carried state and a re-seeded numpy RNG (pyamg's setup draws from it):
        the state a resumed run starts from."""
        self.stepper.solver.reset()
        if self.stepper.viscous is not None:  # the implicit viscous solve's own solver (amg keeps a hierarchy)
            self.stepper.viscous.solver.reset()
        np.random.seed(self.step_count % 2**32)

    def _output(self) -> None:
        if self.on_output is not None:
            self.on_output(self.p, self.t, self.step_count)
        self._reset_solver()

    # ------------------------------------------------------------ time loop
    def run(self, end_time: float | None = None, initial_output: bool | None = None) -> RunStats:
        """Advance to `end_time` (s, default the case's); the snapshot at the start is written if `initial_output`
        (default: when starting at step 0)."""
        end = self.case.time.end_time if end_time is None else end_time
        wall0 = time.perf_counter()
        if initial_output is None:
            initial_output = self.step_count == 0
        if initial_output:
            self._output()
        for t_out in output_times(end, self.case.time.output_interval):
            if t_out <= self.t + 1e-12:
                continue
            while self.t < t_out - 1e-12 * max(1.0, t_out):
                remaining = t_out - self.t
                n_sub = max(1, math.ceil(remaining / self.stable_dt(self.speed) - 1e-9))
                dt = remaining / n_sub
                t_new = t_out if n_sub == 1 else self.t + dt
                info = self.stepper.step(self.p, dt, self.t, t_new)
                self.step_count += 1
                self.t = t_new
                self.dt = dt
                st = self.stats
                st.iterations.append(info.iterations)
                st.dt_min, st.dt_max = min(st.dt_min, dt), max(st.dt_max, dt)
                self._guard(info)
                if self.on_step is not None:
                    self.on_step(self)
                if self.progress:
                    self.progress.update(self.t, self.step_count, dt, f"iters {info.iterations}")
                if self.stop_requested:
                    raise SimulationInterrupted(self.stop_requested, self.step_count, self.t)
            self._output()
        if self.progress:
            self.progress.update(self.t, self.step_count, self.dt, force=True)
            self.progress.close()
        self.stats.steps = self.step_count
        self.stats.time = self.t
        self.stats.wall_seconds += time.perf_counter() - wall0
        return self.stats

    def _guard(self, info):
        p = self.p
        if not (np.isfinite(p.position).all() and np.isfinite(p.velocity).all() and np.isfinite(p.pressure).all()):
            raise SimulationFailed("non-finite position, velocity or pressure", self.step_count, self.t)
        moving = self.fluid & ~self.frozen
        speed2 = (p.velocity[moving] ** 2).sum(axis=1) if moving.any() else np.zeros(1)
        vmax = float(np.sqrt(speed2.max()))
        if vmax > self.speed_limit:
            raise SimulationFailed(
                f"max particle speed {vmax:.3g} m/s exceeds {self.speed_limit:.3g} m/s "
                "(50 x the free-fall speed over the fluid height): the solution blew up; reduce time.step",
                self.step_count,
                self.t,
            )
        s = self.case.solver
        if not math.isfinite(info.residual) or (info.iterations >= s.max_iterations and info.residual > s.tolerance) \
                or info.residual > 1e3 * max(s.tolerance, 1e-6):
            raise SimulationFailed(
                f"pressure solve did not converge: relative residual {info.residual:.3g} after {info.iterations} "
                f"iterations (solver.tolerance = {s.tolerance:g}, solver.max_iterations = {s.max_iterations})",
                self.step_count,
                self.t,
            )
        self._freeze_leavers(moving)
        if self.frozen.any():
            p.position[self.frozen] = self.frozen_position[self.frozen]
            p.velocity[self.frozen] = 0.0
            moving = self.fluid & ~self.frozen
            speed2 = (p.velocity[moving] ** 2).sum(axis=1) if moving.any() else np.zeros(1)
            vmax = float(np.sqrt(speed2.max()))
        self.speed = vmax

    def _freeze_leavers(self, moving: np.ndarray) -> None:
        """Freeze (velocity 0, position kept) moving fluid particles outside the domain; log how many."""
        pos = self.p.position
        out = moving & ((pos < self.lo).any(axis=1) | (pos > self.hi).any(axis=1))
        k = int(np.count_nonzero(out))
        if not k:
            return
        self.frozen |= out
        self.frozen_position[out] = pos[out]
        if self.log is not None:
            idx = np.flatnonzero(out)
            self.log(
                f"step {self.step_count} (t = {self.t:.6g} s): {k} particle(s) left the domain "
                f"{_box(self.lo, self.hi)} and are frozen (index {', '.join(map(str, idx[:5]))}"
                f"{', ...' if k > 5 else ''}); {int(self.frozen.sum())} frozen in all"
            )


def _box(lo, hi) -> str:
    return "[" + ", ".join(f"{a:g}" for a in lo) + "] .. [" + ", ".join(f"{b:g}" for b in hi) + "]"
