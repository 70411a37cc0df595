#!/usr/bin/env bash
# The 1998 paper's Fig. 1 on a Slurm cluster: one array task per panel, each on one core,
# checkpointed every 10 cycles; a task that is preempted or requeued continues from its
# checkpoint (Slurm's SIGTERM stops it cleanly with a checkpoint), and a last job writes the
# report, montage and manifest of everything done.
#
#   OUT=$PWD/patterns sbatch --export=ALL examples/patterns.sbatch
#   # once the array is queued (its job id is printed):
#   sbatch --dependency=afterany:<array job id> --wrap "sidewall patterns --report --out $PWD/patterns"
#
# Every task writes into its own case directory under $OUT (a shared file system); the panels
# take hours (a and b the longest: 684 and 2704 cycles). Rerunning the script resumes all of them
# and keeps the cases done.
#SBATCH --job-name=sidewall-patterns
#SBATCH --array=0-6
#SBATCH --cpus-per-task=1
#SBATCH --mem=2G
#SBATCH --time=2-00:00:00
#SBATCH --requeue
#SBATCH --signal=TERM@120
#SBATCH --output=%x-%A_%a.log
set -euo pipefail

cases=(a b cd e f g h)
case=${cases[$SLURM_ARRAY_TASK_ID]}
out=${OUT:-$PWD/patterns}
bin=${SIDEWALL:-sidewall}

# Exit status 130 (stopped by SIGTERM with a checkpoint) asks Slurm to run the task again.
set +e
"$bin" patterns --case "$case" --out "$out" --jobs 1 --checkpoint-every 10
status=$?
set -e
if [ "$status" -eq 130 ] && [ -n "${SLURM_JOB_ID:-}" ]; then
  scontrol requeue "${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}"
fi
exit "$status"
