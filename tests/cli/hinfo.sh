# hinfo on good files, and on bad ones: exit 2, the file named, no summary left behind.
source "$(dirname "$0")/common.sh"
H="$BIN/hinfo"

expect 0 "DOFs                   23" -- "$H" "$SRC/share/skeleton.json"
expect 0 "mc1 (label 10)" -- "$H" "$SRC/share/skeleton.json"
"$H" --json "$SRC/share/skeleton.json" > sk.json 2>/dev/null
valid_json sk.json

# A closed tetrahedron surface as OBJ, and as a tet mesh in TetGen format.
cat > tet.obj <<'OBJ'
v 0 0 0
v 1 0 0
v 0 1 0
v 0 0 1
f 1 3 2
f 1 2 4
f 1 4 3
f 2 3 4
OBJ
expect 0 "closed                 yes" -- "$H" tet.obj
expect 0 "volume                 0.166667 mm3" -- "$H" tet.obj
printf '4 3 0 0\n0 0 0 0\n1 1 0 0\n2 0 1 0\n3 0 0 1\n' > one.node
printf '1 4 0\n0 0 1 2 3\n' > one.ele
expect 0 "vertices / tets        4 / 1" -- "$H" one.node
"$H" --json tet.obj one.node > two.json 2>/dev/null
valid_json two.json
# --distance-to: to itself 0; moved 2 mm along -x, its corners are 2, 1, 2 and 2 mm from the
# original surface (the nearest points: the corners of its face x = 0).
expect 0 "0 / 0 / 0 mm (mean/95%/max)" -- "$H" tet.obj --distance-to tet.obj
awk '/^v/{printf "v %g %s %s\n", $2 - 2, $3, $4; next} {print}' tet.obj > moved.obj
expect 0 "1.75 / 2 / 2 mm (mean/95%/max)" -- "$H" moved.obj --distance-to tet.obj
expect 2 "missing.obj" -- "$H" tet.obj --distance-to missing.obj

# Bad input. Each: exit 2, message names the file, no --summary output.
python3 - <<'PY'
import struct
open("empty.nii", "wb").close()
# A valid-looking NIfTI-1 header promising 8x8x8 float32 voxels, data cut short.
h = bytearray(348)
struct.pack_into("<i", h, 0, 348)
struct.pack_into("<8h", h, 40, 3, 8, 8, 8, 1, 1, 1, 1)
struct.pack_into("<hh", h, 70, 16, 32)
struct.pack_into("<8f", h, 76, 1, 1, 1, 1, 1, 1, 1, 1)
struct.pack_into("<f", h, 108, 352)
h[344:348] = b"n+1\0"
open("truncated.nii", "wb").write(bytes(h) + b"\0" * 4 + b"\0" * 100)
bad = bytearray(h); bad[344:348] = b"xyz\0"
open("badmagic.nii", "wb").write(bytes(bad) + b"\0" * (4 + 8 * 8 * 8 * 4))
# Binary STL announcing 10 triangles, holding 1.
open("truncated.stl", "wb").write(b"\0" * 80 + struct.pack("<I", 10) + b"\0" * 50)
open("badmagic.ply", "w").write("plx\nformat ascii 1.0\nend_header\n")
open("truncated.ply", "wb").write(b"ply\nformat binary_little_endian 1.0\nelement vertex 100\n"
    b"property float x\nproperty float y\nproperty float z\nelement face 10\n"
    b"property list uchar int vertex_indices\nend_header\n" + b"\0" * 40)
open("nan.obj", "w").write("v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n")
open("range.obj", "w").write("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n")
open("corrupt.vtu", "w").write('<?xml version="1.0"?>\n<VTKFile type="UnstructuredGrid" version="0.1">\n<UnstructuredGrid><Piece NumberOfPoints="4" NumberOfCells="1">\n<Points><DataArray type="Float64" NumberOfComponents="3" format="ascii">0 0 0 1 0')
open("cycle.json", "w").write('{"bones": [{"name": "a", "label": 2, "parent": "b"}, {"name": "b", "label": 3, "parent": "a"}, {"name": "r", "label": 4, "parent": null}]}')
open("range.ele", "w").write("1 4 0\n0 0 1 2 9\n")
PY
cp one.node range.node
for f in missing.nii empty.nii truncated.nii badmagic.nii truncated.stl badmagic.ply \
         truncated.ply nan.obj range.obj corrupt.vtu cycle.json range.ele; do
  expect 2 "$f" -- "$H" --summary "out-$f.json" "$f"
  absent "out-$f.json"
done
expect 2 "cycle" -- "$H" cycle.json

# Rig, transforms and animation files of the later stages.
python3 - <<'PY'
import json
json.dump({"format": "mrihand-rig", "version": 1, "model": "full", "joints": [
  {"name": "pip2", "parent": "prox2", "child": "mid2", "dofs": 1, "dof_names": ["pip2_flex"],
   "axes": [[1, 0, 0]], "center": [1, 2, 3], "range_deg": [[-5, 110]], "sampled_range_deg": [[0, 90]],
   "residual": {"translation_mm": [[0, 0.004, 0], [0, 0, 0], [0, 0, 0]], "rotation_euler_deg": [[], [], []]}}]},
  open("rig.json", "w"))
json.dump({"poses": {"p00": {"mc2": {"rotation": [1, 0, 0, 0], "translation": [0, 0, 0]}},
                     "p01": {"mc2": {"rotation": [0.9659258, 0.2588190, 0, 0], "translation": [0, 0, 0], "failed": True}}}},
          open("transforms.json", "w"))
open("anim.csv", "w").write("time,pip2_flex,mp2_abd\n0,0,0\n0.04,10,-5\n0.08,20,5\n")
open("bad.csv", "w").write("time,nosuchdof\n0,1\n")
PY
expect 0 "residual up to 0.36 mm" -- "$H" rig.json
expect 0 "largest rotation 30 deg (mc2), 1 flagged failed" -- "$H" transforms.json
expect 0 "3, 0 to 0.08 s" -- "$H" anim.csv
expect 0 "[-5, 5] deg" -- "$H" anim.csv
expect 2 "nosuchdof" -- "$H" bad.csv
expect 2 "nan.obj" -- "$H" nan.obj tet.obj   # the good file is still described
finish
