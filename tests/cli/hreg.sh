# hreg: explicit mode recovers a known rigid motion of an asymmetric bone-like mesh; a bone
# that does not fit exits 3, bad input 2, bad usage 1, with the file named.
source "$(dirname "$0")/common.sh"
R="$BIN/hreg"
python3 - <<'PY'
import math
def mesh(path, angle_deg=0.0, t=(0.0, 0.0, 0.0), scale=1.0):
    V, F = [], []
    nu, nv = 40, 20
    for i in range(nv + 1):
        th = math.pi * i / nv
        for j in range(nu):
            ph = 2 * math.pi * j / nu
            x, y, z = 3 * math.sin(th) * math.cos(ph), 10 * math.cos(th), 2 * math.sin(th) * math.sin(ph)
            x += 0.8 * math.exp(-((y - 4) ** 2) / 4) * (1 if x > 0 else 0.2)  # an off-axis bump
            z += 0.005 * y * y                                                # a bow
            V.append((scale * x, scale * y, scale * z))
    idx = lambda i, j: i * nu + (j % nu)
    for i in range(nv):
        for j in range(nu):
            a, b, c, d = idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)
            if i > 0: F.append((a, b, d))
            if i < nv - 1: F.append((b, c, d))
    ca, sa = math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))
    V = [(ca * x - sa * y + t[0], sa * x + ca * y + t[1], z + t[2]) for x, y, z in V]
    with open(path, "w") as f:
        for v in V: f.write("v %.9f %.9f %.9f\n" % v)
        for a, b, c in F: f.write("f %d %d %d\n" % (a + 1, b + 1, c + 1))
mesh("a.obj"); mesh("b.obj", 15, (1.0, -0.5, 0.7)); mesh("small.obj", 0, (200, 0, 0), 0.3)
PY
"$R" --source a.obj --target b.obj --out moved.obj > t.json 2> err.txt
CHECKS=$((CHECKS + 1))
python3 - t.json <<'PY' || fail "explicit mode did not recover the 15° / (1, -0.5, 0.7) mm motion: $(cat t.json err.txt)"
import json, math, sys
t = json.load(open(sys.argv[1]))
w, x, y, z = t["rotation"]
half = math.radians(15) / 2
assert abs(w - math.cos(half)) < 1e-6 and abs(z - math.sin(half)) < 1e-6 and abs(x) < 1e-6 and abs(y) < 1e-6, t
assert all(abs(a - b) < 1e-5 for a, b in zip(t["translation"], [1.0, -0.5, 0.7])), t
assert t["status"] == "converged" and not t["failed"], t
PY
CHECKS=$((CHECKS + 1))
[ -f moved.obj ] || fail "moved.obj not written"

# A far copy is found (centroid alignment); a bone of another size fails the RMS check.
expect 0 "" -- "$R" --source a.obj --target b.obj --max-rms 0.01
expect 3 "small.obj" -- "$R" --source a.obj --target small.obj --out small_moved.obj
absent small_moved.obj
expect 2 "missing.obj" -- "$R" --source missing.obj --target b.obj
expect 2 "nosuch" -- "$R" --subject nosuch
expect 1 "" -- "$R"
finish
