"""models: the sand models side by side on the reference paper's case: cases/hamada1998.toml (constant viscosity),
hamada1998_liquefied.toml (consolidating Mohr-Coulomb), hamada1998_granular.toml (mu(J) with dilatancy) and
hamada1998_elastoplastic.toml (the Mohr-Coulomb stress state), each as its case file stands, beside the paper's MPS
and the experiment (docs/validation/granular-collapse.md, "The three sand models side by side"). The measures are
those of `mps postprocess` (mps_cli/postprocess/lateral.py), at 2 s (the end of the paper's and of the
constant-viscosity run) and at each run's end (10 s for the three with a strength: the experiment's final state is
the deposit after the flow stopped).

A comparison, not a pass/fail against data: the full tier's checks are the experiment's final state as issue 19
states its targets (TARGETS), for each model at its end, and they are reported as they come: where a model misses a
target its row fails (no model reaches the 25-deg slope).

Quick tier: a smoke run of the comparison itself: every model's case at l0 = QUICK_SPACING m to QUICK_END s, through
the same analysis and figures (`analyse_models`). Its checks are that every run reaches the end with no particle
lost and that each model's sand at A has moved more than 2 cm towards B; it compares nothing with the experiment.

`analyse_models` (the figures and the table) and `model_checks` (the full tier's rows) take any finished run folders
(the full tier's, or runs made elsewhere with `mps run CASE --set output.vtu=false`), and `mps validate models --tier
full --reuse --out DIR` keeps the runs already in DIR/models/<model>.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .common import pyplot, run_case_file
from .registry import Check, register

MODELS = {  # name: (case file, label)
    "constant": ("hamada1998.toml", "constant viscosity (nu = 0.01 m^2/s)"),
    "liquefied": ("hamada1998_liquefied.toml", "liquefied (Mohr-Coulomb, consolidating)"),
    "granular": ("hamada1998_granular.toml", "granular (mu(J), dilatancy)"),
    "elastoplastic": ("hamada1998_elastoplastic.toml", "elasto-plastic (Mohr-Coulomb stress state)"),
}
# Issue 19's targets on the experiment's final state (Hamada & Wakamatsu 1998 as the reference paper states it)
TARGETS = {"disp_a": (0.26, 0.04, "m", "displacement at A"), "plateau": (0.05, 0.03, "m", "plateau"),
           "slope": (25.0, 4.0, "deg", "slope behind A")}
COMPARE_AT = 2.0  # s: the end of the paper's run, beside each run's end
NO_VTU = "output.vtu=false"
QUICK_SPACING, QUICK_END = 0.02, 0.5  # m, s
QUICK_FLOWED = 0.02  # m: by 0.5 s the sand at A has moved more than this towards B in every model (7.7-9.9 cm)


def analyse(run_dir: Path, times=None):
    """(run, cfg, lateral measures) of one run at `times` (those past its end dropped; default COMPARE_AT and its
    end)."""
    from mps_cli.postprocess import lateral as lt
    from mps_cli.postprocess.rundir import load_run

    run = load_run(run_dir)
    cfg = lt.lateral_config(run)
    end = round(float(run.times[-1]), 6)
    times = sorted({COMPARE_AT, end}) if times is None else times
    idx = [run.index_at(t) for t in times if t <= run.times[-1] + 1e-9]
    return run, cfg, lt.analyse(run, cfg, idx)


def analyse_models(run_dirs: dict[str, Path], figures: Path) -> str:
    """Measure the finished runs `run_dirs` ({model: folder}; models of MODELS, or others labelled by their name),
    draw models_displacement.png (the paper's Fig. 3a) and models_profile.png (Fig. 3b) into `figures`, and return
    the Markdown table: per model at 2 s and at its end, the displacement at A, the plateau and the slope behind A."""
    from mps_cli.postprocess import lateral as lt

    figures = Path(figures)
    figures.mkdir(parents=True, exist_ok=True)
    results = {m: analyse(Path(d)) for m, d in run_dirs.items()}
    run0, cfg, res0 = results.get("constant", next(iter(results.values())))
    ref = run0.case.reference
    da = abs(cfg.x_a - cfg.upstream_end)
    plt = pyplot()
    fig_d, ax_d = plt.subplots(figsize=(9, 5), constrained_layout=True)
    fig_p, ax_p = plt.subplots(figsize=(9, 5), constrained_layout=True)
    head = " | ".join(f"{lab} ({v:g} +- {tol:g} {u})" for v, tol, u, lab in TARGETS.values())
    rows = [f"| model | t (s) | {head} |", "|---|---|---|---|---|"]
    for k, (m, (run, c, res)) in enumerate(results.items()):
        label = MODELS.get(m, (None, m))[1]
        for j, (met, disp, prof) in enumerate(zip(res["metrics"], res["displacement"], res["profile"][1:])):
            ls = "-" if j == len(res["metrics"]) - 1 else ":"
            lab = f"{label}, t = {met['time']:g} s"
            ax_d.plot(res["distance"], disp, ls, color=f"C{k}", lw=1.4, label=lab)
            ax_p.plot(np.abs(res["profile_x"] - c.upstream_end), prof, ls, color=f"C{k}", lw=1.4,
                      label=f"{lab} ({met['slope']:.1f} deg)")
            rows.append(f"| {label} | {met['time']:g} | {met['disp_a']:.3f} m | {met['plateau']:.3f} m | "
                        f"{met['slope']:.1f} deg |")
    pm = ref.get("paper_mps", {})
    if pm.get("times"):  # the paper's MPS at A at its times
        ax_d.plot([da] * len(pm["times"]), pm["displacement_at_boundary_a"], "ks", mfc="none", ms=7,
                  label="paper's MPS at A, t = " + ", ".join(f"{t:g}" for t in pm["times"]) + " s")
    ex = lt.experiment_curve(ref, cfg)
    if ex is not None:
        ax_d.plot(*ex, "k--", lw=2, label="experiment, final (the paper's stated values)")
    ax_p.plot(np.abs(res0["profile_x"] - cfg.upstream_end), res0["profile"][0], "k-", lw=0.8, alpha=0.5,
              label="before the flow")
    exp = ref.get("experiment", {})
    ang = exp.get("residual_slope_deg")
    if isinstance(ang, (int, float)):  # the experiment's slope over its stated length behind A, from the sand top
        top = float(np.nanmax(res0["profile"][0]))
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
    fig_d.savefig(figures / "models_displacement.png", dpi=130)
    fig_p.savefig(figures / "models_profile.png", dpi=130)
    plt.close(fig_d)
    plt.close(fig_p)
    return "\n".join(rows) + "\n"


@register("models", checks="the four sand models on hamada1998: displacement at A, plateau, slope at each run's end",
          source="the experiment's final state (Hamada & Wakamatsu 1998) as issue 19's targets; a comparison",
          tolerance="full: A 0.26 +- 0.04 m, plateau 0.05 +- 0.03 m, slope 25 +- 4 deg per model (fails reported "
                    "as they come); quick: a smoke run of every model to 0.5 s at l0 = 0.02 m (no particle lost, "
                    "the sand at A moved > 2 cm)",
          # quick measured on the 2-core machine, one thread (43 s); full estimated from the docs' timings on one
          # thread, the runs one after the other: constant 16 min (l0 = 0.005 m, docs/validation/hamada1998.md),
          # liquefied 13, granular 40, elasto-plastic 0.69 x the granular (docs/validation/elastoplastic.md)
          minutes={"quick": 0.8, "full": 100}, docs="docs/validation/granular-collapse.md")
def run(tier: str, out: Path) -> list[Check]:
    extra = [f"particles.spacing={QUICK_SPACING}", f"time.end_time={QUICK_END}"] if tier == "quick" else []
    dirs = {m: run_case_file(case, out / m, [NO_VTU, *extra]) for m, (case, _) in MODELS.items()}
    table = analyse_models(dirs, out)
    (out / "models_table.md").write_text(table)
    return model_checks(dirs, tier)


def model_checks(run_dirs: dict[str, Path], tier: str = "full") -> list[Check]:
    """The checks of finished runs ({model: folder}) at each run's end: no particle lost and, for the full tier,
    the experiment's final state (TARGETS); for the quick tier, that the run reached QUICK_END and the sand flowed."""
    checks = []
    for m, d in run_dirs.items():
        run_, _, res = analyse(Path(d))
        met = res["metrics"][-1]  # at the run's end
        checks.append(Check.at_most(f"{m}: particles that left the domain", run_.manifest.get("frozen_particles",
                                                                                             math.nan), 0))
        if tier == "quick":
            checks.append(Check.at_least(f"{m}: simulated time", float(run_.times[-1]), QUICK_END - 1e-9, "s"))
            checks.append(Check.at_least(f"{m}: displacement at A at {met['time']:g} s (the sand flowed towards B)",
                                         met["disp_a"], QUICK_FLOWED, "m"))
            continue
        for q, (v, tol, u, lab) in TARGETS.items():
            checks.append(Check.absolute(f"{m}: {lab} at {met['time']:g} s (the experiment's final state)", met[q], v,
                                         tol, u))
    return checks
