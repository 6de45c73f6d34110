"""`mps sweep`: one `mps run` per combination of parameter values, on a local pool or a Dask cluster.

::

    SWEEP_DIR/
      base.toml                 the case file the sweep started from (copied, so remote workers can read it)
      <key>=<value>/            one run directory per combination (several keys: joined by ',')
      logs/<run>.log            stdout and stderr of each `mps run`
      sweep_log.csv             one line per run and sweep invocation: parameter values, status, exit code,
                                wall time (s), host
      summary/compare.csv       `mps postprocess --compare` of the runs (one row per run), plus a row for each
                                run that wrote no output; compare_*.png overlay plots

Each run is its own `python -m mps_cli.cli run` process (a crash or a blow-up stops only that run; the numba
thread count is set per run). A run whose run.json says ``completed: true`` is skipped, so an interrupted sweep
resumes where it stopped; any other run directory is run again from the start (``--overwrite``).

Executors: ``local`` keeps JOBS runs going at once on this machine; ``dask`` submits each run as a task to a
dask.distributed cluster (``Client(scheduler)``), whose workers must see SWEEP_DIR at the same path and have
mps-cli installed.
"""

from __future__ import annotations

import csv
import datetime as _dt
import itertools
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import click

from .case import CaseError, load_case

_SAFE = re.compile(r"[^A-Za-z0-9._+\-=,\[\]]")


class SweepError(ValueError):
    """Bad sweep input; the message is one line naming the option or file."""


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: its directory name, the values of the swept keys, and its `--set` overrides."""

    name: str
    params: tuple[tuple[str, str], ...]  # (dotted key, value as given)

    @property
    def overrides(self) -> list[str]:
        return [f"{k}={v}" for k, v in self.params]


def split_values(text: str) -> list[str]:
    """'1e-3,1e-2,[0.1, 0.2]' -> ['1e-3', '1e-2', '[0.1, 0.2]']: commas inside brackets or quotes do not split."""
    out, cur, depth, quote = [], "", 0, None
    for ch in text:
        if quote:
            quote = None if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append(cur.strip())
            cur = ""
            continue
        cur += ch
    out.append(cur.strip())
    return out


def parse_params(specs: list[str]) -> list[tuple[str, list[str]]]:
    """`--param KEY=V1,V2,...` options -> [(key, [values])]; several options sweep their cartesian product."""
    out = []
    for s in specs:
        key, sep, rest = s.partition("=")
        key = key.strip()
        values = split_values(rest) if sep else []
        if not key or not values or any(v == "" for v in values):
            raise SweepError(f"--param {s!r}: expected KEY=V1,V2,... e.g. materials.sand.kinematic_viscosity=1e-3,1e-2")
        if key in (k for k, _ in out):
            raise SweepError(f"--param {key}: given twice; list all its values in one --param")
        out.append((key, values))
    if not out:
        raise SweepError("--param: give at least one KEY=V1,V2,...")
    return out


def run_name(params) -> str:
    """Directory name of a run: 'key=value' per swept key, joined by ','; unsafe characters become '_'."""
    return ",".join(_SAFE.sub("_", f"{k}={v}") for k, v in params)


def plan(case_file: str | Path, params: list[tuple[str, list[str]]]) -> list[RunSpec]:
    """Every combination of the values, each checked as `mps run` checks a case before any work (CaseError names
    the key; SweepError a time step beyond the stability limits)."""
    from .info import check_memory, stability_report

    specs = []
    for combo in itertools.product(*[[(k, v) for v in vals] for k, vals in params]):
        spec = RunSpec(run_name(combo), tuple(combo))
        case = load_case(case_file, spec.overrides)
        check_memory(case)  # the checks `mps run` makes before any work, for every run before the first starts
        viol = stability_report(case)["violations"]
        if viol:
            raise SweepError(f"{case_file}: run {spec.name}: time.step: {case.time.step:g} s exceeds "
                             + "; ".join(viol) + "; allowed: a smaller step or time.adaptive = true")
        specs.append(spec)
    names = [s.name for s in specs]
    dup = next((n for n in names if names.count(n) > 1), None)
    if dup:
        raise SweepError(f"--param: two runs would share the directory {dup!r}; give distinct values")
    return specs


def read_manifest(run_dir: Path) -> dict:
    """run.json of a run directory, or {} if it is missing or unreadable."""
    try:
        return json.loads((Path(run_dir) / "run.json").read_text())
    except (OSError, ValueError):
        return {}


def run_one(case_file: str, run_dir: str, overrides: list[str], log_file: str, threads: int | None = None) -> dict:
    """Run one case into `run_dir` in its own process, unless run.json already says completed.

    Returns {"run_dir", "status" (completed, failed, interrupted, skipped, error), "exit_code", "wall_s" (s, of the
    process; 0 when skipped), "host" (with the Dask worker's address), "error" (last line of the log when the run did not complete)}. Never raises
    for a failed run. Runs on the machine that executes it (a Dask worker, for the dask executor).
    """
    host = platform.node()
    try:  # the Dask worker executing this run, if any
        from distributed import get_worker

        host = f"{host} ({get_worker().address})"
    except (ImportError, ValueError):
        pass
    if read_manifest(Path(run_dir)).get("completed") is True:
        return {"run_dir": run_dir, "status": "skipped", "exit_code": 0, "wall_s": 0.0, "host": host, "error": ""}
    env = dict(os.environ)
    if threads:
        env["NUMBA_NUM_THREADS"] = str(threads)
    cmd = [sys.executable, "-m", "mps_cli.cli", "run", str(case_file), "--out", str(run_dir), "--overwrite", "-q"]
    for o in overrides:
        cmd += ["--set", o]
    Path(log_file).parent.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    try:
        with open(log_file, "w") as log:
            rc = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, env=env).returncode
    except OSError as exc:
        return {"run_dir": run_dir, "status": "error", "exit_code": -1, "wall_s": time.perf_counter() - t0,
                "host": host, "error": f"cannot start mps run: {exc}"}
    wall = time.perf_counter() - t0
    status = read_manifest(Path(run_dir)).get("status") if (Path(run_dir) / "run.json").is_file() else None
    if rc == 0 and status == "completed":
        return {"run_dir": run_dir, "status": "completed", "exit_code": 0, "wall_s": wall, "host": host, "error": ""}
    try:
        lines = [s for s in Path(log_file).read_text(errors="replace").splitlines() if s.strip()]
    except OSError:
        lines = []
    err = next((s for s in reversed(lines) if s.startswith("error:")), lines[-1] if lines else f"exit status {rc}")
    return {"run_dir": run_dir, "status": status if status in ("failed", "interrupted") else "error",
            "exit_code": rc, "wall_s": wall, "host": host, "error": err}


def _collect(futs: dict, dask_completed, sweep_dir: Path):
    """(spec, record) of each Dask future as it finishes; a task that died (worker lost, ...) is an error record."""
    for f in dask_completed(list(futs)):
        s = futs[f]
        try:
            rec = f.result()
        except Exception as exc:
            rec = {"run_dir": str(sweep_dir / s.name), "status": "error", "exit_code": -1, "wall_s": 0.0,
                   "host": "?", "error": f"dask task failed: {type(exc).__name__}: {exc}"}
        yield s, rec


def _log_row(path: Path, keys: list[str], spec: RunSpec, rec: dict):
    """Append one line to sweep_log.csv (header on first use)."""
    new = not path.exists()
    with open(path, "a", newline="") as fh:
        w = csv.writer(fh)
        if new:
            w.writerow(["finished", "run", *keys, "status", "exit_code", "wall_s", "host", "error"])
        vals = dict(spec.params)
        w.writerow([_dt.datetime.now().isoformat(timespec="seconds"), spec.name, *[vals[k] for k in keys],
                    rec["status"], rec["exit_code"], f"{rec['wall_s']:.2f}", rec["host"], rec.get("error", "")])


def _execute(specs, submit_all, sweep_dir: Path, keys: list[str], echo) -> dict[str, dict]:
    """Collect each finished run's record, log it and echo a line, in the order runs finish."""
    results = {}
    for spec, rec in submit_all():
        results[spec.name] = rec
        _log_row(sweep_dir / "sweep_log.csv", keys, spec, rec)
        extra = f": {rec['error']}" if rec["status"] not in ("completed", "skipped") else ""
        echo(f"{spec.name}: {rec['status']} ({rec['wall_s']:.1f} s, {rec['host']}){extra}")
    return results


def run_sweep(case_file, param_specs: list[str], sweep_dir, executor: str = "local", scheduler: str | None = None,
              jobs: int | None = None, threads: int | None = None, times: list[float] | None = None,
              plots: bool = True, echo=print, dry_run: bool = False) -> tuple[list[dict], list[dict]]:
    """Run a sweep (see the module docstring) and write its summary; returns (per-run records, summary rows).

    jobs: concurrent runs of the local executor (default: the number of cores). threads: NUMBA_NUM_THREADS of
    each run (default: inherited if set, else cores // jobs for local, the worker's default for dask).
    Raises SweepError / CaseError for bad input; a failed run is recorded, never raised.
    dry_run: check every combination and return the planned records (status "planned"); nothing is written.
    """
    params = parse_params(param_specs)
    if executor not in ("local", "dask"):
        raise SweepError(f"--executor {executor!r}: allowed: local, dask")
    if executor == "dask" and not scheduler:
        raise SweepError("--executor dask needs --scheduler ADDRESS (e.g. tcp://host:8786)")
    if jobs is not None and jobs < 1:
        raise SweepError(f"-j {jobs}: must be >= 1")
    specs = plan(case_file, params)
    keys = [k for k, _ in params]
    sweep_dir = Path(sweep_dir).resolve()
    if dry_run:
        for s in specs:
            echo(f"planned: {sweep_dir / s.name}: " + " ".join(f"--set {o}" for o in s.overrides))
        return [{"run": s.name, "status": "planned"} for s in specs], []
    sweep_dir.mkdir(parents=True, exist_ok=True)
    base = sweep_dir / "base.toml"
    if Path(case_file).resolve() != base:
        shutil.copyfile(case_file, base)
    if threads is None and "NUMBA_NUM_THREADS" not in os.environ and executor == "local":
        threads = max(1, (os.cpu_count() or 1) // (jobs or os.cpu_count() or 1))

    def args(spec):
        return (str(base), str(sweep_dir / spec.name), spec.overrides, str(sweep_dir / "logs" / f"{spec.name}.log"),
                threads)

    if executor == "local":
        def submit_all():
            pool = ThreadPoolExecutor(max_workers=jobs or os.cpu_count() or 1)
            try:
                futs = {pool.submit(run_one, *args(s)): s for s in specs}
                for f in as_completed(futs):
                    yield futs[f], f.result()
            finally:  # on Ctrl-C: start no further run (the running ones get the signal themselves)
                pool.shutdown(wait=True, cancel_futures=True)
    else:
        def submit_all():
            try:
                from dask.distributed import Client
                from dask.distributed import as_completed as dask_completed
            except ImportError:
                raise SweepError("--executor dask needs dask.distributed: pip install 'mps-cli[dask]'") from None
            try:
                client = Client(scheduler, timeout="30s")
            except (OSError, TimeoutError) as exc:
                raise SweepError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
            with client:
                futs = {client.submit(run_one, *args(s), key=f"mps-run-{s.name}-{time.time_ns()}", pure=False): s
                        for s in specs}
                try:
                    yield from _collect(futs, dask_completed, sweep_dir)
                finally:  # on Ctrl-C: cancel the runs not yet started (started ones finish on their workers)
                    client.cancel(list(futs))

    results = _execute(specs, submit_all, sweep_dir, keys, echo)
    records = [{"run": s.name, "params": dict(s.params), **results[s.name]} for s in specs]
    rows = write_summary(sweep_dir, specs, keys, records, times, plots, echo)
    return records, rows


def _cell(v) -> str:
    if v is None or (isinstance(v, float) and v != v):
        return ""
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float):
        return f"{v:.6g}"
    return json.dumps(v) if isinstance(v, (list, dict)) else str(v)


def write_summary(sweep_dir: Path, specs, keys, records, times, plots: bool, echo) -> list[dict]:
    """summary/compare.csv by `mps postprocess --compare` over the runs with output, plus one row per run without."""
    from .postprocess.report import compare_runs
    from .postprocess.rundir import PostprocessError

    out = sweep_dir / "summary"
    with_output = [s for s in specs if all((sweep_dir / s.name / f).is_file() for f in ("case.toml", "run.json", "particles.h5"))]
    rows = []
    if with_output:
        if plots:
            import matplotlib

            matplotlib.use("Agg")
        try:
            rows = compare_runs([str(sweep_dir / s.name) for s in with_output], times, out, echo=None, plots=plots)
        except PostprocessError as exc:
            echo(f"warning: summary not written: {exc}")
            return []
    by_run = {r["run"]: r for r in records}
    header = list(dict.fromkeys(k for row in rows for k in row)) or ["run", "path", "completed", "status", *keys]
    done = {r["run"] for r in rows}
    for s in specs:
        rec = by_run[s.name]
        if s.name in done:
            rows[[r["run"] for r in rows].index(s.name)].update(sweep_status=rec["status"], error=rec.get("error", ""))
            continue
        rows.append({"run": s.name, "path": str(sweep_dir / s.name), "completed": False, "status": rec["status"],
                     **dict(s.params), "sweep_status": rec["status"], "error": rec.get("error", "")})
    header += [k for k in ("sweep_status", "error") if k not in header]
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "compare.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for row in rows:
            w.writerow([_cell(row.get(k)) for k in header])
    echo(f"summary: {out / 'compare.csv'} ({len(rows)} runs); per-run log: {sweep_dir / 'sweep_log.csv'}")
    return rows


# --------------------------------------------------------------------------
# The command (registered in cli.py)
# --------------------------------------------------------------------------
def _fail(msg: str, code: int = 2):
    click.echo(f"error: {msg}", err=True)
    sys.exit(code)


@click.command("sweep")
@click.argument("case_file", type=click.Path(dir_okay=False))
@click.option("--param", "params", multiple=True, required=True, metavar="KEY=V1,V2,...",
              help="A case key (dotted path, as for --set) and its values; repeat for a grid of all combinations.")
@click.option("--executor", type=click.Choice(["local", "dask"]), default="local", show_default=True,
              help="local: JOBS runs at once on this machine; dask: one task per run on a dask.distributed cluster.")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="Dask scheduler address, e.g. tcp://host:8786 (--executor dask; SWEEP_DIR must be shared).")
@click.option("-j", "--jobs", type=int, default=None, help="Concurrent runs of the local executor (default: cores).")
@click.option("--threads", type=int, default=None,
              help="NUMBA_NUM_THREADS of each run (default: inherited, else cores // JOBS locally).")
@click.option("-o", "--out", "sweep_dir", type=click.Path(file_okay=False), default=None,
              help="Sweep directory (default: sweeps/<case name>/).")
@click.option("--times", default=None, metavar="T[,T...]", help="Summary times (s) (default: the case's [postprocess] times).")
@click.option("--no-plots", is_flag=True, help="Summary CSV only.")
@click.option("--dry-run", is_flag=True, help="Check every combination as `mps run` would, print the plan, run nothing.")
def sweep(case_file, params, executor, scheduler, jobs, threads, sweep_dir, times, no_plots, dry_run):
    """Run CASE_FILE once per value of each --param, each into SWEEP_DIR/<key>=<value>/, then summarise.

    Completed runs (run.json completed: true) are skipped, so rerunning an interrupted sweep resumes it.
    Writes SWEEP_DIR/sweep_log.csv (parameter values, status, wall time per run) and
    SWEEP_DIR/summary/compare.csv (`mps postprocess --compare`, one row per run) with overlay plots.
    Exit status: 0 every run completed, 1 a run failed (the others still ran), 2 bad input.
    """
    try:
        t = [float(x) for x in times.replace(",", " ").split()] if times else None
    except ValueError:
        _fail(f"--times {times!r}: expected numbers (s), e.g. 0.5,1.0")
    if threads is not None and threads < 1:
        _fail(f"--threads {threads}: must be >= 1")
    try:
        name = load_case(case_file).name
        records, _ = run_sweep(case_file, list(params), sweep_dir or Path("sweeps") / name, executor, scheduler, jobs,
                               threads, t, plots=not no_plots, echo=lambda m: click.echo(m, err=True), dry_run=dry_run)
    except (CaseError, SweepError) as exc:
        _fail(str(exc))
    bad = [r for r in records if r["status"] not in ("completed", "skipped", "planned")]
    if bad:
        _fail(f"{len(bad)} of {len(records)} runs did not complete: " + ", ".join(f"{r['run']} ({r['status']})" for r in bad),
              code=1)
