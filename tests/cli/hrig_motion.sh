# hrig ik and hrig retarget on the phantom fixture's truth rig and neutral bones: the opposition
# sequence and Leap recordings give animations inside the joint limits; unreachable targets
# are reported, not forced; bad input exits 2 naming the file and writes nothing.
source "$(dirname "$0")/common.sh"
R="$BIN/hrig"
S="${HAND_FIXTURE_SUBJECT:?the phantom fixture subject}"
LEAP="$SRC/../shared/data/leap"
rigargs=(--subject "$S" --rig "$S/truth/rig.json" --meshes "$S/truth/bones/p00/full")

# within_limits CSV: every DOF of every row inside the rig's range of motion.
within_limits() {
  CHECKS=$((CHECKS + 1))
  python3 - "$S/truth/rig.json" "$1" <<'PY' || fail "$1 has angles outside the joint limits"
import csv, json, sys
rng = {}
for j in json.load(open(sys.argv[1]))["joints"]:
    for n, r in zip(j["dof_names"], j["range_deg"]): rng[n] = r
rows = list(csv.DictReader(open(sys.argv[2])))
assert rows, "no frames"
for i, row in enumerate(rows):
    for n, (lo, hi) in rng.items():
        v = float(row[n])
        assert lo - 1e-9 <= v <= hi + 1e-9, (i, n, v, lo, hi)
PY
}

expect 0 "251 frames at 25 FPS" -- "$R" ik "${rigargs[@]}" --opposition --out opposition.csv --summary opp.json
valid_json opp.json
within_limits opposition.csv
CHECKS=$((CHECKS + 1))
python3 - opp.json <<'PY' || fail "opposition keyframes: $(cat opp.json)"
import json, sys
k = json.load(open(sys.argv[1]))["figures"]["keyframes"]
assert [x["finger"] for x in k] == ["dist2", "dist3", "dist4", "dist5"], k
# The pads touch (the pulp between them is 2 x 3 mm) and nearly face each other: on the
# phantom's truth rig 8-28° from anti-parallel (measured), 53-89° before its thumb was
# pronated.
assert all(x["gap_mm"] < 0.5 for x in k), k
assert all(x["normal_angle_deg"] < 35 for x in k), k
PY

# A target 500 mm away cannot be reached: reported, every angle still inside its limits.
cat > far.json <<'EOF'
{"frames": [{"time": 0, "targets": [{"finger": "dist2", "position": [500, 500, 500]}]},
            {"time": 0.04, "targets": [{"finger": "dist3", "position": [-500, 0, 0], "normal": [0, 0, 1]}]}]}
EOF
expect 0 "could not reach" -- "$R" ik "${rigargs[@]}" --targets far.json --out far.csv
within_limits far.csv
echo '{"frames": [{"targets": [{"finger": "mc2", "position": [0, 0, 0]}]}]}' > notpad.json
expect 2 "notpad.json" -- "$R" ik "${rigargs[@]}" --targets notpad.json --out notpad.csv
absent notpad.csv
echo '{"frames": [' > broken.json
expect 2 "broken.json" -- "$R" ik "${rigargs[@]}" --targets broken.json --out broken.csv
absent broken.csv
expect 1 "exactly one" -- "$R" ik "${rigargs[@]}" --out none.csv

# Leap recordings (real data; skipped when ../shared/data is absent).
if [ -f "$LEAP/pinch.json" ]; then
  expect 0 "307 of 307 frames fitted" -- "$R" retarget "${rigargs[@]}" --leap "$LEAP/pinch.json" --out pinch.csv
  within_limits pinch.csv
  CHECKS=$((CHECKS + 1))
  [ "$(($(wc -l < pinch.csv) - 1))" = 307 ] || fail "pinch.csv should have 307 frames"
  expect 0 "frames ->" -- "$R" retarget "${rigargs[@]}" --leap "$LEAP/HandSplay-110fps.json" --resample 25 --out splay.csv
  within_limits splay.csv
  CHECKS=$((CHECKS + 1))
  python3 - splay.csv <<'PY' || fail "--resample 25 did not give 0.04 s steps"
import csv, sys
t = [float(r["time"]) for r in csv.DictReader(open(sys.argv[1]))]
assert len(t) > 10 and all(abs((b - a) - 0.04) < 1e-9 for a, b in zip(t, t[1:])), t[:5]
PY
else
  echo "skip: no Leap recordings in $LEAP"
fi
echo '{"frames": [{"hands": [{"id": 1}]}]}' > badleap.json
expect 2 "badleap.json" -- "$R" retarget "${rigargs[@]}" --leap badleap.json --out badleap.csv
absent badleap.csv
expect 2 "nosuch.json" -- "$R" retarget "${rigargs[@]}" --leap nosuch.json --out nosuch.csv
finish
