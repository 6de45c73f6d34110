#!/usr/bin/env bash
# Regenerate the README's hamada1998_liquefied figures and table:
#   scripts/liquefied_figures.sh [RUN_DIR]           run the case (10 s, about 13 min on one core), then postprocess
#   scripts/liquefied_figures.sh --no-run [RUN_DIR]  postprocess an existing run only
# Copies the displacement (Fig. 3a of the reference paper) and profile (Fig. 3b) figures, the particles at the end
# and the summary into docs/figures/, beside the constant-viscosity ones of scripts/hamada_figures.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
MPS=${MPS:-mps}
RUN=1
if [[ "${1:-}" == "--no-run" ]]; then RUN=0; shift; fi
DIR=${1:-runs/hamada1998_liquefied}
if [[ $RUN == 1 ]]; then
  "$MPS" run cases/hamada1998_liquefied.toml --out "$DIR" --overwrite --set output.vtu=false
fi
mkdir -p docs/figures
"$MPS" postprocess "$DIR" | tee docs/figures/hamada1998_liquefied_table.txt
cp "$DIR/post/displacement.png" docs/figures/hamada1998_liquefied_displacement.png
cp "$DIR/post/profile.png" docs/figures/hamada1998_liquefied_profile.png
cp "$DIR/post/particles_t10.0_material.png" docs/figures/hamada1998_liquefied_particles_t10.0.png
cp "$DIR/post/summary.json" docs/figures/hamada1998_liquefied_summary.json
echo "figures in docs/figures/ (from $DIR)"
