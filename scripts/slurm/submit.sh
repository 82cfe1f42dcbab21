#!/usr/bin/env bash
# Submit the mrihand pipeline of one subject folder as Slurm jobs, chained by
# --dependency=afterok:
#   1. a job array over the poses: hseg and hsurf of each pose (p00 also its full bones),
#   2. hreg, 3. hrig fit, 4. htet,
#   5. per animation, a job array over chunks of frames (hsim --frames A:B --checkpoint, each
#      chunk into its own folder), then a job that collects the chunks into sim/NAME/ and runs
#      hskin,
#   6. the pictures of every stage and animation and their contact sheet (hview, when it is
#      built in --bin; --no-pictures leaves them out, as where the nodes lack xvfb-run),
#   7. a final job (afterany: it runs whatever happened) that checks that every expected output
#      exists (the pictures included), and fails otherwise.
# Each job runs `make` on scripts/pipeline.mk for its step, so the commands, options and
# outputs are those of a Make run, and a resubmission redoes only what is out of date.
#
#   scripts/slurm/submit.sh SUBJECT [--partition P] [--account A] [--time T] [--sim-time T]
#       [--mem M] [--cpus N] [--anim NAME|FILE.csv]... [--chunk N] [--bin DIR]
#       [--no-pictures] [--sbatch 'MORE OPTIONS'] [--wait] [--dry-run]
#
# Logs: SUBJECT/slurm/logs/JOBNAME-JOBID[_TASK].out, one per job and array task; the job ids
# and names: SUBJECT/slurm/jobs.txt. Tool options come from the environment, as for Make
# (FLAGS, HSEG_FLAGS, HSURF_FLAGS, HREG_FLAGS, HRIG_FLAGS, HTET_FLAGS, HSIM_FLAGS, HSKIN_FLAGS,
# HVIEW_FLAGS):
# sbatch passes it to the jobs. Every job is submitted with --kill-on-invalid-dep=yes, so a
# failed step cancels what depends on it (the final check still runs and says what is missing).
# --wait blocks until the final check and exits 0 when it passed, 3 when it failed or did not
# run. Exit codes otherwise: 0 submitted, 1 bad usage, 2 bad input (the subject, the
# animations, the tools), 4 sbatch refused a job.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
pipeline="$(cd "$here/.." && pwd)/pipeline.mk"

usage() {  # [CODE]: the synopsis above, to stdout for --help, else to stderr
  local code="${1:-1}"
  sed -n 's/^#   \(scripts\/slurm\/submit.sh.*\)/\1/p; s/^#       \(\[.*\)/    \1/p' "${BASH_SOURCE[0]}" |
    if [ "$code" = 0 ]; then cat; else cat >&2; fi
  exit "$code"
}
die() {  # CODE MESSAGE
  echo "submit.sh: $2" >&2
  exit "$1"
}

subject="" bin="$here/../../build/bin" chunk=25 wait=0 dry=0 pictures=1
anims=() common=() sim_time=() extra=()
while [ $# -gt 0 ]; do
  case "$1" in
    --partition|--account|--time|--mem)
      [ $# -ge 2 ] || usage
      common+=("$1=$2"); shift ;;
    --cpus) [ $# -ge 2 ] || usage; common+=("--cpus-per-task=$2"); shift ;;
    --sim-time) [ $# -ge 2 ] || usage; sim_time=("--time=$2"); shift ;;
    --anim) [ $# -ge 2 ] || usage; anims+=("$2"); shift ;;
    --chunk) [ $# -ge 2 ] || usage; chunk="$2"; shift ;;
    --bin) [ $# -ge 2 ] || usage; bin="$2"; shift ;;
    --sbatch) [ $# -ge 2 ] || usage; read -r -a more <<< "$2"; extra+=("${more[@]}"); shift ;;
    --no-pictures) pictures=0 ;;
    --wait) wait=1 ;;
    --dry-run) dry=1 ;;
    -h|--help) usage 0 ;;
    -*) echo "submit.sh: unknown option $1" >&2; usage ;;
    *) [ -z "$subject" ] || usage; subject="$1" ;;
  esac
  shift
done
[ -n "$subject" ] || die 2 "give the subject folder: submit.sh SUBJECT [OPTIONS] (--help)"
[ -d "$subject" ] || die 2 "$subject: no such subject folder"
[ -d "$subject/mri" ] || die 2 "$subject/mri: no such folder (the scans mri/pNN.nii.gz are the pipeline's input)"
[[ "$chunk" =~ ^[1-9][0-9]*$ ]] || die 1 "--chunk $chunk: the frames per chunk (a whole number >= 1)"
[ -d "$bin" ] || die 2 "$bin: no such folder (the tools; --bin DIR)"
subject="$(cd "$subject" && pwd)"
bin="$(cd "$bin" && pwd)"
for i in "${!anims[@]}"; do  # files absolute (the jobs may start elsewhere); names stay names
  case "${anims[$i]}" in
    *.csv) [ -f "${anims[$i]}" ] || die 2 "${anims[$i]}: no such animation"
           anims[$i]="$(cd "$(dirname "${anims[$i]}")" && pwd)/$(basename "${anims[$i]}")" ;;
  esac
done
if [ "$dry" = 0 ]; then
  command -v sbatch > /dev/null || die 2 "sbatch: not found (this is the Slurm submission; scripts/pipeline.mk runs the same steps with make)"
fi

# Ask the pipeline itself for the poses and each animation's chunks (it checks the subject,
# the tools and the animations, and says what is wrong).
mk=(make -s -f "$pipeline" "SUBJECT=$subject" "BIN=$bin")
ask() {
  local out
  out="$("${mk[@]}" "$@" 2>&1)" || { echo "$out" | sed 's/^[^ ]*pipeline.mk:[0-9]*: \*\*\* //' >&2; exit 2; }
  echo "$out"
}
poses=$(ask "ANIM=${anims[*]}" poses)
read -r -a pose_list <<< "$poses"
chunks=()  # per animation, its number of chunks
for a in "${anims[@]}"; do
  c="$(ask "ANIM=$a" "CHUNK=$chunk" chunks)"
  chunks+=("$(wc -w <<< "$c")")
done

jobs_file="$subject/slurm/jobs.txt"
[ "$dry" = 1 ] || { mkdir -p "$subject/slurm/logs" && : > "$jobs_file"; }
job=1000  # the id of the last job submitted (--dry-run: made up)
# submit NAME DEPENDENCY ARRAY -- MAKE-ARGUMENTS...: one job of step.sh; sets job.
submit() {
  local name="mrihand-$1" dep="$2" array="$3"
  shift 4
  local args=(--parsable --job-name="$name" --kill-on-invalid-dep=yes "${common[@]}")
  case "$name" in mrihand-sim-*) args+=("${sim_time[@]}") ;; esac
  if [ -n "$array" ]; then
    args+=(--array="$array" --output="$subject/slurm/logs/%x-%A_%a.out")
  else
    args+=(--output="$subject/slurm/logs/%x-%j.out")
  fi
  [ -z "$dep" ] || args+=(--dependency="$dep")
  args+=("${extra[@]}" "$here/step.sh" "$pipeline" "SUBJECT=$subject" "BIN=$bin" "$@")
  if [ "$dry" = 1 ]; then
    job=$((job + 1))
    echo "sbatch ${args[*]}"
  else
    job="$(sbatch "${args[@]}")" || die 4 "sbatch refused $name"
    job="${job%%;*}"  # --parsable: ID[;CLUSTER]
    echo "$job $name" >> "$jobs_file"
  fi
  echo "submit.sh: $job $name${array:+ (array $array)}${dep:+ after $dep}: make $*"
}

submit bones "" "1-${#pose_list[@]}" -- pose-task
after="$job"
submit reg "afterok:$job" "" -- reg
after="$after:$job"
submit rig "afterok:$job" "" -- rig
after="$after:$job"
submit tet "afterok:$job" "" -- tet
after="$after:$job"
tet="$job"
for i in "${!anims[@]}"; do
  a="${anims[$i]}"
  name="$(basename "$a" .csv)"
  submit "sim-$name" "afterok:$tet" "1-${chunks[$i]}" -- "ANIM=$a" "CHUNK=$chunk" sim-chunk
  after="$after:$job"
  submit "collect-$name" "afterok:$job" "" -- "ANIM=$a" "CHUNK=$chunk" sim
  after="$after:$job"
done
views=()  # make's arguments that leave the pictures out of the run and of the check
if [ "$pictures" = 1 ] && [ -x "$bin/hview" ]; then
  submit pictures "afterok:$after" "" -- "ANIM=${anims[*]}" pictures
  after="$after:$job"
else
  views=("HVIEW=")
  [ "$pictures" = 0 ] || echo "submit.sh: $bin/hview: not built, so no pictures job" >&2
fi
submit check "afterany:$after" "" -- "ANIM=${anims[*]}" ${views[@]+"${views[@]}"} check
check="$job"
echo "submit.sh: $subject: ${#pose_list[@]} poses (${pose_list[*]})${anims[*]:+, animations ${anims[*]} in chunks of $chunk frames}; final check: job $check; logs in $subject/slurm/logs/"
[ "$wait" = 1 ] && [ "$dry" = 0 ] || exit 0

# Wait for the final check, then take its state from Slurm: sbatch --wait would return 0 even
# for a job cancelled because a dependency failed.
while [ -n "$(squeue -h -j "$check" -t PENDING,CONFIGURING,RUNNING,COMPLETING,SUSPENDED -o %T 2>/dev/null)" ]; do
  sleep 2
done
state=$(sacct -X -n -j "$check" -o State 2>/dev/null | awk 'NF {print $1; exit}') || state=""
[ -n "$state" ] || state=$(scontrol show job "$check" 2>/dev/null | sed -n 's/.*JobState=\([A-Z_]*\).*/\1/p' | head -1)
if [ "$state" = COMPLETED ]; then
  echo "submit.sh: $subject: the pipeline is complete (job $check: $state)"
  exit 0
fi
echo "submit.sh: $subject: the final check did not pass (job $check: ${state:-unknown}); see $subject/slurm/logs/mrihand-check-$check.out" >&2
exit 3
