#!/usr/bin/env bash
# The main job: run the mrihand pipeline, as far as it exists, on the built-in sample
# subject, and print where the results are and their key figures.
#   Usage: scripts/demo.sh [OUT]     (default OUT: ./demo-out)
# Sets up (installs missing Debian packages, builds) first.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="${1:-$PWD/demo-out}"
build="${HAND_BUILD_DIR:-$here/build}"
mkdir -p "$out"
if ! "$here/scripts/setup.sh" "$build" > "$out/setup.log" 2>&1; then
  tail -30 "$out/setup.log"; echo "demo: set-up failed, see $out/setup.log" >&2; exit 1
fi
bin="$build/bin"
export HAND_SHARE="$here/share"

echo "== mrihand demo -> $out"
echo "-- skeleton (share/skeleton.json)"
"$bin/hinfo" --quiet "$here/share/skeleton.json" | head -4
cp "$here/share/skeleton.json" "$out/skeleton.json"

subject="$out/subject"
# The paper's 0.5 mm voxels: about 8 minutes on 2 cores. HAND_DEMO_VOXEL=0.8 takes 3, but
# the thin shafts of the small phalanges are then only 2-3 voxels wide and segment worse.
voxel="${HAND_DEMO_VOXEL:-0.5}"
# The neutral fingers spread 8 degrees at their MP joints, as a relaxed hand lies in the scanner:
# with hphantom's default (0) the fingers' skins are one up to their PIP joints, and the thumb
# opposition tears the tissue between index and middle finger (README, hsim).
spread="${HAND_DEMO_SPREAD:-8}"

# The stages run as the Make pipeline (scripts/pipeline.mk), so -j and re-runs come for free: a
# second demo into the same OUT redoes only what is out of date. The demo's options: hseg and
# hsurf compare with the phantom's truth, hreg keeps going past a failed bone (and says so).
jobs="${HAND_DEMO_JOBS:-2}"
# The soft tissue at about 37k tets (htet's defaults give about 145k: a thumb contact frame then
# takes hsim more than 7 minutes on 2 cores instead of about 3).
htet_flags="${HAND_DEMO_HTET_FLAGS:---coarse 5 --crease 2 --bone-size 4}"
mk() {  # LOG TARGET... [VAR=VALUE...]: the pipeline on the demo's subject, its output into OUT/LOG
  local log="$out/$1"
  shift
  echo "   make -f scripts/pipeline.mk SUBJECT=$subject -j$jobs $* (log: $log)"
  if ! make -s -f "$here/scripts/pipeline.mk" SUBJECT="$subject" BIN="$bin" -j"$jobs" FLAGS=--quiet \
       HSEG_FLAGS=--truth HSURF_FLAGS=--truth HREG_FLAGS=--allow-failures HTET_FLAGS="$htet_flags" \
       HSIM_FLAGS="--allow-unconverged --max-iterations 100 --continuation 2" "$@" > "$log" 2>&1; then
    tail -20 "$log" >&2
    echo "demo: make $* failed, see $log" >&2
    exit 1
  fi
}
sum="$subject/summary"

# 1. The sample subject: 12 poses of a synthetic hand with ground truth.
echo "-- hphantom: synthetic subject, 12 poses at $voxel mm, fingers spread $spread deg -> $subject"
if [ -f "$out/hphantom.json" ] &&
   python3 -c 'import json, sys; o = json.load(open(sys.argv[1]))["options"]; sys.exit(not (o["voxel_mm"] == float(sys.argv[2]) and o["spread_deg"] == float(sys.argv[3]) and o["poses"] == 12))' \
     "$subject/truth/phantom.json" "$voxel" "$spread" 2> /dev/null; then
  echo "   (made before with these options: kept, so that the pipeline below has nothing to redo)"
else
  "$bin/hphantom" "$subject" --force --voxel "$voxel" --spread "$spread" --summary "$out/hphantom.json"
fi
python3 - "$out/hphantom.json" <<'PY'
import json, sys
f = json.load(open(sys.argv[1]))["figures"]
p = f["poses"]
print(f"   {len(p)} poses, p00 {p[0]['dims'][0]}x{p[0]['dims'][1]}x{p[0]['dims'][2]} voxels; "
      f"skin {f['skin_triangles']} triangles ({f['skin_crease_triangles']} on creases); "
      f"truth bones {f['truth_bone_triangles']} triangles")
print(f"   seeds: {100 * max(x['seed_fraction'] for x in p):.3f}% of voxels at most; "
      f"{f['seconds']:.0f} s")
PY
echo "   pictures: $subject/mri/p00.png (neutral) ... p11.png"

# 2. Segmentation (hseg) of every pose, full bones of the neutral pose, and bone meshes (hsurf).
poses=$(cd "$subject/mri" && ls p??.nii.gz | sed 's/.nii.gz//')
echo "-- hseg, hsurf: cancellous bones of every pose, full bones of p00 (Dice against the phantom's truth), one mesh per bone"
mk make-seg-bones.log seg bones
python3 - "$sum" $poses <<'PY'
import json, statistics, sys
sums, poses = sys.argv[1], sys.argv[2:]
def fig(name): return json.load(open(f"{sums}/{name}.json"))["figures"]
worst, secs = [], []
for p in poses:
    f = json.load(open(f"{sums}/hseg-{p}.json"))
    worst.append(min(f["figures"]["dice"].values())); secs.append(f["timings"]["segment"])
print(f"   hseg cancellous: worst bone Dice per pose {min(worst):.3f}..{max(worst):.3f}; "
      f"median {statistics.median(secs):.1f} s per pose")
d = fig("hseg-p00-full")["dice"]
print(f"   hseg full (p00): mean Dice {statistics.mean(d.values()):.3f}, worst {min(d.values()):.3f}")
tri, dist, haus = [], [], []
for p in poses:
    f = fig(f"hsurf-{p}")
    tri.append(f["triangles"]); dist.append(f.get("distance_mean_mm", float("nan")))
    haus.append(f.get("hausdorff_mm", float("nan")))
print(f"   hsurf: {tri[0]} triangles in p00 (cancellous + full); mean distance to the truth meshes "
      f"{min(dist):.3f}..{max(dist):.3f} mm per pose, Hausdorff up to {max(haus):.2f} mm")
PY
echo "   meshes: $subject/bones/pNN/cancellous/<bone>.obj, $subject/bones/p00/full/<bone>.obj"
echo "   per-bone Dice and distances to the truth: $sum/hseg-pNN.json; $out/make-seg-bones.log"
echo "   overlays: $subject/seg/p00-full-overlays/<bone>.png"

# 3. Registration (hreg): every bone of every pose, the neutral meshes moved into each pose.
echo "-- hreg: rigid registration of every bone in every pose (errors against the truth)"
mk make-reg.log reg
python3 - "$subject" <<'PY'
import json, math, statistics, sys
s = sys.argv[1]
reg = json.load(open(f"{s}/reg/transforms.json"))["poses"]
tru = json.load(open(f"{s}/truth/transforms.json"))["poses"]
def angle(q, p):  # angle between two unit quaternions, degrees
    d = abs(sum(a * b for a, b in zip(q, p)))
    return math.degrees(2 * math.acos(min(1.0, d)))
rot, bad = [], []
for pose, bones in reg.items():
    if pose == "p00": continue
    for b, t in bones.items():
        e = angle(t["rotation"], tru[pose][b]["rotation"]); rot.append(e)
        if e > 1: bad.append(f"{pose}/{b}")
print(f"   rotation error median {statistics.median(rot):.2f} deg, max {max(rot):.1f} deg over {len(rot)} bone poses; "
      f"{len(bad)} above 1 deg (issue 5 asks median <= 0.3, max <= 1 deg)")
PY
echo "   registered meshes: $subject/reg/pNN/<bone>.obj"

# 4. The rig (hrig): fitted to hreg's transforms (Table 1, compared with the truth rig), the
# naive baseline, the thumb opposition sequence by IK, and a Leap recording retargeted.
echo "-- hrig: joint rig fitted to the registered motion (Table 1 of the paper; truth: $subject/truth/rig.json)"
mk make-rig.log rig
sed 's/^/   /' "$out/make-rig.log"
"$bin/hrig" fit --subject "$subject" --naive --quiet --summary "$out/hrig-naive.json" > /dev/null
"$bin/hrig" ik --subject "$subject" --opposition --quiet --summary "$out/hrig-ik.json"
leap="$here/../shared/data/leap/pinch.json"
if [ -f "$leap" ]; then
  "$bin/hrig" retarget --subject "$subject" --leap "$leap" --resample 25 --quiet --summary "$out/hrig-retarget.json"
fi
python3 - "$out" "$sum" <<'PY'
import json, os, sys
out = sys.argv[1]
f = json.load(open(f"{sys.argv[2]}/hrig-fit.json"))
a, l, t = f["figures"]["average"], f["figures"]["leave_one_out_average"], f["figures"].get("truth", {})
n = json.load(open(f"{out}/hrig-naive.json"))["figures"]["average"]
print(f"   full model {a['FMR_deg']:.2f} deg / {a['FMx_mm']:.2f} mm, partial {a['PMR_deg']:.2f} deg / {a['PMx_mm']:.2f} mm, "
      f"naive {n['FMR_deg']:.2f} deg / {n['FMx_mm']:.2f} mm (paper: 1.84 / 0.45, 2.45 / 0.69); "
      f"fit {f['timings']['fit']:.2f} s")
print(f"   unseen poses (leave one out): full {l['FMR_deg']:.2f} deg / {l['FMx_mm']:.2f} mm, partial {l['PMR_deg']:.2f} deg / {l['PMx_mm']:.2f} mm")
if t:
    print(f"   against the truth rig: axes within {t['max_axis_deg']:.2f} deg, centres within {t['max_centre_mm']:.2f} mm")
tf = f["figures"].get("truth_fit")
if tf:
    print(f"   against the same fit of the truth transforms: axes within {tf['max_axis_deg']:.2f} deg, "
          f"centres within {tf['max_centre_mm']:.2f} mm (the pipeline's own error)")
k = json.load(open(f"{out}/hrig-ik.json"))["figures"]["keyframes"]
print("   thumb opposition: gaps " + ", ".join(f"{x['finger']} {x['gap_mm']:.2f} mm" for x in k) +
      "; pads " + ", ".join(f"{x['normal_angle_deg']:.0f}" for x in k) + " deg from facing each other")
if os.path.exists(f"{out}/hrig-retarget.json"):
    r = json.load(open(f"{out}/hrig-retarget.json"))["figures"]
    print(f"   Leap pinch retargeted: {r['frames_fitted']} frames, {r['mean_rms_error_deg']:.2f} deg RMS, "
          f"{r['mean_ik_ms']:.1f} ms per frame -> {r['output']}")
PY
echo "   rig: $subject/rig/rig.json, report.csv, loo.csv; animations: $subject/anim/"

# 5. The soft-tissue tet mesh (htet) between the skin and hsurf's neutral bones, constrained
# through hrig's fitted rig.
echo "-- htet: soft-tissue tet mesh, joint tets removed, bone constraints, materials"
mk make-tet.log tet
grep '^warning' "$out/make-tet.log" | sed 's/^/   /' || true
python3 - "$sum/htet.json" <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
f, t = j["figures"], j["timings"]
q, c = f["quality"], f["constraints"]
print(f"   {f['tets']} tets, {f['vertices']} vertices (paper: 101,941 / 29,583); skin {f['outer']['faces']} "
      f"and bones {f['inner']['faces']} triangles; min dihedral {q['min_dihedral_deg']:.1f} deg, "
      f"{q['tets_below_10deg']} tets under 10 deg, none inverted: {q['inverted'] == 0}")
print(f"   {c['total']} constrained vertices, every bone: {not c['bones_without']}; "
      f"sweep {t['sweep']:.1f} s (paper: 10 min), TetGen {t['tetgen']:.1f} s, whole htet {j['seconds']:.0f} s")
PY
echo "   tets: $subject/tet/hand.vtu (ParaView), constraints.json, summary.json"

# 6. The soft tissue (hsim) and the skinning baseline (hskin) through the thumb opposition (the
# paper's Fig. 1): the rest shape, two frames on the way to the index fingertip, the thumb at
# the index, then at each further fingertip in turn (hrig ik's keyframes), each frame solved
# from the one before by load continuation in steps of at most 2 degrees per DOF (with hsim's
# default of 4 the contact frame stopped at |g| 2.8 N). The contact takes hsim about 2.5 minutes
# on 2 cores; HAND_DEMO_CONTACTS=4 goes through all four fingers (the whole Fig. 1).
contacts="${HAND_DEMO_CONTACTS:-1}"
echo "-- hsim, hskin: quasi-static FEM of the soft tissue and linear blend skinning, thumb opposition to $contacts fingertip(s)"
python3 - "$subject/anim/opposition.csv" "$out/hrig-ik.json" "$contacts" "$subject/anim/opposition-keys.csv" <<'PY'
import csv, json, sys
rows = list(csv.reader(open(sys.argv[1])))
header, frames = rows[0], rows[1:]
t = [float(r[header.index("time")]) for r in frames]
contact = [k["time_s"] for k in json.load(open(sys.argv[2]))["figures"]["keyframes"]][:max(1, int(sys.argv[3]))]
keys = [0.0, contact[0] / 3, 2 * contact[0] / 3] + contact
pick = sorted({min(range(len(t)), key=lambda i: abs(t[i] - k)) for k in keys})
new = [header] + [frames[i] for i in pick]
try:  # unchanged keys keep the file's time stamp, so that make has nothing to redo
    if list(csv.reader(open(sys.argv[4]))) == new: sys.exit(0)
except FileNotFoundError:
    pass
with open(sys.argv[4], "w", newline="") as f:
    csv.writer(f, lineterminator="\n").writerows(new)
PY
mk make-sim.log sim ANIM=opposition-keys
python3 - "$sum/hsim-opposition-keys.json" "$sum/hskin-opposition-keys.json" "$subject/sim/opposition-keys/frames.csv" <<'PY'
import csv, json, sys
s = json.load(open(sys.argv[1]))["figures"]
k = json.load(open(sys.argv[2]))["figures"]
print(f"   {s['frames'] - s['unconverged']} of {s['frames']} frames converged, {s['median_seconds_per_frame']:.0f} s and "
      f"{s['median_newton_iterations']:.0f} Newton steps a frame (factorization {s['median_factorize_seconds']:.2f} s), "
      f"no inverted tet: {s['inverted_tets'] == 0}, bone penetration <= {s['max_penetration_mm']:.3f} mm")
for r in csv.DictReader(open(sys.argv[3])):
    print(f"   frame {r['frame']} ({r['status']}): {r['newton_iterations']} Newton steps, {float(r['seconds']):.0f} s, "
          f"{r['self_contacts']} skin contacts, min J {float(r['min_J']):.3f}, volume {float(r['volume_change_percent']):+.2f} %")
print(f"   hskin (linear blend skinning, same frames): volume change up to "
      f"{k['max_volume_change_percent']:.2f} %, skin up to {k['max_penetration_mm']:.2f} mm inside bones")
PY
echo "   frames: $subject/sim/opposition-keys/ (hand.pvd for ParaView), $subject/skinning/opposition-keys/"

# 6b. Against the truth: FEM and skinning of a scanned pose (HAND_DEMO_SCAN, default p02, the
# half fist; empty: skipped) driven by the angles hrig fit found for it, each skin measured
# against the phantom's truth skin of that scan (hinfo --distance-to).
scan="${HAND_DEMO_SCAN-p02}"
anims="opposition-keys"
if [ -n "$scan" ]; then
  echo "-- hsim, hskin against the truth: the scanned pose $scan from the fitted rig's angles, to the truth skin truth/skin/$scan.obj"
  python3 - "$subject/rig/angles.csv" "$scan" "$subject/anim/scan-$scan.csv" <<'PY'
import csv, sys
rows = list(csv.reader(open(sys.argv[1])))
new = [rows[0]] + [r for r in rows[1:] if r[0] in ("p00", sys.argv[2])]
if len(new) != 3: sys.exit(f"demo: {sys.argv[1]} has no row {sys.argv[2]}")
try:  # unchanged: keep the time stamp, so that make has nothing to redo
    if list(csv.reader(open(sys.argv[3]))) == new: sys.exit(0)
except FileNotFoundError:
    pass
with open(sys.argv[3], "w", newline="") as f:
    csv.writer(f, lineterminator="\n").writerows(new)
PY
  anims="$anims scan-$scan"
  mk make-sim-scan.log sim ANIM="scan-$scan"
  for who in sim skinning; do
    "$bin/hinfo" "$subject/$who/scan-$scan/$scan.obj" --distance-to "$subject/truth/skin/$scan.obj" \
      --no-self-intersections --json --quiet > "$out/distance-$who-$scan.json" ||
      { echo "demo: hinfo --distance-to failed on $subject/$who/scan-$scan/$scan.obj" >&2; exit 1; }
  done
  python3 - "$out" "$scan" "$subject/sim/scan-$scan/frames.csv" "$subject/skinning/scan-$scan/frames.csv" <<'PY'
import csv, json, sys
out, scan = sys.argv[1], sys.argv[2]
for who, frames in (("hsim (FEM)", sys.argv[3]), ("hskin (skinning)", sys.argv[4])):
    key = "sim" if who.startswith("hsim") else "skinning"
    d = json.load(open(f"{out}/distance-{key}-{scan}.json"))["files"][0]["distance_to"]
    r = {x["name"]: x for x in csv.DictReader(open(frames))}[scan]
    extra = f", {r['status']} in {float(r['seconds']):.0f} s" if "status" in r else ""
    print(f"   {who:17s} to the truth skin: mean {d['mean_mm']:.3f} mm, 95% {d['p95_mm']:.2f} mm, max {d['max_mm']:.2f} mm; "
          f"volume {float(r['volume_change_percent']):+.2f} %{extra}")
PY
fi

# 7. Pictures (hview; offscreen VTK, under xvfb-run where there is no display): the paper's
# figures for the sample hand, one hview run per stage and a contact sheet, by the pipeline.
echo "-- hview: pictures of every stage (the paper's figures) -> $subject/pictures"
mk make-pictures.log pictures ANIM="$anims"
SCAN="$scan" python3 - "$sum" "$subject/pictures" <<'PY'
import glob, json, os, sys
sums, pics = sys.argv[1], sys.argv[2]
written, seconds = [], 0.0
for f in sorted(glob.glob(f"{sums}/hview-*.json")):
    j = json.load(open(f))
    written += [os.path.relpath(p, pics) for p in j["figures"]["pictures"]]
    seconds += j["seconds"]
frames = [p for p in written if os.sep in p]
print(f"   {len(written) - len(frames)} figures and {len(frames)} frame pictures in {seconds:.0f} s of hview")
for name, what in [("seg-p00.png", "segmentation over the scan (seg-pNN.png: every pose)"),
                   ("reg-poses.png", "bones in all poses (the paper's Fig. 8)"),
                   ("rig.png", "rig axes at the joint centres (Fig. 10)"),
                   ("tet.png", "tets cut away, with materials (Fig. 12)"),
                   ("sim-opposition-keys-strip.png", "thumb opposition by FEM (Fig. 1)"),
                   ("sim-opposition-keys-vs-skinning.png", "FEM beside skinning (Fig. 17)"),
                   (f"sim-scan-{os.environ.get('SCAN', 'p02')}-vs-skinning.png", "FEM beside skinning in a scanned pose"),
                   ("contact-sheet.png", "all of them on one sheet")]:
    if name in written:
        print(f"   {name:40s} {what}")
PY
echo "== results in $out"
