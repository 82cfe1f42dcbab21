# hsim on the thumb opposition (hrig ik --opposition) of a phantom whose neutral fingers are
# spread at their MP joints (hphantom --spread 8), so that the skins of neighbouring fingers
# part at their webs: the frame where the thumb pad meets the index pad (1.24 s), reached from
# rest by load continuation (--frames), on a coarse htet mesh. As built (--spread 0) the skins
# are one up to the PIP joints, and this frame tears the tissue between index and middle
# finger (elastic energy 23,000 against 366 here; it did not converge).
source "$(dirname "$0")/common.sh"
expect 0 "" -- "$BIN/hphantom" subject --voxel 2 --poses 2 --no-pictures --skin-facet 1.2 --truth-skin-facet 2 \
  --spread 8 --force --quiet
S=subject R=subject/truth/rig.json K=subject/skeleton.json
"$BIN/htet" --skin "$S/skin/neutral.ply" --bones "$S/truth/bones/p00/full" --rig "$R" --skeleton "$K" --out tet \
  --coarse 5 --crease 2 --bone-size 4 --quiet > htet.log 2>&1 || fail "htet failed: $(cat htet.log)"
CHECKS=$((CHECKS + 1))
! grep -q "joins neighbouring fingers" htet.log || fail "htet still finds fingers joined beyond their webs: $(cat htet.log)"
expect 0 "251 frames" -- "$BIN/hrig" ik --subject "$S" --rig "$R" --meshes "$S/truth/bones/p00/full" --opposition \
  --out opp.csv
expect 0 "1 frame" -- "$BIN/hsim" --tet tet --rig "$R" --skeleton "$K" --anim opp.csv --frames 31:32 --out sim \
  --no-vtu --bones --embed "$S/skin/neutral.ply" --max-iterations 100
CHECKS=$((CHECKS + 1))
python3 - tet/summary.json sim/frames-31-32.csv sim/f0031.obj sim/bones/f0031 <<'PY' || fail "the opposition frame out of bounds"
import csv, json, math, sys
joined = json.load(open(sys.argv[1]))["joined_digits"]
print("htet: fingers joined to " + ", ".join(f"{'-'.join(p['digits'])} {p['joined_mm']:.0f} mm" for p in joined))
f = next(csv.DictReader(open(sys.argv[2])))
def verts(path):
    return [tuple(map(float, l.split()[1:4])) for l in open(path) if l.startswith("v ")]
skin = verts(sys.argv[3])
# The pads: skin vertices within 6 mm of the thumb's or the index's distal phalanx, each to
# the nearer of the two; the gap is the least distance between the two sets.
T, I = (verts(f"{sys.argv[4]}/{b}.obj")[::4] for b in ("dist1", "dist2"))
box = [(min(c) - 6, max(c) + 6) for c in zip(*(T + I))]
thumb, index = [], []
for v in skin:
    if all(lo <= x <= hi for x, (lo, hi) in zip(v, box)):
        dt, di = min(math.dist(v, b) for b in T), min(math.dist(v, b) for b in I)
        if min(dt, di) <= 6:
            (thumb if dt < di else index).append(v)
gap = min(math.dist(a, b) for a in thumb for b in index)
print(f"hsim: {f['status']}, {f['newton_iterations']} Newton steps in {f['continuation_steps']} continuation steps, "
      f"{float(f['seconds']):.0f} s, energy {float(f['energy']):.1f}, min J {float(f['min_J']):.3f}, bone penetration "
      f"{float(f['max_penetration_mm']):.3f} mm, {f['self_contacts']} skin contacts, skin penetration "
      f"{float(f['max_self_penetration_mm']):.2f} mm ({f['folded_through']} folded through), volume "
      f"{float(f['volume_change_percent']):+.2f} %; thumb pad to index pad {gap:.2f} mm")
assert all(not p["beyond_web"] for p in joined)
assert f["status"] == "converged" and int(f["inverted"]) == 0
# measured: converged in 501 Newton steps over 28 continuation steps (it needs more than 50 in
# its last ones), energy 390.8 (as built, without the spread: 23,000, not converged), min J
# 0.098, 6 skin contacts with the pads 0.76 mm apart (the embedded 1.2 mm skin against the
# tets' 5 mm one), volume -2.13 %, bone penetration 0.127 mm (the flexed index's tissue into its
# proximal phalanx; 0.883 with the contact penalty at 10 N/mm instead of 100). Not yet the
# issue's targets: 27 skin vertices folded through the flexed index's creases (2.95 mm).
assert float(f["energy"]) <= 1.5 * 390.8
assert float(f["min_J"]) >= 0.098 / 1.5
assert int(f["self_contacts"]) > 0 and gap <= 1.5 * 0.76
assert abs(float(f["volume_change_percent"])) <= 1.5 * 2.13
assert float(f["max_penetration_mm"]) <= 1.5 * 0.127
assert f["penetrated_bone"] == "prox2"  # measured: tet vertex 5309 into the index's proximal phalanx
PY
finish
