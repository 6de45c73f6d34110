"""The command line fuzzed (tests/fuzz_cli.py): mutated shipped cases, random options to every command, and run
directories complete, killed, failed and damaged. Nothing ends in a traceback; every mutation that is wrong beyond
doubt (another type, NaN / inf, a misspelt key) is refused by `mps info` with exit 2 and one line naming the file
and the key. The separate, larger run: `python tests/fuzz_cli.py` (1,000 case mutations; docs/user-guide)."""

from __future__ import annotations

import pytest

from . import fuzz_cli as fuzz


def test_case_mutations_are_refused_with_one_line(tmp_path):
    f = fuzz.Findings()
    fuzz.fuzz_cases(300, 11, tmp_path, f)
    assert f.problems == []
    for kind in ("type", "nonfinite", "misspell"):  # the generator made each kind, and each was refused
        assert f.counts.get(f"cases {kind} refused", 0) >= 20, f.counts
        assert f.counts.get(f"cases {kind} accepted", 0) == 0, f.counts


def test_every_mutated_table_is_reached():
    """The mutations reach [postprocess] and [reference] (where the unchecked keys were) as well as the core tables."""
    import numpy as np

    rng = np.random.default_rng(5)
    cases = fuzz.shipped_cases()
    where = {fuzz.mutate(rng, cases).where.split(".")[0].split("[")[0] for _ in range(400)}
    assert {"postprocess", "reference", "materials", "fluid", "solver", "time", "tank"} <= where


@pytest.fixture(scope="module")
def small_runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzz")
    return d, *fuzz.make_run_dirs(d)


def test_options_of_every_command_never_end_in_a_traceback(small_runs, monkeypatch):
    d, case_file, run_dirs = small_runs
    monkeypatch.chdir(d)  # commands that default to runs/ or sweeps/ write here
    f = fuzz.Findings()
    fuzz.fuzz_options(150, 3, case_file, run_dirs["complete"], d, f)
    assert f.problems == []
    commands = {k.split()[1] for k in f.counts}
    assert {"info", "run", "postprocess", "export", "sweep"} <= commands, f.counts


def test_postprocess_export_resume_on_complete_killed_failed_and_damaged_runs(small_runs, monkeypatch):
    d, _, run_dirs = small_runs
    monkeypatch.chdir(d)
    f = fuzz.Findings()
    (d / "damaged").mkdir()
    fuzz.fuzz_run_dirs(run_dirs, 25, 4, d / "damaged", f)
    assert f.problems == []
    assert f.counts.get("run dirs postprocess exit 0", 0) >= 6  # the complete, killed and failed runs post-process
