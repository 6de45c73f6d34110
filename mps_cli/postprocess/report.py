"""`mps postprocess`: every output of one run directory, and the comparison of several.

One run, into RUN_DIR/post/ (or --out):

    curves.csv, curves.png        front, residual column height, kinetic energy, max speed vs time
    dambreak.png                  Z and H/L vs T beside the reference data (cases with reference.column_width)
    displacement.csv, .png        surface displacement of the initial top row per time (Fig. 3a)
    profile.csv, .png             sand-surface profile, initial and per time (Fig. 3b)
    particles_t<t>_<colour>.png   particle pictures (Fig. 2)
    forces_<name>.png             with rigid bodies: the force components and moment of each body against time
    line_force_<name>.csv, .png   with piles (vertical cylinders in 3D): the force per unit length against height
                                  at each time (the mean over the output interval before it; bodies.py)
    summary.json                  derived numbers beside the paper's and the experiment's (bodies: the force means
                                  over the last half of the run, forces.py)

Several runs (--compare), into --out (default: <parent of the first run>/compare/):

    compare.csv                   one row per run: varied parameters, derived numbers, completed flag
    compare_curves.png, compare_dambreak.png, compare_lateral.png
"""

from __future__ import annotations

import csv
import json
import math
import shlex
from pathlib import Path

import numpy as np

from . import forces as fo
from . import front as fr
from . import lateral as lt
from .deposit import STOP_SPEED
from .rundir import PostprocessError, Run, _read, load_run
from .stress import STOPPED_DEAD

COLOURINGS = ("material", "pressure", "speed")


def ttag(t: float) -> str:
    """Time (s) as a short tag for file and column names: 1.0, 1.5, 0.15."""
    s = f"{t:.6f}".rstrip("0")
    return s + "0" if s.endswith(".") else s


def _num(v):
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def resolve_times(run: Run, times: list[float] | None, warn=None) -> list[int]:
    """Snapshot indices for requested times (error past the end), else the case's [postprocess].times
    (those past the end of the run dropped with a warning), else four evenly spaced snapshots."""
    if times:
        return [run.index_at(t) for t in times]
    default = run.case.postprocess.get("times")
    if default:
        out = []
        for t in default:
            try:
                out.append(run.index_at(float(t)))
            except PostprocessError as exc:
                if warn:
                    warn(f"warning: {exc}; skipped")
        return out
    return sorted(set(np.linspace(0, len(run.times) - 1, 4).round().astype(int).tolist()))


def _write_csv(path: Path, header: list[str], columns: list[np.ndarray]):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for row in zip(*columns):
            w.writerow(["" if (isinstance(v, float) and math.isnan(v)) else f"{v:.6g}" for v in map(float, row)])


def analyse_run(run: Run, indices: list[int]) -> dict:
    """All derived numbers and curves of a run: {"curves", "dambreak" (or None), "lateral" (or None), "config"}."""
    curves = fr.generic_curves(run)
    dam = fr.dambreak_errors(curves["T"], curves["Z"]) if "Z" in curves else None
    cfg = lt.lateral_config(run)
    lat = lt.analyse(run, cfg, indices) if cfg is not None else None
    return {"curves": curves, "dambreak": dam, "lateral": lat, "config": cfg, "bodies": fo.body_forces(run)}


def summary_of(run: Run, indices: list[int], a: dict) -> dict:
    """The summary.json content."""
    c = a["curves"]
    s = {
        "run": run.path.name, "case": run.case.name, "completed": run.completed,
        "status": run.manifest.get("status"), "simulated_time_s": float(run.times[-1]),
        "snapshots": len(run.times), "times_s": [float(run.times[i]) for i in indices],
        "generic": {
            "front_m_end": _num(c["front"][-1]), "column_height_m_end": _num(c["column_height"][-1]),
            "kinetic_energy_end": _num(c["kinetic_energy"][-1]), "max_speed_m_s_max": _num(c["max_speed"].max()),
            "max_material_speed_m_s_end": _num(c["max_speed_material"][-1]),
            "p99_material_speed_m_s_end": _num(c["p99_speed_material"][-1]),
            "max_material_rate_m_s_end": _num(c["max_rate_material"][-1]),
            "p99_material_rate_m_s_end": _num(c["p99_rate_material"][-1]),
            "rate_window_s": c["rate_window"],
            "definitions": "front: most advanced particle attached to the bulk within 3 l0 of the floor, + l0/2; "
                           "column height: highest particle within 2 l0 of the wall behind, + l0/2; "
                           "kinetic energy: sum rho l0^d |u|^2 / 2 of the fluid (J/m in 2D); "
                           "max material speed: fastest particle of the [postprocess] material in the last snapshot; "
                           "p99 material speed: the 99th percentile of that material's particle speeds there; "
                           "material rate: |x(t) - x(t - W)| / W of each particle of that material, W = rate_window_s "
                           "(the mean velocity over the last W s: the particle noise averages out), max and 99th "
                           "percentile at the end",
        },
    }
    if a["dambreak"] is not None:
        s["dambreak"] = {**{k: _num(v) for k, v in a["dambreak"].items()}, "window_T": list(fr.ERROR_WINDOW),
                         "definition": "mean |Z(T_ref) - Z_ref| / Z_ref over reference points with T in window_T; "
                                       f"shifted: simulated T + {fr.GATE_SHIFT}"}
    if a["lateral"] is not None:
        s["lateral"] = {
            "config": a["config"].as_dict(),
            "definitions": {k: lt.DEFINITIONS[k] for k in ("disp_a", "disp_near_a", "plateau", "slope")},
            "metrics": [{k: (_num(v) if not isinstance(v, str) else v) for k, v in m.items()} for m in a["lateral"]["metrics"]],
        }
    stop = _stopped(run, s["generic"])
    if stop is not None:
        s["stopped"] = stop
    if a.get("bodies"):
        s["bodies"] = {**fo.summary(a["bodies"]),
                       "definition": "time-mean of each column of forces_<name>.csv over the last half of the run "
                                     "(t >= t_end / 2); fx = fx_p + fx_v, fy = fy_p + fy_v; force of the fluid on the "
                                     "body, N/m (per metre in 2D), moment about its current centre N m/m"}
    return s


def _stopped(run: Run, g: dict) -> dict | None:
    """The project's "stopped" measure for a granular or elasto-plastic [postprocess] material (None otherwise):
    the 99th percentile of its grains' mean speed over the last rate window (generic curves) below 1 mm/s
    (deposit.STOP_SPEED, granular) or 0.1 mm/s ("stopped dead", stress.STOPPED_DEAD, elasto-plastic); with the
    fraction of the elasto-plastic grains on the yield surface in the last snapshot."""
    name = run.case.postprocess.get("material") if run.case.postprocess else None
    mats = {m.name: m for m in run.case.materials}
    m = mats.get(name) if name else next((x for x in run.case.materials if x.rheology.granular or
                                         x.rheology.elastoplastic), None)
    if m is None or not (m.rheology.granular or m.rheology.elastoplastic):
        return None
    p99 = g.get("p99_material_rate_m_s_end")
    limit = STOPPED_DEAD if m.rheology.elastoplastic else STOP_SPEED
    out = {"material": m.name, "stopped": None if p99 is None else bool(p99 < limit), "p99_mean_speed_m_s": p99,
           "limit_m_s": limit, "window_s": g["rate_window_s"],
           "definition": "stopped: the 99th percentile of the material's grains' mean speed over the last window_s "
                         "below limit_m_s (granular: 1 mm/s; elasto-plastic: 0.1 mm/s, stopped dead)"}
    if m.rheology.elastoplastic:
        grains = run.material_mask(m.name)

        def read(f):
            g_ = f["snapshots"][run.snapshot_names[-1]]
            return g_["yield_ratio"][()] if "yield_ratio" in g_ else None

        r = _read(run.path / "particles.h5", read)
        out["yielded_fraction_end"] = None if r is None else float(np.mean(r[grains] < 1.0))
    return out


def table(summary: dict) -> str:
    """The printed table of a summary: each quantity beside the paper's and the experiment's value."""
    lines = []
    lat = summary.get("lateral")
    if lat:
        lines.append(f"{'t (s)':>6}  {'quantity':<25} {'this run':>9} {'paper MPS':>10} {'diff':>8} {'experiment':>11} {'diff':>8}")
        for m in lat["metrics"]:
            for k, q in enumerate(lt.QUANTITIES):
                unit = lt.QUANTITIES[q][2]

                def f(v, signed=False):
                    if v is None:
                        return "-"
                    return f"{v:+.3f}" if signed and unit == "m" else (f"{v:+.1f}" if signed else (f"{v:.3f}" if unit == "m" else f"{v:.1f}"))

                t = f"{m['time']:6.2f}" if k == 0 else " " * 6
                lines.append(f"{t}  {lt.LABELS[q] + ' (' + unit + ')':<25} {f(m[q]):>9} {f(m[q + '_paper']):>10} "
                             f"{f(m[q + '_diff_paper'], True):>8} {f(m[q + '_experiment']):>11} {f(m[q + '_diff_experiment'], True):>8}")
                if q == "disp_a" and m.get("disp_near_a") is not None:  # the same off the corner (no reference)
                    lines.append(f"{' ' * 6}  {lt.LABELS['disp_near_a'] + ' (m)':<25} {f(m['disp_near_a']):>9}")
        cfg = lat["config"]
        lines.append(f"windows (m behind A): at A {cfg['a_window_m_behind_a']}, near A "
                     f"{cfg.get('near_a_window_m_behind_a', '-')}, slope {cfg['slope_window_m_behind_a']}, plateau "
                     f"{cfg['plateau_window_m_behind_a']}; experiment: final values")
    g = summary["generic"]
    lines.append(f"end of run t = {summary['simulated_time_s']:g} s ({summary['status']}): front {g['front_m_end']:.4f} m, "
                 f"column height {g['column_height_m_end']:.4f} m, max speed over the run {g['max_speed_m_s_max']:.3f} m/s, "
                 f"fastest particle of the [postprocess] material at the end {g['max_material_speed_m_s_end'] * 1e3:.2f} mm/s "
                 f"(99th percentile {g['p99_material_speed_m_s_end'] * 1e3:.2f} mm/s)")
    if g.get("max_material_rate_m_s_end") is not None:
        lines.append(f"mean velocity of that material over the last {g['rate_window_s']:g} s: fastest particle "
                     f"{g['max_material_rate_m_s_end'] * 1e3:.2f} mm/s (99th percentile "
                     f"{g['p99_material_rate_m_s_end'] * 1e3:.2f} mm/s)")
    st = summary.get("stopped")
    if st and st["stopped"] is not None:
        lines.append(f"{st['material']}: {'stopped' if st['stopped'] else 'not stopped'} (99th percentile of the mean "
                     f"speed over the last {st['window_s']:g} s {st['p99_mean_speed_m_s'] * 1e3:.3f} mm/s, limit "
                     f"{st['limit_m_s'] * 1e3:g} mm/s)" + ("" if st.get("yielded_fraction_end") is None else
                     f"; {100 * st['yielded_fraction_end']:.0f}% of its grains on the yield surface at the end"))
    if summary.get("bodies"):
        lines += fo.table_lines({k: v for k, v in summary["bodies"].items() if k != "definition"})
    d = summary.get("dambreak")
    if d and d["error_martin_moyce"] is None:  # a short run: it ends before the references' window
        lines.append(f"dam-break front: no error against the references (the run ends before T = {d['window_T'][0]:g})")
    elif d:
        def e(k):
            return "n/a" if d[k] is None else f"{d[k]:.3f}"

        lines.append(f"dam-break front, mean |dZ|/Z over T in {d['window_T']}: Martin & Moyce {e('error_martin_moyce')} "
                     f"(T + {fr.GATE_SHIFT}: {e('error_martin_moyce_shifted')}), Koshizuka & Oka MPS {e('error_koshizuka_oka')}")
    return "\n".join(lines)


def postprocess_run(run_dir, times: list[float] | None = None, out=None, colourings=("material",), echo=print,
                    warn=None, plots: bool = True, note=None) -> dict:
    """Write every output of one run directory (see the module docstring); returns the summary. ``echo`` gets
    the table, ``warn`` the warnings, ``note`` where the outputs went (the command sends the last two to stderr, so
    a table redirected to a file holds no machine path)."""
    from . import plots as pl

    run = load_run(run_dir)
    if run.skipped and warn:
        warn(f"warning: {run.path / 'particles.h5'}: skipped incomplete snapshot(s) {', '.join(run.skipped)}")
    bad = [c for c in colourings if c not in COLOURINGS]
    if bad:
        raise PostprocessError(f"unknown colouring {bad[0]!r}; choose from {', '.join(COLOURINGS)}")
    indices = resolve_times(run, times, warn)
    out = Path(out) if out else run.path / "post"
    out.mkdir(parents=True, exist_ok=True)
    a = analyse_run(run, indices)
    c = a["curves"]
    keys = [k for k in ("time", "front", "column_height", "kinetic_energy", "max_speed", "max_speed_material",
                        "p99_speed_material", "max_rate_material", "p99_rate_material", "T", "Z", "H_over_L") if k in c]
    names = {"time": "time_s", "front": "front_m", "column_height": "column_height_m", "kinetic_energy": "kinetic_energy_J",
             "max_speed": "max_speed_m_s", "max_speed_material": "max_material_speed_m_s",
             "p99_speed_material": "p99_material_speed_m_s", "max_rate_material": "max_material_rate_m_s",
             "p99_rate_material": "p99_material_rate_m_s", "T": "T", "Z": "Z", "H_over_L": "H_over_L"}
    _write_csv(out / "curves.csv", [names[k] for k in keys], [c[k] for k in keys])
    title = run.case.name if run.path.name == run.case.name else f"{run.case.name} (run {run.path.name})"
    if plots:
        pl.plot_curves(out / "curves.png", {run.name: c}, title)
        if a["dambreak"] is not None:
            pl.plot_dambreak(out / "dambreak.png", {run.name: c}, title)
    lat = a["lateral"]
    if lat is not None:
        tcols = [f"t={ttag(m['time'])}" for m in lat["metrics"]]
        _write_csv(out / "displacement.csv", ["distance_from_upstream_m", "x0_m"] + [f"displacement_m_{t}" for t in tcols],
                   [lat["distance"], lat["x0"], *lat["displacement"]])
        _write_csv(out / "profile.csv", ["x_m", "distance_from_upstream_m", "elevation_m_t=0"] + [f"elevation_m_{t}" for t in tcols],
                   [lat["profile_x"], np.abs(lat["profile_x"] - a["config"].upstream_end), *lat["profile"]])
        if plots:
            pl.plot_displacement(out / "displacement.png", lat, a["config"], run.case.reference, title)
            pl.plot_profile(out / "profile.png", lat, a["config"], run.case.reference, title)
    for name, lf in fo.pile_line_forces(run).items():
        cols, profiles = [lf["z"]], {}
        for i in indices:
            cols += [lf[k][i] for k in ("fx", "fy", "fx_p", "fx_v")]
            profiles[run.times[i]] = (lf["fx"][i], lf["fy"][i])
        _write_csv(out / f"line_force_{name}.csv", ["z_m"] + [f"{k}_N_per_m_t={ttag(run.times[i])}" for i in indices
                                                            for k in ("fx", "fy", "fx_p", "fx_v")], cols)
        if plots:
            pl.plot_line_force(out / f"line_force_{name}.png", lf["z"], profiles, name, title,
                               run.case.time.output_interval)
    if plots:
        for name, f in a["bodies"].items():
            pl.plot_forces(out / f"forces_{name}.png", f, name, title)
        for i in indices:
            for col in colourings:
                pl.plot_particles(out / f"particles_t{ttag(run.times[i])}_{col}.png", run, i, col,
                                  f"{title}, t = {run.times[i]:g} s")
    summary = summary_of(run, indices, a)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if echo:
        echo(table(summary))
    if note:
        note(f"outputs in {out}")
    return summary


# --------------------------------------------------------------------------
# Several runs
# --------------------------------------------------------------------------
def _flatten(d, prefix=""):
    out = {}
    if isinstance(d, dict):
        for k, v in d.items():
            out.update(_flatten(v, f"{prefix}{k}."))
    elif isinstance(d, list) and d and all(isinstance(v, dict) for v in d):
        for i, v in enumerate(d):
            out.update(_flatten(v, f"{prefix[:-1]}[{i}]."))
    else:
        out[prefix[:-1]] = d
    return out


def override_keys(manifest: dict) -> list[str]:
    """Dotted keys a run overrode: run.json 'overrides' (list of KEY=VALUE or a table) and the command's --set / --end-time."""
    keys = []
    ov = manifest.get("overrides")
    if isinstance(ov, dict):
        keys += list(_flatten(ov))
    elif isinstance(ov, list):
        keys += [str(s).split("=", 1)[0].strip() for s in ov]
    cmd = manifest.get("command") or []
    if isinstance(cmd, str):
        cmd = shlex.split(cmd)
    for k, a in enumerate(cmd):
        if a == "--set" and k + 1 < len(cmd):
            keys.append(cmd[k + 1].split("=", 1)[0].strip())
        elif a.startswith("--set="):
            keys.append(a[6:].split("=", 1)[0].strip())
        elif a == "--end-time" or a.startswith("--end-time="):
            keys.append("time.end_time")
    return list(dict.fromkeys(keys))


def _fmt(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float):
        return "" if math.isnan(v) else f"{v:.6g}"
    if isinstance(v, list):
        return json.dumps(v)
    return str(v)


def compare_runs(run_dirs, times: list[float] | None = None, out=None, echo=print, plots: bool = True,
                 warn=None, note=None) -> list[dict]:
    """Overlay the curves of several runs and write compare.csv (one row per run); returns the rows.

    A run directory that cannot be read (a sweep member that never started, say) gets a row with
    completed = false and its error, and a warning; it is an error only if no run can be read.
    """
    from . import plots as pl

    runs, broken = [], []
    for d in run_dirs:
        try:
            runs.append(load_run(d))
        except PostprocessError as exc:
            broken.append({"run": Path(d).name, "path": str(d), "completed": False, "status": "unreadable",
                           "error": str(exc)})
            if warn:
                warn(f"warning: {exc}")
    if not runs:
        raise PostprocessError(broken[0]["error"] if broken else "--compare needs at least one run directory")
    if not times:
        times = [float(t) for t in runs[0].case.postprocess.get("times", [])] or [float(runs[0].times[-1])]
    out = Path(out) if out else runs[0].path.parent / "compare"
    out.mkdir(parents=True, exist_ok=True)
    flat = [_flatten(r.raw_case) for r in runs]
    keys = set()
    for r in runs:
        keys.update(override_keys(r.manifest))
    allkeys = set().union(*flat)
    keys.update(k for k in allkeys if len({json.dumps(f.get(k), sort_keys=True) for f in flat}) > 1)
    keys -= {"case.description"}
    varied = sorted(keys)
    rows, curves, lateral = [], {}, {}
    for r, f in zip(runs, flat):
        idx = [r.index_at(t) for t in times if t <= r.times[-1] + 1e-6 * max(1.0, t)]
        a = analyse_run(r, idx)
        row = {"run": r.name, "path": str(r.path), "completed": r.completed, "status": r.manifest.get("status"),
               "simulated_time_s": float(r.times[-1]), "wall_seconds": r.manifest.get("wall_seconds")}
        for k in varied:
            row[k] = f.get(k)
        if a["lateral"] is not None:
            lateral[r.name] = (a["lateral"], a["config"])
            by_t = {round(m["time"], 6): m for m in a["lateral"]["metrics"]}
            for t in times:
                m = by_t.get(round(float(r.times[r.index_at(t)]), 6)) if t <= r.times[-1] + 1e-6 else None
                for q in lt.QUANTITIES:
                    unit = lt.QUANTITIES[q][2]
                    row[f"{q}_{unit}_t={ttag(t)}"] = None if m is None else _num(m[q])
                    if q == "disp_a":  # the same off the sand's top corner, beside it
                        row[f"disp_near_a_m_t={ttag(t)}"] = None if m is None else _num(m.get("disp_near_a"))
        c = a["curves"]
        curves[r.name] = c
        row.update({"front_m_end": _num(c["front"][-1]), "column_height_m_end": _num(c["column_height"][-1]),
                    "max_speed_m_s_max": _num(c["max_speed"].max()),
                    "max_material_speed_m_s_end": _num(c["max_speed_material"][-1]),
                    "p99_material_speed_m_s_end": _num(c["p99_speed_material"][-1]),
                    "max_material_rate_m_s_end": _num(c["max_rate_material"][-1]),
                    "p99_material_rate_m_s_end": _num(c["p99_rate_material"][-1])})
        if a["dambreak"] is not None:
            row.update({k: _num(v) for k, v in a["dambreak"].items()})
        rows.append(row)
    rows += broken
    header = list(dict.fromkeys(k for row in rows for k in row))
    with open(out / "compare.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for row in rows:
            w.writerow([_fmt(row.get(k)) for k in header])
    if plots:
        title = "comparison: " + ", ".join(r.name for r in runs)
        pl.plot_curves(out / "compare_curves.png", curves, title)
        if all("Z" in c for c in curves.values()):
            pl.plot_dambreak(out / "compare_dambreak.png", curves, title)
        if lateral:
            pl.plot_compare_lateral(out / "compare_lateral.png", lateral, times, title)
    if echo:
        cols = ["run", "completed"] + varied + [k for k in header if k.startswith(("disp_a_", "disp_near_a_", "slope_",
                                                                                      "error_"))]
        echo("  ".join(cols))
        for row in rows:
            echo("  ".join(_fmt(row.get(k)) for k in cols))
    if note:
        note(f"outputs in {out}")
    return rows
