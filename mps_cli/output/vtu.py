"""VTU particle files (meshio) and the ParaView ``.pvd`` collection of them.

Each snapshot becomes ``vtu/<case>_NNNNNN.vtu``: particles as VTK vertex
cells, every field as point data (material, kind and, with rigid bodies, body as
integer fields), 2D
positions padded with z = 0. The ``.pvd`` file is rewritten after every
snapshot, so ParaView opens the whole series (with its times) at any moment.
"""

from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import quoteattr

import meshio
import numpy as np


def write_vtu(path: Path, position: np.ndarray, fields: dict[str, np.ndarray]) -> None:
    n, dim = position.shape
    pts = np.zeros((n, 3))
    pts[:, :dim] = position
    point_data = {}
    for k, v in fields.items():
        v = np.asarray(v)
        if v.ndim == 3:  # a dim x dim tensor per particle: padded to 3 x 3, the 9 components ParaView reads
            pad = np.zeros((n, 3, 3), dtype=v.dtype)
            pad[:, : v.shape[1], : v.shape[2]] = v
            v = pad.reshape(n, 9)
        elif v.ndim == 2 and v.shape[1] < 3:
            pad = np.zeros((n, 3), dtype=v.dtype)
            pad[:, : v.shape[1]] = v
            v = pad
        if v.dtype == np.bool_:
            v = v.astype(np.int8)
        point_data[k] = v
    cells = [("vertex", np.arange(n, dtype=np.int64).reshape(-1, 1))]
    meshio.write(str(path), meshio.Mesh(pts, cells, point_data=point_data), binary=True)


class VTUSeries:
    def __init__(self, directory: Path, case_name: str):
        self.dir = Path(directory)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.name = case_name
        self.entries: list[tuple[float, str]] = []
        self.pvd = self.dir / f"{case_name}.pvd"

    def resume(self, times: list[float]) -> None:
        """Continue a series whose snapshots 0..len(times)-1 are kept: drop later files, rewrite the .pvd."""
        keep = len(times)
        self.entries = [(t, f"{self.name}_{i:06d}.vtu") for i, t in enumerate(times)]
        for f in self.dir.glob(f"{self.name}_*.vtu"):
            tail = f.stem[len(self.name) + 1:]
            if tail.isdigit() and int(tail) >= keep:
                f.unlink()
        self._write_pvd()

    def write(self, index: int, time: float, position, fields) -> Path:
        fname = f"{self.name}_{index:06d}.vtu"
        write_vtu(self.dir / fname, position, fields)
        self.entries.append((time, fname))
        self._write_pvd()
        return self.dir / fname

    def _write_pvd(self):
        lines = ['<?xml version="1.0"?>', '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">', "  <Collection>"]
        for t, f in self.entries:
            lines.append(f'    <DataSet timestep="{t:.9g}" group="" part="0" file={quoteattr(f)}/>')
        lines += ["  </Collection>", "</VTKFile>", ""]
        tmp = self.pvd.with_suffix(".pvd.tmp")
        tmp.write_text("\n".join(lines))
        tmp.replace(self.pvd)


def particle_fields(particles_static: dict, snap: dict) -> dict[str, np.ndarray]:
    """The point data of one snapshot: every snapshot field but position, plus material and kind."""
    fields = {k: v for k, v in snap.items() if k not in ("position", "neighbour_reference")}
    fields["material"] = particles_static["material"].astype(np.int32)
    fields["kind"] = particles_static["kind"].astype(np.int32)
    if "body" in particles_static:  # rigid bodies: body index per particle, -1 off the bodies
        fields["body"] = particles_static["body"].astype(np.int32)
    return fields
