"""SPHERIC Test 6 (cases/spheric_test6.toml): a square of side D = 1 m towed through a closed box at Re = 100; the
drag coefficient against the finite-difference solution of the SPHERIC benchmark (Colagrossi et al., INSEAN;
mps_cli/data/spheric_test6_moving_square_re100_force.csv, its header names the source).

The drag is made dimensionless, c_D = -F_x / (0.5 rho U^2 D) with U = 1 m/s (the reference's U; the motion table ends
at 0.999899 U) and D the square's side from the case, against t U / D (RUN_DIR/forces_square.csv, mps_cli/bodies.py):

* the mean absolute relative error of the total c_D = c_D,p + c_D,v over t U/D in [1, 8] (WINDOW), at the
  reference's times within the run, of the force low-passed by a centred moving average over SMOOTH = 0.25 D/U, and
  of the raw per-step force. The per-step force carries the particles' pressure noise (a standard deviation of
  about the drag itself at D/20); time-averaging the pressure is the classic MPS remedy (Sueyoshi). The width is
  the widest that leaves the reference itself within 2% (mean absolute) of its own moving average over [1, 8]
  (0.5 D/U: 2.2%, and 15% at the steep rise near the far wall);
* the same for the pressure and the viscous parts, and the mean c_D over t U/D in [2, 6] beside the reference's;
* the pressure noise on the body: the standard deviation of the high-pass part (raw minus the moving average) of
  c_D,p over the window, and of F_x,p in N/m.

Any run of the case (other spacings, tolerances): ``print(report(compare(RUN_DIR)))``; ``plot(res, path)`` draws its
figure.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .common import run_case_file
from .registry import Check, register

REFERENCE = Path(__file__).resolve().parents[1] / "data" / "spheric_test6_moving_square_re100_force.csv"
U_REF = 1.0  # m/s, the reference's velocity scale
WINDOW = (1.0, 8.0)  # t U / D of the error
SMOOTH = 0.25  # D / U, width of the centred moving average (the low-pass; module docstring)
STEADY = (2.0, 6.0)  # t U / D of the mean c_D (the plateau between the start and the approach to the far wall)
TARGET = 0.10  # the page's target: the low-passed total c_D within 10% (mean absolute) over the window, D/20 and finer
STEADY_REL = 0.10  # the mean c_D over [2, 6] within the same 10% of the reference's
# quick: D/8 with a 0.025 s step (the mean drag holds the target there; the total's mean absolute error does not:
# 30% at D/8, the particles' pressure noise); full: the case, D/20 (docs/validation/spheric-test6.md)
OVERRIDES = {"quick": ("particles.spacing=0.125", "time.step=0.025"), "full": ()}


def read_reference(path: Path = REFERENCE) -> dict[str, np.ndarray]:
    """The reference's columns t, cd_p, cd_v (and their sum cd) from a CSV with '#' header lines."""
    lines = [ln for ln in Path(path).read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    names = lines[0].split(",")
    arr = np.array([[float(x) for x in ln.split(",")] for ln in lines[1:]])
    ref = {n: arr[:, k] for k, n in enumerate(names)}
    ref["cd"] = ref["cd_p"] + ref["cd_v"]
    return ref


def moving_average(t: np.ndarray, y: np.ndarray, width: float) -> np.ndarray:
    """Centred moving average of y(t) over [t - width/2, t + width/2] (cut at the ends of the series)."""
    c = np.concatenate([[0.0], np.cumsum(y)])
    lo = np.searchsorted(t, t - 0.5 * width, side="left")
    hi = np.searchsorted(t, t + 0.5 * width, side="right")
    return (c[hi] - c[lo]) / (hi - lo)


def compare(run_dir: Path, body: str = "square", window=WINDOW, smooth: float = SMOOTH) -> dict:
    """The run's drag against the reference (module docstring), as a dict; ``run`` is the run folder's name."""
    from mps_cli.bodies import force_file, read_forces
    from mps_cli.case import load_case

    run_dir = Path(run_dir)
    case = load_case(run_dir / "case.toml")
    b = next(x for x in case.bodies if x.name == body)
    d = b.max[1] - b.min[1] if b.shape == "box" else 2.0 * b.radius  # m, the side across the flow
    rho = case.materials[0].density
    q = 0.5 * rho * U_REF ** 2 * d  # N/m
    f = read_forces(force_file(run_dir, body))
    tau = f["t"] * U_REF / d
    run = {"cd_p": -f["fx_p"] / q, "cd_v": -f["fx_v"] / q}
    run["cd"] = run["cd_p"] + run["cd_v"]
    low = {k: moving_average(tau, v, smooth) for k, v in run.items()}
    ref = read_reference()
    t1 = min(window[1], float(tau[-1]) - 0.5 * smooth)
    sel = (ref["t"] >= window[0]) & (ref["t"] <= t1)
    out = {"run": run_dir.name, "spacing_m": case.spacing, "D_over_l0": d / case.spacing, "window": [window[0], t1],
           "smooth_D_over_U": smooth, "reference_points": int(sel.sum()), "steps": int(len(tau))}
    for k in ("cd", "cd_p", "cd_v"):
        r = ref[k][sel]
        out[f"mare_{k}_smoothed"] = float(np.mean(np.abs(np.interp(ref["t"][sel], tau, low[k]) - r) / np.abs(r)))
        out[f"mare_{k}_raw"] = float(np.mean(np.abs(np.interp(ref["t"][sel], tau, run[k]) - r) / np.abs(r)))
    st = (tau >= STEADY[0]) & (tau <= STEADY[1])
    rs = (ref["t"] >= STEADY[0]) & (ref["t"] <= STEADY[1])
    for k in ("cd", "cd_p", "cd_v"):
        out[f"mean_{k}_steady"] = float(run[k][st].mean()) if st.any() else float("nan")
        out[f"mean_{k}_steady_reference"] = float(ref[k][rs].mean())
    w = (tau >= window[0]) & (tau <= t1)
    out["noise_cd_p_std"] = float(np.std(run["cd_p"][w] - low["cd_p"][w]))
    out["noise_fx_p_std_N_per_m"] = float(out["noise_cd_p_std"] * q)
    out["noise_cd_v_std"] = float(np.std(run["cd_v"][w] - low["cd_v"][w]))
    out["_series"] = (tau, run, low, ref)
    return out


def report(res: dict) -> str:
    """A :func:`compare` result as the table the page quotes (docs/figures/spheric_test6_table.txt)."""
    w = res["window"]
    lines = [f"{res['run']}: l0 = {res['spacing_m']:g} m (D/l0 = {res['D_over_l0']:g}), {res['steps']} steps",
             f"mean |relative error| of c_D over t U/D in [{w[0]:g}, {w[1]:.3g}] ({res['reference_points']} reference "
             f"points), moving average over {res['smooth_D_over_U']:g} D/U / every step:"]
    for k, label in (("cd", "total"), ("cd_p", "pressure"), ("cd_v", "viscous")):
        lines.append(f"  {label:<9} {100 * res[f'mare_{k}_smoothed']:6.1f}% / {100 * res[f'mare_{k}_raw']:6.1f}%   "
                     f"mean over t U/D in [{STEADY[0]:g}, {STEADY[1]:g}]: {res[f'mean_{k}_steady']:.3f} "
                     f"(reference {res[f'mean_{k}_steady_reference']:.3f})")
    lines.append(f"pressure noise on the body (std of the high-pass part, raw minus moving average): c_D,p "
                 f"{res['noise_cd_p_std']:.3f} ({res['noise_fx_p_std_N_per_m']:.1f} N/m); viscous c_D,v "
                 f"{res['noise_cd_v_std']:.4f}")
    return "\n".join(lines)


def plot(res: dict, path: Path) -> None:
    """The drag against the reference: total (raw, low-passed) above, the two parts below."""
    from .common import pyplot

    plt = pyplot()
    tau, run, low, ref = res["_series"]
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(8, 6), layout="constrained")
    ax1.plot(tau, run["cd"], "-", color="0.75", lw=0.5, label="this run, every step")
    ax1.plot(tau, low["cd"], "-", color="C0", lw=1.4, label=f"this run, moving average over {res['smooth_D_over_U']:g} D/U")
    ax1.plot(ref["t"], ref["cd"], "k--", lw=1.4, label="reference (finite differences, SPHERIC Test 6)")
    ax1.axvspan(*res["window"], color="C2", alpha=0.06, lw=0)
    ax1.set_ylim(0, 4)
    ax1.set_ylabel("total drag c_D = F / (0.5 rho U^2 D)")
    ax1.set_title(f"SPHERIC Test 6, Re = 100, D/l0 = {res['D_over_l0']:g}: mean |error| over t U/D in "
                  f"[{res['window'][0]:g}, {res['window'][1]:.3g}]: {100 * res['mare_cd_smoothed']:.1f}% "
                  f"(every step {100 * res['mare_cd_raw']:.0f}%)", fontsize=9)
    ax1.legend(fontsize=7, loc="upper right")
    ax1.grid(alpha=0.3)
    ax2.plot(tau, low["cd_p"], "-", color="C0", lw=1.2, label="pressure, this run (moving average)")
    ax2.plot(ref["t"], ref["cd_p"], "--", color="C0", lw=1.0, label="pressure, reference")
    ax2.plot(tau, low["cd_v"], "-", color="C1", lw=1.2, label="viscous, this run (moving average)")
    ax2.plot(ref["t"], ref["cd_v"], "--", color="C1", lw=1.0, label="viscous, reference")
    ax2.set_ylim(0, 3.5)
    ax2.set_xlabel("t U / D")
    ax2.set_ylabel("c_D parts")
    ax2.legend(fontsize=7, loc="upper right")
    ax2.grid(alpha=0.3)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    plt.close(fig)


@register("spheric_test6", checks="drag on a square towed through a closed box at Re = 100 (rigid body)",
          source="SPHERIC Test 6 finite-difference solution (Colagrossi et al., INSEAN)",
          tolerance="mean c_D over t U/D 2-6 within 10%; full (D/20): low-passed c_D within 10% (mean absolute error, 1-8)",
          minutes={"quick": 0.3, "full": 3.5},  # measured on one thread beside other runs: 14 s and 211 s
          docs="docs/validation/spheric-test6.md")
def run(tier: str, out: Path) -> list[Check]:
    res = compare(run_case_file("spheric_test6.toml", out / "run", (*OVERRIDES[tier], "output.vtu=false")))
    plot(res, out / "spheric_test6_drag.png")
    (out / "spheric_test6_table.txt").write_text(report(res) + "\n")
    at = f", D/{res['D_over_l0']:g}"
    checks = [Check.relative("mean c_D over t U/D in [2, 6]" + at, res["mean_cd_steady"],
                             res["mean_cd_steady_reference"], STEADY_REL),
              Check.at_least("run covers the error window: its end (t U/D)", res["window"][1], 7.8)]
    if tier == "full":
        checks.insert(0, Check.at_most("c_D mean absolute relative error over t U/D in [1, 8], low-passed" + at,
                                       res["mare_cd_smoothed"], TARGET))
    return checks
