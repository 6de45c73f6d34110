"""The validation suite (`mps validate`): one module per benchmark, registered by name (registry.py).

    from mps_cli.validation import benchmarks, run_benchmark
    res = run_benchmark("dambreak", "quick", Path("runs/validate/dambreak"))
    print(res.passed, res.rows())
"""

from .registry import TIERS, Benchmark, Check, Result, benchmarks, get, register, run_benchmark

__all__ = ["TIERS", "Benchmark", "Check", "Result", "benchmarks", "get", "register", "run_benchmark"]
