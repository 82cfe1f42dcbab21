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

# 1. The sample subject: 12 poses of a synthetic hand with ground truth.
echo "-- hphantom: synthetic subject, 12 poses at $voxel mm -> $subject"
"$bin/hphantom" "$subject" --force --voxel "$voxel" --summary "$out/hphantom.json"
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
echo "-- hseg: cancellous bones of every pose, full bones of p00 (Dice against the phantom's truth)"
for p in $poses; do
  "$bin/hseg" --subject "$subject" --pose "$p" --truth --quiet --no-overlays --summary "$out/hseg-$p.json"
done
"$bin/hseg" --subject "$subject" --pose p00 --mode full --truth --quiet --summary "$out/hseg-p00-full.json"
echo "-- hsurf: one mesh per bone and label map"
for p in $poses; do
  "$bin/hsurf" --subject "$subject" --pose "$p" --truth --quiet --summary "$out/hsurf-$p.json" \
    > "$out/hsurf-$p.txt"
done
python3 - "$out" $poses <<'PY'
import json, statistics, sys
out, poses = sys.argv[1], sys.argv[2:]
def fig(name): return json.load(open(f"{out}/{name}.json"))["figures"]
worst, secs = [], []
for p in poses:
    f = json.load(open(f"{out}/hseg-{p}.json"))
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
echo "   per-bone distances to the truth: $out/hsurf-pNN.txt"
echo "   overlays: $subject/seg/p00-full-overlays/<bone>.png"

# 3. Registration (hreg): every bone of every pose, the neutral meshes moved into each pose.
echo "-- hreg: rigid registration of every bone in every pose (errors against the truth)"
"$bin/hreg" --subject "$subject" --allow-failures --quiet --summary "$out/hreg.json"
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
"$bin/hrig" fit --subject "$subject" --summary "$out/hrig-fit.json" | sed 's/^/   /'
"$bin/hrig" fit --subject "$subject" --naive --quiet --summary "$out/hrig-naive.json" > /dev/null
"$bin/hrig" ik --subject "$subject" --opposition --quiet --summary "$out/hrig-ik.json"
leap="$here/../shared/data/leap/pinch.json"
if [ -f "$leap" ]; then
  "$bin/hrig" retarget --subject "$subject" --leap "$leap" --resample 25 --quiet --summary "$out/hrig-retarget.json"
fi
python3 - "$out" <<'PY'
import json, os, sys
out = sys.argv[1]
f = json.load(open(f"{out}/hrig-fit.json"))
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
"$bin/htet" --subject "$subject" --quiet --summary "$out/htet.json"
python3 - "$out/htet.json" <<'PY'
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

# 6. The soft tissue (hsim) and the skinning baseline (hskin) over the start of hrig's thumb
# opposition (its first 0.2 s: 5 frames at 25 fps; the sample hand is hphantom's default, whose
# fingers' skins are one up to the PIP joints, and the rest of the opposition tears the tissue
# between index and middle finger: on a phantom made with --spread 8 it converges, README hsim,
# issue 14). The run reports what converged.
echo "-- hsim: quasi-static FEM of the soft tissue, thumb opposition frames 0-4 (0.2 s at 25 fps)"
head -n 6 "$subject/anim/opposition.csv" > "$subject/anim/opposition-start.csv"
"$bin/hsim" --subject "$subject" --anim opposition-start --allow-unconverged --quiet --summary "$out/hsim.json"
"$bin/hskin" --subject "$subject" --anim opposition-start --quiet --summary "$out/hskin.json"
python3 - "$out/hsim.json" "$out/hskin.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))["figures"]
k = json.load(open(sys.argv[2]))["figures"]
print(f"   {s['frames'] - s['unconverged']} of {s['frames']} frames converged, {s['median_seconds_per_frame']:.1f} s and "
      f"{s['median_newton_iterations']:.0f} Newton steps a frame (factorization {s['median_factorize_seconds']:.2f} s), "
      f"no inverted tet: {s['inverted_tets'] == 0}, bone penetration <= {s['max_penetration_mm']:.3f} mm")
print(f"   hskin (linear blend skinning, same frames): volume change up to "
      f"{k['max_volume_change_percent']:.2f} %, skin up to {k['max_penetration_mm']:.2f} mm inside bones")
PY
echo "   frames: $subject/sim/opposition-start/ (hand.pvd for ParaView), $subject/skinning/opposition-start/"

# 7. Pictures (hview; offscreen VTK, under xvfb-run where there is no display): the paper's
# figures for the sample hand. For the thumb opposition (its Fig. 1) hskin skins the start, hrig
# ik's four keyframes (the thumb at each fingertip) and the end; hview poses the bones by the rig.
echo "-- hview: pictures of every stage (the paper's figures) -> $subject/pictures"
python3 - "$subject/anim/opposition.csv" "$out/hrig-ik.json" "$subject/anim/opposition-keys.csv" <<'PY'
import csv, json, sys
rows = list(csv.reader(open(sys.argv[1])))
header, frames = rows[0], rows[1:]
t = [float(r[header.index("time")]) for r in frames]
keys = [0.0] + [k["time_s"] for k in json.load(open(sys.argv[2]))["figures"]["keyframes"]] + [t[-1]]
pick = sorted({min(range(len(t)), key=lambda i: abs(t[i] - k)) for k in keys})
with open(sys.argv[3], "w", newline="") as f:
    csv.writer(f, lineterminator="\n").writerows([header] + [frames[i] for i in pick])
PY
"$bin/hskin" --subject "$subject" --anim opposition-keys --quiet --summary "$out/hskin-keys.json"
"$bin/hview" --subject "$subject" --stage all --quiet --summary "$out/hview.json"
python3 - "$out/hview.json" "$subject/pictures" <<'PY'
import json, os, sys
j, pics = json.load(open(sys.argv[1])), sys.argv[2]
written = [os.path.relpath(p, pics) for p in j["figures"]["pictures"]]
frames = [p for p in written if os.sep in p]
print(f"   {len(written) - len(frames)} figures and {len(frames)} frame pictures in {j['seconds']:.0f} s")
for name, what in [("seg-p00.png", "segmentation over the scan (seg-pNN.png: every pose)"),
                   ("reg-poses.png", "bones in all poses (the paper's Fig. 8)"),
                   ("rig.png", "rig axes at the joint centres (Fig. 10)"),
                   ("tet.png", "tets cut away, with materials (Fig. 12)"),
                   ("sim-opposition-start-vs-skinning.png", "FEM beside skinning (Fig. 17)"),
                   ("sim-opposition-keys-skinning-strip.png", "thumb opposition (Fig. 1)"),
                   ("contact-sheet.png", "all of them on one sheet")]:
    if name in written:
        print(f"   {name:40s} {what}")
PY
echo "== results in $out"
