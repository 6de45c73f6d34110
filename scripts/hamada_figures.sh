#!/usr/bin/env bash
# Regenerate the docs' Hamada & Wakamatsu (1998) figures and table:
#   scripts/hamada_figures.sh [RUN_DIR]              run cases/hamada1998.toml (about 1 min on 2 cores), postprocess
#   scripts/hamada_figures.sh --liquefied [RUN_DIR]  the same for cases/hamada1998_liquefied.toml (10 s, about
#                                                    13 min on one core; no VTU files)
#   scripts/hamada_figures.sh [--liquefied] --no-run [RUN_DIR]   postprocess an existing run only
# Copies the particle picture (Fig. 2 of the reference paper; at 1.0 s, or 10 s for the liquefied case), the
# displacement (Fig. 3a) and profile (Fig. 3b) figures and the summary into docs/figures/.
set -euo pipefail
cd "$(dirname "$0")/.."
MPS=${MPS:-mps}
RUN=1
CASE=hamada1998
PICTURE=1.0
RUN_ARGS=()
if [[ "${1:-}" == "--liquefied" ]]; then CASE=hamada1998_liquefied; PICTURE=10.0; RUN_ARGS=(--set output.vtu=false); shift; fi
if [[ "${1:-}" == "--no-run" ]]; then RUN=0; shift; fi
DIR=${1:-runs/$CASE}
if [[ $RUN == 1 ]]; then
  "$MPS" run "cases/$CASE.toml" --out "$DIR" --overwrite ${RUN_ARGS[@]+"${RUN_ARGS[@]}"}
fi
mkdir -p docs/figures
"$MPS" postprocess "$DIR" --colour material --colour speed | tee "docs/figures/${CASE}_table.txt"
cp "$DIR/post/particles_t${PICTURE}_material.png" "docs/figures/${CASE}_particles_t${PICTURE}.png"
cp "$DIR/post/displacement.png" "docs/figures/${CASE}_displacement.png"
cp "$DIR/post/profile.png" "docs/figures/${CASE}_profile.png"
cp "$DIR/post/summary.json" "docs/figures/${CASE}_summary.json"
echo "figures in docs/figures/ (from $DIR)"
