# scripts/slurm/submit.sh against a single-node Slurm that this test starts on localhost (its
# own munged, or auth/none without munge; state, spool, logs in the work folder; ports 16817
# and 16818 or the next free pair), on a small phantom (1.2 mm, 5 poses) and a 3-frame
# animation in chunks of 2: a failing array task stops its dependants (cancelled, no outputs)
# and the final check fails; a good run completes every job and array task in order, writes a
# log per task, and its outputs equal those of a Make run of the same subject. Skips (exit 77)
# where Slurm is not installed or does not start.
source "$(dirname "$0")/common.sh"
SUBMIT="$SRC/scripts/slurm/submit.sh"
# Where Slurm is missing the test skips, unless the checks that need no Slurm failed.
skip() {
  [ "$FAILED" = 0 ] || finish
  echo "SKIP: $*"
  exit 77
}

# Without Slurm: bad input exits 2 naming it; --dry-run prints the chain (a job array over the
# poses of mri/, one over the chunks of each animation, afterok between steps, afterany before
# the check) and submits nothing.
expect 2 "give the subject folder" -- "$SUBMIT"
expect 2 "none: no such subject folder" -- "$SUBMIT" none
mkdir -p d/mri d/seeds && touch d/mri/p00.nii.gz d/mri/p01.nii.gz
expect 2 "d/seeds/mri: no such folder" -- "$SUBMIT" d/seeds
expect 2 "d/anim/walk.csv: no such animation" -- "$SUBMIT" d --bin "$BIN" --anim walk --dry-run
pip_flexion "$SRC/share/skeleton.json" d/anim/flex.csv 3 5
"$SUBMIT" d --bin "$BIN" --anim flex --chunk 2 --partition p1 --dry-run > dry.txt 2>&1
CHECKS=$((CHECKS + 1))
python3 - dry.txt <<'PY' || { fail "submit.sh --dry-run: a wrong chain"; cat dry.txt; }
import re, sys
jobs = {}
for line in open(sys.argv[1]):
    if line.startswith("sbatch "):
        name = re.search(r"--job-name=(\S+)", line).group(1)
        jobs[name] = line
        assert "--partition=p1" in line and "--kill-on-invalid-dep=yes" in line, line
print(" ".join(jobs))
assert list(jobs) == ["mrihand-" + n for n in ("bones", "reg", "rig", "tet", "sim-flex", "collect-flex", "pictures", "check")]
assert "--array=1-2 " in jobs["mrihand-bones"] and "pose-task" in jobs["mrihand-bones"]
assert "--array=1-2 " in jobs["mrihand-sim-flex"] and "CHUNK=2 sim-chunk" in jobs["mrihand-sim-flex"]
assert "--dependency=afterok:1001 " in jobs["mrihand-reg"]
assert "--dependency=afterok:1001:1002:1003:1004:1005:1006 " in jobs["mrihand-pictures"] and " pictures" in jobs["mrihand-pictures"]
assert "--dependency=afterany:1001:1002:1003:1004:1005:1006:1007 " in jobs["mrihand-check"]
PY
"$SUBMIT" d --bin "$BIN" --anim flex --no-pictures --dry-run > dry-nopic.txt 2>&1
CHECKS=$((CHECKS + 1))
! grep -q "mrihand-pictures" dry-nopic.txt && grep -q "mrihand-check.* HVIEW= check" dry-nopic.txt ||
  { fail "submit.sh --no-pictures: a pictures job, or a check that expects pictures"; cat dry-nopic.txt; }
absent d/slurm
for c in slurmctld slurmd sbatch squeue scontrol sinfo; do
  command -v "$c" > /dev/null || skip "$c not found: Slurm is not installed (Debian: slurmctld slurmd slurm-client; scripts/setup.sh installs them)"
done
[ "$(id -u)" = 0 ] || skip "slurmd needs root to start jobs"

# ---- A single-node cluster on localhost -------------------------------------------------------
C="$WORK/slurm"
mkdir -p "$C/state" "$C/spool"
pids=()
stop_cluster() {
  for p in "${pids[@]}"; do kill "$p" 2> /dev/null; done
  for p in "${pids[@]}"; do
    for _ in $(seq 50); do kill -0 "$p" 2> /dev/null || break; sleep 0.1; done
    kill -9 "$p" 2> /dev/null
  done
  pids=()
}
trap stop_cluster EXIT
port_free() { ! (exec 3<> "/dev/tcp/127.0.0.1/$1") 2> /dev/null; }
port=16817
while ! port_free "$port" || ! port_free $((port + 1)); do
  port=$((port + 2))
  [ "$port" -lt 16840 ] || skip "ports 16817-16840 are all in use"
done
auth="AuthType=auth/none
CredType=cred/none"
if command -v munged > /dev/null; then
  mkdir -p -m 700 "$C/munge"
  head -c 1024 /dev/urandom > "$C/munge/munge.key" && chmod 400 "$C/munge/munge.key"
  if munged --force --key-file="$C/munge/munge.key" --socket="$C/munge/socket" \
       --pid-file="$C/munge/munged.pid" --log-file="$C/munge/munged.log" --seed-file="$C/munge/seed"; then
    pids+=("$(cat "$C/munge/munged.pid")")
    auth="AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$C/munge/socket"
  fi
fi
node="$(hostname -s)"
cat > "$C/slurm.conf" <<EOF
ClusterName=mrihandtest
SlurmctldHost=$node(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
$auth
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$C/state
SlurmdSpoolDir=$C/spool
SlurmctldPidFile=$C/slurmctld.pid
SlurmdPidFile=$C/slurmd.pid
SlurmctldLogFile=$C/slurmctld.log
SlurmdLogFile=$C/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SwitchType=switch/none
MpiDefault=none
SchedulerType=sched/builtin
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
JobCompType=jobcomp/filetxt
JobCompLoc=$C/jobcomp.txt
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
DependencyParameters=kill_invalid_depend
MinJobAge=3600
NodeName=$node NodeAddr=127.0.0.1 CPUs=$(nproc) State=UNKNOWN
PartitionName=test Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF="$C/slurm.conf"
slurmctld -D > "$C/slurmctld.out" 2>&1 &
pids+=($!)
sleep 1
slurmd -D > "$C/slurmd.out" 2>&1 &
pids+=($!)
# Up to 30 s for the node to come up; a daemon that exits ends the wait (sinfo without a
# controller takes seconds to give up, hence timeout).
node_state() { timeout 5 sinfo -h -o %T 2> /dev/null; }
start=$SECONDS
until [ "$(node_state)" = idle ]; do
  if ! kill -0 "${pids[-2]}" 2> /dev/null || ! kill -0 "${pids[-1]}" 2> /dev/null || [ $((SECONDS - start)) -gt 30 ]; then
    tail -n 5 "$C"/slurmctld.out "$C"/slurmd.out
    skip "the single-node Slurm did not start (logs in $C)"
  fi
  sleep 0.5
done
echo "slurm: node $node idle, ports $port/$((port + 1)), ${auth%%$'\n'*}"

# ---- A small subject and a short animation ---------------------------------------------------------
T="$WORK/tiny"
expect 0 "" -- "$BIN/hphantom" "$T" --quiet --voxel 1.2 --poses 5 --skin-facet 2 --truth-skin-facet 3 \
  --bone-facet 1.5 --supersample 1 --no-pictures
pip_flexion "$T/skeleton.json" "$T/anim/flex.csv" 3 5
# Cheap settings: coarse meshes, and hsim's frames cut at one Newton step (the chain is tested
# here, not the accuracy). At 1.2 mm small bones miss hreg's 0.5 mm RMS; flagged failed, they
# would leave hrig fit too few poses of some joints.
export FLAGS=--quiet HSURF_FLAGS="--facet 1.2 --approximation 0.2 --no-self-intersections" \
  HREG_FLAGS="--allow-failures --max-rms 3" HTET_FLAGS="--coarse 5 --crease 2 --bone-size 4 --sweep-step 5" \
  HSIM_FLAGS="--allow-unconverged --max-iterations 1" HVIEW_FLAGS="--size 400x250"
copy_inputs() {  # TO: the subject's inputs only
  mkdir -p "$1" && cp -r "$T/skeleton.json" "$T/mri" "$T/seeds" "$T/skin" "$T/anim" "$1/"
}
# states DIR: every job and array task of DIR/slurm/jobs.txt as "NAME TASK STATE START END", from
# scontrol (MinJobAge keeps finished jobs), into DIR.states.
states() {
  while read -r id _; do
    scontrol -o show job "$id"
  done < "$1/slurm/jobs.txt" | sed -n 's/.*JobName=\([^ ]*\) .*JobState=\([A-Z_]*\) .*StartTime=\([^ ]*\) EndTime=\([^ ]*\) .*/\1 \2 \3 \4/p' > "$1.states"
  sed 's/^/  /' "$1.states"
}
# count FILE NAME STATE N: FILE has N lines of job NAME in STATE.
count() {
  CHECKS=$((CHECKS + 1))
  local n
  n=$(grep -c "^$2 $3 " "$1")
  [ "$n" = "$4" ] || fail "$1: $n of $2 in $3, expected $4"
}

# ---- A failing task: its dependants are cancelled and the final check fails ------------------------
F="$WORK/failing"
mkdir -p "$F/mri" "$F/seeds" && cp "$T/skeleton.json" "$F/" && cp -r "$T/skin" "$F/"
cp "$T/mri/p00.nii.gz" "$T/mri/p01.nii.gz" "$F/mri/" && cp "$T/seeds/p00.nii.gz" "$F/seeds/"
head -c 200 "$T/seeds/p01.nii.gz" > "$F/seeds/p01.nii.gz"
expect 3 "the final check did not pass" -- "$SUBMIT" "$F" --bin "$BIN" --time 10:00 --no-pictures --wait
states "$F"
count "$F.states" mrihand-bones COMPLETED 1
count "$F.states" mrihand-bones FAILED 1
for j in reg rig tet; do count "$F.states" "mrihand-$j" CANCELLED 1; done
count "$F.states" mrihand-check FAILED 1
CHECKS=$((CHECKS + 1))
grep -q "Reason=DependencyNeverSatisfied" <(scontrol -o show job "$(awk '$2 == "mrihand-reg" {print $1}' "$F/slurm/jobs.txt")") ||
  fail "mrihand-reg was not cancelled for its dependency"
absent "$F/reg/transforms.json" "$F/seg/p01-cancellous.nii.gz"
CHECKS=$((CHECKS + 1))
grep -q "seeds/p01.nii.gz" "$F"/slurm/logs/mrihand-bones-*_2.out || fail "the failed task's log does not name the bad seeds"
CHECKS=$((CHECKS + 1))
grep -q "check: missing $F/reg/transforms.json" "$F"/slurm/logs/mrihand-check-*.out || fail "the check's log does not name what is missing"

# ---- A good run: every job and array task ran, in dependency order -------------------------------
G="$WORK/good"
copy_inputs "$G"
expect 0 "the pipeline is complete" -- "$SUBMIT" "$G" --bin "$BIN" --anim flex --chunk 2 --time 10:00 --wait
states "$G"
count "$G.states" mrihand-bones COMPLETED 5
for j in reg rig tet collect-flex pictures check; do count "$G.states" "mrihand-$j" COMPLETED 1; done
count "$G.states" mrihand-sim-flex COMPLETED 2
CHECKS=$((CHECKS + 1))
[ "$(wc -l < "$G.states")" = 13 ] || fail "$G.states: $(wc -l < "$G.states") jobs and tasks, expected 13"
# Each step started after every job of the step before it ended (ISO times sort as text).
CHECKS=$((CHECKS + 1))
python3 - "$G.states" <<'PY' || fail "a job started before the jobs it depends on ended"
import sys
jobs = [l.split() for l in open(sys.argv[1])]
order = ["mrihand-bones", "mrihand-reg", "mrihand-rig", "mrihand-tet", "mrihand-sim-flex", "mrihand-collect-flex", "mrihand-pictures"]
for a, b in zip(order, order[1:]):
    assert min(j[2] for j in jobs if j[0] == b) >= max(j[3] for j in jobs if j[0] == a), (a, b)
assert min(j[2] for j in jobs if j[0] == "mrihand-check") >= max(j[3] for j in jobs if j[0] != "mrihand-check")
PY
CHECKS=$((CHECKS + 1))
[ "$(ls "$G/slurm/logs" | wc -l)" = 13 ] || fail "logs: $(ls "$G/slurm/logs" | tr '\n' ' ')"
CHECKS=$((CHECKS + 1))
grep -q "every output of poses p00 p01 p02 p03 p04 and animations flex" "$G"/slurm/logs/mrihand-check-*.out ||
  fail "the final check did not pass: $(cat "$G"/slurm/logs/mrihand-check-*.out)"
# The pictures job: every stage's pictures, the animation's frames and the contact sheet.
for f in seg-p00 bones-poses reg-poses rig tet sim-flex-strip sim-flex-vs-skinning contact-sheet sim-flex/f0002; do
  CHECKS=$((CHECKS + 1))
  [ -s "$G/pictures/$f.png" ] || fail "the pictures job did not write pictures/$f.png: $(ls "$G/pictures" | tr '\n' ' ')"
done
stop_cluster

# ---- The same subject through Make: the same outputs --------------------------------------------------
M="$WORK/make"
copy_inputs "$M"
expect 0 "" -- make -f "$SRC/scripts/pipeline.mk" SUBJECT="$M" BIN="$BIN" HVIEW= -j2 all ANIM=flex CHUNK=2
expect 0 "" -- make -f "$SRC/scripts/pipeline.mk" SUBJECT="$G" BIN="$BIN" HVIEW= -q all ANIM=flex CHUNK=2
CHECKS=$((CHECKS + 1))
python3 - "$G" "$M" <<'PY' || fail "the Slurm run's outputs differ from the Make run's"
import csv, filecmp, json, os, sys
g, m = sys.argv[1:3]
def files(root):
    return sorted(os.path.relpath(os.path.join(d, f), root) for top in ("seg", "bones", "reg", "rig", "tet", "sim", "skinning")
                  for d, _, fs in os.walk(os.path.join(root, top)) for f in fs)
a, b = files(g), files(m)
assert a == b, set(a) ^ set(b)
def table(p):  # frames.csv without its timings
    rows = list(csv.reader(open(p)))
    keep = [i for i, h in enumerate(rows[0]) if "seconds" not in h]
    return [[r[i] for i in keep] for r in rows]
def untimed(j):  # a JSON record without its timings
    if isinstance(j, dict):
        return {k: untimed(v) for k, v in j.items() if "seconds" not in k}
    return [untimed(v) for v in j] if isinstance(j, list) else j
differ = []
for f in a:
    pg, pm = os.path.join(g, f), os.path.join(m, f)
    same = filecmp.cmp(pg, pm, shallow=False)
    if not same and f.endswith("frames.csv"):
        same = table(pg) == table(pm)
    elif not same and f.endswith(".json"):
        same = untimed(json.load(open(pg))) == untimed(json.load(open(pm)))
    if not same:
        differ.append(f)
print(f"{len(a)} output files compared, {len(differ)} differ")
assert not differ, differ
PY
finish
