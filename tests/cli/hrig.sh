# hrig: fit recovers a known hinge and a known 2-DOF joint from transforms.json; pose moves a
# mesh by the fitted rig, clamps (or with --strict refuses) angles outside the range; sweep
# writes the frames; bad input exits 2 naming the file, bad usage 1, nothing half-written.
source "$(dirname "$0")/common.sh"
R="$BIN/hrig"
python3 - <<'PY'
import json, math, os
def quat(axis, deg):
    n = math.sqrt(sum(a * a for a in axis)); axis = [a / n for a in axis]
    h = math.radians(deg) / 2
    return [math.cos(h)] + [math.sin(h) * a for a in axis]
def qmul(a, b):
    w1, x1, y1, z1 = a; w2, x2, y2, z2 = b
    return [w1*w2 - x1*x2 - y1*y2 - z1*z2, w1*x2 + x1*w2 + y1*z2 - z1*y2,
            w1*y2 - x1*z2 + y1*w2 + z1*x2, w1*z2 + x1*y2 - y1*x2 + z1*w2]
def rot(q, v):
    w, x, y, z = q
    R = [[1-2*(y*y+z*z), 2*(x*y-w*z), 2*(x*z+w*y)], [2*(x*y+w*z), 1-2*(x*x+z*z), 2*(y*z-w*x)],
         [2*(x*z-w*y), 2*(y*z+w*x), 1-2*(x*x+y*y)]]
    return [sum(R[i][k] * v[k] for k in range(3)) for i in range(3)]
skel = {"name": "two", "bones": [{"name": "base", "label": 2, "parent": None},
                                 {"name": "hinge", "label": 3, "parent": "base"},
                                 {"name": "ball", "label": 4, "parent": "base"}],
        "joints": [{"name": "h", "parent": "base", "child": "hinge", "dofs": 1,
                    "dof_names": ["h_flex"], "range_deg": [[-10, 90]]},
                   {"name": "b", "parent": "base", "child": "ball", "dofs": 2,
                    "dof_names": ["b_flex", "b_abd"], "range_deg": [[-20, 80], [-30, 30]]}]}
json.dump(skel, open("skeleton.json", "w"))
a = [0.0, 0.6, 0.8]; ch = [10.0, 20.0, 5.0]
ba = [1.0, 0.0, 0.0]; bb = [0.0, 0.8, -0.6]; cb = [-15.0, 0.0, 2.0]
poses = {}
for i in range(8):
    phi = 0 if i == 0 else -5 + 12 * i
    fl = 0 if i == 0 else -10 + 11 * i
    ab = 0 if i == 0 else 25 * math.sin(1.3 * i)
    qh = quat(a, phi)
    qb = qmul(quat(ba, fl), quat(bb, ab))
    t = lambda q, c: [c[k] - rot(q, c)[k] for k in range(3)]
    poses["p%02d" % i] = {"base": {"rotation": [1, 0, 0, 0], "translation": [0, 0, 0]},
                          "hinge": {"rotation": qh, "translation": t(qh, ch)},
                          "ball": {"rotation": qb, "translation": t(qb, cb)}}
json.dump({"poses": poses}, open("transforms.json", "w"))
json.dump({"poses": {"p00": poses["p00"], "p01": poses["p01"]}}, open("few.json", "w"))
os.makedirs("meshes", exist_ok=True)
def box(path, c, half):
    V = [(c[0] + sx * half[0], c[1] + sy * half[1], c[2] + sz * half[2])
         for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
    F = [(0,1,3),(0,3,2),(4,6,7),(4,7,5),(0,4,5),(0,5,1),(2,3,7),(2,7,6),(0,2,6),(0,6,4),(1,5,7),(1,7,3)]
    with open(path, "w") as f:
        for v in V: f.write("v %.9f %.9f %.9f\n" % v)
        for t in F: f.write("f %d %d %d\n" % (t[0] + 1, t[1] + 1, t[2] + 1))
box("meshes/base.obj", (0, 0, 0), (20, 8, 6))
box("meshes/hinge.obj", (10, 32, 5), (4, 12, 3))
box("meshes/ball.obj", (-15, 14, 2), (5, 12, 3))
PY
expect 0 "hrig fit" -- "$R" fit --skeleton skeleton.json --transforms transforms.json --meshes meshes --out rig --summary fit.json
valid_json rig/rig.json
valid_json fit.json
CHECKS=$((CHECKS + 1))
python3 - <<'PY' || fail "fit did not recover the generating axes and centres: $(cat rig/rig.json)"
import json, math
r = {j["name"]: j for j in json.load(open("rig/rig.json"))["joints"]}
def ang(u, v):
    n = math.sqrt(sum(x * x for x in u)) * math.sqrt(sum(x * x for x in v))
    return math.degrees(math.acos(max(-1, min(1, sum(a * b for a, b in zip(u, v)) / n))))
h, b = r["h"], r["b"]
# Signs: the range rule makes most angles positive, so the axes come out as generated.
assert ang(h["axes"][0], [0, 0.6, 0.8]) < 1e-5, h["axes"]
assert ang(b["axes"][0], [1, 0, 0]) < 1e-5 and ang(b["axes"][1], [0, 0.8, -0.6]) < 1e-5, b["axes"]
d = [c - t for c, t in zip(h["center"], [10, 20, 5])]
along = sum(x * y for x, y in zip(d, [0, 0.6, 0.8]))
assert math.sqrt(max(0.0, sum(x * x for x in d) - along * along)) < 1e-6, h["center"]
assert max(abs(c - t) for c, t in zip(b["center"], [-15, 0, 2])) < 1e-6, b["center"]
PY
CHECKS=$((CHECKS + 1))
head -1 rig/report.csv | grep -qx "joint,FMR,PMR,FMx,PMx" || fail "report.csv header: $(head -1 rig/report.csv)"
CHECKS=$((CHECKS + 1))
grep -q "^average," rig/report.csv || fail "report.csv lacks the average row"
CHECKS=$((CHECKS + 1))
[ -f rig/loo.csv ] && [ "$(wc -l < rig/angles.csv)" = 9 ] || fail "loo.csv missing or angles.csv not 8 poses"
expect 0 "naive" -- "$R" fit --skeleton skeleton.json --transforms transforms.json --meshes meshes --out rig --naive
CHECKS=$((CHECKS + 1))
[ -f rig/naive.json ] && [ -f rig/naive-report.csv ] || fail "--naive did not write naive.json and naive-report.csv"

# pose: 90° about the hinge axis moves the hinge box's far corner as the rig says.
expect 0 "2 angles clamped" -- "$R" pose --skeleton skeleton.json --rig rig/rig.json --meshes meshes \
  --set h_flex=120 --set b_abd=-50 --out clamped
expect 0 "3 bone meshes" -- "$R" pose --skeleton skeleton.json --rig rig/rig.json --meshes meshes \
  --angles rig/angles.csv --pose p05 --out posed
CHECKS=$((CHECKS + 1))
python3 - <<'PY' || fail "pose at p05 does not reproduce the generating motion"
import math
def quat(axis, deg):
    n = math.sqrt(sum(a * a for a in axis)); axis = [a / n for a in axis]
    h = math.radians(deg) / 2
    return [math.cos(h)] + [math.sin(h) * a for a in axis]
def rot(q, v):
    w, x, y, z = q
    R = [[1-2*(y*y+z*z), 2*(x*y-w*z), 2*(x*z+w*y)], [2*(x*y+w*z), 1-2*(x*x+z*z), 2*(y*z-w*x)],
         [2*(x*z-w*y), 2*(y*z+w*x), 1-2*(x*x+y*y)]]
    return [sum(R[i][k] * v[k] for k in range(3)) for i in range(3)]
read = lambda p: [list(map(float, l.split()[1:4])) for l in open(p) if l.startswith("v ")]
q = quat([0, 0.6, 0.8], -5 + 12 * 5)
c = [10.0, 20.0, 5.0]
for v0, v1 in zip(read("meshes/hinge.obj"), read("posed/hinge.obj")):
    want = [c[k] + rot(q, [v0[i] - c[i] for i in range(3)])[k] for k in range(3)]
    assert max(abs(a - b) for a, b in zip(want, v1)) < 1e-5, (want, v1)
PY
# --root-from: the root bone placed as in a pose of transforms.json (here the base moves).
python3 - <<'PY'
import json
t = json.load(open("transforms.json"))
t["poses"]["p05"]["base"] = {"rotation": [1, 0, 0, 0], "translation": [3, -2, 1]}
json.dump(t, open("moved.json", "w"))
PY
expect 0 "3 bone meshes" -- "$R" pose --skeleton skeleton.json --rig rig/rig.json --meshes meshes \
  --root-from p05 --transforms moved.json --out rooted
CHECKS=$((CHECKS + 1))
python3 - <<'PY' || fail "--root-from did not move the bones by the root's transform"
read = lambda p: [list(map(float, l.split()[1:4])) for l in open(p) if l.startswith("v ")]
for a, b in zip(read("meshes/base.obj"), read("rooted/base.obj")):
    assert max(abs(x + d - y) for x, d, y in zip(a, (3, -2, 1), b)) < 1e-6, (a, b)
PY
expect 2 "no transform of the root bone" -- "$R" pose --skeleton skeleton.json --rig rig/rig.json --meshes meshes \
  --root-from p99 --transforms moved.json --out rooted2
absent rooted2/base.obj
expect 2 "outside the rig's range" -- "$R" pose --skeleton skeleton.json --rig rig/rig.json --meshes meshes \
  --set h_flex=120 --strict --out strict
absent strict/hinge.obj

# sweep: the hinge from -10 to 90 in 10° steps; the 2-DOF joint as a grid.
expect 0 "11 frames" -- "$R" sweep --skeleton skeleton.json --rig rig/rig.json --joint h --step 10 --out sweep.csv
expect 0 "77 frames" -- "$R" sweep --skeleton skeleton.json --rig rig/rig.json --joint b --step 10 --out sweep-b.csv
CHECKS=$((CHECKS + 1))
[ "$(head -1 sweep.csv)" = "h_flex,b_flex,b_abd" ] || fail "sweep.csv header: $(head -1 sweep.csv)"

# Bad input: exit 2 naming the file or joint, nothing written.
expect 2 "joint 'h'" -- "$R" fit --skeleton skeleton.json --transforms few.json --out few
absent few/rig.json
expect 2 "missing.json" -- "$R" fit --skeleton skeleton.json --transforms missing.json --out bad
expect 2 "nosuch" -- "$R" fit --subject nosuch
expect 2 "no joint 'zz'" -- "$R" sweep --skeleton skeleton.json --rig rig/rig.json --joint zz --out z.csv
absent z.csv
printf 'h_flex,bogus\n1,2\n' > bad.csv
expect 2 "bogus" -- "$R" pose --skeleton skeleton.json --rig rig/rig.json --meshes meshes --angles bad.csv --out bad_pose
absent bad_pose/hinge.obj
# Usage: exit 1.
expect 1 "" -- "$R"
expect 1 "NAME=DEGREES" -- "$R" pose --skeleton skeleton.json --rig rig/rig.json --meshes meshes --set h_flex --out u
expect 1 "" -- "$R" fit --transforms transforms.json --skeleton skeleton.json --ranges sometimes --out u
finish
