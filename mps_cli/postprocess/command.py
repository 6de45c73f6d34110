"""The `mps postprocess` command (registered in mps_cli/cli.py)."""

from __future__ import annotations

import sys

import click


def _fail(msg: str, code: int = 2):
    click.echo(f"error: {msg}", err=True)
    sys.exit(code)


def _times(values: tuple[str, ...]) -> list[float] | None:
    out = []
    for v in values:
        for part in v.replace(",", " ").split():
            try:
                out.append(float(part))
            except ValueError:
                _fail(f"--times: {part!r} is not a number (s)")
    return out or None


@click.command("postprocess")
@click.argument("run_dirs", nargs=-1, required=True, type=click.Path(file_okay=False))
@click.option("--times", "times", multiple=True, metavar="T[,T...]",
              help="Snapshot times (s), comma-separated or repeated (default: the case's [postprocess] times).")
@click.option("--out", type=click.Path(file_okay=False), default=None,
              help="Output directory (default RUN_DIR/post/, or <parent of the first run>/compare/ with --compare).")
@click.option("--compare", is_flag=True, help="Overlay several runs' curves and write one compare.csv row per run.")
@click.option("--colour", "--color", "colourings", multiple=True, type=click.Choice(["material", "pressure", "speed"]),
              help="Colouring of the particle pictures (repeatable; default material).")
@click.option("--no-plots", is_flag=True, help="CSV and JSON only.")
def postprocess(run_dirs, times, out, compare, colourings, no_plots):
    """Figures, curves and derived numbers from RUN_DIR (particles.h5, case.toml, run.json), into RUN_DIR/post/.

    Surface displacement and profile (the reference paper's Fig. 3), particle
    pictures (Fig. 2), front / column height / kinetic energy / max speed
    curves, summary.json and a printed table against the paper's values.
    """
    import matplotlib

    matplotlib.use("Agg")
    from .report import compare_runs, postprocess_run
    from .rundir import PostprocessError

    t = _times(times)

    def stderr(msg: str) -> None:
        click.echo(msg, err=True)

    try:
        if compare:
            compare_runs(list(run_dirs), t, out, echo=click.echo, plots=not no_plots, warn=stderr, note=stderr)
        else:
            if len(run_dirs) != 1:
                _fail("give one RUN_DIR, or --compare RUN_DIR...")
            postprocess_run(run_dirs[0], t, out, colourings or ("material",), echo=click.echo, warn=stderr,
                            plots=not no_plots, note=stderr)
    except PostprocessError as exc:
        _fail(str(exc))
