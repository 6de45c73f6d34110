"""`mps export RUN_DIR --vtu`: (re)write the VTU + PVD series of a run from its particles.h5.

For runs made with ``output.vtu = false``, or whose vtu/ folder was deleted:
the files are the ones `mps run` would have written (same names, same point
data), so ParaView opens ``vtu/<case>.pvd`` as one time series.
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np

from .output.hdf5 import read_snapshots
from .output.vtu import VTUSeries

# the point data `mps run` writes, in its order (run.py); the rest of a snapshot is resume state
VTU_FIELDS = ("velocity", "pressure", "number_density", "free_surface", "frozen",
              "pore_pressure", "pore_pressure_ratio",  # liquefied materials only
              "effective_viscosity", "shear_strain")  # yield-stress materials only (rheology/)


class ExportError(RuntimeError):
    pass


def export_vtu(run_dir: Path, out: Path | None = None, overwrite: bool = False) -> tuple[Path, int]:
    """Write ``<out or RUN_DIR/vtu>/<case>_NNNNNN.vtu`` and ``<case>.pvd``; returns (pvd path, snapshots written)."""
    run_dir = Path(run_dir)
    h5 = run_dir / "particles.h5"
    if not h5.is_file():
        raise ExportError(f"{run_dir}: no particles.h5 (not a run directory?)")
    try:
        with h5py.File(h5, "r") as f:
            name = str(f.attrs.get("case", run_dir.name))
        static, snaps = read_snapshots(h5, fields=("position",) + VTU_FIELDS)
    except (OSError, KeyError) as exc:
        raise ExportError(f"{h5}: cannot be read as an mps particles file ({exc})") from None
    if not snaps:
        raise ExportError(f"{h5}: holds no complete snapshot")
    target = Path(out) if out else run_dir / "vtu"
    if target.exists() and any(target.glob("*.vtu")) and not overwrite:
        raise ExportError(f"{target} already holds VTU files; pass --overwrite to replace them")
    if target.exists():
        for old in list(target.glob(f"{name}_*.vtu")) + list(target.glob(f"{name}.pvd")):
            old.unlink()
    series = VTUSeries(target, name)
    for i, (t, _step, snap) in enumerate(snaps):
        fields = {k: snap[k] for k in VTU_FIELDS if k in snap}
        for k in ("free_surface", "frozen"):
            if k in fields:
                fields[k] = fields[k].astype(np.int8)
        fields["material"] = static["material"]
        fields["kind"] = static["kind"].astype(np.int32)
        if "body" in static:  # rigid bodies
            fields["body"] = static["body"]
        series.write(i, t, snap["position"], fields)
    return series.pvd, len(snaps)
