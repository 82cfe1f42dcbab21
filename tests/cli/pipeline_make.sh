# scripts/pipeline.mk on a copy of the phantom fixture (0.8 mm, 3 poses): bad input exits 2
# naming the problem; the plan of a fresh subject has every pose of mri/; the segmentation and
# one pose's meshes run for real and a second run does nothing; with the rest marked done
# (make -t), a complete subject gives nothing to do and a touched input re-runs exactly what
# depends on it (one pose's seeds: that pose's hseg and hsurf, then hreg, hrig, htet, hsim,
# hskin; not the other poses); a failed step leaves no target; chunked hsim (stand-in tools)
# is collected into sim/NAME/; the check target names what is missing.
source "$(dirname "$0")/common.sh"
S="${HAND_FIXTURE_SUBJECT:?the phantom fixture subject}"
MK="$SRC/scripts/pipeline.mk"
W="$WORK/subject"
mkdir -p "$W" && cp -r "$S/skeleton.json" "$S/mri" "$S/seeds" "$S/skin" "$W/"
pip_flexion "$W/skeleton.json" "$W/anim/flex.csv" 3 5
# HVIEW= leaves the pictures out of "all": they are hview's to test (cli.hview, view.render).
mk() { make -f "$MK" SUBJECT="$W" BIN="$BIN" HVIEW= "$@"; }

# plan NAME ARGS...: the tool commands `make -n ARGS` would run, one per line, into NAME.txt.
plan() {
  local name="$1"
  shift
  mk -n "$@" 2>&1 | sed -n "s|^$BIN/||p; s|^python3 .*/\(sim_chunks.py\).*|\1|p" > "$name.txt"
}
# runs NAME COUNT [PATTERN...]: NAME.txt has COUNT commands and a line matching each PATTERN.
runs() {
  local name="$1" count="$2"
  shift 2
  CHECKS=$((CHECKS + 1))
  local n
  n=$(wc -l < "$name.txt")
  [ "$n" = "$count" ] || { fail "$name: $n commands, expected $count:"; cat "$name.txt"; }
  for p in "$@"; do
    CHECKS=$((CHECKS + 1))
    grep -q -- "$p" "$name.txt" || { fail "$name: no command matching '$p':"; cat "$name.txt"; }
  done
}
# not_runs NAME PATTERN...: no command of NAME.txt matches a PATTERN.
not_runs() {
  local name="$1"
  shift
  for p in "$@"; do
    CHECKS=$((CHECKS + 1))
    ! grep -q -- "$p" "$name.txt" || { fail "$name: runs '$p':"; cat "$name.txt"; }
  done
}

# Bad input: make's exit code 2 and a message naming the problem.
expect 2 "give SUBJECT=DIR" -- make -f "$MK" BIN="$BIN"
expect 2 "$WORK/none: no such subject folder" -- make -f "$MK" SUBJECT="$WORK/none" BIN="$BIN"
mkdir -p empty nop00/mri && touch nop00/mri/p01.nii.gz
expect 2 "empty/mri: no such folder" -- make -f "$MK" SUBJECT=empty BIN="$BIN"
expect 2 "nop00/mri/p00.nii.gz: missing" -- make -f "$MK" SUBJECT=nop00 BIN="$BIN"
expect 2 "empty/hseg: no such tool" -- make -f "$MK" SUBJECT="$W" BIN=empty
expect 2 "anim/walk.csv: no such animation" -- mk -n sim ANIM=walk
expect 2 "give ANIM=" -- mk sim
expect 2 "CHUNK=x" -- mk -n sim ANIM=flex CHUNK=x

# A fresh subject: every pose of mri/, the full bones of p00 only, no sim without ANIM.
plan fresh all
runs fresh 10 "hseg --subject $W --pose p00 " "hseg --subject $W --pose p02 " \
  "hseg --subject $W --pose p00 --mode full" "hsurf --subject $W --pose p01 " "hreg " "hrig fit " "htet "
# Fewer poses: what mri/ holds (seeds of other poses do not count).
mkdir -p two/mri && cp -r "$W/seeds" "$W/skeleton.json" two/ && ln -s "$W/mri/p00.nii.gz" "$W/mri/p01.nii.gz" two/mri/
expect 0 "p00 p01" -- make -f "$MK" SUBJECT=two BIN="$BIN" -s poses
make -f "$MK" SUBJECT=two BIN="$BIN" HVIEW= -n all 2>&1 | sed -n "s|^$BIN/||p" > two.txt
runs two 8 "hseg --subject two --pose p01 " "hsurf --subject two --pose p01 "
not_runs two "--pose p02"

# make -B remakes the stages, never the inputs (a rule for an existing input would let
# .DELETE_ON_ERROR remove it): no input has a rule, a missing one a message.
plan always -B all ANIM=flex
runs always 12 "hseg " "hskin "
CHECKS=$((CHECKS + 1))
! mk -B -n all ANIM=flex 2>&1 | grep -q "missing" || fail "make -B would remake an input"
mv "$W/seeds/p02.nii.gz" p02-seeds.nii.gz
expect 2 "seeds/p02.nii.gz: missing" -- mk seg-p02
mv p02-seeds.nii.gz "$W/seeds/p02.nii.gz"

# For real: the segmentation of every pose (-j2), then one pose's meshes; again: nothing to do.
expect 0 "" -- mk -j2 seg FLAGS=--quiet HSEG_FLAGS=--no-overlays
for f in p00-cancellous p01-cancellous p02-cancellous p00-full; do
  CHECKS=$((CHECKS + 1))
  [ -s "$W/seg/$f.nii.gz" ] || fail "seg/$f.nii.gz missing after make seg"
done
expect 0 "" -- mk -q seg
expect 0 "" -- mk bones-p01 FLAGS=--quiet HSURF_FLAGS="--facet 1.5 --approximation 0.2"
CHECKS=$((CHECKS + 1))
ls "$W/bones/p01/cancellous/"*.obj > /dev/null 2>&1 && valid_json "$W/summary/hsurf-p01.json" ||
  fail "make bones-p01 wrote no meshes or summary"
expect 0 "" -- mk -q bones-p01

# A failing step leaves no target: a stand-in hsurf that writes its summary and exits 3 (as
# hsurf does when a mesh fails its checks), and hseg on seeds that are not a volume.
mkdir -p fake && for t in "$BIN"/h*; do ln -s "$t" fake/; done
rm fake/hsurf fake/hsim fake/hskin
cat > fake/hsurf <<'SH'
#!/usr/bin/env bash
while [ $# -gt 0 ]; do [ "$1" = --summary ] && echo '{}' > "$2"; shift; done
echo "error: hsurf: a mesh failed its checks" >&2
exit 3
SH
# Stand-in hsim --frames A:B --out DIR and hskin --subject S --anim CSV: tiny frames, quickly.
cat > fake/hsim <<'SH'
#!/usr/bin/env bash
while [ $# -gt 0 ]; do
  case "$1" in --frames) fr="$2" ;; --out) out="$2" ;; --summary) sum="$2" ;; esac
  shift
done
a="${fr%%:*}" b="${fr##*:}"
mkdir -p "$out"
echo "frame,name,status" > "$out/frames-$a-$b.csv"
for ((f = a; f < b; f++)); do
  n=$(printf f%04d "$f")
  echo "v 0 0 $f" > "$out/$n.obj" && echo "<VTKFile/>" > "$out/$n.vtu" && echo "$f,$n,converged" >> "$out/frames-$a-$b.csv"
done
echo '{}' > "$sum"
SH
cat > fake/hskin <<'SH'
#!/usr/bin/env bash
while [ $# -gt 0 ]; do
  case "$1" in --subject) subject="$2" ;; --anim) anim="$2" ;; --summary) sum="$2" ;; esac
  shift
done
out="$subject/skinning/$(basename "$anim" .csv)"
mkdir -p "$out" && echo "frame,name" > "$out/frames.csv"
for ((f = 0; f < $(($(wc -l < "$anim") - 1)); f++)); do
  n=$(printf f%04d "$f") && echo "v 0 0 0" > "$out/$n.obj" && echo "$f,$n" >> "$out/frames.csv"
done
echo '{}' > "$sum"
SH
chmod +x fake/hsurf fake/hsim fake/hskin
expect 2 "Deleting file '$W/summary/hsurf-p02.json'" -- mk bones-p02 BIN=fake
absent "$W/summary/hsurf-p02.json"
mkdir broken && cp -r "$W/skeleton.json" "$W/mri" "$W/seeds" broken/ && head -c 100 "$W/seeds/p02.nii.gz" > broken/seeds/p02.nii.gz
expect 2 "broken/seeds/p02.nii.gz" -- make -f "$MK" SUBJECT=broken BIN="$BIN" seg-p02 FLAGS=--quiet
absent broken/seg/p02-cancellous.nii.gz

# The rest marked done (make -t touches the targets, in folders that must exist): a complete
# subject has nothing to do.
(cd "$W" && mkdir -p reg rig tet sim/flex skinning/flex)
mk -t all ANIM=flex > /dev/null
expect 0 "" -- mk -q all ANIM=flex
plan done all ANIM=flex
runs done 0
plan done_chunks all ANIM=flex CHUNK=2  # the chunks are secondary: sim/flex/ is up to date
runs done_chunks 0

# settle: make -t, so that the next touch starts from a complete subject. touch_later: a newer
# time stamp than those make -t just wrote (file times move in clock ticks of a few ms).
settle() { mk -t all ANIM=flex > /dev/null; }
touch_later() { sleep 0.1 && touch "$@"; }
touch_later "$W/seeds/p01.nii.gz"
plan seeds_p01 all ANIM=flex
runs seeds_p01 7 "hseg --subject $W --pose p01 " "hsurf --subject $W --pose p01 " "hreg " "hrig fit " \
  "htet " "hsim --subject $W --anim $W/anim/flex.csv " "hskin "
not_runs seeds_p01 "--pose p00" "--pose p02" "--mode full"
settle
touch_later "$W/seeds/p00.nii.gz"
plan seeds_p00 all ANIM=flex
runs seeds_p00 8 "hseg --subject $W --pose p00 " "hseg --subject $W --pose p00 --mode full" \
  "hsurf --subject $W --pose p00 " "hreg " "hsim "
not_runs seeds_p00 "--pose p01" "--pose p02"
settle
touch_later "$W/skin/neutral.ply"
plan skin all ANIM=flex
runs skin 3 "htet " "hsim " "hskin "
settle
touch_later "$W/anim/flex.csv"
plan anim all ANIM=flex CHUNK=2
runs anim 4 "hsim --subject $W --anim $W/anim/flex.csv --frames 0:2 --checkpoint --out $W/sim-chunks/flex/0-2 " \
  "hsim .* --frames 2:3 " "sim_chunks.py" "hskin "

# Chunked hsim for real with the stand-ins, in parallel, collected into sim/flex/ (the frames,
# frames.csv in frame order, hand.pvd at the animation's times); then nothing to do.
expect 0 "2 chunks, 3 frames" -- mk -j2 sim ANIM=flex CHUNK=2 BIN=fake
CHECKS=$((CHECKS + 1))
[ "$(ls "$W/sim/flex")" = "$(printf '%s\n' f0000.obj f0000.vtu f0001.obj f0001.vtu f0002.obj f0002.vtu frames.csv hand.pvd)" ] ||
  fail "sim/flex holds: $(ls "$W/sim/flex" | tr '\n' ' ')"
CHECKS=$((CHECKS + 1))
[ "$(cut -d, -f1 "$W/sim/flex/frames.csv" | tr '\n' ' ')" = "frame 0 1 2 " ] || fail "sim/flex/frames.csv: $(cat "$W/sim/flex/frames.csv")"
CHECKS=$((CHECKS + 1))
grep -q 'timestep="0.08" group="" part="0" file="f0002.vtu"' "$W/sim/flex/hand.pvd" || fail "hand.pvd: $(cat "$W/sim/flex/hand.pvd")"
absent "$W/sim-chunks"
expect 0 "" -- mk -q sim ANIM=flex CHUNK=2 BIN=fake

# check: names what is missing (make -t left the mesh folders out), passes once they are there.
expect 2 "missing $W/bones/p00/cancellous" -- mk check ANIM=flex
for d in bones/p00/cancellous bones/p00/full bones/p02/cancellous reg/p00 reg/p01 reg/p02; do
  mkdir -p "$W/$d" && touch "$W/$d/capitate.obj"
done
for f in seg/p00-cancellous.nii.gz reg/transforms.json rig/report.csv rig/angles.csv tet/hand.vtu tet/constraints.json; do
  touch "$W/$f"
done
expect 0 "every output of poses p00 p01 p02 and animations flex" -- mk check ANIM=flex
rm "$W/sim/flex/f0001.obj"
expect 2 "sim/flex/frames.csv: not all 3 frames" -- mk check ANIM=flex
finish
