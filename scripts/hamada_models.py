#!/usr/bin/env python
"""The sand models on the paper's case side by side: the displacement (the paper's Fig. 3a) and profile
(Fig. 3b) figures of cases/hamada1998.toml (constant viscosity), cases/hamada1998_liquefied.toml (consolidating
Mohr-Coulomb) and cases/hamada1998_granular.toml (mu(J) with dilatancy), beside the paper's MPS and the experiment.

    python scripts/hamada_models.py                  # runs the four (about 1 + 10 + 40 + 25 min here) into runs/hamada_models/
    python scripts/hamada_models.py --no-run         # the figures from the runs already there
    python scripts/hamada_models.py --run-dir constant=runs/hamada1998 --run-dir granular=runs/hg --no-run

Each model is shown at 2 s (the end of the paper's and of the constant-viscosity run) and, for those that run
on, at their end (10 s: the experiment's final state is the deposit after the flow stopped). The measures are
those of `mps postprocess` (mps_cli/postprocess/lateral.py). Writes ``models_displacement.png``,
``models_profile.png`` and prints the table of docs/validation/granular-collapse.md into --figures (default
``<out>/figures``).
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mps_cli.postprocess import lateral as lt  # noqa: E402
from mps_cli.postprocess.rundir import load_run  # noqa: E402

MODELS = {  # name: (case file, label, extra --set)
    "constant": ("hamada1998.toml", "constant viscosity (nu = 0.01 m^2/s)", []),
    "liquefied": ("hamada1998_liquefied.toml", "liquefied (Mohr-Coulomb, consolidating)", []),
    "granular": ("hamada1998_granular.toml", "granular (mu(J), dilatancy)", []),
    "elastoplastic": ("hamada1998_elastoplastic.toml", "elasto-plastic (Mohr-Coulomb stress state)", []),
}


def analyse(run_dir: Path, times: list[float]):
    run = load_run(run_dir)
    cfg = lt.lateral_config(run)
    idx = [run.index_at(t) for t in times if t <= run.times[-1] + 1e-9]
    return run, cfg, lt.analyse(run, cfg, idx)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "hamada_models", help="parent of the runs")
    ap.add_argument("--run-dir", action="append", default=[], metavar="MODEL=DIR",
                    help="use DIR for MODEL (constant, liquefied, granular) instead of <out>/<model>")
    ap.add_argument("--figures", type=Path, default=None, help="where the figures go (default <out>/figures)")
    ap.add_argument("--no-run", action="store_true", help="analyse existing runs only")
    a = ap.parse_args(argv)
    dirs = {m: a.out / m for m in MODELS}
    for item in a.run_dir:
        m, _, d = item.partition("=")
        if m not in MODELS:
            print(f"--run-dir {item}: unknown model {m!r}; allowed: {', '.join(MODELS)}", file=sys.stderr)
            return 2
        dirs[m] = Path(d)
    if not a.no_run:
        for m, (case, _, extra) in MODELS.items():
            cmd = [sys.executable, "-m", "mps_cli.cli", "run", str(ROOT / "cases" / case), "--out", str(dirs[m]),
                   "--overwrite", "-q", "--set", "output.vtu=false", *extra]
            print("$", " ".join(cmd[2:]), flush=True)
            subprocess.run(cmd, check=True, cwd=ROOT)
    missing = [str(d) for d in dirs.values() if not (d / "particles.h5").is_file()]
    if missing:
        print(f"missing runs: {', '.join(missing)} (run without --no-run)", file=sys.stderr)
        return 1
    figs = a.figures or a.out / "figures"
    figs.mkdir(parents=True, exist_ok=True)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    results = {}
    for m, d in dirs.items():
        run = load_run(d)
        times = sorted({2.0, round(float(run.times[-1]), 6)})
        results[m] = analyse(d, times)
    run0, cfg, _ = results["constant"]
    ref = run0.case.reference
    da = abs(cfg.x_a - cfg.upstream_end)

    fig_d, ax_d = plt.subplots(figsize=(9, 5), constrained_layout=True)
    fig_p, ax_p = plt.subplots(figsize=(9, 5), constrained_layout=True)
    print("| model | t (s) | displacement at A (m) | plateau (m) | slope behind A (deg) |")
    print("|---|---|---|---|---|")
    for k, (m, (run, c, res)) in enumerate(results.items()):
        label = MODELS[m][1]
        for j, (met, disp, prof) in enumerate(zip(res["metrics"], res["displacement"], res["profile"][1:])):
            ls = "-" if j == len(res["metrics"]) - 1 else ":"
            lab = f"{label}, t = {met['time']:g} s"
            ax_d.plot(res["distance"], disp, ls, color=f"C{k}", lw=1.4, label=lab)
            ax_p.plot(np.abs(res["profile_x"] - c.upstream_end), prof, ls, color=f"C{k}", lw=1.4,
                      label=f"{lab} ({met['slope']:.1f} deg)")
            print(f"| {m} | {met['time']:g} | {met['disp_a']:.3f} | {met['plateau']:.3f} | {met['slope']:.1f} |")
    # the paper's MPS at its times (displacement at A), the experiment (the paper's stated values)
    pm = ref.get("paper_mps", {})
    if pm.get("times"):
        ax_d.plot([da] * len(pm["times"]), pm["displacement_at_boundary_a"], "ks", mfc="none", ms=7,
                  label="paper's MPS at A, t = " + ", ".join(f"{t:g}" for t in pm["times"]) + " s")
    ex = lt.experiment_curve(ref, cfg)
    if ex is not None:
        ax_d.plot(*ex, "k--", lw=2, label="experiment, final (the paper's stated values)")
    ax_p.plot(np.abs(results["constant"][2]["profile_x"] - cfg.upstream_end), results["constant"][2]["profile"][0],
              "k-", lw=0.8, alpha=0.5, label="before the flow")
    exp = ref.get("experiment", {})
    ang = exp.get("residual_slope_deg")
    if isinstance(ang, (int, float)):  # the experiment's slope over its stated length behind A, from the sand top
        top = float(np.nanmax(results["constant"][2]["profile"][0]))
        d0 = da - float(exp.get("slope_length", 0.3))
        ax_p.plot([d0, da], [top, top - math.tan(math.radians(ang)) * (da - d0)], "k--", lw=2,
                  label=f"experiment's residual slope ({ang:g} deg over {exp.get('slope_length', 0.3):g} m behind A, "
                  "drawn from the initial surface)")
    for ax in (ax_d, ax_p):
        ax.axvline(da, color="0.5", lw=0.8)
        ax.grid(alpha=0.3)
    ax_d.set_xlabel("initial distance from the upstream end of the tank (m)")
    ax_p.set_xlabel("distance from the upstream end of the tank (m)")
    ax_d.set_ylabel("surface horizontal displacement (m), + towards B")
    ax_p.set_ylabel("sand surface elevation (m)")
    ax_d.set_title("hamada1998: surface displacement of the sand models (dotted: 2 s; solid: the end)")
    ax_p.set_title("hamada1998: sand surface of the sand models (dotted: 2 s; solid: the end)")
    ax_d.legend(fontsize=7, loc="upper left")
    ax_p.legend(fontsize=7, loc="lower left")
    fig_d.savefig(figs / "models_displacement.png", dpi=130)
    fig_p.savefig(figs / "models_profile.png", dpi=130)
    print(f"figures in {figs}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
