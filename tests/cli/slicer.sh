# 3D Slicer's formats against SimpleITK (ITK's NRRD reader, independent of ours), on the phantom
# fixture (0.8 mm): hseg writes its label map as NRRD, which SimpleITK reads with the scan's world
# frame and the same labels as the NIfTI hseg writes; seeds that SimpleITK saves as a Slicer
# segmentation (.seg.nrrd: cropped to the strokes, Slicer's own label values, segments named by
# bone) give hseg the same segmentation as the ITK-SNAP seeds they came from, in explicit and in
# subject mode. Skips (exit 77) where SimpleITK cannot be imported or installed with pip.
source "$(dirname "$0")/common.sh"
S="${HAND_FIXTURE_SUBJECT:?the phantom fixture subject}"
if ! python3 -c 'import SimpleITK, numpy' 2> /dev/null; then
  python3 -m pip install --quiet SimpleITK numpy > pip.log 2>&1 || true
  python3 -c 'import SimpleITK, numpy' 2> /dev/null || { echo "SKIP: SimpleITK cannot be imported or installed (pip.log)"; exit 77; }
fi

# hseg's label map as NRRD and as NIfTI.
expect 0 "" -- "$BIN/hseg" --subject "$S" --pose p01 --out "$WORK/seg.nrrd" --quiet --no-overlays
expect 0 "" -- "$BIN/hseg" --subject "$S" --pose p01 --out "$WORK/seg.nii.gz" --quiet --no-overlays
CHECKS=$((CHECKS + 1))
python3 - "$S/mri/p01.nii.gz" seg.nrrd seg.nii.gz <<'PY' || fail "SimpleITK reads hseg's NRRD in another frame or with other labels"
import sys
import numpy as np, SimpleITK as sitk
mri, nrrd, nii = (sitk.ReadImage(p) for p in sys.argv[1:4])
for name, img in (("seg.nrrd", nrrd), ("seg.nii.gz", nii)):
    assert img.GetSize() == mri.GetSize(), (name, img.GetSize(), mri.GetSize())
    assert np.allclose(img.GetOrigin(), mri.GetOrigin(), atol=1e-4), (name, img.GetOrigin(), mri.GetOrigin())
    assert np.allclose(img.GetSpacing(), mri.GetSpacing(), atol=1e-6), (name, img.GetSpacing())
    assert np.allclose(img.GetDirection(), mri.GetDirection(), atol=1e-6), (name, img.GetDirection())
a, b = sitk.GetArrayFromImage(nrrd), sitk.GetArrayFromImage(nii)
assert (a == b).all() and a.max() > 1, (int((a != b).sum()), int(a.max()))
print("NRRD: labels", sorted(set(np.unique(a).tolist()))[:5], "... same as the NIfTI, in the scan's frame")
PY

# The ITK-SNAP seeds as a Slicer segmentation, written by SimpleITK.
CHECKS=$((CHECKS + 1))
python3 - "$S/seeds/p01.nii.gz" "$S/skeleton.json" seeds.seg.nrrd <<'PY' || fail "could not write the Slicer segmentation"
import json, sys
import numpy as np, SimpleITK as sitk
seeds = sitk.ReadImage(sys.argv[1])
a = sitk.GetArrayFromImage(seeds)  # z, y, x
names = {b["label"]: b["name"] for b in json.load(open(sys.argv[2]))["bones"]}
names[1] = "Background"
nz = np.argwhere(a > 0)
lo, hi = np.maximum(nz.min(0) - 1, 0), np.minimum(nz.max(0) + 2, a.shape)
crop = a[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]]
values = sorted(int(v) for v in np.unique(crop) if v > 0)
slicer = np.zeros_like(crop, dtype=np.uint8)
for n, v in enumerate(values):  # Slicer numbers its segments 1, 2, ... in its own order
    slicer[crop == v] = n + 1
img = sitk.GetImageFromArray(slicer)
img.SetSpacing(seeds.GetSpacing()); img.SetDirection(seeds.GetDirection())
img.SetOrigin(seeds.TransformIndexToPhysicalPoint([int(lo[2]), int(lo[1]), int(lo[0])]))
for n, v in enumerate(values):
    for key, val in (("ID", f"Segment_{n + 1}"), ("Name", names[v].upper() if n % 2 else names[v]),
                     ("LabelValue", str(n + 1)), ("Layer", "0"), ("Color", "0.5 0.5 0.5")):
        img.SetMetaData(f"Segment{n}_{key}", val)
img.SetMetaData("Segmentation_MasterRepresentation", "Binary labelmap")
sitk.WriteImage(img, sys.argv[3], True)
print(f"seeds.seg.nrrd: {len(values)} segments, cropped to {slicer.shape[::-1]} of {a.shape[::-1]}")
PY
head -c 2000 seeds.seg.nrrd | grep -aq "Segment0_Name:=" || fail "SimpleITK wrote no segment names: $(head -c 600 seeds.seg.nrrd | tr -c '[:print:]\n' .)"
expect 0 "" -- "$BIN/hseg" --mri "$S/mri/p01.nii.gz" --seeds seeds.seg.nrrd --skeleton "$S/skeleton.json" \
  --out "$WORK/slicer.nii.gz" --quiet --no-overlays
CHECKS=$((CHECKS + 1))
cmp -s <(python3 -c 'import sys, SimpleITK as s; sys.stdout.buffer.write(s.GetArrayFromImage(s.ReadImage(sys.argv[1])).tobytes())' slicer.nii.gz) \
       <(python3 -c 'import sys, SimpleITK as s; sys.stdout.buffer.write(s.GetArrayFromImage(s.ReadImage(sys.argv[1])).tobytes())' seg.nii.gz) ||
  fail "hseg on the Slicer seeds differs from hseg on the ITK-SNAP seeds"

# Subject mode finds seeds/pNN.seg.nrrd where there is no seeds/pNN.nii.gz.
mkdir -p sub/mri sub/seeds && cp "$S/skeleton.json" sub/ && ln -s "$S/mri/p01.nii.gz" sub/mri/p01.nii.gz
cp seeds.seg.nrrd sub/seeds/p01.seg.nrrd
expect 0 "" -- "$BIN/hseg" --subject sub --pose p01 --quiet --no-overlays
CHECKS=$((CHECKS + 1))
cmp -s <(python3 -c 'import sys, SimpleITK as s; sys.stdout.buffer.write(s.GetArrayFromImage(s.ReadImage(sys.argv[1])).tobytes())' sub/seg/p01-cancellous.nii.gz) \
       <(python3 -c 'import sys, SimpleITK as s; sys.stdout.buffer.write(s.GetArrayFromImage(s.ReadImage(sys.argv[1])).tobytes())' seg.nii.gz) ||
  fail "hseg --subject on seeds/p01.seg.nrrd differs"

# Bad input: a segment that names no bone, exit 2 naming the file; nothing written.
LC_ALL=C sed 's/Segment0_Name:=[A-Za-z0-9]*/Segment0_Name:=thumbnail/' seeds.seg.nrrd > bad.seg.nrrd
expect 2 "bad.seg.nrrd: segment 'thumbnail'" -- "$BIN/hseg" --mri "$S/mri/p01.nii.gz" --seeds bad.seg.nrrd \
  --skeleton "$S/skeleton.json" --out "$WORK/bad.nii.gz" --quiet
absent bad.nii.gz
finish
