"""Shared helpers for the test suite."""

from __future__ import annotations

from pathlib import Path

import pytest

from mps_cli.case import load_case
from mps_cli.run import run_case

ROOT = Path(__file__).resolve().parents[1]
CASES = ROOT / "cases"

# the dam-break validation run (test_validation) whose front `mps postprocess` must report (test_postprocess)
DAMBREAK_VALIDATION = ("time.end_time=0.24", "output.vtu=false")
_RUNS: dict = {}


def load_script(name: str):
    """The module scripts/<name>.py (the validation scripts are not a package), loaded once."""
    import importlib.util
    import sys

    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod  # dataclasses look their module up
        spec.loader.exec_module(mod)
    return sys.modules[name]


def cached_run(tmp_path_factory, case_file, overrides=()) -> Path:
    """Run a case once per test session into a temporary run directory (reused by later callers)."""
    key = (str(case_file), tuple(overrides))
    if key not in _RUNS:
        case = load_case(case_file, list(overrides))
        out = tmp_path_factory.mktemp(case.name) / "run"
        run_case(case, out, quiet=True, command=["mps", "run", str(case_file), *[f"--set={o}" for o in overrides]])
        _RUNS[key] = out
    return _RUNS[key]


@pytest.fixture
def cases_dir():
    return CASES
