#!/usr/bin/env bash
# Regenerate every figure of the docs (docs/figures/) and the tables the validation pages quote, from fresh runs.
#
#   scripts/make_figures.sh [RUNS_DIR]          (default RUNS_DIR: runs/figures; every run is redone)
#   ONLY="dambreak hamada1998" scripts/make_figures.sh    one or more of the parts below
#
# Parts, in order (docs/figures/make_figures_times.txt: the wall time of each part, written by a full run of this
# script; the benchmarks' full-tier minutes on the 2-core machine are in mps validate --list):
#   dambreak     cases/dambreak.toml to 0.24 s -> dambreak_front.png, dambreak_summary.json
#   hamada1998   cases/hamada1998.toml (scripts/hamada_figures.sh) -> hamada1998_{particles_t1.0,displacement,
#                profile}.png, hamada1998_summary.json, hamada1998_table.txt; then mps animate ->
#                hamada1998_animation.gif
#   liquefied    cases/hamada1998_liquefied.toml to 10 s (scripts/hamada_figures.sh --liquefied) ->
#                hamada1998_liquefied_*.png / .json / .txt
#   sweep        the sand-viscosity sweep (scripts/hamada_sweep.sh, five runs) -> sweep_hamada1998_nu.{csv,png}
#   convergence  mps validate hamada1998 --tier full: l0 = 0.01, 0.007, 0.005, 0.0035 m (the longest part: about
#                1 h on 2 cores), then the same study with the paper's standard gradient and with the paper's
#                per-particle viscosity (three spacings each) -> hamada1998_convergence.png,
#                hamada1998_convergence_table.txt, hamada1998_convergence_standard_table.txt,
#                hamada1998_convergence_particle_viscosity_table.txt
#   spheric      mps validate spheric_test6 --tier full -> spheric_test6_drag.png, spheric_test6_table.txt
#   spheric3d    mps validate spheric_test2 --tier full (104k particles to 2 s; about 20 min on 2 cores) ->
#                spheric_test2.png, spheric_test2_table.txt, spheric_test2_particles_t0.5.png
#   three_d      mps validate hamada1998_3d --tier full (l0 = 0.02 m, 0.1 and 0.3 m wide) -> hamada1998_3d_table.txt,
#                hamada1998_3d_profiles.png
#   column       mps validate yeh_petroff --tier full (the dam break onto a column, l0 = 0.03 and 0.02 m) ->
#                yeh_petroff_force.png, yeh_petroff_table.txt
#   bingham      mps validate bingham_pile --tier full (a pile towed through a Bingham soil, Bi = 10, 100, 1000;
#                about 26 min on one core) -> bingham_pile.png, bingham_pile_table.txt
#   models       mps validate models --tier full: the four sand models on hamada1998 (about 1.5 h on 2 cores) ->
#                hamada1998_models_{displacement,profile}.png, hamada1998_models_table.txt
#   piles        mps validate piles_3d --tier full (with and without the piles; about 35 min on 2 cores) ->
#                hamada1998_piles_{force_time,line_force,displacement}.png, hamada1998_piles_table.txt
# The other validation pages' figures and tables: mps validate --all --tier full (docs/validation/benchmarks.md).
# mps validate exits 1 when a check fails; the full tiers record known misses, so their status is not fatal here.
# Every image the README and docs/ show, one per line (tests/test_docs.py checks the docs show no other):
# FIGURE dambreak_front.png
# FIGURE hamada1998_particles_t1.0.png
# FIGURE hamada1998_displacement.png
# FIGURE hamada1998_profile.png
# FIGURE hamada1998_animation.gif
# FIGURE hamada1998_liquefied_particles_t10.0.png
# FIGURE hamada1998_liquefied_displacement.png
# FIGURE hamada1998_liquefied_profile.png
# FIGURE sweep_hamada1998_nu.png
# (liquefied_tradeoff.png is recorded: its one-off study is `git show 01470ce:scripts/liquefied_tradeoff.py`)
# FIGURE liquefied_tradeoff.png
# FIGURE spheric_test6_drag.png
# FIGURE hamada1998_convergence.png
# FIGURE spheric_test2.png
# FIGURE spheric_test2_particles_t0.5.png
# FIGURE hamada1998_models_displacement.png
# FIGURE hamada1998_models_profile.png
# FIGURE hamada1998_piles_force_time.png
# FIGURE hamada1998_piles_line_force.png
# FIGURE hamada1998_piles_displacement.png
# FIGURE hamada1998_3d_profiles.png
# FIGURE yeh_petroff_force.png
# FIGURE bingham_pile.png
set -euo pipefail
cd "$(dirname "$0")/.."
MPS=${MPS:-mps}
PY=${PYTHON:-python}
RUNS=${1:-runs/figures}
ONLY=${ONLY:-dambreak hamada1998 liquefied sweep convergence spheric spheric3d three_d column bingham models piles}
FIG=docs/figures
TIMES=$FIG/make_figures_times.txt
mkdir -p "$RUNS" "$FIG"
want() { [[ " $ONLY " == *" $1 "* ]]; }
t_all=$(date +%s)
: > "$RUNS/times.txt"
stamp() { echo "$1: $(( $(date +%s) - $2 )) s wall" | tee -a "$RUNS/times.txt"; }

if want dambreak; then
  t0=$(date +%s)
  "$MPS" run cases/dambreak.toml --set time.end_time=0.24 --set output.vtu=false --out "$RUNS/dambreak" --overwrite -q
  "$MPS" postprocess "$RUNS/dambreak" > "$FIG/dambreak_table.txt"
  cp "$RUNS/dambreak/post/dambreak.png" "$FIG/dambreak_front.png"
  cp "$RUNS/dambreak/post/summary.json" "$FIG/dambreak_summary.json"
  stamp dambreak "$t0"
fi
if want hamada1998; then
  t0=$(date +%s)
  MPS=$MPS scripts/hamada_figures.sh "$RUNS/hamada1998"
  "$MPS" animate "$RUNS/hamada1998" --colour material --out "$FIG/hamada1998_animation.gif" --overwrite
  stamp hamada1998 "$t0"
fi
if want liquefied; then
  t0=$(date +%s)
  MPS=$MPS scripts/hamada_figures.sh --liquefied "$RUNS/hamada1998_liquefied"
  stamp liquefied "$t0"
fi
if want sweep; then
  t0=$(date +%s)
  rm -rf "$RUNS/sweep_hamada1998_nu"
  PYTHON=$PY sh scripts/hamada_sweep.sh -j 2 -o "$RUNS/sweep_hamada1998_nu" | tee "$FIG/sweep_hamada1998_nu_table.txt"
  cp "$RUNS/sweep_hamada1998_nu/summary/compare.csv" "$FIG/sweep_hamada1998_nu.csv"
  cp "$RUNS/sweep_hamada1998_nu/summary/compare_lateral.png" "$FIG/sweep_hamada1998_nu.png"
  stamp sweep "$t0"
fi
if want convergence; then
  t0=$(date +%s)
  "$MPS" validate hamada1998 --tier full --out "$RUNS/validate" -q || true
  cp "$RUNS/validate/hamada1998/convergence/convergence.png" "$FIG/hamada1998_convergence.png"
  cp "$RUNS/validate/hamada1998/convergence/convergence.md" "$FIG/hamada1998_convergence_table.txt"
  "$PY" -c 'import sys; from mps_cli.validation.hamada1998 import convergence_study as c; c(sys.argv[1], spacings=(0.01, 0.007, 0.005), overrides=["solver.gradient_correction=false"])' "$RUNS/convergence_standard"
  cp "$RUNS/convergence_standard/convergence.md" "$FIG/hamada1998_convergence_standard_table.txt"
  "$PY" -c 'import sys; from mps_cli.validation.hamada1998 import convergence_study as c; c(sys.argv[1], spacings=(0.01, 0.007, 0.005), overrides=["solver.viscosity_average=\"particle\""])' "$RUNS/convergence_particle_viscosity"
  cp "$RUNS/convergence_particle_viscosity/convergence.md" "$FIG/hamada1998_convergence_particle_viscosity_table.txt"
  stamp convergence "$t0"
fi
if want spheric; then
  t0=$(date +%s)
  "$MPS" validate spheric_test6 --tier full --out "$RUNS/validate" -q || true
  cp "$RUNS/validate/spheric_test6/"{spheric_test6_drag.png,spheric_test6_table.txt} "$FIG/"
  stamp spheric "$t0"
fi
if want spheric3d; then
  t0=$(date +%s)
  "$MPS" validate spheric_test2 --tier full --out "$RUNS/validate" -q || true
  cp "$RUNS/validate/spheric_test2/"{spheric_test2.png,spheric_test2_table.txt} "$FIG/"
  "$MPS" postprocess "$RUNS/validate/spheric_test2/run" --times 0.5 > /dev/null
  cp "$RUNS/validate/spheric_test2/run/post/particles_t0.5_material.png" "$FIG/spheric_test2_particles_t0.5.png"
  stamp spheric3d "$t0"
fi
if want three_d; then
  t0=$(date +%s)
  "$MPS" validate hamada1998_3d --tier full --out "$RUNS/validate" -q || true
  cp "$RUNS/validate/hamada1998_3d/hamada1998_3d_table.md" "$FIG/hamada1998_3d_table.txt"
  cp "$RUNS/validate/hamada1998_3d/hamada1998_3d_profiles.png" "$FIG/"
  stamp three_d "$t0"
fi
if want column; then
  t0=$(date +%s)
  "$MPS" validate yeh_petroff --tier full --out "$RUNS/validate" -q || true
  cp "$RUNS/validate/yeh_petroff/"{yeh_petroff_force.png,yeh_petroff_table.txt} "$FIG/"
  stamp column "$t0"
fi
if want bingham; then
  t0=$(date +%s)
  "$MPS" validate bingham_pile --tier full --out "$RUNS/validate" -q || true
  cp "$RUNS/validate/bingham_pile/bingham_pile.png" "$FIG/"
  cp "$RUNS/validate/bingham_pile/bingham_pile_table.md" "$FIG/bingham_pile_table.txt"
  stamp bingham "$t0"
fi
if want models; then
  t0=$(date +%s)
  "$MPS" validate models --tier full --out "$RUNS/validate" -q || true
  cp "$RUNS/validate/models/models_table.md" "$FIG/hamada1998_models_table.txt"
  for f in displacement profile; do cp "$RUNS/validate/models/models_$f.png" "$FIG/hamada1998_models_$f.png"; done
  stamp models "$t0"
fi
if want piles; then
  t0=$(date +%s)
  "$MPS" validate piles_3d --tier full --out "$RUNS/validate" -q || true
  cp "$RUNS/validate/piles_3d/piles_3d_table.md" "$FIG/hamada1998_piles_table.txt"
  for f in force_time line_force; do cp "$RUNS/validate/piles_3d/pile_$f.png" "$FIG/hamada1998_piles_$f.png"; done
  cp "$RUNS/validate/piles_3d/pile_displacement_plan.png" "$FIG/hamada1998_piles_displacement.png"
  stamp piles "$t0"
fi
if [[ -d "$RUNS/validate" ]]; then  # the benchmarks' records, and the pages' tables generated from them
  "$PY" -m mps_cli.validation.records --record "$RUNS/validate"
fi
stamp "all ($ONLY)" "$t_all"
if [[ "$ONLY" == "dambreak hamada1998 liquefied sweep convergence spheric spheric3d three_d column bingham models piles" ]]; then
  { echo "# scripts/make_figures.sh on $(uname -n), $(nproc) cores, $(date -u +%Y-%m-%d)"; cat "$RUNS/times.txt"; } > "$TIMES"
fi
echo "figures in $FIG/ (runs in $RUNS/)"
