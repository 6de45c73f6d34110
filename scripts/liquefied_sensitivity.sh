#!/bin/sh
# Sensitivity of cases/hamada1998_liquefied.toml to the coefficient of consolidation c_v and the friction angle:
#   scripts/liquefied_sensitivity.sh [-j JOBS] [-o SWEEP_DIR]      (default SWEEP_DIR: sweeps/hamada1998_liquefied)
# Runs `mps sweep` over c_v = 1e-2, 5e-2 m^2/s x phi = 25, 30, 35 degrees (six runs of the case's 10 s, about
# 13 min each on one core; completed runs are skipped, so rerun to resume), without VTU files, then prints the
# docs' table: displacement at A, plateau displacement and slope behind A at 1, 2, 4, 10 s and the fastest
# and the 99th-percentile sand particle speed at the end.
set -e
here=$(dirname "$0")
SWEEP_DIR=sweeps/hamada1998_liquefied
JOBS=2
while [ $# -gt 0 ]; do
  case "$1" in
    -j) JOBS=$2; shift 2 ;;
    -o) SWEEP_DIR=$2; shift 2 ;;
    *) echo "usage: $0 [-j JOBS] [-o SWEEP_DIR]" >&2; exit 2 ;;
  esac
done
MPS=${MPS:-mps}
PYTHON=${PYTHON:-python}
status=0
"$MPS" sweep "$here/../cases/hamada1998_liquefied.toml" \
  --param materials.sand.rheology.consolidation_coefficient=1e-2,5e-2 \
  --param materials.sand.rheology.friction_angle=25.0,30.0,35.0 \
  --param output.vtu=false --times 1.0,2.0,4.0,10.0 -j "$JOBS" -o "$SWEEP_DIR" --no-plots || status=$?
"$PYTHON" "$here/sweep_table.py" "$SWEEP_DIR/summary/compare.csv" \
  --param materials.sand.rheology.consolidation_coefficient --param materials.sand.rheology.friction_angle --speed
exit $status
