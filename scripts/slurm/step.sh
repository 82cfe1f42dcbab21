#!/usr/bin/env bash
# One step of the mrihand pipeline as a Slurm job, submitted by submit.sh: make of
# scripts/pipeline.mk with the arguments given, and TASK=SLURM_ARRAY_TASK_ID in an array job
# (the pose, or the chunk of frames, of this task). The rules, and so the commands each job
# runs, are those of a Make run.
#   sbatch [OPTIONS] step.sh PIPELINE.mk SUBJECT=DIR BIN=DIR [VAR=VALUE...] TARGET...
set -uo pipefail
mk="$1"
shift
echo "mrihand: job ${SLURM_JOB_ID:-?}${SLURM_ARRAY_TASK_ID:+ task $SLURM_ARRAY_TASK_ID} on $(hostname) at $(date -Is): make $*"
exec make -f "$mk" ${SLURM_ARRAY_TASK_ID:+TASK=$SLURM_ARRAY_TASK_ID} "$@"
