#!/usr/bin/env bash
# The 1998 paper's Fig. 1 on a Slurm cluster: one array task per panel, each on one core,
# checkpointed every 10 cycles; a last job writes the report, montage and manifest of
# everything done. Two minutes before its time limit Slurm signals the task's shell
# (`--signal=B:TERM@120`), which passes the signal on to sidewall: it stops at its next phase
# with a checkpoint and exits with status 130, and the task requeues itself and continues from
# that checkpoint. A task killed without warning (a node lost) continues from its last periodic
# checkpoint when it is requeued.
#
#   OUT=$PWD/patterns sbatch --export=ALL examples/patterns.sbatch
#   # once the array is queued (its job id is printed):
#   sbatch --dependency=afterany:<array job id> --wrap "sidewall patterns --report --out $PWD/patterns"
#
# Every task writes into its own case directory under $OUT (a shared file system); the panels
# take hours (a and b the longest: 684 and 2704 cycles). Rerunning the script resumes all of them
# and keeps the cases done. SIDEWALL names the binary (default: `sidewall` on the PATH);
# PATTERNS_ARGS adds arguments to every task's `sidewall patterns`, e.g. a reduced layer for a
# trial of the set-up: PATTERNS_ARGS="--set n=2000 --set box_width=18.26 --set cycles=40".
# Memory: a case at N = 60 000 holds about 0.15 GB; checkpoints written by sidewall before
# their format 3 (written out in full, 45-95 MB) take up to 1.6 GB to read.
#SBATCH --job-name=sidewall-patterns
#SBATCH --array=0-6
#SBATCH --cpus-per-task=1
#SBATCH --mem=4G
#SBATCH --time=2-00:00:00
#SBATCH --requeue
#SBATCH --signal=B:TERM@120
#SBATCH --output=%x-%A_%a.log
#SBATCH --open-mode=append
set -euo pipefail

cases=(a b cd e f g h)
case=${cases[$SLURM_ARRAY_TASK_ID]}
out=${OUT:-$PWD/patterns}
bin=${SIDEWALL:-sidewall}
read -r -a extra <<< "${PATTERNS_ARGS:-}"

# sidewall runs in the background so that the shell, which Slurm signals, can pass SIGTERM on
# (a shell waiting on a foreground command would act on it only once the command had ended).
# Exit status 130 (stopped by SIGTERM with a checkpoint) asks Slurm to run the task again.
set +e
"$bin" patterns --case "$case" --out "$out" --jobs 1 --checkpoint-every 10 "${extra[@]}" &
pid=$!
term=0
trap 'term=1; kill -TERM "$pid" 2>/dev/null' TERM
wait "$pid"
status=$?
# The trapped signal ends `wait` at once: wait again, until sidewall has written its checkpoint
# and exited, and take its own status (127: it had already ended and been waited for).
if [ "$term" -eq 1 ]; then
  wait "$pid"
  again=$?
  [ "$again" -ne 127 ] && status=$again
fi
set -e
if [ "$status" -eq 130 ] && [ -n "${SLURM_JOB_ID:-}" ]; then
  scontrol requeue "${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}"
fi
exit "$status"
