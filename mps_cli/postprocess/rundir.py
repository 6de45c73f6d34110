"""A run directory read back for post-processing (particles.h5, case.toml, run.json).

Everything wrong with a run directory (missing file, unreadable or truncated
HDF5, a snapshot with missing fields, a requested time past the end) is a
:class:`PostprocessError` whose message is one line naming the file.
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from ..case import Case, CaseError, load_case
from ..operators import FLUID


class PostprocessError(RuntimeError):
    """A run directory that cannot be post-processed; the message is one line."""


@dataclass
class Run:
    """One run directory in memory.

    times (S,) s; position, velocity (S, N, dim) m, m/s; material (N,) index
    into material_names (-1 wall); kind (N,) 0 fluid, 1 wall, 2 dummy.
    Pressure is read on demand (:meth:`pressure`). Snapshots interrupted while
    being written (no ``complete`` attribute where the writer sets one, or a
    missing field) are skipped, as the writer documents.
    """

    path: Path
    case: Case
    raw_case: dict
    manifest: dict
    material: np.ndarray
    kind: np.ndarray
    material_names: list[str]
    times: np.ndarray
    steps: np.ndarray
    status: list[str]
    position: np.ndarray
    velocity: np.ndarray
    frozen: np.ndarray  # (S, N) bool: particles that left the domain (frozen by the run), excluded from the measures
    snapshot_names: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)  # incomplete snapshots (a run killed while writing one)

    @property
    def name(self) -> str:
        return self.path.name

    @property
    def l0(self) -> float:
        return self.case.spacing

    @property
    def fluid(self) -> np.ndarray:
        return self.kind == FLUID

    @property
    def completed(self) -> bool:
        return bool(self.manifest.get("completed", False))

    def material_mask(self, name: str | None) -> np.ndarray:
        """Fluid particles of material `name` (all fluid particles if None)."""
        if name is None:
            return self.fluid
        if name not in self.material_names:
            raise PostprocessError(f"{self.path}: material {name!r} not in the run (materials: {', '.join(self.material_names)})")
        return self.fluid & (self.material == self.material_names.index(name))

    def index_at(self, t: float) -> int:
        """Index of the snapshot nearest to time t (s); error if t lies outside the run."""
        tol = 1e-6 * max(1.0, abs(t))
        if not math.isfinite(t) or t < self.times[0] - tol:
            raise PostprocessError(f"{self.path}: t = {t:g} s is before the first snapshot ({self.times[0]:g} s)")
        if t > self.times[-1] + tol:
            raise PostprocessError(f"{self.path}: t = {t:g} s is past the end of the run (last snapshot at {self.times[-1]:g} s)")
        return int(np.argmin(np.abs(self.times - t)))

    def pressure(self, i: int) -> np.ndarray:
        """Pressure (Pa) of snapshot i."""
        return _read(self.path / "particles.h5", lambda f: f["snapshots"][self.snapshot_names[i]]["pressure"][()])


def _read(path: Path, fn):
    try:
        with h5py.File(path, "r") as f:
            return fn(f)
    except (OSError, KeyError, ValueError) as exc:
        raise PostprocessError(f"{path}: cannot read HDF5 file (truncated or corrupt?): {_first_line(exc)}") from None


def _first_line(exc: Exception) -> str:
    s = str(exc).strip().splitlines()
    return s[0] if s else type(exc).__name__


def load_run(path: str | Path) -> Run:
    """Read a run directory; raises PostprocessError naming what is wrong."""
    path = Path(path)
    if not path.is_dir():
        raise PostprocessError(f"{path}: not a run directory (does not exist)")
    for name in ("case.toml", "run.json", "particles.h5"):
        if not (path / name).is_file():
            raise PostprocessError(f"{path}: not a complete run directory: {name} is missing")
    try:
        case = load_case(path / "case.toml")
        raw_case = tomllib.loads((path / "case.toml").read_text())
    except CaseError as exc:
        raise PostprocessError(str(exc)) from None
    try:
        manifest = json.loads((path / "run.json").read_text())
    except (OSError, ValueError) as exc:
        raise PostprocessError(f"{path / 'run.json'}: cannot read manifest: {_first_line(exc)}") from None

    def read(f):
        if "particles" not in f or "snapshots" not in f:
            raise KeyError("missing /particles or /snapshots group")
        material = f["particles/material"][()]
        kind = f["particles/kind"][()]
        names = [s.decode() if isinstance(s, bytes) else str(s) for s in f["particles"].attrs["material_names"]]
        snaps = sorted(f["snapshots"])
        if not snaps:
            raise KeyError("no snapshots")
        times, steps, status, pos, vel, frozen, used, skipped = [], [], [], [], [], [], [], []
        for s in snaps:
            g = f["snapshots"][s]
            if ("complete" in g.attrs and int(g.attrs["complete"]) != 1) or \
                    not all(k in g for k in ("position", "velocity", "pressure")):
                skipped.append(s)
                continue
            used.append(s)
            times.append(float(g.attrs["time"]))
            steps.append(int(g.attrs.get("step", -1)))
            st = g.attrs.get("status", "ok")
            status.append(st.decode() if isinstance(st, bytes) else str(st))
            pos.append(g["position"][()])
            vel.append(g["velocity"][()])
            frozen.append(g["frozen"][()].astype(bool) if "frozen" in g else np.zeros(len(kind), dtype=bool))
        if not used:
            raise KeyError("no complete snapshot")
        return material, kind, names, used, skipped, times, steps, status, np.array(pos), np.array(vel), np.array(frozen)

    material, kind, names, snaps, skipped, times, steps, status, pos, vel, frozen = _read(path / "particles.h5", read)
    if names != case.material_names:
        raise PostprocessError(f"{path / 'particles.h5'}: material names {names!r} do not match case.toml's "
                               f"{case.material_names!r} (a damaged file, or files of different runs)")
    if pos.shape[1] != material.shape[0]:
        raise PostprocessError(f"{path / 'particles.h5'}: position has {pos.shape[1]} particles, material {material.shape[0]}")
    return Run(path, case, raw_case, manifest, material, kind, names, np.array(times), np.array(steps), status,
               pos, vel, frozen, snaps, skipped)
