"""A run directory and everything written into it; starting, and resuming, a run.

::

    RUN_DIR/
      case.toml      the resolved case, every default written out
      run.json       manifest: version, command, times, completed flag, steps, timers, failure, resumes
      particles.h5   the canonical output (see output/hdf5.py); every snapshot is a checkpoint
      vtu/           <case>_NNNNNN.vtu per snapshot + <case>.pvd for ParaView
      forces_<name>.csv  with rigid bodies: the force on each body, one row per step (bodies.py)
      probes.csv         with [[probe]] tables: each probe's height or pressure, one row per step (probes.py)

A run ends in one of three ways, recorded in run.json ``status``:
``completed``; ``failed`` (a guard stopped it: a last snapshot marked
``failed``, and ``failure`` = reason, step, time); ``interrupted`` (SIGINT or
SIGTERM: a snapshot marked ``interrupted`` after the current step). A killed
process leaves ``running``. :func:`resume_run` continues an interrupted or
killed run (or a completed one to a later end time) from its last complete
snapshot.
"""

from __future__ import annotations

import copy
import datetime as _dt
import json
import os
import platform
import shutil
import signal
import sys
import threading
import time
from pathlib import Path

import numpy as np
import tomli_w

from . import __version__, threads
from .case import Case, CaseError, apply_overrides, case_to_dict, load_raw, parse_case
from . import rheology
from .bodies import ForceLog
from .probes import ProbeLog
from .consolidation import pore_pressure_ratio
from .output.hdf5 import GRANULAR_FIELDS, HDF5Writer, elastoplastic_fields, last_resumable, read_state, truncate
from .output.vtu import VTUSeries
from .particles import Particles, build_particles
from .simulation import Progress, Simulation, SimulationFailed, SimulationInterrupted


class RunDirectoryError(RuntimeError):
    """A run directory that cannot be written or resumed; the message names the directory and says why."""


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def prepare_run_dir(out: Path, overwrite: bool) -> Path:
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise RunDirectoryError(f"{out}: exists and is not a directory; choose another --out")
    if out.exists() and any(out.iterdir()):
        if not overwrite:
            raise RunDirectoryError(f"{out}: output directory already holds files; use --overwrite, --resume {out}, or choose --out")
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)
    return out


class Manifest:
    """run.json, rewritten atomically whenever it changes."""

    def __init__(self, path: Path, data: dict):
        self.path = Path(path)
        self.data = data
        self.save()

    def update(self, **kw):
        self.data.update(kw)
        self.save()

    def save(self):
        tmp = self.path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(self.data, indent=2, default=_json_default) + "\n")
        tmp.replace(self.path)


def _json_default(o):
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    raise TypeError(repr(o))


def _stderr_log(progress: Progress):
    def log(msg: str):
        if progress.quiet:
            return
        s = progress.stream
        s.write(("\r" + msg + "\033[K\n") if progress.tty else msg + "\n")
        s.flush()

    return log


def _install_stop_handlers(sim: Simulation) -> dict:
    """SIGINT/SIGTERM ask the simulation to stop after the current step; a second one stops at once."""
    if threading.current_thread() is not threading.main_thread():
        return {}

    def handler(signum, frame):
        if sim.stop_requested:
            raise KeyboardInterrupt
        sim.stop_requested = signal.Signals(signum).name

    return {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}


def run_case(case: Case, out: Path, overwrite: bool = False, quiet: bool = False, command: list[str] | None = None,
             particles: Particles | None = None, log=None, overrides: list[str] | None = None) -> dict:
    """Run a case into a new run directory `out`; returns the manifest.

    Raises SimulationFailed or SimulationInterrupted after recording it (snapshot and run.json).
    """
    out = prepare_run_dir(out, overwrite)
    (out / "case.toml").write_text(tomli_w.dumps(case_to_dict(case)))
    p = particles if particles is not None else build_particles(case)
    manifest = Manifest(
        out / "run.json",
        {
            "mps_cli_version": __version__,
            "command": command if command is not None else sys.argv,
            "overrides": list(overrides or []),  # the --set KEY=VALUE applied to the case file, in order
            "case": case.name,
            "case_source": case.source,
            "python": platform.python_version(),
            "host": platform.node(),
            "pid": os.getpid(),
            "threads": threads.summary(),
            "started": _now(),
            "finished": None,
            "completed": False,
            "status": "running",
            "particles": {"total": p.n, **p.counts()},
            "steps": 0,
            "simulated_time": 0.0,
            "wall_seconds": 0.0,
            "snapshots": 0,
            "frozen_particles": 0,
        },
    )
    h5 = HDF5Writer(out / "particles.h5", p, case.material_names, case.output.hdf5_compression,
                    attrs={"case": case.name, "dimension": case.dimension, "spacing": case.spacing},
                    effective_viscosity=rheology.active(case), bodies=case.bodies,
                    spacing=case.spacing)
    vtu = VTUSeries(out / "vtu", case.name) if case.output.vtu else None
    forces = ForceLog(out, [b.name for b in case.bodies], case.dimension) if case.bodies else None
    probes = ProbeLog(out, case) if case.probes else None
    return _execute(case, out, p, manifest, h5, vtu, quiet, log, forces=forces, probes=probes)


def _execute(case: Case, out: Path, p: Particles, manifest: Manifest, h5: HDF5Writer, vtu: VTUSeries | None,
             quiet: bool, log, restore: dict | None = None, forces: ForceLog | None = None,
             probes: ProbeLog | None = None) -> dict:
    """The time loop with its output, guards and stop handling, shared by a new and a resumed run."""
    static = {"material": p.material, "kind": p.kind}
    timers_out = {"output": 0.0}
    holder: dict = {}

    logs = [x for x in (forces, probes) if x is not None]

    def on_step(sim: Simulation):  # a row per step in each forces_<name>.csv and in probes.csv
        if forces is not None:
            forces.append(sim.t, sim.stepper.bodies)
        if probes is not None:
            probes.append(sim.t, sim.p)

    def on_output(parts: Particles, t: float, step: int, status: str = "ok"):
        t0 = time.perf_counter()
        sim = holder["sim"]
        idx = h5.count
        bodies = sim.stepper.bodies
        h5.write(parts, t, step, status, sim.checkpoint_state(), None if bodies is None else bodies.snapshot_state(t))
        for x in logs:
            x.flush()
        if vtu is not None:
            fields = {
                "velocity": parts.velocity, "pressure": parts.pressure, "number_density": parts.number_density,
                "free_surface": parts.free_surface.astype(np.int8), "material": static["material"],
                "kind": static["kind"].astype(np.int32), "frozen": sim.frozen.astype(np.int8),
            }
            if parts.pore_pressure is not None:  # liquefied materials (consolidation.py)
                fields["pore_pressure"] = parts.pore_pressure
                fields["pore_pressure_ratio"] = pore_pressure_ratio(parts.pore_pressure, parts.effective_stress0)
            if h5.effective_viscosity:  # yield-stress materials (rheology/)
                fields["effective_viscosity"] = parts.viscosity
            if parts.shear_strain is not None:  # yield-stress materials: accumulated shear strain (rheology/)
                fields["shear_strain"] = parts.shear_strain
            for k in GRANULAR_FIELDS:  # granular materials (rheology/)
                if getattr(parts, k) is not None:
                    fields[k] = getattr(parts, k)
            if parts.stress is not None:  # elasto-plastic materials (rheology/elastoplastic.py)
                fields.update(elastoplastic_fields(parts))
            if bodies is not None:  # rigid bodies: the body index of each particle (-1 off the bodies)
                fields["body"] = parts.body
            vtu.write(idx, t, parts.position, fields)
        manifest.update(steps=step, simulated_time=t, snapshots=h5.count, frozen_particles=int(sim.frozen.sum()))
        timers_out["output"] += time.perf_counter() - t0

    t_start = 0.0 if restore is None else float(restore["time"])
    step_start = 0 if restore is None else int(restore["step"])
    progress = Progress(case.time.end_time, quiet=quiet, start_time=t_start, start_step=step_start)
    sim = Simulation(case, p, on_output=on_output, progress=progress, log=log or _stderr_log(progress),
                     on_step=on_step if logs else None)
    holder["sim"] = sim
    if restore is not None:
        sim.restore(restore)
    elif probes is not None:  # the initial state (pressure not yet solved: 0)
        probes.append(0.0, p)
    wall0 = time.perf_counter()
    failure = interrupted = None
    old_handlers = _install_stop_handlers(sim)
    try:
        sim.run(initial_output=restore is None)
    except SimulationFailed as exc:
        failure = exc
        progress.close()
        on_output(p, sim.t, sim.step_count, status="failed")
    except SimulationInterrupted as exc:
        interrupted = exc
        progress.close()
        on_output(p, sim.t, sim.step_count, status="interrupted")
    except KeyboardInterrupt:  # a second signal, possibly mid-step: no snapshot of a half-done step
        progress.close()
        last = manifest.data.get("simulated_time", 0.0)
        interrupted = SimulationInterrupted(f"a second signal (no snapshot written; the last one is at t = {last:g} s)",
                                            sim.step_count, sim.t)
    finally:
        for sig, h in old_handlers.items():
            signal.signal(sig, h)
        for x in logs:
            x.close()

    prior = manifest.data
    wall = time.perf_counter() - wall0
    it = sim.stats.iterations
    old_it = prior.get("pressure_iterations") or {}
    n_old = int(old_it.get("count", 0)) if restore is not None else 0
    n_it = n_old + len(it)
    mean = ((old_it.get("mean", 0.0) * n_old + float(np.sum(it))) / n_it) if n_it else 0.0
    timers = dict(sim.stepper.timers)
    timers["output"] = timers_out["output"]
    old_ph = prior.get("seconds_per_phase", {}) if restore is not None else {}
    phases = {k: round(old_ph.get(k, 0.0) + timers.get(k, 0.0), 4) for k in {**old_ph, **timers}}
    old_dt = (prior.get("dt") or {}) if restore is not None else {}
    dts = [v for v in (old_dt.get("min"), sim.stats.dt_min if it else None) if v is not None]
    dtx = [v for v in (old_dt.get("max"), sim.stats.dt_max if it else None) if v is not None]
    status = "completed" if failure is None and interrupted is None else ("failed" if failure else "interrupted")
    result = dict(
        finished=_now(),
        completed=status == "completed",
        status=status,
        steps=sim.step_count,
        simulated_time=sim.t,
        wall_seconds=round((prior.get("wall_seconds", 0.0) if restore is not None else 0.0) + wall, 3),
        seconds_per_phase=phases,
        pressure_iterations={"mean": mean, "max": max([int(old_it.get("max", 0)) if n_old else 0] + [int(v) for v in it]),
                             "count": n_it},
        dt={"min": min(dts) if dts else None, "max": max(dtx) if dtx else None},
        neighbour_rebuilds=int(prior.get("neighbour_rebuilds", 0) if restore is not None else 0) + sim.stepper.rebuilds,
        amg_setups=_amg_setups(sim.stepper, prior.get("amg_setups") if restore is not None else None),
        frozen_particles=int(sim.frozen.sum()),
    )
    vis = _viscous_iterations(sim.stepper, prior.get("viscous_iterations") if restore is not None else None)
    if vis is not None:
        result["viscous_iterations"] = vis
    if failure is not None:
        result["failure"] = {"reason": failure.reason, "step": failure.step, "time": failure.time}
    if interrupted is not None:
        result["interrupted"] = {"reason": interrupted.reason, "step": interrupted.step, "time": interrupted.time}
    manifest.update(**result)
    if failure is not None:
        raise failure
    if interrupted is not None:
        raise interrupted
    return manifest.data


# --------------------------------------------------------------------------
# Resume
# --------------------------------------------------------------------------
def _flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, key + "."))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for i, x in enumerate(v):
                out.update(_flatten(x, f"{key}[{i}]."))
            out[key + ".count"] = len(v)
        else:
            out[key] = v
    return out


def _pid_alive(pid) -> bool:
    try:
        os.kill(int(pid), 0)
    except (OSError, ValueError, TypeError):
        return False
    return True


def _amg_setups(stepper, prior: dict | None) -> dict:
    """AMG hierarchy set-ups of the run (pressure; viscous where the implicit viscosity uses AMG), added to a
    resumed run's earlier ones."""
    prior, out = prior or {}, {}
    if hasattr(stepper.solver, "setups"):
        out["pressure"] = int(prior.get("pressure", 0)) + int(stepper.solver.setups)
    vs = getattr(stepper.viscous, "solver", None)
    if vs is not None and hasattr(vs, "setups"):
        out["viscous"] = int(prior.get("viscous", 0)) + int(vs.setups)
    return out


def _viscous_iterations(stepper, prior: dict | None) -> dict | None:
    """Mean iterations per step of the implicit viscous solve (every velocity component summed), or None without
    one; a resumed run's earlier steps included."""
    prior = prior or {}
    n_old = int(prior.get("count", 0))
    n = n_old + stepper.viscous_solves
    if n == 0:
        return None
    return {"mean": (float(prior.get("mean", 0.0)) * n_old + stepper.viscous_iterations) / n, "count": n}


def load_resume_case(run_dir: Path, overrides: list[str], case_file: str | None = None) -> Case:
    """The case to resume with: the run's own case.toml, with only time.end_time allowed to change.

    `case_file` (optional) must resolve to the same case; `overrides` may only set time.end_time.
    """
    stored_path = run_dir / "case.toml"
    stored_raw = load_raw(stored_path)
    stored = parse_case(copy.deepcopy(stored_raw), str(stored_path))
    source = str(case_file) if case_file else str(stored_path)
    raw = load_raw(case_file) if case_file else stored_raw
    raw = apply_overrides(raw, list(overrides))
    new = parse_case(raw, source)
    a, b = _flatten(case_to_dict(stored)), _flatten(case_to_dict(new))
    changed = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k) and k != "time.end_time")
    if changed:
        k = changed[0]
        raise CaseError(
            f"{source}: {k}: {b.get(k, '(absent)')!r} differs from {a.get(k, '(absent)')!r} in {stored_path}, "
            f"the case the run was started with; on resume only time.end_time may change (--end-time)"
        )
    return new


def particles_from_state(case: Case, arr: dict, h5_path: Path, last) -> Particles:
    """The particles of `case` with the state of snapshot `last` (`arr`, from output.hdf5.read_state) of `h5_path`:
    positions, velocities, pressure, number density, free surface, density, and where the case has them the pore
    pressure, effective viscosity, shear strain and filtered velocity. RunDirectoryError when the snapshot does not fit the case."""
    p = build_particles(case)
    if p.n != len(arr["static_kind"]) or not np.array_equal(p.kind, arr["static_kind"]) \
            or not np.array_equal(p.material, arr["static_material"]) \
            or ("static_body" in arr and not np.array_equal(p.body, arr["static_body"])):
        raise RunDirectoryError(f"{h5_path}: its particles do not match {h5_path.parent / 'case.toml'}; cannot resume")
    p.position = np.ascontiguousarray(arr["position"], dtype=np.float64)
    p.velocity = np.ascontiguousarray(arr["velocity"], dtype=np.float64)
    p.pressure = np.ascontiguousarray(arr["pressure"], dtype=np.float64)
    p.number_density = np.ascontiguousarray(arr["number_density"], dtype=np.float64)
    p.free_surface = arr["free_surface"].astype(bool)
    if "density" in arr:
        p.density = np.ascontiguousarray(arr["density"], dtype=np.float64)
    if p.pore_pressure is not None:  # liquefied materials: u_e as written; sigma'_v0 rebuilt from the geometry
        if "pore_pressure" not in arr:
            raise RunDirectoryError(f"{h5_path}: snapshot {last} has no pore_pressure for the liquefied material(s); "
                                    "cannot resume")
        p.pore_pressure = np.ascontiguousarray(arr["pore_pressure"], dtype=np.float64)
    if "effective_viscosity" in arr:  # yield stress: recomputed from u, x before every viscous solve; restored anyway
        p.viscosity = np.ascontiguousarray(arr["effective_viscosity"], dtype=np.float64)
    if p.shear_strain is not None:  # yield-stress materials: the accumulated strain is state (solidification)
        if "shear_strain" not in arr:
            raise RunDirectoryError(f"{h5_path}: snapshot {last} has no shear_strain for the yield-stress material(s); "
                                    "cannot resume")
        p.shear_strain = np.ascontiguousarray(arr["shear_strain"], dtype=np.float64)
    if p.volume_fraction is not None:  # granular materials: phi is state; p' and I are written diagnostics
        if "volume_fraction" not in arr:
            raise RunDirectoryError(f"{h5_path}: snapshot {last} has no volume_fraction for the granular material(s); "
                                    "cannot resume")
        p.volume_fraction = np.ascontiguousarray(arr["volume_fraction"], dtype=np.float64)
        for k in GRANULAR_FIELDS:  # effective_pressure, flow_number (diagnostics, recomputed each step)
            if k != "volume_fraction" and k in arr:
                setattr(p, k, np.ascontiguousarray(arr[k], dtype=np.float64))
    if p.stress is not None:  # elasto-plastic materials: s, r and the plastic strain are state
        for k, attr in (("deviatoric_stress", "stress"), ("yield_ratio", "yield_ratio"),
                        ("plastic_strain", "plastic_strain")):
            if k not in arr:
                raise RunDirectoryError(f"{h5_path}: snapshot {last} has no {k} for the elastoplastic material(s); "
                                        "cannot resume")
            setattr(p, attr, np.ascontiguousarray(arr[k], dtype=np.float64))
        if "effective_pressure" in arr:
            p.effective_pressure = np.ascontiguousarray(arr["effective_pressure"], dtype=np.float64)
    if p.filtered_velocity is not None:  # solver.shear_rate_filter > 0: the filtered velocity is state
        if "filtered_velocity" not in arr:
            raise RunDirectoryError(f"{h5_path}: snapshot {last} has no filtered_velocity for solver.shear_rate_filter; "
                                    "cannot resume")
        p.filtered_velocity = np.ascontiguousarray(arr["filtered_velocity"], dtype=np.float64)
    return p


def resume_run(run_dir: Path, overrides: list[str] | None = None, case_file: str | None = None, quiet: bool = False,
               command: list[str] | None = None, log=None) -> dict:
    """Continue the run in `run_dir` from its last complete snapshot (status ok or interrupted); returns the manifest.

    Raises RunDirectoryError if it cannot be resumed, CaseError for a changed case, and like :func:`run_case`.
    """
    run_dir = Path(run_dir)
    need = [run_dir / n for n in ("case.toml", "run.json", "particles.h5")]
    missing = [x.name for x in need if not x.is_file()]
    if missing:
        raise RunDirectoryError(f"{run_dir}: not a run directory (missing {', '.join(missing)}); nothing to resume")
    try:
        data = json.loads((run_dir / "run.json").read_text())
    except (OSError, ValueError) as exc:
        raise RunDirectoryError(f"{run_dir / 'run.json'}: unreadable ({exc}); cannot resume") from None
    if not isinstance(data, dict):
        raise RunDirectoryError(f"{run_dir / 'run.json'}: not a run manifest (expected a JSON object); cannot resume")
    case = load_resume_case(run_dir, overrides or [], case_file)
    status = data.get("status")
    if status == "failed":
        f = data.get("failure", {})
        raise RunDirectoryError(
            f"{run_dir}: the run failed at step {f.get('step')} (t = {f.get('time')} s): {f.get('reason')}; resuming would "
            "repeat the failure: change the case and start a new run")
    if status == "running" and data.get("host") == platform.node() and _pid_alive(data.get("pid")) \
            and int(data.get("pid", -1)) != os.getpid():
        raise RunDirectoryError(f"{run_dir}: the run is still going (pid {data.get('pid')}); stop it before resuming")
    h5_path = run_dir / "particles.h5"
    try:
        complete, last, drop = last_resumable(h5_path)
    except (OSError, KeyError) as exc:
        raise RunDirectoryError(f"{h5_path}: cannot be read ({exc}); cannot resume") from None
    if last is None:
        raise RunDirectoryError(f"{h5_path}: no complete snapshot to resume from; start the run again with --overwrite")
    attrs, arr = read_state(h5_path, last)
    t_last = float(attrs["time"])
    if case.time.end_time <= t_last * (1 + 1e-12):
        what = "completed to" if status == "completed" else "reached"
        raise CaseError(
            f"{case.source}: time.end_time: the run {what} t = {t_last:g} s; allowed: an end time beyond it "
            f"(e.g. --end-time {2 * max(t_last, case.time.output_interval):g})")

    p = particles_from_state(case, arr, h5_path, last)
    ref = arr.get("neighbour_reference")
    state = {
        "time": t_last, "step": int(attrs["step"]), "dt": float(attrs.get("dt", case.time.step)),
        "max_speed": float(attrs.get("max_speed", 0.0)),
        "frozen": arr["frozen"].astype(bool) if "frozen" in arr else np.zeros(p.n, dtype=bool),
        "neighbour_reference": None if ref is None or not np.isfinite(ref).all() else ref,
    }

    truncate(h5_path, drop)
    (run_dir / "case.toml").write_text(tomli_w.dumps(case_to_dict(case)))
    h5 = HDF5Writer(h5_path, p, case.material_names, case.output.hdf5_compression, append=True,
                    effective_viscosity=rheology.active(case), bodies=case.bodies,
                    spacing=case.spacing)
    forces = ForceLog(run_dir, [b.name for b in case.bodies], case.dimension, resume_time=t_last) if case.bodies else None
    probes = ProbeLog(run_dir, case, resume_time=t_last) if case.probes else None
    vtu = None
    if case.output.vtu:
        from .output.hdf5 import read_snapshots

        _, kept = read_snapshots(h5_path, fields=())
        vtu = VTUSeries(run_dir / "vtu", case.name)
        vtu.resume([t for t, _, _ in kept])
    resumes = list(data.get("resumes", []))
    resumes.append({
        "started": _now(), "command": command if command is not None else sys.argv, "previous_status": status,
        "from_snapshot": last, "from_time": t_last, "from_step": int(attrs["step"]),
        "dropped_snapshots": drop, "end_time": case.time.end_time,
        "threads": threads.summary(),
    })
    data.update(status="running", completed=False, finished=None, pid=os.getpid(), host=platform.node(),
                snapshots=h5.count, steps=int(attrs["step"]), simulated_time=t_last, resumes=resumes)
    data.pop("interrupted", None)
    manifest = Manifest(run_dir / "run.json", data)
    return _execute(case, run_dir, p, manifest, h5, vtu, quiet, log, restore=state, forces=forces, probes=probes)
