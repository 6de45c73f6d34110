"""The wait-policy rule of the numba workers (mps_cli/threads.py): another live mps-cli process or a busy
machine at start-up means passive waiting. The measured reason (two runs spinning side by side were each
10-50 times slower than alone) is in docs/performance.md, "A shared machine"."""

import os
import subprocess
import sys
import time

import pytest

from mps_cli import threads


def test_this_process_is_registered_and_not_counted():
    threads.choose()
    marker = threads._marker_dir() / str(os.getpid())
    assert marker.exists()
    assert os.getpid() not in threads.other_runs()


def test_a_live_marker_counts_and_a_stale_one_is_removed():
    d = threads._marker_dir()
    live = os.getppid()  # the parent process is alive while this test runs
    stale = 2 ** 22 + 12345  # above the default pid_max: never a live process
    (d / str(live)).write_text("")
    (d / str(stale)).write_text("")
    try:
        others = threads.other_runs()
        assert live in others
        assert stale not in others
        assert not (d / str(stale)).exists()
    finally:
        threads._remove(d / str(live))


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux /proc")
def test_busy_cpu_of_another_process_is_measured():
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        time.sleep(0.3)
        cores = threads.other_processes_cores(0.3)
    finally:
        busy.kill()
        busy.wait()
    # one spinning interpreter uses one core; the tolerance allows for a machine that shares that core
    assert cores is not None and cores >= threads.BUSY_CORES


def _policy_of_new_process(env):
    code = "from mps_cli import jit, threads; print(threads.WAIT_POLICY['policy'])"
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          check=True).stdout.strip()


def test_a_second_process_beside_a_live_one_waits_passively():
    # this pytest process is a live mps-cli process (it imported mps_cli.jit), so a new one must not spin
    threads.choose()
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    assert _policy_of_new_process(env) == "PASSIVE"


def test_a_policy_in_the_environment_is_kept():
    env = dict(os.environ, OMP_WAIT_POLICY="active")
    assert _policy_of_new_process(env) == "ACTIVE"


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux /proc")
def test_a_run_just_after_another_spins_whatever_the_load_average(monkeypatch):
    """Issue 41, back-to-back runs: the load average lags by a minute, so where /proc can be sampled it does not
    decide; an idle sample and no other live run give the default (spinning) policy."""
    monkeypatch.setattr(os, "getloadavg", lambda: (64.0, 64.0, 64.0))
    monkeypatch.setattr(threads, "other_processes_cores", lambda sample_s=threads.SAMPLE_S: 0.0)
    monkeypatch.setattr(threads, "other_runs", lambda: [])
    assert threads._busy_reason() is None
    monkeypatch.setattr(threads, "other_processes_cores", lambda sample_s=threads.SAMPLE_S: 1.0)
    assert "other processes use 1.00 cores" in threads._busy_reason()


def test_without_proc_the_load_average_decides(monkeypatch):
    monkeypatch.setattr(threads, "other_processes_cores", lambda sample_s=threads.SAMPLE_S: None)
    monkeypatch.setattr(threads, "other_runs", lambda: [])
    monkeypatch.setattr(threads, "SAMPLE_S", 0.0)
    monkeypatch.setattr(os, "getloadavg", lambda: (64.0, 64.0, 64.0))
    assert "load average" in threads._busy_reason()
    monkeypatch.setattr(os, "getloadavg", lambda: (0.0, 0.0, 0.0))
    assert threads._busy_reason() is None
