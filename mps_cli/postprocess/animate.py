"""`mps animate`: a GIF (or MP4) of a run's particles, one frame per HDF5 snapshot.

The drawing is plots.py's particle picture (discs of diameter l0, walls in grey,
material colours and legend, or a pressure / speed colour bar), kept in one
figure whose particles are moved from frame to frame. Colour limits are fixed
over the whole movie so that frames compare.
"""

from __future__ import annotations

import math
import os
import subprocess
from pathlib import Path

import numpy as np

from .rundir import PostprocessError, load_run

COLOURINGS = ("material", "pressure", "speed")
FORMATS = (".gif", ".mp4")
WIDTH_IN = 8.0  # figure width (in); the height follows the tank's aspect


def parse_times(text: str | None) -> tuple[float, float] | None:
    """'T0,T1' (s) as (T0, T1); None for None or ''."""
    if text is None or not text.strip():
        return None
    parts = [s for s in text.replace(",", " ").split()]
    try:
        t0, t1 = (float(s) for s in parts)
    except ValueError:
        raise PostprocessError(f"--times: {text!r} is not T0,T1 (two times in s, T0 <= T1)") from None
    if not (math.isfinite(t0) and math.isfinite(t1)) or t0 > t1:
        raise PostprocessError(f"--times: {text!r} is not T0,T1 (two finite times in s, T0 <= T1)")
    return t0, t1


def parse_number(option: str, text, kind=float, allowed: str = ""):
    """An option's value as `kind` (int or float); a one-line PostprocessError naming the option otherwise."""
    try:
        v = kind(text)
    except (TypeError, ValueError):
        raise PostprocessError(f"{option}: {text!r} is not {'a whole number' if kind is int else 'a number'}"
                               + (f"; allowed: {allowed}" if allowed else "")) from None
    if kind is float and not math.isfinite(v):
        raise PostprocessError(f"{option}: {text!r} is not a finite number" + (f"; allowed: {allowed}" if allowed else ""))
    return v


def frame_indices(run, every: int, times: tuple[float, float] | None) -> list[int]:
    """Indices of every `every`-th snapshot with time within [T0, T1] (s, inclusive; all if None)."""
    t = run.times
    if times is None:
        sel = list(range(len(t)))
    else:
        t0, t1 = times
        tol = 1e-6 * max(1.0, abs(t0), abs(t1))
        sel = [i for i in range(len(t)) if t0 - tol <= t[i] <= t1 + tol]
    if not sel:
        raise PostprocessError(f"{run.path}: no snapshot within --times {times[0]:g},{times[1]:g} s "
                               f"(the run has {len(t)} from {t[0]:g} to {t[-1]:g} s)")
    return sel[::every]


def colour_limits(values: list[np.ndarray], colour: str) -> tuple[float, float]:
    """Fixed colour range over the movie from the frames' fluid values: pressure 0 to the 99th percentile of the
    frames' maximum pressures (Pa); speed 0 to the 99th percentile of all fluid speeds in all frames (m/s)."""
    if colour == "pressure":
        vmax = float(np.percentile([float(v.max()) if v.size else 0.0 for v in values], 99))
    else:
        v = np.concatenate(values)
        vmax = float(np.percentile(v, 99)) if v.size else 1.0
    return 0.0, vmax if vmax > 0 and math.isfinite(vmax) else 1.0


def _decimals(times: np.ndarray) -> int:
    """Decimals (1 to 3) that show every frame time exactly, if three suffice."""
    for d in (1, 2, 3):
        if np.all(np.abs(times * 10**d - np.round(times * 10**d)) < 1e-6 * 10**d):
            return d
    return 3


def _touching(ax, l0: float, collections):
    """Disc diameter l0 + 1 pixel (m) at the figure's dpi: antialiased discs of a few pixels drawn at exactly l0
    leave white gaps (and a speckle that bloats a GIF); one pixel more makes neighbours touch."""
    px_per_m = abs(float(np.diff(ax.transData.transform([[0.0, 0.0], [1.0, 0.0]])[:, 0])[0]))
    d = l0 + (1.0 / px_per_m if px_per_m > 0 else 0.0)
    for c in collections:
        n = len(c.get_offsets())
        c.set_widths(np.full(n, d))
        c.set_heights(np.full(n, d))


def _writer(out: Path, fps: float):
    from matplotlib import animation

    if out.suffix.lower() == ".mp4":
        if not animation.writers.is_available("ffmpeg"):
            raise PostprocessError(f"--out: {out}: writing .mp4 needs ffmpeg, which is not on PATH; "
                                   "install ffmpeg, or write a .gif")
        return animation.FFMpegWriter(fps=fps, codec="h264", extra_args=["-pix_fmt", "yuv420p"])
    return animation.PillowWriter(fps=fps)


def write_animation(run_dir, out=None, colour: str = "material", fps: float = 10.0, every: int = 1,
                    times: tuple[float, float] | None = None, dpi: float = 80.0, overwrite: bool = False,
                    ) -> tuple[Path, int]:
    """Write an animation of the particles of run directory `run_dir`; returns (path, number of frames).

    out: .gif (Pillow) or .mp4 (ffmpeg) file, default RUN_DIR/post/animation.gif; colour: 'material'
    (categorical, legend), 'pressure' (Pa) or 'speed' (m/s) with a colour bar whose range is fixed over the
    movie (see :func:`colour_limits`); fps: frames per second (> 0); every: every K-th snapshot (>= 1);
    times: (T0, T1) s, the snapshots animated (default all); dpi: pixels per inch of the 8 in wide figure
    (80 gives 640 px); overwrite: replace an existing `out`. Incomplete snapshots (a killed run) are skipped;
    an incomplete run animates the snapshots it has. Raises PostprocessError (one line) for bad input.
    """
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from . import plots as pl

    if colour not in COLOURINGS:
        raise PostprocessError(f"--colour: {colour!r} is not a colouring; allowed: {', '.join(COLOURINGS)}")
    if not (isinstance(every, int) and every >= 1):
        raise PostprocessError(f"--every: {every!r} is too small; allowed: a whole number >= 1 (every K-th snapshot)")
    if not (math.isfinite(fps) and fps > 0):
        raise PostprocessError(f"--fps: {fps:g} is not > 0; allowed: a number > 0 (frames per second)")
    if not (math.isfinite(dpi) and 10 <= dpi <= 1000):
        raise PostprocessError(f"--dpi: {dpi:g} is out of range; allowed: 10 to 1000 (pixels per inch)")
    run_dir = Path(run_dir)
    out = Path(out) if out is not None else run_dir / "post" / "animation.gif"
    if out.suffix.lower() not in FORMATS:
        raise PostprocessError(f"--out: {out}: unknown format {out.suffix or '(no extension)'!r}; allowed: .gif, .mp4")
    if out.is_dir():
        raise PostprocessError(f"--out: {out}: is a directory; give a .gif or .mp4 file")
    if out.exists() and not overwrite:
        raise PostprocessError(f"{out}: exists; use --overwrite to replace it")
    writer = _writer(out, fps)
    run = load_run(run_dir)
    indices = frame_indices(run, every, times)

    lo, hi = pl.particle_bounds(run, run.position[indices])
    pos = pl.view(run, run.position[indices])
    aspect = (hi[1] - lo[1]) / (hi[0] - lo[0])
    height = min(8.0, max(2.5, 0.8 * WIDTH_IN * aspect + 1.0))  # axes ~80 % of the width, + room for labels
    fig = Figure(figsize=(WIDTH_IN, height), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    walls = pl.add_walls(ax, run, pos[0])
    fluid = run.fluid
    if colour == "material":
        ec = pl.add_discs(ax, run, pos[0], fluid, colours=pl.fluid_material_colours(run))
        fig.legend(handles=pl.material_handles(run), fontsize=8, loc="outside right upper", frameon=False)
        values = None
    else:
        label = pl.COLOURINGS_UNITS[colour]
        values = [pl.fluid_values(run, i, colour)[0] for i in indices]
        vmin, vmax = colour_limits(values, colour)
        ec = pl.add_discs(ax, run, pos[0], fluid, values=values[0], cmap="viridis", vmin=vmin, vmax=vmax)
        fig.colorbar(ec, ax=ax, label=label, shrink=0.9, extend="max")
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)", fontsize=9)
    ax.set_ylabel(pl.vertical_label(run), fontsize=9)
    ax.tick_params(labelsize=8)
    name = run.case.name if run.path.name == run.case.name else f"{run.case.name} (run {run.path.name})"
    if not run.completed:
        name += f", incomplete run ({run.manifest.get('status', 'unknown')})"
    ax.set_title(name, loc="left", fontsize=9)
    d = _decimals(run.times[indices])
    stamp = ax.set_title(f"t = {run.times[indices[0]]:.{d}f} s", loc="right", fontsize=10, family="monospace")

    tmp = out.with_name(f".{out.stem}.partial{out.suffix}")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        with writer.saving(fig, str(tmp), dpi):
            fig.canvas.draw()
            fig.set_layout_engine(None)  # keep the first frame's layout for all (and no layout pass per frame)
            _touching(ax, run.l0, (walls, ec))
            for k, i in enumerate(indices):
                if k:
                    ec.set_offsets(pos[k][fluid, :2])
                    if values is not None:
                        ec.set_array(values[k])
                    stamp.set_text(f"t = {run.times[i]:.{d}f} s")
                writer.grab_frame()
        os.replace(tmp, out)
    except OSError as exc:
        raise PostprocessError(f"{out}: cannot write the animation ({exc.strerror or exc})") from None
    except subprocess.CalledProcessError as exc:  # ffmpeg failed
        raise PostprocessError(f"{out}: ffmpeg failed (exit status {exc.returncode})") from None
    finally:
        tmp.unlink(missing_ok=True)
    return out, len(indices)
