"""The `mps` command line (Click). Commands only; the work is done elsewhere."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from . import __version__
from .case import CaseError, load_case


def _fail(msg: str, code: int = 2):
    click.echo(f"error: {msg}", err=True)
    sys.exit(code)


def _load(case_file: str, overrides: tuple[str, ...]):
    try:
        case = load_case(case_file, list(overrides))
    except CaseError as exc:
        _fail(str(exc))
    _warn(case)
    return case


def _warn(case) -> None:
    """The case's warnings (keys that are valid but will not do what they say, e.g. times past the end), on stderr."""
    for w in case.warnings:
        click.echo(f"warning: {w}", err=True)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="mps")
def main():
    """mps: semi-implicit MPS particle simulations of liquefied sand and water.

    Read a TOML case, run it, and write HDF5 snapshots plus VTU files for
    ParaView. Start with `mps info CASE`, then `mps run CASE`.
    """


@main.command()
@click.argument("case_file", type=click.Path(dir_okay=False), required=False)
@click.option("--out", "out", type=click.Path(file_okay=False), default=None,
              help="Run directory (default: runs/<case name>/).")
@click.option("--end-time", type=float, default=None, help="Override time.end_time (s).")
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
              help="Override any case key by its dotted path, e.g. --set solver.linear_solver='amg'. Repeatable.")
@click.option("--overwrite", is_flag=True, help="Replace an existing run directory.")
@click.option("--force", is_flag=True, help="Run even if the fixed time step exceeds a stability limit.")
@click.option("--resume", "resume_dir", type=click.Path(file_okay=False), default=None, metavar="RUN_DIR",
              help="Continue the stopped or killed run in RUN_DIR from its last complete snapshot, with its own "
                   "case.toml; only the end time may change (--end-time). CASE_FILE, if given, must match it.")
@click.option("-q", "--quiet", is_flag=True, help="No progress output.")
def run(case_file, out, end_time, overrides, overwrite, force, resume_dir, quiet):
    """Run CASE_FILE and write its run directory (case.toml, run.json, particles.h5, vtu/).

    Exit status: 0 done, 1 the run failed (a last snapshot marked failed is written), 2 bad input,
    130/143 stopped by SIGINT/SIGTERM (a snapshot is written; continue with --resume RUN_DIR).
    """
    from .info import check_memory, stability_report
    from .run import RunDirectoryError, resume_run, run_case
    from .simulation import SimulationFailed, SimulationInterrupted

    overrides = list(overrides)
    if end_time is not None:
        overrides.append(f"time.end_time={end_time!r}")
    if resume_dir is None and case_file is None:
        raise click.UsageError("give CASE_FILE, or --resume RUN_DIR")
    if resume_dir is not None and (out is not None or overwrite):
        raise click.UsageError("--resume RUN_DIR continues RUN_DIR in place; --out and --overwrite do not apply")
    try:
        if resume_dir is not None:
            out = Path(resume_dir)
            if not quiet:
                click.echo(f"mps {__version__}: resuming {out}", err=True)
            manifest = resume_run(out, overrides, case_file, quiet=quiet, command=sys.argv)
        else:
            case = load_case(case_file, overrides)
            _warn(case)
            check_memory(case)
            rep = stability_report(case)
            if rep["violations"] and not force:
                _fail(f"{case_file}: time.step: {case.time.step:g} s exceeds " + "; ".join(rep["violations"])
                      + "; allowed: a smaller step, time.adaptive = true, or --force to run anyway")
            out = Path(out) if out else Path("runs") / case.name
            if not quiet:
                click.echo(f"mps {__version__}: case '{case.name}' -> {out}", err=True)
                click.echo(rep["summary"], err=True)
            manifest = run_case(case, out, overwrite=overwrite, quiet=quiet, command=sys.argv, overrides=overrides)
    except (CaseError, RunDirectoryError) as exc:
        _fail(str(exc))
    except SimulationFailed as exc:
        _fail(f"{exc}; snapshots so far are kept in {out} (run.json: status failed)", code=1)
    except SimulationInterrupted as exc:
        _fail(f"{exc}; snapshot written; continue with: mps run --resume {out}",
              code=143 if exc.reason == "SIGTERM" else 130)
    except OSError as exc:
        _fail(f"{out}: cannot write the run directory ({exc.strerror or exc})", code=1)
    except KeyboardInterrupt:  # before the run's own handlers were installed
        _fail("interrupted before the time loop started; nothing to resume", code=130)
    if not quiet:
        ph = manifest["seconds_per_phase"]
        frozen = f"; {manifest['frozen_particles']} particle(s) left the domain and were frozen" if manifest.get("frozen_particles") else ""
        click.echo(
            f"done: {manifest['steps']} steps to t = {manifest['simulated_time']:g} s in {manifest['wall_seconds']:.1f} s wall; "
            f"pressure iterations mean {manifest['pressure_iterations']['mean']:.1f} max {manifest['pressure_iterations']['max']}"
            + frozen,
            err=True,
        )
        click.echo("  seconds per phase: " + ", ".join(f"{k} {v:.2f}" for k, v in ph.items()), err=True)
        setups = manifest.get("amg_setups") or {}
        vis = manifest.get("viscous_iterations")
        solvers = [f"AMG set-ups: pressure {setups['pressure']}"] if "pressure" in setups else []
        if "viscous" in setups:
            solvers.append(f"viscous {setups['viscous']}")
        if vis:
            solvers.append(f"viscous iterations mean {vis['mean']:.1f} a step")
        if solvers:
            click.echo("  " + ", ".join(solvers), err=True)


@main.command()
@click.argument("case_file", type=click.Path(dir_okay=False))
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE", help="Override a case key (as for run).")
def info(case_file, overrides):
    """Print particle counts, n0, lambda, stable time-step limits and a memory estimate for CASE_FILE."""
    from .info import case_info

    case = _load(case_file, overrides)
    try:
        click.echo(case_info(case))
    except CaseError as exc:
        _fail(str(exc))


@main.command("export")
@click.argument("run_dir", type=click.Path(file_okay=False))
@click.option("--vtu", "vtu", is_flag=True, required=True, help="Write the VTU + PVD series from particles.h5 (the only format for now).")
@click.option("--out", "out", type=click.Path(file_okay=False), default=None, help="Folder for the files (default: RUN_DIR/vtu).")
@click.option("--overwrite", is_flag=True, help="Replace VTU files already in the folder.")
def export(run_dir, vtu, out, overwrite):
    """Rewrite the VTU + PVD series of RUN_DIR from its HDF5 snapshots (for runs made with output.vtu = false)."""
    from .export import ExportError, export_vtu

    try:
        pvd, n = export_vtu(Path(run_dir), Path(out) if out else None, overwrite)
    except ExportError as exc:
        _fail(str(exc))
    click.echo(f"wrote {n} VTU files and {pvd} (open it in ParaView)", err=True)


@main.command()
@click.argument("run_dir", type=click.Path(file_okay=False))
@click.option("--colour", "--color", "colour", default="material", metavar="material|pressure|speed",
              help="Colour the particles by material (legend), pressure (Pa) or speed (m/s) (default material).")
@click.option("--out", default=None, metavar="FILE",
              help="Output .gif, or .mp4 if ffmpeg is installed (default RUN_DIR/post/animation.gif).")
@click.option("--fps", default="10", metavar="N", help="Frames per second (> 0; default 10).")
@click.option("--every", default="1", metavar="K", help="Every K-th snapshot (>= 1; default 1).")
@click.option("--times", default=None, metavar="T0,T1", help="Snapshots with time in [T0, T1] s (default all).")
@click.option("--dpi", default="80", metavar="D", help="Pixels per inch of the 8 in wide figure (default 80).")
@click.option("--overwrite", is_flag=True, help="Replace an existing output file.")
def animate(run_dir, colour, out, fps, every, times, dpi, overwrite):
    """Animate RUN_DIR's particles, one frame per HDF5 snapshot, into a GIF (or MP4).

    Colour limits are fixed over the movie; each frame shows the simulated time.
    """
    from .postprocess import animate as an
    from .postprocess.rundir import PostprocessError

    try:
        path, n = an.write_animation(
            run_dir, out, colour, an.parse_number("--fps", fps, float, "a number > 0 (frames per second)"),
            an.parse_number("--every", every, int, "a whole number >= 1"), an.parse_times(times),
            an.parse_number("--dpi", dpi, float, "10 to 1000 (pixels per inch)"), overwrite)
    except PostprocessError as exc:
        _fail(str(exc))
    click.echo(f"wrote {path} ({n} frames)", err=True)


from .postprocess.command import postprocess  # noqa: E402  (mps postprocess; its work is in mps_cli/postprocess/)

main.add_command(postprocess)

from .sweep import sweep  # noqa: E402  (mps sweep; its work is in mps_cli/sweep.py)

main.add_command(sweep)



@main.command("schema")
@click.option("--out", default=None, type=click.Path(dir_okay=False), metavar="FILE",
              help="Write the schema to FILE instead of standard output.")
@click.option("--validate", "cases", multiple=True, type=click.Path(dir_okay=False), metavar="CASE",
              help="Check CASE (a TOML case file) against the schema instead; repeatable (needs jsonschema).")
def schema(out, cases):
    """Write the case format as JSON Schema (for editors that validate and complete TOML as it is typed).

    Generated from the tables the parser checks against (mps_cli/case/keys.py). Point an editor at it, e.g. the first
    line `#:schema ./mps-case.schema.json` of a case file for VS Code's Even Better TOML (taplo).
    """
    from .schema import render, validate_files

    if cases:
        bad = validate_files(cases)
        for line in bad:
            click.echo(line, err=True)
        if bad:
            sys.exit(1)
        click.echo(f"{len(cases)} case file(s) valid against the schema", err=True)
        return
    text = render()
    if out:
        Path(out).write_text(text)
        click.echo(f"wrote {out}", err=True)
    else:
        click.echo(text, nl=False)


from .validation.command import validate  # noqa: E402  (mps validate; the benchmarks are in mps_cli/validation/)

main.add_command(validate)

if __name__ == "__main__":  # pragma: no cover
    main()
