#!/usr/bin/env python
"""Fuzz the whole command line: mutated copies of the shipped cases, bad options to every command, damaged run
directories. Nothing may end in a traceback; a mutation that is wrong beyond doubt must be refused by `mps info`
with exit 2 and one line that names the file and the key, before any work.

    python tests/fuzz_cli.py                      # 1,000 case mutations, 300 option sets, run-directory damage
    python tests/fuzz_cli.py --cases 200 --options 100 --seed 7 --no-runs

Prints one line per phase (counts), then every finding; exit 1 if there is any. tests/test_fuzz.py runs the same
functions with fewer mutations. Seeded (numpy's default_rng): the same seed gives the same mutations.

Case mutations "wrong beyond doubt":
  type       a value (or table) replaced by one of another type (number, bool, string, list, table)
  nonfinite  a number replaced by nan, inf or -inf
  misspell   a key renamed by one letter typo into a name no table of the schema knows
Mutations "random" (anything: deletions, out-of-range numbers, random types) must only never end in a traceback.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import os
import shutil
import string
import sys
import tempfile
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import tomli_w
from click.testing import CliRunner

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mps_cli.case import keys as schema  # noqa: E402  (the case format: every table's keys)
from mps_cli.cli import main  # noqa: E402

CASES = ROOT / "cases"
KINDS = ("number", "bool", "str", "list", "table")
SAMPLES = {"number": [7, 3.5, -2.0, 0], "bool": [True, False], "str": ["x", "water", "amg"],
           "list": [[1.0, "a"], [], [0.1, 0.2]], "table": [{"a": 1}, {}]}
# every key name some table of the schema accepts (a typo that lands on one of them is not wrong beyond doubt)
KNOWN_KEYS = set().union(*[set(t) for t in schema.SCHEMA.values()], schema.SCHEMA, schema.TOP_LEVEL,
                         schema.MATERIAL_KEYS, schema.RHEOLOGY_KEYS, schema.BLOCK_KEYS, schema.BODY_KEYS, schema.POSTPROCESS_KEYS,
                         schema.REFERENCE_KEYS, schema.EXPERIMENT_KEYS, schema.PAPER_MPS_KEYS)


def kind_of(v) -> str:
    if isinstance(v, bool):
        return "bool"
    if isinstance(v, (int, float)):
        return "number"
    if isinstance(v, str):
        return "str"
    return "list" if isinstance(v, list) else "table"


def shipped_cases() -> dict[str, dict]:
    return {p.stem: tomllib.loads(p.read_text()) for p in sorted(CASES.glob("*.toml"))}


def paths(node, prefix=()):
    """Every (key or index) path in a raw TOML document."""
    out = []
    items = node.items() if isinstance(node, dict) else enumerate(node)
    for k, v in items:
        out.append(prefix + (k,))
        if isinstance(v, (dict, list)):
            out += paths(v, prefix + (k,))
    return out


def get(node, path):
    for k in path:
        node = node[k]
    return node


def key_name(path) -> str:
    """The key path an error must name: fluid[i] for blocks, body[i] for bodies, a vector's element as the vector."""
    out = ""
    for i, k in enumerate(path):
        if isinstance(k, int):
            if path[i - 1] in ("fluid", "body") and i == 1:
                out += f"[{k}]"
            else:
                break
        else:
            out += ("." if out else "") + k
    return out


@dataclass
class Mutation:
    case: str
    kind: str  # type | nonfinite | misspell | random
    where: str  # the key path the error must name (wrong-beyond-doubt kinds)
    raw: dict | None = None
    text: str = ""

    @property
    def wrong(self) -> bool:
        return self.kind != "random"


def _typo(rng, name: str) -> str:
    letters = string.ascii_lowercase
    i = int(rng.integers(0, len(name) + 1))
    op = rng.integers(0, 3)
    if op == 0 or len(name) < 2:  # insert
        return name[:i] + str(rng.choice(list(letters))) + name[i:]
    i = min(i, len(name) - 1)
    if op == 1:  # delete
        return name[:i] + name[i + 1:]
    return name[:i] + str(rng.choice([c for c in letters if c != name[i]])) + name[i + 1:]  # replace


def mutate(rng, cases: dict[str, dict]) -> Mutation:
    """One mutation of a random shipped case (three quarters wrong beyond doubt, a quarter random)."""
    name = str(rng.choice(sorted(cases)))
    raw = copy.deepcopy(cases[name])
    every = paths(raw)
    kind = str(rng.choice(["type", "type", "nonfinite", "misspell", "random"]))
    for _ in range(20):  # find a path the kind applies to
        path = every[int(rng.integers(0, len(every)))]
        parent, key = get(raw, path[:-1]), path[-1]
        value = parent[key]
        if kind == "type":
            k = kind_of(value)
            choices = [c for c in KINDS if c != k]
            if path[:2] == ("reference", "paper_mps") and key in schema.PAPER_MPS_QUANTITIES:
                choices = [c for c in choices if c not in ("number", "list")]  # either form is valid there
            parent[key] = copy.deepcopy(SAMPLES[str(rng.choice(choices))][0 if rng.random() < 0.5 else -1])
            return Mutation(name, kind, key_name(path), raw)
        if kind == "nonfinite" and kind_of(value) == "number":
            parent[key] = float(rng.choice([math.nan, math.inf, -math.inf]))
            return Mutation(name, kind, key_name(path), raw)
        if kind == "misspell" and isinstance(parent, dict) and path[:1] + path[2:] != ("materials",):  # not a name
            new = _typo(rng, key)
            if new in KNOWN_KEYS or new in parent or schema._AT_TIME.fullmatch(new) or not new:
                continue
            parent[new] = parent.pop(key)
            return Mutation(name, kind, key_name(path[:-1] + (new,)), raw)
        if kind == "random":
            op = rng.integers(0, 3)
            pool = [v for vs in SAMPLES.values() for v in vs] + [math.nan, 1e300, -1e-300, 1e-3, 0.5, 2]
            if op == 0 and isinstance(parent, dict):
                del parent[key]
            elif op == 1:
                parent[key] = copy.deepcopy(pool[int(rng.integers(0, len(pool)))])
            elif isinstance(parent, dict):
                parent[str(rng.choice(["extra", "step", "min", "times"]))] = copy.deepcopy(pool[int(rng.integers(0, len(pool)))])
            text = tomli_w.dumps(raw)
            if rng.random() < 0.25 and text:  # and sometimes a broken character
                i = int(rng.integers(0, len(text)))
                text = text[:i] + str(rng.choice(["", "[", "=", '"', "\n", "]]"])) + text[i + 1:]
            return Mutation(name, kind, "", None, text)
    return Mutation(name, "random", "", raw)  # no applicable path found: an unchanged copy, as a random case


@dataclass
class Findings:
    counts: dict = field(default_factory=dict)
    problems: list = field(default_factory=list)

    def count(self, what: str):
        self.counts[what] = self.counts.get(what, 0) + 1

    def problem(self, what: str):
        self.problems.append(what)


def invoke(args: list[str]):
    return CliRunner().invoke(main, [str(a) for a in args])


def traceback_in(res) -> bool:
    return (res.exception is not None and not isinstance(res.exception, SystemExit)) or "Traceback" in res.output


def fuzz_cases(n: int, seed: int, workdir: Path, findings: Findings) -> None:
    """`mps info` on n mutated shipped cases."""
    rng = np.random.default_rng(seed)
    cases = shipped_cases()
    for i in range(n):
        m = mutate(rng, cases)
        f = workdir / f"mut{i}_{m.case}.toml"
        f.write_text(m.text if m.raw is None else tomli_w.dumps(m.raw))
        res = invoke(["info", f])
        lines = [ln for ln in res.output.splitlines() if ln.strip() and not ln.startswith("warning:")]
        tag = f"{m.kind} {m.where or ''} in {m.case} ({f})"
        if traceback_in(res):
            findings.problem(f"info: traceback for {tag}: {res.exception!r}")
        elif m.wrong and res.exit_code != 2:
            findings.problem(f"info: accepted (exit {res.exit_code}) {tag}")
        elif res.exit_code == 2 and not (len(lines) == 1 and lines[0].startswith(f"error: {f}: ")):
            findings.problem(f"info: not one line naming the file for {tag}: {res.output!r}")
        elif m.wrong and m.where not in lines[0]:
            findings.problem(f"info: the message does not name {m.where!r} for {tag}: {lines[0]}")
        elif res.exit_code not in (0, 2):
            findings.problem(f"info: exit {res.exit_code} for {tag}")
        findings.count(f"cases {m.kind} " + ("refused" if res.exit_code == 2 else "accepted"))


# --------------------------------------------------------------------------
# Options of every command
# --------------------------------------------------------------------------
BAD_NUMBERS = ["-1", "nan", "inf", "x", "", "0", "1e400", "--"]
BAD_SETS = ["time.end_time", "=1", "nope.key=1", "solver.tolerance=-1", "fluid[9].min=[0,0]", "fluid[x].min=[0,0]",
            "postprocess.times=-7", "postprocess.flow_direction=0", "reference.column_width={a=1}",
            "materials.water.density=nan", "case.dimension=7", "time.step='fast'", "particles.spacing=0",
            "postprocess.material=\"gravel\"", "tank.min.x=1", "output.vtu=1"]


def option_sets(rng, case_file: Path, run_dir: Path, a_file: Path, n: int) -> list[list[str]]:
    """n argument lists, each a command with random (mostly bad) options."""
    missing = run_dir.parent / "no_such_dir"

    def pick(xs):
        return xs[int(rng.integers(0, len(xs)))]

    makers = [
        lambda: ["info", pick([case_file, missing, a_file, run_dir]), "--set", pick(BAD_SETS)],
        lambda: ["run", case_file, "--end-time", pick(BAD_NUMBERS), "-q", "--out", run_dir.parent / "o1"],
        lambda: ["run", case_file, "--set", pick(BAD_SETS), "-q", "--out", run_dir.parent / "o2"],
        lambda: ["run", case_file, "--out", pick([a_file, run_dir]), "-q"],
        lambda: ["run", "--resume", pick([missing, a_file, run_dir]), "--end-time", pick(BAD_NUMBERS + ["0.001"])],
        lambda: ["run", "--resume", run_dir, "--set", pick(BAD_SETS)],
        lambda: ["run", "--resume", run_dir, "--out", run_dir.parent / "o3"],
        lambda: ["run"],
        lambda: ["postprocess", pick([run_dir, missing, a_file, case_file]), "--times", pick(BAD_NUMBERS + ["1e9"]),
                 "--no-plots", "--out", run_dir.parent / "p1"],
        lambda: ["postprocess", run_dir, "--colour", pick(["mud", "", "1"])],
        lambda: ["postprocess", run_dir, "--out", a_file, "--no-plots"],
        lambda: ["postprocess", "--compare", pick([run_dir, missing]), pick([a_file, missing]), "--no-plots",
                 "--out", run_dir.parent / "c1"],
        lambda: ["postprocess", run_dir, run_dir],
        lambda: ["export", pick([run_dir, missing, a_file])],
        lambda: ["export", pick([missing, a_file]), "--vtu"],
        lambda: ["export", run_dir, "--vtu", "--out", a_file],
        lambda: ["sweep", case_file, "--param", pick(["a", "a=", "=1", "time.step=x,y", "nope.key=1,2",
                                                      "time.end_time=-1,1", "solver.linear_solver=gmres"]),
                 "--dry-run", "-o", run_dir.parent / "s1"],
        lambda: ["sweep", case_file, "--param", "time.end_time=0.01", pick(["-j", "--threads"]),
                 pick(["0", "-3", "x"]), "--dry-run", "-o", run_dir.parent / "s2"],
        lambda: ["sweep", case_file, "--param", "time.end_time=0.01", "--executor", pick(["dask", "mpi"]),
                 "--dry-run"],
        lambda: ["sweep", case_file, "--param", "time.end_time=0.01", "--times", pick(BAD_NUMBERS), "--dry-run",
                 "-o", run_dir.parent / "s3"],
        lambda: ["sweep", pick([missing, a_file]), "--param", "time.end_time=0.01", "--dry-run"],
        lambda: [pick(["nope", "--nope", "run --nope", "info"])],
    ]
    if "animate" in main.commands:
        makers += [
            lambda: ["animate", pick([run_dir, missing, a_file]), "--fps", pick(BAD_NUMBERS), "--out",
                     run_dir.parent / "a.gif", "--overwrite"],
            lambda: ["animate", run_dir, "--every", pick(BAD_NUMBERS), "--out", run_dir.parent / "b.gif"],
            lambda: ["animate", run_dir, "--colour", pick(["mud", ""]), "--out", run_dir.parent / "c.gif"],
            lambda: ["animate", run_dir, "--out", a_file],
        ]
    return [[str(a) for a in pick(makers)()] for _ in range(n)]


def fuzz_options(n: int, seed: int, case_file: Path, run_dir: Path, workdir: Path, findings: Findings) -> None:
    """n random (mostly bad) option sets over every command against one small case and its run directory."""
    rng = np.random.default_rng(seed + 1)
    a_file = workdir / "a_file.txt"
    a_file.write_text("not a run\n")
    for args in option_sets(rng, case_file, run_dir, a_file, n):
        args = " ".join(args).split() if len(args) == 1 else args
        res = invoke(args)
        if traceback_in(res):
            findings.problem(f"options: traceback for mps {' '.join(args)}: {res.exception!r}")
        elif res.exit_code not in (0, 1, 2):
            findings.problem(f"options: exit {res.exit_code} for mps {' '.join(args)}")
        elif res.exit_code == 2 and "error" not in res.output.lower():
            findings.problem(f"options: exit 2 without an error line for mps {' '.join(args)}: {res.output!r}")
        findings.count(f"options {args[0]} exit {res.exit_code}")


# --------------------------------------------------------------------------
# Run directories: complete, killed, failed and damaged
# --------------------------------------------------------------------------
def damaged_copies(rng, run_dir: Path, workdir: Path, n: int):
    """n damaged copies of a run directory: a file missing, truncated, garbled, or its case.toml mutated."""
    files = ["particles.h5", "run.json", "case.toml"]
    for i in range(n):
        d = workdir / f"damaged{i}"
        shutil.copytree(run_dir, d)
        target = d / files[int(rng.integers(0, len(files)))]
        op = int(rng.integers(0, 5))
        data = target.read_bytes()
        if op == 0:
            target.unlink()
            what = f"{target.name} deleted"
        elif op == 1:
            cut = int(rng.integers(0, max(1, len(data))))
            target.write_bytes(data[:cut])
            what = f"{target.name} truncated at {cut} bytes"
        elif op == 2:
            b = bytearray(data)
            for _ in range(8):
                if b:
                    b[int(rng.integers(0, len(b)))] = int(rng.integers(0, 256))
            target.write_bytes(bytes(b))
            what = f"{target.name} garbled"
        elif op == 3 and target.name == "run.json":
            m = json.loads(data)
            m[str(rng.choice(["status", "completed", "simulated_time", "steps"]))] = ["x", None, -1, True][int(rng.integers(0, 4))]
            target.write_text(json.dumps(m))
            what = "run.json field changed"
        else:
            raw = tomllib.loads((d / "case.toml").read_text())
            pp = raw.setdefault("postprocess", {})
            k = str(rng.choice(["times", "material", "boundary_a", "rest_window", "flow_direction"]))
            pp[k] = copy.deepcopy([[-1.0], "gravel", 99.0, 0.0, 0, "x"][int(rng.integers(0, 6))])
            (d / "case.toml").write_text(tomli_w.dumps(raw))
            what = f"case.toml postprocess.{k} = {pp[k]!r}"
        yield d, what


def fuzz_run_dirs(run_dirs: dict[str, Path], n: int, seed: int, workdir: Path, findings: Findings) -> None:
    """`mps postprocess`, `mps export` and `mps run --resume` on the given run directories and n damaged copies."""
    rng = np.random.default_rng(seed + 2)
    targets = [(d, what) for what, d in run_dirs.items()]
    base = next(iter(run_dirs.values()))
    targets += list(damaged_copies(rng, base, workdir, n))
    for d, what in targets:
        for args in (["postprocess", d, "--no-plots"], ["postprocess", d, "--out", d / "post2"],
                     ["export", d, "--vtu", "--overwrite", "--out", d / "vtu2"], ["run", "--resume", d, "-q"]):
            res = invoke(args)
            if traceback_in(res):
                findings.problem(f"run dirs: traceback for mps {' '.join(map(str, args))} ({what}): {res.exception!r}")
            elif res.exit_code not in (0, 1, 2):
                findings.problem(f"run dirs: exit {res.exit_code} for mps {' '.join(map(str, args))} ({what})")
            elif res.exit_code == 2:
                lines = [ln for ln in res.output.splitlines() if ln.strip() and not ln.startswith("warning:")]
                if len(lines) != 1 or not lines[0].startswith("error: "):
                    findings.problem(f"run dirs: not one error line for mps {' '.join(map(str, args))} ({what}): "
                                     f"{res.output!r}")
            findings.count(f"run dirs {args[0]} exit {res.exit_code}")


SMALL_CASE = ("dambreak", ["particles.spacing=0.0146", "time.end_time=0.004", "time.output_interval=0.002"])


def make_run_dirs(workdir: Path) -> tuple[Path, dict[str, Path]]:
    """A small case file and three run directories of it: complete, killed (last snapshot cut, status running)
    and failed (run.json status failed)."""
    from mps_cli.case import apply_overrides, load_raw

    raw = apply_overrides(load_raw(CASES / f"{SMALL_CASE[0]}.toml"), SMALL_CASE[1])
    case_file = workdir / "small.toml"
    case_file.write_text(tomli_w.dumps(raw))
    done = workdir / "complete"
    res = invoke(["run", case_file, "--out", done, "-q"])
    if res.exit_code != 0:
        raise RuntimeError(f"the small case did not run: {res.output}")
    killed = workdir / "killed"
    shutil.copytree(done, killed)
    m = json.loads((killed / "run.json").read_text())
    m.update(completed=False, status="running")
    (killed / "run.json").write_text(json.dumps(m))
    import h5py

    with h5py.File(killed / "particles.h5", "a") as f:  # the last snapshot interrupted while being written
        last = sorted(f["snapshots"])[-1]
        f["snapshots"][last].attrs["complete"] = 0
    failed = workdir / "failed"
    shutil.copytree(done, failed)
    m.update(status="failed", error="planted: pressure solve did not converge")
    (failed / "run.json").write_text(json.dumps(m))
    return case_file, {"complete": done, "killed": killed, "failed": failed}


def run_all(cases: int, options: int, damaged: int, seed: int, runs: bool, workdir: Path) -> Findings:
    findings = Findings()
    fuzz_cases(cases, seed, workdir, findings)
    if runs:
        case_file, run_dirs = make_run_dirs(workdir)
        fuzz_options(options, seed, case_file, run_dirs["complete"], workdir, findings)
        fuzz_run_dirs(run_dirs, damaged, seed, workdir, findings)
    return findings


def main_cli(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", type=int, default=1000, help="case mutations (mps info)")
    ap.add_argument("--options", type=int, default=300, help="random option sets over every command")
    ap.add_argument("--damaged", type=int, default=60, help="damaged copies of a run directory")
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--no-runs", action="store_true", help="case mutations only (no run directories)")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        cwd = os.getcwd()
        os.chdir(tmp)  # commands that default to runs/ or sweeps/ write into the scratch directory
        try:
            f = run_all(a.cases, a.options, a.damaged, a.seed, not a.no_runs, Path(tmp))
        finally:
            os.chdir(cwd)
    for k in sorted(f.counts):
        print(f"{k}: {f.counts[k]}")
    print(f"findings: {len(f.problems)}")
    for p in f.problems:
        print("  " + p)
    return 1 if f.problems else 0


if __name__ == "__main__":
    sys.exit(main_cli())
