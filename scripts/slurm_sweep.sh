#!/bin/sh
# A parameter sweep as a SLURM job array, for clusters without Dask (example: adapt the #SBATCH lines).
#
# On the login node, from the repository root (the sweep directory must be on a file system the nodes share):
#
#   scripts/slurm_sweep.sh CASE VALUE... [-o SWEEP_DIR]
#   scripts/slurm_sweep.sh cases/hamada1998.toml 1e-3 3e-3 1e-2 3e-2 1e-1 -o sweeps/hamada_nu
#
# submits one array task per value (task i runs the i-th value into SWEEP_DIR/<PARAM>=<value>/) and a summary job
# that starts when every task has ended, however it ended (afterany), and writes SWEEP_DIR/summary/compare.csv
# with `mps postprocess --compare`. As with scripts/sweep_viscosity.sh: PARAM (default
# materials.sand.kinematic_viscosity) names the swept key, a completed run is skipped (submit again to resume),
# and SWEEP_DIR/sweep_log.csv gets one line per task (value, status, exit code, wall s, node).
#
#SBATCH --job-name=mps-sweep
#SBATCH --cpus-per-task=4
#SBATCH --mem=4G
#SBATCH --time=02:00:00
#SBATCH --output=slurm-%x-%A_%a.out

set -u
PARAM=${PARAM:-materials.sand.kinematic_viscosity}
MPS=${MPS:-mps}

CASE= VALUES= SWEEP_DIR= N=0
while [ $# -gt 0 ]; do
    case $1 in
        -o) [ $# -ge 2 ] || { echo "error: -o needs SWEEP_DIR" >&2; exit 2; }; SWEEP_DIR=$2; shift 2 ;;
        -*) echo "error: unknown option $1; usage: $0 CASE VALUE... [-o SWEEP_DIR]" >&2; exit 2 ;;
        *) if [ -z "$CASE" ]; then CASE=$1; else VALUES="$VALUES $1"; N=$((N + 1)); fi; shift ;;
    esac
done
[ -n "$CASE" ] && [ "$N" -gt 0 ] || { echo "usage: $0 CASE VALUE... [-o SWEEP_DIR]" >&2; exit 2; }
SWEEP_DIR=${SWEEP_DIR:-sweeps/$(basename "$CASE" .toml)}

# ---- on the login node: submit the array, then the summary job ---------------------------------------------------
if [ -z "${SLURM_ARRAY_TASK_ID:-}" ] && [ -z "${SWEEP_SUMMARY:-}" ]; then
    [ -f "$CASE" ] || { echo "error: $CASE: case file not found" >&2; exit 2; }
    mkdir -p "$SWEEP_DIR/logs" || exit 2
    # shellcheck disable=SC2086  # VALUES is a word list on purpose
    array=$(sbatch --parsable --array=0-$((N - 1)) --export=ALL,PARAM="$PARAM" "$0" "$CASE" $VALUES -o "$SWEEP_DIR") || exit 1
    array=${array%%;*}  # "jobid;cluster" -> jobid
    # shellcheck disable=SC2086
    summary=$(sbatch --parsable --dependency=afterany:"$array" --cpus-per-task=1 \
        --export=ALL,PARAM="$PARAM",SWEEP_SUMMARY=1 "$0" "$CASE" $VALUES -o "$SWEEP_DIR") || exit 1
    echo "submitted: array job $array ($N runs of $PARAM), summary job ${summary%%;*}; results in $SWEEP_DIR"
    exit 0
fi

# ---- the summary job ---------------------------------------------------------------------------------------------
if [ -n "${SWEEP_SUMMARY:-}" ]; then
    set --
    for value in $VALUES; do
        [ -f "$SWEEP_DIR/$PARAM=$value/particles.h5" ] && set -- "$@" "$SWEEP_DIR/$PARAM=$value"
    done
    [ $# -gt 0 ] || { echo "error: no run wrote any output; see $SWEEP_DIR/logs/" >&2; exit 1; }
    exec "$MPS" postprocess --compare "$@" --out "$SWEEP_DIR/summary"
fi

# ---- one array task: the value with index SLURM_ARRAY_TASK_ID ---------------------------------------------------
case $SLURM_ARRAY_TASK_ID in *[!0-9]*) echo "error: SLURM_ARRAY_TASK_ID=$SLURM_ARRAY_TASK_ID" >&2; exit 2 ;; esac
[ "$SLURM_ARRAY_TASK_ID" -lt "$N" ] || { echo "error: task $SLURM_ARRAY_TASK_ID: only $N values" >&2; exit 2; }
set -- $VALUES
shift "$SLURM_ARRAY_TASK_ID"
value=$1
name=$PARAM=$value
dir=$SWEEP_DIR/$name
mkdir -p "$SWEEP_DIR/logs"
LOG=$SWEEP_DIR/sweep_log.csv
[ -f "$LOG" ] || echo "finished,run,$PARAM,status,exit_code,wall_s,host" > "$LOG"
if grep -q '"completed": *true' "$dir/run.json" 2>/dev/null; then
    echo "$name: already completed, skipped"
    echo "$(date +%Y-%m-%dT%H:%M:%S),$name,$value,skipped,0,0,$(uname -n)" >> "$LOG"
    exit 0
fi
export NUMBA_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}
start=$(date +%s)
"$MPS" run "$CASE" --out "$dir" --overwrite -q --set "$PARAM=$value" > "$SWEEP_DIR/logs/$name.log" 2>&1
rc=$?
status=$(sed -n 's/^ *"status": *"\([a-z]*\)".*/\1/p' "$dir/run.json" 2>/dev/null | head -n 1)
[ "$rc" -eq 0 ] || [ "${status:-error}" != completed ] || status=error
echo "$(date +%Y-%m-%dT%H:%M:%S),$name,$value,${status:-error},$rc,$(( $(date +%s) - start )),$(uname -n)" >> "$LOG"
echo "$name: ${status:-error} (exit $rc)"
exit "$rc"
