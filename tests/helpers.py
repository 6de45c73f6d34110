"""Shared helpers for the test suite."""

from __future__ import annotations

from pathlib import Path

import pytest

from mps_cli.case import load_case
from mps_cli.run import run_case

ROOT = Path(__file__).resolve().parents[1]
CASES = ROOT / "cases"

# the dam-break run whose front `mps postprocess` must report (test_postprocess; the benchmark is mps validate dambreak)
DAMBREAK_VALIDATION = ("time.end_time=0.24", "output.vtu=false")
_RUNS: dict = {}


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
