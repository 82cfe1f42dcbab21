# htet on the phantom fixture's truth bones and rig (explicit mode), then bad input: each
# case exits 2 naming the file and leaves no tet folder behind.
source "$(dirname "$0")/common.sh"
S="${HAND_FIXTURE_SUBJECT:?the phantom fixture subject}"
B="$S/truth/bones/p00/full"
R="$S/truth/rig.json"
K="$S/skeleton.json"
SKIN="$S/skin/neutral.ply"

expect 0 "tets" -- "$BIN/htet" --skin "$SKIN" --bones "$B" --rig "$R" --skeleton "$K" --out good --summary good.json
valid_json good.json
valid_json good/constraints.json
CHECKS=$((CHECKS + 1))
python3 - good.json <<'PY' || fail "htet figures out of bounds"
import json, sys
f = json.load(open(sys.argv[1]))["figures"]
q = f["quality"]
print(f"{f['tets']} tets, min dihedral {q['min_dihedral_deg']:.2f}, max radius-edge {q['max_radius_edge']:.2f}, "
      f"inverted {q['inverted']}, constraints {f['constraints']['total']}")
assert q["inverted"] == 0 and q["degenerate"] == 0
assert f["tetgen"]["boundary_is_input"] is True
assert not f["constraints"]["bones_without"], f["constraints"]["bones_without"]
g = sum(j["gap_samples"] for j in f["joint_tets"].values())
c = sum(j["gap_samples_in_tets"] for j in f["joint_tets"].values())
print(f"joint gaps: {c} of {g} mid-gap samples still inside a tet")
# measured on the fixture: 12 of 447 (the rim of the articular regions, where the facing
# surfaces end)
assert g > 300 and c <= 18
a = f["auto_creases_vs_input"]
print(f"automatic creases: {a['input_share_found']:.3f} of the phantom's crease area found, "
      f"{a['auto_share_in_input']:.3f} of theirs inside it")
# measured on the fixture: 0.590 found, 0.712 inside (the thenar crease is not drawn by the rule)
assert a["input_share_found"] >= 0.40 and a["auto_share_in_input"] >= 0.48
PY

# Real bone shapes (MyoHand, overlapping third metacarpal and capitate), when the data is there.
M="${HAND_FIXTURE_BONES_SUBJECT:-}"
if [ -n "$M" ] && [ -f "$M/skin/neutral.ply" ]; then
  expect 0 "tets" -- "$BIN/htet" --skin "$M/skin/neutral.ply" --bones "$M/truth/bones/p00/full" \
    --rig "$M/truth/rig.json" --skeleton "$M/skeleton.json" --out myo --summary myo.json
  CHECKS=$((CHECKS + 1))
  python3 - myo.json <<'PY' || fail "htet on the MyoHand bones: figures out of bounds"
import json, sys
f = json.load(open(sys.argv[1]))["figures"]
q = f["quality"]
print(f"MyoHand: {f['tets']} tets, min dihedral {q['min_dihedral_deg']:.2f}, welded {f['inner']['overlapping_bones']}, "
      f"kept input meshes {f['inner']['kept_input_mesh']}")
assert q["inverted"] == 0 and q["degenerate"] == 0 and f["tetgen"]["boundary_is_input"] is True
assert ["capitate", "mc3"] in f["inner"]["overlapping_bones"]
assert not f["constraints"]["bones_without"], f["constraints"]["bones_without"]
PY
else
  echo "skipped: no MyoHand fixture subject"
fi

# Bad input.
python3 - "$S/skin/neutral.obj" <<'PY'
import sys
lines = open(sys.argv[1]).read().splitlines()
# An open skin that repair cannot close: the faces beyond y = 150 mm (the middle fingertip) cut
# away, a hole far longer than --max-hole.
vs = [tuple(map(float, l.split()[1:4])) for l in lines if l.startswith("v ")]
def keep(l):
    if not l.startswith("f "): return True
    return max(vs[int(t.split("/")[0]) - 1][1] for t in l.split()[1:4]) < 150
open("open.obj", "w").write("\n".join(l for l in lines if keep(l)) + "\n")
verts = [i for i, l in enumerate(lines) if l.startswith("v ")]
lines[verts[3]] = "v nan 0 0"
open("nan.obj", "w").write("\n".join(lines) + "\n")
PY
mkdir -p far && cp "$B"/*.obj far/
python3 - far/mid3.obj <<'PY'
import sys
out = []
for l in open(sys.argv[1]):
    if l.startswith("v "):
        x, y, z = map(float, l.split()[1:4]); l = f"v {x} {y + 80} {z}\n"
    out.append(l)
open(sys.argv[1], "w").write("".join(out))
PY
python3 - "$R" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
r["joints"] = [j for j in r["joints"] if j["name"] != "pip3"]
json.dump(r, open("nopip3.json", "w"))
PY
echo -n "" > empty.json
echo '{"crease": {"E_Pa": -5}}' > badE.json
echo '{"crease": {"nu": 0.5}}' > badnu.json

expect 2 "nosuch.ply: no such file" -- "$BIN/htet" --skin nosuch.ply --bones "$B" --rig "$R" --skeleton "$K" --out t1
absent t1
expect 2 "open.obj: not closed after repair" -- "$BIN/htet" --skin open.obj --bones "$B" --rig "$R" --skeleton "$K" --out t2
absent t2
expect 2 "nan.obj" -- "$BIN/htet" --skin nan.obj --bones "$B" --rig "$R" --skeleton "$K" --out t3
absent t3
expect 2 "outside the skin" -- "$BIN/htet" --skin "$SKIN" --bones far --rig "$R" --skeleton "$K" --out t4
absent t4
expect 2 "no joint 'pip3'" -- "$BIN/htet" --skin "$SKIN" --bones "$B" --rig nopip3.json --skeleton "$K" --out t5
absent t5
expect 2 "empty.json" -- "$BIN/htet" --skin "$SKIN" --bones "$B" --rig "$R" --skeleton "$K" --out t6 --materials empty.json
absent t6
expect 2 "E_Pa" -- "$BIN/htet" --skin "$SKIN" --bones "$B" --rig "$R" --skeleton "$K" --out t7 --materials badE.json
absent t7
expect 2 "nu" -- "$BIN/htet" --skin "$SKIN" --bones "$B" --rig "$R" --skeleton "$K" --out t8 --materials badnu.json
absent t8
expect 1 "" -- "$BIN/htet" --skin "$SKIN" --out t9
absent t9
expect 1 "--align needs --mri" -- "$BIN/htet" --skin "$SKIN" --bones "$B" --rig "$R" --skeleton "$K" --out t10 --align
absent t10
expect 2 "bones/p00/full: missing (run hseg" -- "$BIN/htet" --subject "$S"
# Subject mode reads the standard paths and writes tet/ whole.
W="$WORK/subject"
mkdir -p "$W/bones/p00" "$W/rig" && cp -r "$S/skeleton.json" "$S/skin" "$W/" && cp -r "$B" "$W/bones/p00/full"
expect 2 "rig/rig.json: missing (run hrig fit" -- "$BIN/htet" --subject "$W"
absent "$W/tet"
cp "$R" "$W/rig/rig.json"
expect 0 "wrote $W/tet" -- "$BIN/htet" --subject "$W" --formats veg
for f in hand.vtu hand.node hand.ele hand.veg outer.obj inner.obj inner.ply creases.ply constraints.json summary.json; do
  CHECKS=$((CHECKS + 1)); [ -s "$W/tet/$f" ] || fail "subject mode did not write tet/$f"
done
valid_json "$W/tet/summary.json"
finish
