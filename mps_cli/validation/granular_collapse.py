"""Dry granular column collapse with the mu(I) rheology (cases/granular_collapse.toml: glass beads with the
parameters of Jop, Forterre & Pouliquen 2006): run-out, final height, deposit slope and stop time against the
published figures (mps_cli/data/granular_collapse.md, after Lube et al. 2005, Lajeunesse et al. 2005, Sarlin et al.
2021, Lagree et al. 2011).

A planar column L0 long and H0 = a L0 high is released from the back wall at t = 0 and measured by:

* the run-out r = (L_inf - L0) / L0 (L_inf: the deposit's edge, mps_cli/postprocess/deposit.deposit_front);
* the final height at the back wall H_inf (for a = 0.5 the top survives: H_inf = H0 within one spacing);
* the steepest local slope of the deposit's surface (a line through 11 columns, 10 l0, of the surface profile
  averaged over the run's last 0.5 s) against the repose angle atan(mu_s) + 2 deg;
* the stop time: the earliest snapshot time t after which the 99th percentile of the grains' mean speed over
  [t, t + 1 s] is below 1 mm/s and the front moves less than 2 mm (mps_cli/postprocess/deposit.stop_time), against
  2.5-5 sqrt(H0/g).

The quick tier is a = 0.5 at L0 = 40 l0 (l0 = 5 mm, 800 grains, to 1.6 s); the full tier adds a = 2 (3,200 grains,
to 2.5 s, the docs' table) and the stop time of both, which the split step does not meet (the deposit creeps:
docs/limitations.md, "Granular deposits creep"). cases/elastoplastic_collapse.toml runs through the same code
(mps_cli/validation/elastoplastic_collapse.py).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .common import case_path, pyplot
from .registry import Check, register

CASE = "granular_collapse.toml"
ENVELOPE = (1.2, 2.3)  # r / a: 1.2 a (Lube et al. 2005) to 2.2-2.3 a (Lagree et al. 2011), for a <= ~2
TOP_SPACINGS = 1.0  # a <= 0.7: H_inf = H0 within one spacing (Lajeunesse et al. 2005: the top survives)
TOP_SURVIVES_BELOW = 0.7  # a below which the top survives (Lajeunesse et al. 2005)
SLOPE_MARGIN = 2.0  # deg over the repose angle atan(mu_s) (the issue's tolerance)
STOP_BAND = (2.5, 5.0)  # t_stop / sqrt(H0/g): "flow stops after about 3 sqrt(H0/g)" (Lube et al. 2005)
SLOPE_AVERAGE = 0.5  # s: the surface profile averaged over the snapshots of the run's last SLOPE_AVERAGE seconds
ASPECTS = {"quick": (0.5,), "full": (0.5, 2.0)}
END_TIME = {0.5: None, 2.0: 2.5}  # s; None: 5 sqrt(H0/g) + the stop window (1.6 s at a = 0.5)


def make_case(aspect: float, cells: int = 40, l0: float = 0.005, end_time: float | None = None,
              overrides: list[str] | None = None, case_file: str | Path = CASE):
    """The case file with a column of `cells` spacings long and `aspect` times as high, the tank sized for a run-out
    of 2.5 a + 0.5 L0 past the column and 1.5 H0 high, run to 5 sqrt(H0/g) plus the stop window (or `end_time`)."""
    from mps_cli.case import apply_overrides, load_raw, parse_case
    from mps_cli.postprocess.deposit import STOP_WINDOW

    path = Path(case_file) if Path(case_file).is_file() else case_path(str(case_file))
    raw = load_raw(path)
    length = cells * l0
    height = round(aspect * cells) * l0
    raw["particles"]["spacing"] = l0
    raw["fluid"][0]["max"] = [length, height]
    raw["tank"]["max"] = [length * (1.5 + 2.5 * aspect), 1.5 * height]
    raw["postprocess"]["boundary_a"] = length
    raw["time"]["end_time"] = end_time or round(5.0 * math.sqrt(height / 9.81) + STOP_WINDOW + 0.1, 2)
    raw["case"]["description"] = f"dry glass-bead column collapse, a = {aspect:g}"
    raw = apply_overrides(raw, overrides or [])
    return parse_case(raw, str(path))


def measure(aspect: float, cells: int = 40, l0: float = 0.005, overrides: list[str] | None = None,
            end_time: float | None = None, case_file: str | Path = CASE, stop_speed: float | None = None) -> dict:
    """Run one collapse in memory; returns the measures of the module docstring (lengths m, angles deg, times s,
    speeds m/s), the front and the p99 mean speed over the last 1 s per snapshot, and the final positions.
    `stop_speed` (m/s): the stop measure's speed (default deposit.STOP_SPEED, 1 mm/s)."""
    from mps_cli.operators import FLUID
    from mps_cli.particles import build_particles
    from mps_cli.postprocess.deposit import STOP_SPEED, deposit_front, max_slope, p99_mean_speed, stop_time
    from mps_cli.simulation import Simulation

    case = make_case(aspect, cells, l0, end_time, overrides, case_file)
    p = build_particles(case)
    grains = np.flatnonzero(p.kind == FLUID)
    length = cells * l0
    height = float(p.position[grains, 1].max() + 0.5 * l0)
    times, positions = [], []

    def cb(parts, t, step):
        times.append(t)
        positions.append(parts.position[grains].copy())

    Simulation(case, p, on_output=cb).run()
    times = np.array(times)
    front = np.array([deposit_front(x[:, 0], l0) for x in positions])
    final = positions[-1]
    h_inf = float(final[final[:, 0] < 2 * l0, 1].max() + 0.5 * l0)
    mean_top = _mean_profile(times, positions, l0)
    slope, slope_at = max_slope(final[:, 0], final[:, 1], l0, mean_top)
    slope_now = max_slope(final[:, 0], final[:, 1], l0)[0]
    t_stop, p99 = stop_time(times, positions, front, speed=STOP_SPEED if stop_speed is None else stop_speed)
    v99 = p99_mean_speed(times, positions)
    t_ref = math.sqrt(height / 9.81)
    mu_s = math.tan(math.radians(case.materials[0].rheology.friction_angle))
    return {"aspect": aspect, "l0": l0, "L0": length, "H0": height, "runout": (front[-1] - length) / length,
            "runout_over_a": (front[-1] - length) / length / aspect, "H_inf": h_inf, "max_slope_deg": slope,
            "max_slope_at": slope_at, "max_slope_last_snapshot_deg": slope_now,
            "repose_deg": math.degrees(math.atan(mu_s)), "t_stop": t_stop,
            "t_stop_over_t_ref": None if t_stop is None else t_stop / t_ref, "t_ref": t_ref,
            "p99_mean_speed_last": p99, "end_time": float(times[-1]), "times": times, "front": front,
            "p99_mean_speed": v99, "final": final}


def _mean_profile(times: np.ndarray, positions: list[np.ndarray], l0: float) -> np.ndarray:
    """The surface profile (tops of the l0-wide columns, m; NaN where a column is empty in any of them) averaged over
    the snapshots of the last SLOPE_AVERAGE seconds: the particle jitter averaged out."""
    from mps_cli.postprocess.deposit import surface_profile

    late = [surface_profile(x[:, 0], x[:, 1], l0)[1] for t, x in zip(times, positions)
            if t >= times[-1] - SLOPE_AVERAGE - 1e-9]
    stack = np.full((len(late), max(len(tp) for tp in late)), np.nan)
    for k, tp in enumerate(late):
        stack[k, : len(tp)] = tp
    return stack.mean(axis=0)  # NaN where any snapshot has the column empty


def checks(m: dict, stop: bool = False, label: str | None = None,
           stop_name: str = "stop (1 mm/s) / sqrt(H0/g)") -> list[Check]:
    """The checks of one measured collapse `m` (measure's dict): run-out in ENVELOPE, the top surviving (a <= 0.7),
    the steepest slope, and with `stop` the stop time in STOP_BAND (NaN, a failed check, where it did not stop)."""
    a = f"a = {m['aspect']:g}" if label is None else label
    out = [Check.between(f"{a}: run-out r / a", m["runout_over_a"], *ENVELOPE, reference="1.2-2.3 (published)")]
    if m["aspect"] <= TOP_SURVIVES_BELOW:
        out.append(Check.at_most(f"{a}: top, abs(H_inf - H0) (l0)", abs(m["H_inf"] - m["H0"]) / m["l0"], TOP_SPACINGS,
                                 reference="0 (the top survives)"))
    out.append(Check.at_most(f"{a}: steepest slope (10 l0)", m["max_slope_deg"], m["repose_deg"] + SLOPE_MARGIN,
                             "deg", reference=f"repose angle {m['repose_deg']:.1f} deg"))
    if stop:
        ts = float("nan") if m["t_stop_over_t_ref"] is None else m["t_stop_over_t_ref"]
        out.append(Check.between(f"{a}: {stop_name}", ts, *STOP_BAND, reference="about 3 (published)"))
    return out


def table(runs: list[dict]) -> str:
    """The docs' table: per run the run-out, r / a, H_inf / H0, the steepest slope, the stop and the p99 mean speed
    over the last 1 s."""
    lines = ["| a | end (s) | run-out r | r / a (1.2-2.3) | H_inf / H0 | steepest slope (deg) | stopped (2.5-5 sqrt(H0/g)) "
             "| p99 mean speed, last 1 s (mm/s) |", "|---|---|---|---|---|---|---|---|"]
    for m in runs:
        stop = "no" if m["t_stop"] is None else f"{m['t_stop_over_t_ref']:.2f} (from {m['t_stop']:.2f} s)"
        v = "-" if m["p99_mean_speed_last"] is None else f"{1e3 * m['p99_mean_speed_last']:.2f}"  # None: under 1 s
        lines.append(f"| {m['aspect']:g} | {m['end_time']:g} | {m['runout']:.3f} | {m['runout_over_a']:.2f} "
                     f"| {m['H_inf'] / m['H0']:.3f} | {m['max_slope_deg']:.1f} at x = {m['max_slope_at']:.3f} m "
                     f"| {stop} | {v} |")
    return "\n".join(lines) + "\n"


def save_series(m: dict, path: Path) -> None:
    """The run's front (m) and p99 mean speed over the last 1 s (m/s) against time (s), CSV."""
    np.savetxt(path, np.column_stack([m["times"], m["front"], m["p99_mean_speed"]]), delimiter=",",
               header="time_s,front_m,p99_mean_speed_last_1s_m_per_s", comments="")


def plot(runs: list[dict], path: Path, title: str) -> None:
    """Each deposit's grains (x / L0, y / L0) with the published run-out band, and the front against time."""
    plt = pyplot()
    fig, axes = plt.subplots(len(runs), 2, figsize=(10, 2.6 * len(runs)), constrained_layout=True, squeeze=False)
    ax, bx = axes[:, 0], axes[:, 1]
    for k, m in enumerate(runs):
        x = m["final"] / m["L0"]
        ax[k].scatter(x[:, 0], x[:, 1], s=1.5, c="C1")
        lo, hi = (1.0 + e * m["aspect"] for e in ENVELOPE)
        ax[k].axvspan(lo, hi, color="0.85", zorder=0, label="published run-out 1.2-2.3 a")
        ax[k].axvline(1.0 + m["runout"], color="C0", label=f"deposit edge, r / a = {m['runout_over_a']:.2f}")
        ax[k].set_aspect("equal")
        ax[k].set_xlabel("x / L0")
        ax[k].set_ylabel("y / L0")
        ax[k].set_title(f"a = {m['aspect']:g}, t = {m['end_time']:.2f} s")
        ax[k].legend(fontsize=7, loc="upper right")
        bx[k].plot(m["times"] / m["t_ref"], (m["front"] - m["L0"]) / m["L0"] / m["aspect"], "C0-")
        bx[k].axhspan(*ENVELOPE, color="0.85", zorder=0)
        bx[k].axvspan(*STOP_BAND, color="C2", alpha=0.15, label="published stop 2.5-5 sqrt(H0/g)")
        bx[k].set_xlabel("t / sqrt(H0 / g)")
        bx[k].set_ylabel("r / a")
        bx[k].grid(alpha=0.3)
        bx[k].legend(fontsize=7, loc="lower right")
    fig.suptitle(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)


@register("granular_collapse", checks="dry mu(I) column collapse: run-out, surviving top, deposit slope, stop time",
          source="Lube et al. 2005; Lajeunesse et al. 2005; Lagree et al. 2011 (mps_cli/data/granular_collapse.md)",
          tolerance="r in 1.2-2.3 a; H_inf = H0 within l0 (a = 0.5); slope <= atan(mu_s) + 2 deg; "
                    "full: stop within 2.5-5 sqrt(H0/g)",
          minutes={"quick": 0.6, "full": 6.7},  # both measured, one thread
          docs="docs/validation/granular-collapse.md")
def run(tier: str, out: Path) -> list[Check]:
    return run_collapses(tier, out, END_TIME, out / "granular_collapse.png", "dry glass-bead collapse, mu(I), l0 = 5 mm")


def run_collapses(tier: str, out: Path, end_time: dict, figure: Path, title: str, case_file: str | Path = CASE,
                  stop_speed: float | None = None, stop_name: str = "stop (1 mm/s) / sqrt(H0/g)") -> list[Check]:
    """The collapses of `tier` (ASPECTS) of `case_file`, each to end_time[a]: their series (a<a>.csv), table
    (collapse.md) and `figure`, and their checks (the stop time with the full tier, by `stop_speed`, m/s)."""
    runs = []
    for a in ASPECTS[tier]:
        m = measure(a, end_time=end_time[a], case_file=case_file, stop_speed=stop_speed)
        save_series(m, out / f"a{a:g}.csv")
        runs.append(m)
    (out / "collapse.md").write_text(table(runs))
    plot(runs, figure, title)
    return [c for m in runs for c in checks(m, stop=tier == "full", stop_name=stop_name)]
