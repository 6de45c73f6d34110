"""The validation registry: every benchmark against an analytic result or published data, by name.

A benchmark is one module of this package that calls `register` once. It names what it checks, its published
source, its tolerance and the minutes each tier takes, and it provides one function ``run(tier, out)`` that makes
its runs under the folder ``out``, writes its figure there and returns its checks. A check holds the measured
value, the reference, the tolerance and whether it passed; the tolerance is applied in the benchmark module (one
module-level constant per tolerance), and the tests call the same ``run`` with ``tier="quick"``, so a tolerance lives
in one place.

Tiers: ``quick`` is what CI runs (minutes in all, coarse); ``full`` is the resolution the docs quote.
"""

from __future__ import annotations

import dataclasses
import importlib
import json
import math
import pkgutil
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

TIERS = ("quick", "full")
ROOT = Path(__file__).resolve().parents[2]
CASES = ROOT / "cases"  # the shipped case files (an editable install or a source checkout has them)


@dataclass(frozen=True)
class Check:
    """One measured figure against its reference. `tolerance` is the rule as words ("within 3%", "<= 0.10")."""

    quantity: str
    measured: float
    reference: float | str | None
    tolerance: str
    passed: bool
    unit: str = ""

    @staticmethod
    def relative(quantity: str, measured: float, reference: float, rel: float, unit: str = "") -> "Check":
        """Passes when |measured / reference - 1| <= rel."""
        ok = _finite(measured) and abs(measured / reference - 1.0) <= rel
        return Check(quantity, float(measured), float(reference), f"within {100 * rel:g}%", bool(ok), unit)

    @staticmethod
    def absolute(quantity: str, measured: float, reference: float, tol: float, unit: str = "") -> "Check":
        """Passes when |measured - reference| <= tol."""
        ok = _finite(measured) and abs(measured - reference) <= tol
        return Check(quantity, float(measured), float(reference), f"within {tol:.4g} {unit}".strip(), bool(ok), unit)

    @staticmethod
    def at_most(quantity: str, measured: float, limit: float, unit: str = "", reference=None) -> "Check":
        """Passes when measured <= limit."""
        ok = _finite(measured) and measured <= limit
        return Check(quantity, float(measured), reference, f"<= {limit:.4g} {unit}".strip(), bool(ok), unit)

    @staticmethod
    def at_least(quantity: str, measured: float, limit: float, unit: str = "", reference=None) -> "Check":
        """Passes when measured >= limit."""
        ok = _finite(measured) and measured >= limit
        return Check(quantity, float(measured), reference, f">= {limit:.4g} {unit}".strip(), bool(ok), unit)

    @staticmethod
    def between(quantity: str, measured: float, lo: float, hi: float, unit: str = "", reference=None) -> "Check":
        """Passes when lo <= measured <= hi."""
        ok = _finite(measured) and lo <= measured <= hi
        return Check(quantity, float(measured), reference, f"in [{lo:.4g}, {hi:.4g}] {unit}".strip(), bool(ok), unit)

    def row(self, name: str) -> str:
        ref = "" if self.reference is None else (self.reference if isinstance(self.reference, str)
                                                else f"{self.reference:.4g}")
        u = f" {self.unit}" if self.unit and not isinstance(self.reference, str) and self.reference is not None else ""
        return (f"| {name} | {self.quantity} | {self.measured:.4g}{(' ' + self.unit) if self.unit else ''} | "
                f"{ref}{u} | {self.tolerance} | {'pass' if self.passed else '**FAIL**'} |")


def _finite(x) -> bool:
    try:
        return math.isfinite(float(x))
    except (TypeError, ValueError):
        return False


@dataclass(frozen=True)
class Benchmark:
    """A registered benchmark. `minutes` is the wall time of each tier on the 2-core reference machine."""

    name: str
    checks: str
    source: str
    tolerance: str
    minutes: dict
    run: Callable[[str, Path], list[Check]]
    docs: str = ""
    module: str = ""


@dataclass
class Result:
    """What one benchmark run gives: its checks (or the error that stopped it) and where its files are."""

    name: str
    tier: str
    checks: list[Check] = field(default_factory=list)
    error: str | None = None
    wall_seconds: float = 0.0
    out: str = ""
    figures: list[str] = field(default_factory=list)
    started: str = ""

    @property
    def passed(self) -> bool:
        return self.error is None and bool(self.checks) and all(c.passed for c in self.checks)

    def rows(self) -> list[str]:
        if self.error is not None:
            return [f"| {self.name} | (did not finish) | | | | **FAIL**: {self.error} |"]
        return [c.row(self.name) for c in self.checks]

    def to_json(self) -> dict:
        d = dataclasses.asdict(self)
        d["passed"] = self.passed
        return d

    @staticmethod
    def from_json(d: dict) -> "Result":
        checks = [Check(**c) for c in d.get("checks", [])]
        keys = {f.name for f in dataclasses.fields(Result)} - {"checks"}
        return Result(checks=checks, **{k: v for k, v in d.items() if k in keys})


TABLE_HEAD = ("| benchmark | quantity | measured | reference | tolerance | result |\n"
              "|---|---|---|---|---|---|")

_REGISTRY: dict[str, Benchmark] = {}
_LOADED = False


def register(name: str, checks: str, source: str, tolerance: str, minutes: dict, docs: str = ""):
    """Decorator: register ``run(tier, out) -> list[Check]`` as the benchmark `name`."""
    missing = [t for t in TIERS if t not in minutes]
    if missing:
        raise ValueError(f"benchmark {name}: minutes for tiers {missing} missing")

    def deco(fn):
        if name in _REGISTRY and _REGISTRY[name].module != fn.__module__:
            raise ValueError(f"benchmark {name!r} registered twice ({_REGISTRY[name].module}, {fn.__module__})")
        _REGISTRY[name] = Benchmark(name, checks, source, tolerance, dict(minutes), fn, docs, fn.__module__)
        return fn

    return deco


def _load_all() -> None:
    global _LOADED
    if _LOADED:
        return
    from mps_cli import validation

    for m in sorted(pkgutil.iter_modules(validation.__path__), key=lambda m: m.name):
        if not m.name.startswith("_") and m.name not in ("registry", "runner", "common", "command", "page"):
            importlib.import_module(f"mps_cli.validation.{m.name}")
    _LOADED = True


def benchmarks() -> dict[str, Benchmark]:
    """Every registered benchmark by name, in name order."""
    _load_all()
    return dict(sorted(_REGISTRY.items()))


def get(name: str) -> Benchmark:
    b = benchmarks()
    if name not in b:
        raise KeyError(f"unknown benchmark {name!r}; allowed: {', '.join(b)}")
    return b[name]


def run_benchmark(name: str, tier: str, out: Path, catch: bool = True) -> Result:
    """Run one benchmark at `tier` into the folder `out`; writes ``out/result.json``. With `catch`, an exception
    becomes a failed result with its message (the traceback goes to ``out/error.txt``)."""
    if tier not in TIERS:
        raise ValueError(f"tier {tier!r}; allowed: {', '.join(TIERS)}")
    b = get(name)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    res = Result(name, tier, out=str(out), started=time.strftime("%Y-%m-%d %H:%M:%S"))
    commit = _commit()  # the code that runs: taken at the start (a commit made during a long run is not it)
    t0 = time.perf_counter()
    try:
        res.checks = list(b.run(tier, out))
    except Exception as exc:  # noqa: BLE001 - a benchmark that breaks is a failed row, the others go on
        if not catch:
            raise
        res.error = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
        (out / "error.txt").write_text(traceback.format_exc())
    res.wall_seconds = time.perf_counter() - t0
    res.figures = sorted(p.name for p in out.glob("*.png"))
    record = {"mps_cli_version": _version(), "commit": commit, **res.to_json(),
              "benchmark": {"checks": b.checks, "source": b.source, "tolerance": b.tolerance, "docs": b.docs}}
    (out / "result.json").write_text(json.dumps(record, indent=2, default=float) + "\n")
    return res


def _version() -> str:
    from mps_cli import __version__

    return __version__


def _commit() -> str | None:
    import subprocess

    try:
        r = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                           timeout=10)
        return r.stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None
