"""What the benchmarks share: running a case into a run directory (or reusing a finished one), and the figure's
matplotlib set-up."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from .registry import CASES


@dataclass
class Options:
    """Set by `mps validate` for every benchmark of one invocation."""

    reuse: bool = False  # keep a finished run directory made with the same case and overrides
    quiet: bool = True  # no progress bar of the runs


OPTIONS = Options()


def case_path(name: str) -> Path:
    """cases/<name> of the source checkout (an editable install has it)."""
    p = CASES / name
    if not p.is_file():
        raise FileNotFoundError(f"{p}: the benchmark's case file is missing (mps validate needs the source checkout's "
                                "cases/ folder: pip install -e .)")
    return p


def run_case_file(case_file: str | Path, out: Path, overrides=(), particles=None) -> Path:
    """Run the shipped case `case_file` (a name in cases/ or a path) with `overrides` into `out`; returns `out`.

    With OPTIONS.reuse, a run directory that finished with the same case file and overrides is kept as it is."""
    from mps_cli.case import load_case
    from mps_cli.run import run_case

    path = Path(case_file) if Path(case_file).is_file() else case_path(str(case_file))
    overrides = [str(o) for o in overrides]
    out = Path(out)
    if OPTIONS.reuse and _finished(out, path, overrides):
        return out
    case = load_case(path, overrides)
    run_case(case, out, overwrite=True, quiet=OPTIONS.quiet, particles=particles, overrides=overrides,
             command=["mps", "run", str(path), *[f"--set={o}" for o in overrides], "--out", str(out)])
    return out


def _finished(out: Path, path: Path, overrides: list[str]) -> bool:
    try:
        m = json.loads((out / "run.json").read_text())
    except (OSError, ValueError):
        return False
    return (m.get("completed") is True and m.get("overrides") == overrides
            and Path(str(m.get("case_source", ""))).name == path.name)


def pyplot():
    """matplotlib.pyplot on the Agg backend (files only)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt
