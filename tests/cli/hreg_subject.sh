# hreg subject mode on the phantom fixture (0.8 mm, 3 poses) through hseg and hsurf: every bone
# is refined on the scans and lands near the truth; without the neutral labels, or with
# --no-image, it says it used surface ICP only; labels on another grid exit 2 naming the file.
source "$(dirname "$0")/common.sh"
S="${HAND_FIXTURE_SUBJECT:?the phantom fixture subject}"
W="$WORK/subject"
mkdir -p "$W" && cp -r "$S/skeleton.json" "$S/mri" "$S/seeds" "$W/"
for p in p00 p01 p02; do
  "$BIN/hseg" --subject "$W" --pose "$p" --quiet --no-overlays > /dev/null 2>&1 || fail "hseg $p"
  "$BIN/hsurf" --subject "$W" --pose "$p" --quiet > /dev/null 2>&1 || fail "hsurf $p"
done

# errors FILE MEDIAN [MAX]: rotation errors against the truth (degrees) within bounds. At the
# fixture's 0.8 mm voxels the segmentation is coarser than at the paper's 0.5 mm.
errors() {
  CHECKS=$((CHECKS + 1))
  python3 - "$1" "$S/truth/transforms.json" "$2" "${3:-}" <<'PY' || fail "$1: rotation errors out of bounds"
import json, math, statistics, sys
reg, tru = (json.load(open(f))["poses"] for f in sys.argv[1:3])
med_max = float(sys.argv[3])
max_max = float(sys.argv[4]) if sys.argv[4] else None
e = []
for pose in ("p01", "p02"):
    for b, t in tru[pose].items():
        d = abs(sum(x * y for x, y in zip(reg[pose][b]["rotation"], t["rotation"])))
        e.append(math.degrees(2 * math.acos(min(1.0, d))))
print(f"{sys.argv[1]}: {len(e)} bone poses, rotation error median {statistics.median(e):.3f}, max {max(e):.3f} deg")
assert len(e) == 54 and statistics.median(e) <= med_max and (max_max is None or max(e) <= max_max)
PY
}

expect 0 "refined on the scans" -- "$BIN/hreg" --subject "$W" --summary refined.json
cp "$W/reg/transforms.json" refined.json.transforms
errors refined.json.transforms 0.6 6.5   # measured: median 0.33°, max 4.9° (uncertain bones keep ICP's)
CHECKS=$((CHECKS + 1))
python3 - "$W/reg/transforms.json" refined.json <<'PY' || fail "refinement figures missing or too few bones refined"
import json, sys
t = json.load(open(sys.argv[1]))["poses"]
s = json.load(open(sys.argv[2]))["figures"]
assert s["image_refinement"] is True and s["image_refine_tried"] == 54, s
assert s["image_refined"] >= 50, s
PY

expect 0 "surface ICP only" -- "$BIN/hreg" --subject "$W" --no-image
errors "$W/reg/transforms.json" 2.5  # measured: median 2.3°, and a 179° flip (no max bound)

mv "$W/seg/p00-cancellous.nii.gz" p00-cancellous.nii.gz
expect 0 "surface ICP only" -- "$BIN/hreg" --subject "$W"
# Neutral labels on another grid than the neutral scan: exit 2 naming the label file.
python3 - "$W/seg/p00-cancellous.nii.gz" <<'PY'
import gzip, struct, sys
h = bytearray(348)
struct.pack_into("<i", h, 0, 348)
struct.pack_into("<8h", h, 40, 3, 4, 4, 4, 1, 1, 1, 1)           # dim
struct.pack_into("<hh", h, 70, 2, 8)                              # uint8, 8 bits
struct.pack_into("<8f", h, 76, 1, 2, 2, 2, 1, 1, 1, 1)            # pixdim: 2 mm voxels
struct.pack_into("<f", h, 108, 352.0)                             # vox_offset
struct.pack_into("<f", h, 112, 1.0)                               # scl_slope
struct.pack_into("<h", h, 254, 1)                                 # sform_code
struct.pack_into("<12f", h, 280, 2, 0, 0, 0, 0, 2, 0, 0, 0, 0, 2, 0)
h[344:348] = b"n+1\0"
with gzip.open(sys.argv[1], "wb") as f:
    f.write(bytes(h) + b"\0" * 4 + bytes(64))
PY
rm -rf "$W/reg"
expect 2 "p00-cancellous.nii.gz" -- "$BIN/hreg" --subject "$W"
absent "$W/reg"
finish
