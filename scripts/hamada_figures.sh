#!/usr/bin/env bash
# Regenerate the README's Hamada & Wakamatsu (1998) figures and table:
#   scripts/hamada_figures.sh [RUN_DIR]          run the case (about 1 min on 2 cores), then postprocess
#   scripts/hamada_figures.sh --no-run [RUN_DIR] postprocess an existing run only
# Copies the three figures (Fig. 2, 3a, 3b of the reference paper) and the summary into docs/figures/.
set -euo pipefail
cd "$(dirname "$0")/.."
MPS=${MPS:-mps}
RUN=1
if [[ "${1:-}" == "--no-run" ]]; then RUN=0; shift; fi
DIR=${1:-runs/hamada1998}
if [[ $RUN == 1 ]]; then
  "$MPS" run cases/hamada1998.toml --out "$DIR" --overwrite
fi
mkdir -p docs/figures
"$MPS" postprocess "$DIR" --colour material --colour speed | tee docs/figures/hamada1998_table.txt
cp "$DIR/post/particles_t1.0_material.png" docs/figures/hamada1998_particles_t1.0.png
cp "$DIR/post/displacement.png" docs/figures/hamada1998_displacement.png
cp "$DIR/post/profile.png" docs/figures/hamada1998_profile.png
cp "$DIR/post/summary.json" docs/figures/hamada1998_summary.json
echo "figures in docs/figures/ (from $DIR)"
