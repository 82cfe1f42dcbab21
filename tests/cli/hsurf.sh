# hsurf on small label maps written here (NIfTI bytes by hand): one mesh per bone label with
# skeleton names, subject mode, the quality gate (exit 3), and bad input (exit 2, the file
# named, nothing written).
source "$(dirname "$0")/common.sh"
H="$BIN/hsurf"

python3 - <<'PY'
import gzip, math, struct

def nifti(path, dims, spacing, origin, voxels, dtype="B"):
    """NIfTI-1 with an sform (scanner); dtype 'B' uint8, 'f' float32."""
    code, bits = {"B": (2, 8), "f": (16, 32)}[dtype]
    h = bytearray(348)
    struct.pack_into("<i", h, 0, 348)
    struct.pack_into("<8h", h, 40, 3, *dims, 1, 1, 1, 1)
    struct.pack_into("<hh", h, 70, code, bits)
    struct.pack_into("<8f", h, 76, 1, *spacing, 1, 1, 1, 1)
    struct.pack_into("<f", h, 108, 352)
    struct.pack_into("<f", h, 112, 1)       # scl_slope
    struct.pack_into("<h", h, 254, 1)       # sform_code
    for row in range(3):
        r = [0.0] * 4
        r[row] = spacing[row]
        r[3] = origin[row]
        struct.pack_into("<4f", h, 280 + 16 * row, *r)
    h[344:348] = b"n+1\0"
    data = struct.pack("<%d%s" % (len(voxels), dtype), *voxels)
    raw = bytes(h) + b"\0" * 4 + data
    (gzip.open if path.endswith(".gz") else open)(path, "wb").write(raw)

n, h0 = 48, 0.5
org = (-12.0, 5.0, 30.0)
def centre(i, j, k):
    return (org[0] + h0 * i, org[1] + h0 * j, org[2] + h0 * k)

def volume(shapes, extra=()):
    v = []
    for k in range(n):
        for j in range(n):
            for i in range(n):
                x, y, z = centre(i, j, k)
                lab = 0
                for (cx, cy, cz, r, l) in shapes:
                    if (x - cx) ** 2 + (y - cy) ** 2 + (z - cz) ** 2 < r * r:
                        lab = l
                v.append(lab)
    for (i, j, k, l) in extra:
        v[i + n * (j + n * k)] = l
    return v

# capitate (2), mc1 (10) and a label no skeleton bone has (99); sphere radii in mm.
# Off the voxel centres, so that the voxels sample each sphere without a lattice bias.
shapes = [(-6.13, 11.21, 36.37, 4.1, 2), (3.29, 16.07, 38.41, 3.15, 10), (-4.33, 20.19, 44.05, 2.7, 99)]
v = volume(shapes)
nifti("labels.nii", (n, n, n), (h0, h0, h0), org, v)
open("spheres.txt", "w").write("\n".join("%g %g %g %g %d" % s for s in shapes) + "\n")
nifti("subj_p00.nii.gz", (n, n, n), (h0, h0, h0), org, v)
nifti("float.nii", (n, n, n), (h0, h0, h0), org, [float(x) for x in v], "f")
nifti("background.nii", (n, n, n), (h0, h0, h0), org, [1 if x else 0 for x in v])
# An integer-typed "scan": reads as a label map, with 254 labels no bone has.
nifti("scan.nii", (n, n, n), (h0, h0, h0), org, [(i * 37) % 256 for i in range(n ** 3)])
# One isolated voxel of label 5: nothing of it survives the blur -> that bone fails.
nifti("speck.nii", (n, n, n), (h0, h0, h0), org, volume(shapes[:1], [(40, 40, 40, 5)]))
PY

# The OBJ of label L lies on its sphere: vertex centroid within 0.05 mm of the centre, mean
# radius within 0.1 mm (two smoothing steps shrink a 2.7 mm sphere by about 0.05 mm).
check_sphere() {
  CHECKS=$((CHECKS + 1))
  python3 - "$1" "$2" <<'PY' || fail "$1 is not the sphere of label $2"
import math, sys
V = [tuple(map(float, l.split()[1:4])) for l in open(sys.argv[1]) if l.startswith("v ")]
cx, cy, cz, r, _ = [s for s in (tuple(map(float, l.split())) for l in open("spheres.txt"))
                    if int(s[4]) == int(sys.argv[2])][0]
m = [sum(v[a] for v in V) / len(V) for a in range(3)]
off = math.dist(m, (cx, cy, cz))
mean_r = sum(math.dist(v, (cx, cy, cz)) for v in V) / len(V)
assert off < 0.05 and abs(mean_r - r) < 0.1, (off, mean_r, r)
PY
}

# A label map -> one mesh per label, bone names from the default skeleton.
expect 0 "label_99" -- "$H" labels.nii --out out --summary s.json
for f in capitate mc1 label_99; do
  CHECKS=$((CHECKS + 1))
  [ -s "out/$f.obj" ] || fail "out/$f.obj missing"
done
expect 0 "closed                 yes" -- "$BIN/hinfo" out/capitate.obj
expect 0 "self-intersections     0 face pairs" -- "$BIN/hinfo" out/mc1.obj
check_sphere out/capitate.obj 2
check_sphere out/mc1.obj 10
check_sphere out/label_99.obj 99
valid_json s.json
python3 - s.json <<'PY' || fail "summary lacks the per-bone figures"
import json, sys
s = json.load(open(sys.argv[1]))
f = s["figures"]
assert s["status"] == "ok" and f["bones"] == 3 and f["failed"] == 0 and f["triangles"] > 1000
b = {x["bone"]: x for x in f["labels"]["bones"]}
assert set(b) == {"capitate", "mc1", "label_99"}
for x in b.values():
    assert x["status"] == "ok" and x["closed"] and x["manifold"] and x["oriented"]
    assert x["self_intersections"] == 0 and x["triangles"] > 100 and x["seconds"] >= 0
PY
ls -a out | grep -q '^\.tmp-' && fail "staged files left in out/"
ls -a . | grep -q '^\.tmp-' && fail "staging folder left beside out/"

# The same input again, compared with the first run: identical meshes (distance 0); other
# files in an existing output folder stay.
touch out/keep.txt
expect 0 "mean 0.000 mm" -- "$H" labels.nii --out out --compare out --no-self-intersections
CHECKS=$((CHECKS + 1))
[ -e out/keep.txt ] || fail "hsurf removed a file it did not write"

# Subject mode: seg/p00-cancellous -> bones/p00/cancellous; no p00-full there is fine.
mkdir -p subj/seg && cp "$SRC/share/skeleton.json" subj/ && mv subj_p00.nii.gz subj/seg/p00-cancellous.nii.gz
expect 0 "3 bones" -- "$H" --subject subj --pose p00
for f in capitate mc1 label_99; do
  CHECKS=$((CHECKS + 1))
  [ -s "subj/bones/p00/cancellous/$f.obj" ] || fail "subj/bones/p00/cancellous/$f.obj missing"
done
expect 2 "p01" -- "$H" --subject subj --pose p01
absent subj/bones/p01

# Quality gate: a bone that cannot be meshed fails the run (exit 3), nothing is written;
# --allow-failures writes the others and exits 0.
expect 3 "--allow-failures" -- "$H" speck.nii --out gated/a --summary gated.json
absent gated
valid_json gated.json
python3 - gated.json <<'PY' || fail "summary of the failed run lacks the failing bone"
import json, sys
s = json.load(open(sys.argv[1]))
assert s["exit_code"] == 3 and s["figures"]["failed"] == 1
assert [b["status"] for b in s["figures"]["labels"]["bones"] if b["label"] == 5] == ["empty"]
PY
expect 0 "failed the checks" -- "$H" speck.nii --out allowed --allow-failures
CHECKS=$((CHECKS + 1))
[ -s allowed/capitate.obj ] && [ ! -e allowed/trapezoid.obj ] || fail "--allow-failures wrote the wrong set"

# Bad input: exit 2, the file named, no output folder (nor its parents) left behind.
expect 2 "missing.nii" -- "$H" missing.nii --out bad1/x
absent bad1
expect 2 "not a label map" -- "$H" float.nii --out bad2/x --summary bad2.json
absent bad2 bad2.json
expect 2 "no bone labels" -- "$H" background.nii --out bad3
absent bad3
expect 2 "not a bone label map" -- "$H" scan.nii --out bad5
absent bad5
expect 2 "no such subject" -- "$H" --subject nowhere --pose p00
expect 2 "hinfo.json" -- "$H" labels.nii --out bad4 --skeleton hinfo.json
absent bad4

# Usage errors: exit 1.
expect 1 "" -- "$H" labels.nii
expect 1 "" -- "$H" --subject subj --pose neutral
expect 1 "" -- "$H" labels.nii --out x --implicit spline
expect 1 "" -- "$H" labels.nii --out x --facet 0
expect 1 "" -- "$H" labels.nii --out x --lambda 2
absent x
finish
