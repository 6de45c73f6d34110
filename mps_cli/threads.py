"""How the numba worker threads wait between parallel regions (libgomp's wait policy).

A time step launches a few hundred short parallel regions (the AMG cycle alone
4 per level and iteration). Between two regions libgomp's workers spin by
default: on an idle machine that is the fastest choice (2D dam break 7k, 2
threads: about 20% faster than passive waiting), but where another
CPU-bound process shares the cores the spinning workers take the cores from
the threads that have work, and two runs side by side were each measured 10-15
times slower than alone (docs/performance.md, "A shared machine").

So the workers wait passively (``OMP_WAIT_POLICY=PASSIVE``) when, as the run
starts, the machine is busy now: another mps-cli process is alive (each
one leaves a marker file, named by its pid, in ``<tmp>/mps-cli-<uid>/`` while it
lives), or the other processes together used at least half a core over a short
sample (0.2 s of /proc, Linux). The markers catch two runs started at the same
instant: each writes its own before it looks, so both see the other (two
identical runs sample /proc at the same moment, each while the other sleeps in
its own sample). The 1-minute load average is read only where there is no
/proc: it lags by a minute, so a run started just after another ended (a
sweep's next run, a benchmark after a run) would wait passively on an idle
machine and lose about 40% (docs/performance.md, "A shared machine"). A policy set in the environment is
always kept. libgomp reads it when numba starts its threads,
so `choose` must run before the first parallel kernel: `mps_cli.jit`, which
every kernel module imports, calls it on import.

`WAIT_POLICY` records the choice and why (written to ``run.json``).
"""

from __future__ import annotations

import atexit
import os
import tempfile
import time
from pathlib import Path

# Other processes' CPU use, in cores, from which the machine counts as shared.
BUSY_CORES = 0.5
SAMPLE_S = 0.2

WAIT_POLICY: dict = {}


def _cpu_ticks_of_others(own: int) -> dict[int, int]:
    """utime + stime (clock ticks) of every process but this one, from /proc/<pid>/stat."""
    ticks = {}
    for name in os.listdir("/proc"):
        if not name.isdigit() or int(name) == own:
            continue
        try:
            with open(f"/proc/{name}/stat", "rb") as f:
                fields = f.read().rsplit(b")", 1)[1].split()
            ticks[int(name)] = int(fields[11]) + int(fields[12])  # fields 14 and 15 of stat(5)
        except (OSError, IndexError, ValueError):  # the process ended, or no access
            continue
    return ticks


def other_processes_cores(sample_s: float = SAMPLE_S) -> float | None:
    """CPU cores used by all other processes over `sample_s` seconds; None where /proc is not readable."""
    if not os.path.isdir("/proc/self"):
        return None
    try:
        hz = os.sysconf("SC_CLK_TCK")
        own = os.getpid()
        before = _cpu_ticks_of_others(own)
        t0 = time.monotonic()
        time.sleep(sample_s)
        after = _cpu_ticks_of_others(own)
        elapsed = time.monotonic() - t0
    except (OSError, ValueError):
        return None
    used = sum(after[p] - before[p] for p in after.keys() & before.keys())
    return used / hz / elapsed


def _marker_dir() -> Path:
    uid = os.getuid() if hasattr(os, "getuid") else 0
    return Path(tempfile.gettempdir()) / f"mps-cli-{uid}"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True
    return True


def _remove(path: Path) -> None:
    try:
        path.unlink()
    except OSError:
        pass


def register() -> Path | None:
    """Leave this process's marker (removed at exit); None where the temporary directory is not writable."""
    try:
        d = _marker_dir()
        d.mkdir(exist_ok=True)
        mine = d / str(os.getpid())
        mine.write_text("")
    except OSError:
        return None
    atexit.register(_remove, mine)
    return mine


def other_runs() -> list[int]:
    """pids of the other live mps-cli processes (stale markers are removed)."""
    own, pids = os.getpid(), []
    try:
        entries = list(_marker_dir().iterdir())
    except OSError:
        return pids
    for f in entries:
        if not f.name.isdigit() or int(f.name) == own:
            continue
        if _alive(int(f.name)):
            pids.append(int(f.name))
        else:
            _remove(f)
    return pids


def _busy_reason() -> str | None:
    """Why the machine counts as busy now (the module docstring), or None if it does not."""
    others = other_processes_cores()  # also the pause in which a run started beside this one registers
    if others is None:  # no /proc (not Linux): the 1-minute load average is all there is, though it lags
        time.sleep(SAMPLE_S)
    runs = other_runs()
    if runs:
        return f"{len(runs)} other mps-cli process(es) running (pid {', '.join(map(str, runs[:4]))})"
    if others is not None:
        return f"other processes use {others:.2f} cores (>= {BUSY_CORES})" if others >= BUSY_CORES else None
    cores = os.cpu_count() or 1
    try:
        load = os.getloadavg()[0]
        if load >= cores:
            return f"load average {load:.2f} >= {cores} cores (no /proc to sample)"
    except (AttributeError, OSError):  # no load average on this platform
        pass
    return None


def choose() -> dict:
    """Set OMP_WAIT_POLICY=PASSIVE if the machine is busy (see the module docstring); return the choice."""
    if WAIT_POLICY:
        return WAIT_POLICY
    register()
    if "OMP_WAIT_POLICY" in os.environ:
        WAIT_POLICY.update(policy=os.environ["OMP_WAIT_POLICY"].upper(), reason="set in the environment")
        return WAIT_POLICY
    reason = _busy_reason()
    if reason is None:
        WAIT_POLICY.update(policy="default", reason="machine idle at start-up: libgomp's default (spin, then sleep)")
    else:
        os.environ["OMP_WAIT_POLICY"] = "PASSIVE"
        WAIT_POLICY.update(policy="PASSIVE", reason=reason)
    return WAIT_POLICY


def summary() -> dict:
    """The thread count and the wait policy with its reason, as run.json records them."""
    import numba

    return {"numba": numba.get_num_threads(), "wait_policy": WAIT_POLICY.get("policy"), "why": WAIT_POLICY.get("reason")}
