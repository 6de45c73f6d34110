"""The `mps validate` command (its work is in runner.py)."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from .registry import TIERS


@click.command("validate")
@click.argument("names", nargs=-1)
@click.option("--list", "list_", is_flag=True, help="Print every benchmark: what it checks, its source, tolerance and minutes.")
@click.option("--all", "all_", is_flag=True, help="Run every benchmark.")
@click.option("--tier", type=click.Choice(TIERS), default="quick", show_default=True,
              help="quick: coarse, what CI runs; full: the resolution the docs quote.")
@click.option("--jobs", "-j", type=click.IntRange(min=1), default=1, show_default=True,
              help="Benchmarks run at once (child processes sharing the cores).")
@click.option("--out", type=click.Path(file_okay=False), default=None,
              help="Output folder: one sub-folder per benchmark (runs, figure, result.json) (default runs/validate-TIER).")
@click.option("--reuse", is_flag=True, help="Keep run directories that finished with the same case and overrides.")
@click.option("-q", "--quiet", is_flag=True, help="No progress bars of the runs.")
@click.option("--child", is_flag=True, hidden=True)
def validate(names, list_, all_, tier, jobs, out, reuse, quiet, child):
    """Run the validation benchmarks NAMES (or --all) against their published data and print pass / fail.

    Each benchmark prints one row per check (measured, reference, tolerance, result) and writes its figure and a
    JSON record into OUT/NAME/; a summary table ends the output. Exit status: 0 all passed, 1 one or more failed,
    2 bad input.
    """
    from .registry import benchmarks, run_benchmark
    from .runner import list_table, validate as run_all

    reg = benchmarks()
    if list_:
        click.echo(list_table())
        return
    unknown = [n for n in names if n not in reg]
    if unknown:
        click.echo(f"error: unknown benchmark {unknown[0]!r}; allowed: {', '.join(reg)} (mps validate --list)", err=True)
        sys.exit(2)
    if all_ and names:
        click.echo("error: give benchmark names or --all, not both", err=True)
        sys.exit(2)
    chosen = list(reg) if all_ else list(dict.fromkeys(names))
    if not chosen:
        click.echo("error: no benchmark named; give NAMES, --all or --list", err=True)
        sys.exit(2)
    out_dir = Path(out) if out else Path("runs") / f"validate-{tier}"
    if child:  # one benchmark for a parent `mps validate --jobs N`
        from .common import OPTIONS

        OPTIONS.reuse, OPTIONS.quiet = reuse, True
        res = run_benchmark(chosen[0], tier, out_dir / chosen[0])
        sys.exit(0 if res.passed else 1)
    results = run_all(chosen, tier, out_dir, jobs=jobs, reuse=reuse, progress=not quiet and jobs == 1, echo=click.echo)
    sys.exit(0 if all(r.passed for r in results) else 1)
