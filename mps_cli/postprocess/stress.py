"""Measures of the elasto-plastic sand's stress state (mps_cli/rheology/elastoplastic.py; docs/validation/elastoplastic.md).

A sand block at rest (cases/elastoplastic_at_rest.toml) is measured by:

- **K**, the coefficient of earth pressure sigma'_h / sigma'_v of its interior: the sums over the grains more than
  `margin` spacings from the tank's walls and floor and below the top `margin` spacings of the block, of
  sigma'_h = p' - s_xx and sigma'_v = p' - s_zz (effective stresses, compression positive; p' written with the
  snapshots as ``effective_pressure``, s as ``deviatoric_stress``); the ratio of sums weighs the deeper grains,
  which carry the most, more. In 3D sigma'_h is the mean of the two horizontal directions.
- **p99 mean speed**: the 99th percentile over all the grains of their mean speed over the `window` seconds before
  the snapshot (mps_cli/postprocess/deposit.p99_mean_speed), the project's measure of a stopped deposit; the
  elasto-plastic target of "stopped dead" is 0.1 mm/s, the granular models' 1 mm/s (deposit.STOP_SPEED).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .deposit import p99_mean_speed
from .rundir import PostprocessError, _read, load_run

STOPPED_DEAD = 1e-4  # m/s: the elasto-plastic sand's "stopped dead" (issue: elasto-plastic sand, item 1)


def stress_ratio(position: np.ndarray, stress: np.ndarray, p_eff: np.ndarray, mask: np.ndarray) -> float:
    """sum sigma'_h / sum sigma'_v over the particles of `mask` (module docstring); position (n, dim) m,
    stress (n, dim, dim) Pa deviatoric, p_eff (n,) Pa."""
    dim = position.shape[1]
    sv = p_eff - stress[:, dim - 1, dim - 1]
    sh = np.mean([p_eff - stress[:, a, a] for a in range(dim - 1)], axis=0)
    return float(sh[mask].sum() / sv[mask].sum())


def at_rest_state(run_dir: str | Path, t: float | None = None, material: str | None = None, margin: float = 3.0,
                  window: float = 1.0) -> dict:
    """{"time", "K", "p99_mean_speed" (m/s, NaN where no snapshot lies `window` s back), "yielded" (fraction of
    the interior grains with r < 1)} at the snapshot nearest to t (default the last) of an elasto-plastic run."""
    run = load_run(run_dir)
    case = run.case
    if material is None:
        names = [m.name for m in case.materials if m.rheology.elastoplastic]
        if not names:
            raise PostprocessError(f"{run.path}: no elastoplastic material in the run")
        material = names[0]
    i = len(run.times) - 1 if t is None else run.index_at(t)
    grains = run.material_mask(material)

    def read(f):
        g = f["snapshots"][run.snapshot_names[i]]
        if "deviatoric_stress" not in g:
            raise KeyError("no deviatoric_stress (not an elastoplastic run?)")
        return g["deviatoric_stress"][()], g["effective_pressure"][()], g["yield_ratio"][()]

    stress, p_eff, ratio = _read(run.path / "particles.h5", read)
    x = run.position[i]
    dim = x.shape[1]
    l0 = run.l0
    lo, hi = np.asarray(case.tank.min), np.asarray(case.tank.max)
    top = x[grains, dim - 1].max()
    inner = grains.copy()
    for a in range(dim - 1):
        inner &= (x[:, a] > lo[a] + margin * l0) & (x[:, a] < hi[a] - margin * l0)
    inner &= (x[:, dim - 1] > lo[dim - 1] + margin * l0) & (x[:, dim - 1] < top - margin * l0)
    if not inner.any():
        raise PostprocessError(f"{run.path}: no grains more than {margin:g} spacings inside the block")
    speeds = p99_mean_speed(run.times[: i + 1], [p[grains] for p in run.position[: i + 1]], window)
    return {"time": float(run.times[i]), "K": stress_ratio(x, stress, p_eff, inner),
            "p99_mean_speed": float(speeds[-1]), "yielded": float(np.mean(ratio[inner] < 1.0))}


def footing_pressure(run_dir: str | Path, body: str | None = None, material: str | None = None) -> dict:
    """The bearing pressure under a strip footing (a [[body]] box pushed down into an elasto-plastic soil) per
    snapshot: {"time" (S,) s, "settlement" (S,) m, "q_soil" (S,) Pa, "q_body" (S,) Pa, "width" m}. q_soil is the
    soil's own vertical stress p' - s_zz (compression positive) averaged over the soil particles under the base
    (within its width, less l0 at each edge, and within 1.5 l0 below it): the stress the footing carries, read from
    the soil. q_body is the force of forces_<name>.csv on the body (pressure and viscous pair terms, vertical) over
    its width: the solver's pair forces carry the pressure and the step's elastic increment, not the accumulated
    deviatoric stress, so it is a lower bound."""
    import csv

    run = load_run(run_dir)
    case = run.case
    b = case.bodies[0] if body is None else next(x for x in case.bodies if x.name == body)
    if material is None:
        material = next(m.name for m in case.materials if m.rheology.elastoplastic)
    grains = run.material_mask(material)
    l0 = run.l0
    dim = run.position.shape[2]
    width = b.max[0] - b.min[0]
    times, settle, q_soil = [], [], []
    for i, name in enumerate(run.snapshot_names):
        t = float(run.times[i])
        base = b.min[dim - 1] + b.displacement(t)[dim - 1]
        x = run.position[i]

        def read(f, name=name):
            g = f["snapshots"][name]
            return g["deviatoric_stress"][()], g["effective_pressure"][()]

        s, p_eff = _read(run.path / "particles.h5", read)
        under = grains & (x[:, 0] > b.min[0] + l0) & (x[:, 0] < b.max[0] - l0) & (x[:, dim - 1] < base) & \
            (x[:, dim - 1] > base - 1.5 * l0)
        times.append(t)
        settle.append(b.min[dim - 1] - base)
        q_soil.append(float(np.mean(p_eff[under] - s[under, dim - 1, dim - 1])) if under.any() else float("nan"))
    q_body = np.full(len(times), np.nan)
    path = run.path / f"forces_{b.name}.csv"
    if path.is_file():
        with open(path) as fh:
            rows = list(csv.DictReader(fh))
        if rows:
            t_f = np.array([float(r["t"]) for r in rows])
            fz = np.array([float(r["fy_p"]) + float(r["fy_v"]) for r in rows])
            q_body = np.interp(times, t_f, fz) / width
    return {"time": np.array(times), "settlement": np.array(settle), "q_soil": np.array(q_soil), "q_body": q_body,
            "width": width}
