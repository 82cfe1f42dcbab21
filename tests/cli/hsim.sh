# hsim and hskin on a coarse htet mesh of the phantom fixture (truth bones and rig): a short
# flexion of fingers II-V, its last frames again as an independent chunk (--frames), a killed
# run resumed with --checkpoint, hskin beside it, then bad input: each exits 2 naming the file.
source "$(dirname "$0")/common.sh"
coarse_fixture_tets tet
# Frames 0-2: PIP II-V 0, 10, 20 deg and MP II-V 0, 5, 10 deg, 25 fps.
python3 - "$K" anim.csv <<'PY'
import json, sys
sk = json.load(open(sys.argv[1]))
dofs = [d for j in sk["joints"] for d in j.get("dof_names", [])]
rows = []
for f in range(3):
    q = {d: 0.0 for d in dofs}
    for i in (2, 3, 4, 5):
        q[f"pip{i}_flex"] = 10.0 * f
        q[f"mp{i}_flex"] = 5.0 * f
    rows.append([0.04 * f] + [q[d] for d in dofs])
with open(sys.argv[2], "w") as out:
    out.write("time," + ",".join(dofs) + "\n")
    for r in rows:
        out.write(",".join(repr(v) for v in r) + "\n")
PY
SIM=(--tet tet --rig "$R" --skeleton "$K" --anim anim.csv --embed "$S/skin/neutral.ply")
expect 0 "3 frames" -- "$BIN/hsim" "${SIM[@]}" --out seq --summary seq.json
valid_json seq.json
CHECKS=$((CHECKS + 1))
python3 - seq/frames.csv <<'PY' || fail "hsim figures out of bounds"
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
assert len(rows) == 3
for r in rows:
    print(f"{r['name']}: {r['newton_iterations']} Newton steps, |g| {float(r['gradient_norm']):.1e}, "
          f"min J {float(r['min_J']):.3f}, penetration {float(r['max_penetration_mm']):.4f} mm, "
          f"volume {float(r['volume_change_percent']):+.3f} %")
    assert r["status"] == "converged" and int(r["inverted"]) == 0
    # measured: at most 0.0084 mm (frame 2; 0.0266 with the contact penalty at 10 N/mm instead
    # of 100), 0.160 % volume lost (frame 2)
    assert float(r["max_penetration_mm"]) <= 0.013
    assert abs(float(r["volume_change_percent"])) <= 0.21
PY
for f in seq/f0000.obj seq/f0001.obj seq/f0002.obj seq/f0002.vtu seq/hand.pvd; do
  CHECKS=$((CHECKS + 1))
  [ -s "$f" ] || fail "$f missing"
done

# The last frame alone, reached from rest by load continuation, against the sequential run.
expect 0 "1 frames" -- "$BIN/hsim" "${SIM[@]}" --frames 2:3 --out chunk --no-vtu
CHECKS=$((CHECKS + 1))
python3 - seq/f0002.obj chunk/f0002.obj <<'PY' || fail "chunk differs from the sequential run"
import sys
def verts(p):
    return [tuple(map(float, l.split()[1:4])) for l in open(p) if l.startswith("v ")]
a, b = verts(sys.argv[1]), verts(sys.argv[2])
assert len(a) == len(b)
d = [sum((x - y) ** 2 for x, y in zip(p, q)) ** 0.5 for p, q in zip(a, b)]
print(f"chunk vs sequential: max {max(d):.2e} mm, mean {sum(d) / len(d):.2e} mm")
# measured: max 1.12e-3 mm, mean 8.3e-6 mm (the solves stop on a full Newton step of at most
# 1e-3 mm, with the frozen contact planes checked against a fresh search at the solution; CG
# on an earlier factorization and the contact guard in the line search; with the contact
# penalty at 10 N/mm instead of 100 the chunk was 1.07e-4 mm away)
assert max(d) <= 1.7e-3
PY
[ -e chunk/frames-2-3.csv ] || fail "chunk/frames-2-3.csv missing"

# Killed after its first frame, resumed: the same frames as the uninterrupted run.
"$BIN/hsim" "${SIM[@]}" --checkpoint --out ck --quiet &
pid=$!
for _ in $(seq 600); do
  [ -f .ck.hsim-partial/checkpoint.bin ] && break
  sleep 0.1
done
kill -9 "$pid" 2>/dev/null
wait "$pid" 2>/dev/null
CHECKS=$((CHECKS + 1))
[ -f .ck.hsim-partial/checkpoint.bin ] || fail "no checkpoint after the first frame"
expect 0 "resuming" -- "$BIN/hsim" "${SIM[@]}" --checkpoint --out ck
for f in f0000.obj f0001.obj f0002.obj; do
  CHECKS=$((CHECKS + 1))
  cmp -s "seq/$f" "ck/$f" || fail "resumed $f differs from the uninterrupted run"
done
absent .ck.hsim-partial

# hskin: the same frames by linear blend skinning.
expect 0 "3 frames" -- "$BIN/hskin" --tet tet --rig "$R" --skeleton "$K" --anim anim.csv \
  --embed "$S/skin/neutral.ply" --out lbs --summary lbs.json
CHECKS=$((CHECKS + 1))
python3 - lbs/frames.csv seq/frames.csv <<'PY' || fail "hskin figures out of bounds"
import csv, sys
lbs = list(csv.DictReader(open(sys.argv[1])))
sim = list(csv.DictReader(open(sys.argv[2])))
for a, b in zip(lbs, sim):
    print(f"{a['name']}: volume hskin {float(a['volume_change_percent']):+.3f} %, hsim {float(b['volume_change_percent']):+.3f} %")
assert len(lbs) == 3 and float(lbs[0]["volume_change_percent"]) == 0
PY

# Bad input.
cp -r tet badbone
python3 - badbone/constraints.json <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
j["constraints"][0]["bone"] = "nobone"
json.dump(j, open(sys.argv[1], "w"))
PY
expect 2 "'nobone'" -- "$BIN/hsim" --tet badbone --rig "$R" --skeleton "$K" --anim anim.csv --out out1
absent out1
bad_anim() {  # NAME PYTHON-EDIT NEEDLE
  python3 - anim.csv "$1.csv" "$2" <<'PY'
import csv, sys
rows = list(csv.reader(open(sys.argv[1])))
exec(sys.argv[3])
csv.writer(open(sys.argv[2], "w")).writerows(rows)
PY
  expect 2 "$3" -- "$BIN/hsim" --tet tet --rig "$R" --skeleton "$K" --anim "$1.csv" --out "out_$1"
  absent "out_$1"
}
bad_anim unknown 'rows[0][1] = "wrist_twist"' "wrist_twist"
bad_anim nan 'rows[2][rows[0].index("pip3_flex")] = "nan"' "pip3_flex"
bad_anim range 'rows[2][rows[0].index("pip3_flex")] = "200"' "row 2"
bad_anim missing '[r.pop(rows[0].index("dip2_flex")) for r in rows[::-1]]' "dip2_flex"
# An inverted tet: tet/hand.vtu rewritten as ASCII VTU with the first tet's corners swapped.
cp -r tet inverted
python3 - tet/hand.node tet/hand.ele inverted/hand.vtu <<'PY'
import sys
def rows(p):
    lines = [l.split() for l in open(p) if l.strip() and not l.startswith("#")]
    return lines[1:int(lines[0][0]) + 1]
V = [r[1:4] for r in rows(sys.argv[1])]
T = [r[1:5] for r in rows(sys.argv[2])]
M = [r[5] if len(r) > 5 else "0" for r in rows(sys.argv[2])]
T[0][0], T[0][1] = T[0][1], T[0][0]
with open(sys.argv[3], "w") as f:
    f.write('<VTKFile type="UnstructuredGrid" version="0.1"><UnstructuredGrid>'
            f'<Piece NumberOfPoints="{len(V)}" NumberOfCells="{len(T)}"><Points>'
            '<DataArray type="Float64" NumberOfComponents="3" format="ascii">')
    f.write(" ".join(" ".join(v) for v in V))
    f.write('</DataArray></Points><Cells><DataArray type="Int64" Name="connectivity" format="ascii">')
    f.write(" ".join(" ".join(t) for t in T))
    f.write('</DataArray><DataArray type="Int64" Name="offsets" format="ascii">')
    f.write(" ".join(str(4 * (i + 1)) for i in range(len(T))))
    f.write('</DataArray><DataArray type="UInt8" Name="types" format="ascii">')
    f.write(" ".join("10" for _ in T))
    f.write('</DataArray></Cells><CellData><DataArray type="Float64" Name="E_Pa" format="ascii">')
    f.write(" ".join("12000" for _ in T))
    f.write('</DataArray><DataArray type="Float64" Name="nu" format="ascii">')
    f.write(" ".join("0.495" for _ in T))
    f.write("</DataArray></CellData></Piece></UnstructuredGrid></VTKFile>\n")
PY
expect 2 "inverted/hand.vtu" -- "$BIN/hsim" --tet inverted --rig "$R" --skeleton "$K" --anim anim.csv --out out2
absent out2
# A rig of another neutral pose: every joint centre 30 mm away.
python3 - "$R" shifted.json <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
for joint in j["joints"]:
    if "center" in joint:
        joint["center"][0] += 30
json.dump(j, open(sys.argv[2], "w"))
PY
expect 2 "different subjects" -- "$BIN/hsim" --tet tet --rig shifted.json --skeleton "$K" --anim anim.csv --out out3
absent out3
expect 2 "different subjects" -- "$BIN/hskin" --tet tet --rig shifted.json --skeleton "$K" --anim anim.csv --out out4
# Without bone contact (the rest frame only: it is solved at once).
expect 0 "1 frames" -- "$BIN/hsim" "${SIM[@]}" --frames 0:1 --no-bone-collision --no-vtu --out nobone
expect 1 "--frames" -- "$BIN/hsim" "${SIM[@]}" --frames 3:1 --out out5
expect 2 "not a range" -- "$BIN/hsim" "${SIM[@]}" --frames 5:9 --out out6
absent out6
finish
