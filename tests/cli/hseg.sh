# hseg on a tiny two-bone volume, and on bad input: exit 2, the file named, nothing written.
source "$(dirname "$0")/common.sh"
S="$BIN/hseg"
python3 - <<'PY'
import struct, math, random
def nifti(path, dims, values, dtype):
    code, bitpix, fmt = {"f32": (16, 32, "f"), "u8": (2, 8, "B")}[dtype]
    h = bytearray(348)
    struct.pack_into("<i", h, 0, 348)
    struct.pack_into("<8h", h, 40, 3, dims[0], dims[1], dims[2], 1, 1, 1, 1)
    struct.pack_into("<hh", h, 70, code, bitpix)
    struct.pack_into("<8f", h, 76, 1, 0.5, 0.5, 0.5, 1, 1, 1, 1)
    struct.pack_into("<f", h, 108, 352)
    struct.pack_into("<f", h, 112, 1.0)
    h[123] = 2  # mm
    struct.pack_into("<hh", h, 252, 0, 1)          # qform 0, sform 1
    struct.pack_into("<4f", h, 280, 0.5, 0, 0, 0)  # srow_x
    struct.pack_into("<4f", h, 296, 0, 0.5, 0, 0)
    struct.pack_into("<4f", h, 312, 0, 0, 0.5, 0)
    h[344:348] = b"n+1\0"
    open(path, "wb").write(bytes(h) + b"\0" * 4 + struct.pack("<%d%s" % (len(values), fmt), *values))
random.seed(1)
X, Y, Z = 40, 20, 20
mri, seeds = [], []
for k in range(Z):
    for j in range(Y):
        for i in range(X):
            core = 6 <= j < 14 and 6 <= k < 14 and (4 <= i < 18 or 22 <= i < 36)
            shell = 5 <= j < 15 and 5 <= k < 15 and (3 <= i < 19 or 21 <= i < 37)
            mri.append((900 if core else 60 if shell else 600) + random.gauss(0, 20))
            s = 0
            if j == 10 and k == 10 and 6 <= i < 16: s = 2
            if j == 10 and k == 10 and 24 <= i < 34: s = 3
            if j == 2 and k == 2: s = 1
            seeds.append(s)
nifti("mri.nii", (X, Y, Z), mri, "f32")
nifti("seeds.nii", (X, Y, Z), seeds, "u8")
nifti("seeds_small.nii", (X, Y, Z - 1), seeds[: X * Y * (Z - 1)], "u8")
bad = list(mri); bad[5] = float("nan")
nifti("nan.nii", (X, Y, Z), bad, "f32")
open("sk.json", "w").write('{"bones": [{"name": "a", "label": 2, "parent": null}, {"name": "b", "label": 3, "parent": "a"}]}')
PY
expect 0 "2 bones solved" -- "$S" --mri mri.nii --seeds seeds.nii --out out/seg.nii.gz --skeleton sk.json --margin 4 --summary s.json
valid_json s.json
CHECKS=$((CHECKS + 1))
[ -f out/seg.nii.gz ] && [ -f out/labels.txt ] && [ -f out/seg.json ] && [ -f out/seg-overlays/a.png ] || fail "outputs missing"
expect 0 "label 3                896 voxels" -- "$BIN/hinfo" --skeleton sk.json out/seg.nii.gz
expect 0 "" -- "$S" --mri mri.nii --seeds seeds.nii --out out/seg.nii.gz --skeleton sk.json --margin 4 --mode full --no-overlays

expect 2 "seeds_small.nii" -- "$S" --mri mri.nii --seeds seeds_small.nii --out bad1/seg.nii.gz --skeleton sk.json
absent bad1/seg.nii.gz
expect 2 "nan.nii" -- "$S" --mri nan.nii --seeds seeds.nii --out bad2/seg.nii.gz --skeleton sk.json
absent bad2/seg.nii.gz
expect 2 "missing.nii" -- "$S" --mri missing.nii --seeds seeds.nii --out bad3/seg.nii.gz --skeleton sk.json
absent bad3/seg.nii.gz
expect 1 "" -- "$S" --mri mri.nii --seeds seeds.nii --out bad4/seg.nii.gz --mode sideways
expect 1 "" -- "$S" --mri mri.nii
expect 2 "no seeds" -- "$S" --mri mri.nii --seeds seeds.nii --out bad5/seg.nii.gz --strict
absent bad5/seg.nii.gz
finish
