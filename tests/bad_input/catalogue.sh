# The bad-input catalogue: one ctest per case (bad_input.NAME), each a kind of bad input that a
# user can give a tool, with the exit code and the words of the message the user must see; the
# README's table lists them (scripts/bad_input_table.sh prints it from this file).
#   bash tests/bad_input/catalogue.sh CASE BIN_DIR WORK_DIR SOURCE_DIR
# A case is a function case_NAME, its first line a comment "#: TOOL | what is wrong". It makes
# its input from the phantom fixture (HAND_FIXTURE_SUBJECT) and calls
#   bad CODE 'WORDS' [OUTPUT] -- COMMAND...
# which checks the exit code, that the message holds WORDS, that no crash report or library
# trace came out, and that OUTPUT (when given) was not written, nor a staged temporary left.
set -uo pipefail
CASE="$1" BIN="$2" WORK="$3" SRC="$4"
S="${HAND_FIXTURE_SUBJECT:?the phantom fixture subject}"
rm -rf "$WORK" && mkdir -p "$WORK" && cd "$WORK" || exit 1

bad() {
  local code="$1" words="$2" output=""
  shift 2
  if [ "$1" != -- ]; then output="$1"; shift; fi
  shift
  local out rc
  if declare -F "$1" > /dev/null; then out="$("$@" 2>&1)"; else out="$(timeout 300 "$@" 2>&1)"; fi
  rc=$?
  echo "\$ ${*#"$BIN/"}"
  echo "$out" | head -5
  local failed=0
  [ "$rc" = "$code" ] || { echo "FAIL: exit code $rc, expected $code"; failed=1; }
  grep -qF -- "$words" <<< "$out" || { echo "FAIL: the message lacks '$words'"; failed=1; }
  if grep -qE "Segmentation fault|core dumped|terminate called|Assertion|AddressSanitizer|runtime error:" <<< "$out"; then
    echo "FAIL: a crash, an abort or a sanitizer report"
    failed=1
  fi
  if [ -n "$output" ]; then
    [ ! -e "$output" ] || { echo "FAIL: $output was written"; failed=1; }
    local dir
    dir="$(dirname "$output")"
    [ ! -d "$dir" ] || ! ls -a "$dir" | grep -q '^\.tmp-' || { echo "FAIL: a staged temporary is left in $dir"; failed=1; }
  fi
  exit "$failed"
}

# FILE, which hinfo must refuse: exit 2 and a message naming FILE (and holding WORDS, if given).
unreadable() {  # FILE [WORDS]
  bad 2 "${2:-$1}" -- "$BIN/hinfo" "$1"
}

# A NIfTI-1 header and data written by python (numbers as given, so that any of them can be bad).
nifti() {  # FILE DIMX DIMY DIMZ DX DY DZ [VOX_OFFSET]
  python3 - "$@" <<'PY'
import struct, sys
path, dims, pix = sys.argv[1], [int(x) for x in sys.argv[2:5]], [float(x) for x in sys.argv[5:8]]
off = float(sys.argv[8]) if len(sys.argv) > 8 else 352
h = bytearray(348)
struct.pack_into("<i", h, 0, 348)
struct.pack_into("<8h", h, 40, 3, *dims, 1, 1, 1, 1)
struct.pack_into("<hh", h, 70, 2, 8)  # uint8
struct.pack_into("<8f", h, 76, 1, *pix, 1, 1, 1, 1)
struct.pack_into("<f", h, 108, off)
struct.pack_into("<f", h, 112, 1.0)
h[344:348] = b"n+1\0"
n = max(0, dims[0]) * max(0, dims[1]) * max(0, dims[2])
open(path, "wb").write(bytes(h) + b"\0" * 4 + bytes(min(n, 1000)))
PY
}

# A small skeleton.json edited by python: EXPR applied to the default skeleton's JSON `s`.
skeleton() {  # FILE 'PYTHON STATEMENTS ON s'
  python3 - "$SRC/share/skeleton.json" "$1" "$2" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
exec(sys.argv[3])
json.dump(s, open(sys.argv[2], "w"))
PY
}

# ---- volumes -------------------------------------------------------------------------------

case_volume_empty() {
  #: hinfo | an empty volume file (0 bytes)
  : > scan.nii.gz
  unreadable scan.nii.gz
}
case_volume_truncated() {
  #: hinfo | a gzip-compressed scan cut short
  head -c 20000 "$S/mri/p00.nii.gz" > scan.nii.gz
  unreadable scan.nii.gz
}
case_volume_wrong_magic() {
  #: hinfo | a file named .nii that is not NIfTI (a PNG's bytes)
  printf '\x89PNG\r\n\x1a\n%0400d' 0 > scan.nii
  unreadable scan.nii
}
case_volume_gzip_named_nii() {
  #: hinfo | a gzip-compressed NIfTI named .nii
  cp "$S/mri/p00.nii.gz" scan.nii
  unreadable scan.nii "rename it to .nii.gz"
}
case_volume_dims_zero() {
  #: hinfo | a NIfTI header with a dimension of 0
  nifti scan.nii 10 0 10 1 1 1
  unreadable scan.nii
}
case_volume_dims_negative() {
  #: hinfo | a NIfTI header with a negative dimension
  nifti scan.nii 10 -4 10 1 1 1
  unreadable scan.nii
}
case_volume_huge_header() {
  #: hinfo | a header that claims 10^12 voxels in a 1 kB file (no allocation is tried)
  nifti scan.nii 10000 10000 10000 1 1 1
  unreadable scan.nii
}
case_volume_spacing_zero() {
  #: hseg | a scan with a voxel spacing of 0 (and no sform)
  nifti scan.nii 10 10 10 1 0 1
  bad 2 "scan.nii: voxel size pixdim[2]" out.nii.gz -- "$BIN/hseg" --mri scan.nii --seeds scan.nii --out out.nii.gz
}
case_volume_spacing_nan() {
  #: hseg | a scan with a NaN voxel spacing (and no sform)
  nifti scan.nii 10 10 10 nan 1 1
  bad 2 "scan.nii: voxel size pixdim[1]" out.nii.gz -- "$BIN/hseg" --mri scan.nii --seeds scan.nii --out out.nii.gz
}
case_volume_unknown_format() {
  #: hseg | a scan in a format no reader knows (.dcm)
  cp "$S/mri/p00.nii.gz" scan.dcm
  bad 2 "unknown volume format" out.nii.gz -- "$BIN/hseg" --mri scan.dcm --seeds "$S/seeds/p00.nii.gz" --out out.nii.gz
}
case_nrrd_truncated() {
  #: hinfo | a NRRD whose data is shorter than its sizes
  printf 'NRRD0004\ntype: float\ndimension: 3\nsizes: 20 20 20\nendian: little\nencoding: raw\n\n%032d' 0 > scan.nrrd
  unreadable scan.nrrd "truncated"
}
case_mha_bad_dims() {
  #: hinfo | a MetaImage with a DimSize that is not three positive numbers
  printf 'ObjectType = Image\nNDims = 3\nDimSize = 10 -3 x\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n%030d' 0 > scan.mha
  unreadable scan.mha "DimSize"
}

# ---- seeds ---------------------------------------------------------------------------------

case_seeds_other_grid() {
  #: hseg | seeds drawn on another scan (another voxel grid)
  bad 2 "grid" seg.nii.gz -- "$BIN/hseg" --mri "$S/mri/p00.nii.gz" --seeds "$S/seeds/p01.nii.gz" --out seg.nii.gz
}
case_seeds_unknown_label() {
  #: hseg | a seed label that no bone of the skeleton has
  python3 - "$S/seeds/p00.nii.gz" seeds.nii.gz <<'PY'
import gzip, sys
b = bytearray(gzip.open(sys.argv[1]).read())
off = int(__import__("struct").unpack_from("<f", b, 108)[0])
i = next(k for k in range(off, len(b)) if b[k] > 1)
b[i] = 99  # uint8 labels
gzip.open(sys.argv[2], "wb").write(bytes(b))
PY
  bad 2 "seeds.nii.gz: seed label 99 is not a bone" seg.nii.gz -- "$BIN/hseg" --mri "$S/mri/p00.nii.gz" --seeds seeds.nii.gz --out seg.nii.gz
}
case_seeds_slicer_unknown_segment() {
  #: hseg | a 3D Slicer segmentation whose segment names no bone
  printf 'NRRD0004\ntype: uint8\ndimension: 3\nspace: left-posterior-superior\nsizes: 1 1 1\nspace directions: (1,0,0) (0,1,0) (0,0,1)\nencoding: raw\nspace origin: (0,0,0)\nSegment0_Name:=Segment_1\nSegment0_LabelValue:=1\n\n\001' > seeds.seg.nrrd
  bad 2 "names no bone" seg.nii.gz -- "$BIN/hseg" --mri "$S/mri/p00.nii.gz" --seeds seeds.seg.nrrd --out seg.nii.gz
}

# ---- skeletons, rigs, transforms -------------------------------------------------------------

case_skeleton_cycle() {
  #: hinfo | a skeleton whose joints make a cycle
  skeleton sk.json 'j = s["joints"]; j[0]["parent"], j[0]["child"] = j[1]["child"], j[1]["parent"]'
  unreadable sk.json
}
case_skeleton_two_roots() {
  #: hinfo | a skeleton with two root bones (a bone no joint reaches)
  skeleton sk.json 's["bones"].append({"name": "sesamoid", "label": 40})'
  unreadable sk.json
}
case_skeleton_duplicate_label() {
  #: hseg | a skeleton in which two bones share a label id
  skeleton sk.json 's["bones"][1]["label"] = s["bones"][0]["label"]'
  bad 2 "sk.json" seg.nii.gz -- "$BIN/hseg" --mri "$S/mri/p00.nii.gz" --seeds "$S/seeds/p00.nii.gz" --skeleton sk.json --out seg.nii.gz
}
case_rig_other_skeleton() {
  #: hrig pose | a rig made for another skeleton (a joint the skeleton lacks)
  python3 - "$S/truth/rig.json" rig.json <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
r["joints"][0]["name"] = "elbow"
json.dump(r, open(sys.argv[2], "w"))
PY
  bad 2 "rig.json: rig has no joint" out -- "$BIN/hrig" pose --rig rig.json --skeleton "$S/skeleton.json" --meshes "$S/truth/bones/p00/full" \
    --angles "$S/truth/angles.csv" --pose p01 --out out
}
case_rig_not_json() {
  #: hrig pose | a rig.json that is not JSON
  echo '{"joints": [' > rig.json
  bad 2 "rig.json" out -- "$BIN/hrig" pose --rig rig.json --skeleton "$S/skeleton.json" --meshes "$S/truth/bones/p00/full" \
    --angles "$S/truth/angles.csv" --pose p01 --out out
}
case_transforms_not_unit() {
  #: hinfo | transforms.json with a quaternion that is not of unit length
  python3 - "$S/truth/transforms.json" transforms.json <<'PY'
import json, sys
t = json.load(open(sys.argv[1]))
p = next(iter(t["poses"].values())); b = next(iter(p.values()))
b["rotation"] = [2, 0, 0, 0]
json.dump(t, open(sys.argv[2], "w"))
PY
  unreadable transforms.json
}
case_transforms_nan() {
  #: hinfo | transforms.json with a NaN translation (as Python's json writes it: not JSON)
  python3 - "$S/truth/transforms.json" transforms.json <<'PY'
import sys
text = open(sys.argv[1]).read()
i = text.index('"translation"')
j = text.index("[", i)
open(sys.argv[2], "w").write(text[:j + 1] + "NaN, " + text[text.index(",", j) + 1:])
PY
  unreadable transforms.json
}

# ---- animations ------------------------------------------------------------------------------

anim() {  # FILE 'PYTHON ON rows (header first)'
  python3 - "$S/truth/angles.csv" "$1" "$2" <<'PY'
import csv, sys
rows = list(csv.reader(open(sys.argv[1])))[:3]
exec(sys.argv[3])
csv.writer(open(sys.argv[2], "w", newline=""), lineterminator="\n").writerows(rows)
PY
}
pose_with() {  # ANIM.csv: hrig pose of its second row with the truth rig
  "$BIN/hrig" pose --rig "$S/truth/rig.json" --skeleton "$S/skeleton.json" --meshes "$S/truth/bones/p00/full" \
    --angles "$1" --frame 1 --out out
}
case_anim_unknown_dof() {
  #: hrig pose | an animation with a column that names no DOF
  anim a.csv 'rows[0][1] = "wrist_twist"'
  bad 2 "wrist_twist" out -- pose_with a.csv
}
case_anim_missing_dof() {
  #: hsim | an animation without one of the skeleton's DOFs (hrig pose takes a missing DOF as 0)
  anim a.csv 'rows = [r[:1] + r[2:] for r in rows]'
  cp "$S/skeleton.json" . && "$BIN/htet" --skin "$S/skin/neutral.ply" --bones "$S/truth/bones/p00/full" --rig "$S/truth/rig.json" \
    --skeleton skeleton.json --out tet --coarse 5 --crease 2 --bone-size 4 --quiet || exit 1
  bad 2 "a.csv: no column for DOF 'cmc1_flex'" sim -- "$BIN/hsim" --tet tet --rig "$S/truth/rig.json" --anim a.csv --out sim
}
case_anim_nan() {
  #: hrig pose | an animation with a NaN angle
  anim a.csv 'rows[2][3] = "nan"'
  bad 2 "a.csv" out -- pose_with a.csv
}
case_anim_not_a_number() {
  #: hrig pose | an animation with a word where an angle belongs
  anim a.csv 'rows[2][3] = "ninety"'
  bad 2 "ninety" out -- pose_with a.csv
}
case_anim_empty() {
  #: hrig pose | an empty animation file
  : > a.csv
  bad 2 "a.csv" out -- pose_with a.csv
}
case_leap_not_json() {
  #: hrig retarget | a Leap Motion recording that is not JSON
  echo '[{"hands": [' > leap.json
  bad 2 "leap.json" anim.csv -- "$BIN/hrig" retarget --rig "$S/truth/rig.json" --skeleton "$S/skeleton.json" --leap leap.json --out anim.csv
}

# ---- meshes ----------------------------------------------------------------------------------

case_mesh_nan_vertex() {
  #: hinfo | an OBJ with a NaN vertex coordinate
  printf 'v 0 0 0\nv 1 0 0\nv 0 nan 0\nf 1 2 3\n' > m.obj
  unreadable m.obj
}
case_mesh_index_out_of_range() {
  #: hinfo | an OBJ face with a vertex index past the vertices
  printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n' > m.obj
  unreadable m.obj
}
case_mesh_empty() {
  #: hinfo | an empty OBJ
  : > m.obj
  unreadable m.obj
}
case_mesh_ply_truncated() {
  #: hinfo | a binary PLY cut short
  printf 'ply\nformat binary_little_endian 1.0\nelement vertex 100\nproperty float x\nproperty float y\nproperty float z\nelement face 10\nproperty list uchar int vertex_indices\nend_header\n\001\002' > m.ply
  unreadable m.ply
}
case_mesh_stl_truncated() {
  #: hinfo | a binary STL that claims more triangles than it holds
  python3 -c 'import struct, sys; open("m.stl", "wb").write(b"\0" * 80 + struct.pack("<I", 1000) + b"\0" * 100)'
  unreadable m.stl
}
case_bone_mesh_open() {
  #: htet | a bone mesh with a hole (not closed)
  mkdir -p bones && cp "$S"/truth/bones/p00/full/*.obj bones/
  python3 - bones/mc3.obj <<'PY'
import sys
lines = open(sys.argv[1]).read().splitlines()
faces = [i for i, l in enumerate(lines) if l.startswith("f ")]
del lines[faces[len(faces) // 2]]
open(sys.argv[1], "w").write("\n".join(lines) + "\n")
PY
  bad 2 "mc3" tet -- "$BIN/htet" --skin "$S/skin/neutral.ply" --bones bones --rig "$S/truth/rig.json" \
    --skeleton "$S/skeleton.json" --out tet --coarse 5 --crease 2 --bone-size 4
}
case_bone_mesh_missing() {
  #: htet | (accepted, with a warning) a bone folder without one of the skeleton's bones: left out
  mkdir -p bones && cp "$S"/truth/bones/p00/full/*.obj bones/ && rm bones/mid4.obj
  bad 0 "no bones/mid4.obj; that bone is left out" -- "$BIN/htet" --skin "$S/skin/neutral.ply" --bones bones --rig "$S/truth/rig.json" \
    --skeleton "$S/skeleton.json" --out tet --coarse 5 --crease 2 --bone-size 4
}

# ---- tet meshes and materials ------------------------------------------------------------------

case_tetgen_index_out_of_range() {
  #: hinfo | a TetGen .ele with a vertex index past the .node's vertices
  printf '4 3 0 0\n0 0 0 0\n1 1 0 0\n2 0 1 0\n3 0 0 1\n' > t.node
  printf '1 4 0\n0 0 1 2 9\n' > t.ele
  unreadable t.node "t.ele"
}
case_vtu_corrupt() {
  #: hinfo | a .vtu tet mesh that is not VTK XML
  echo 'not a VTK file' > t.vtu
  unreadable t.vtu
}
case_msh_bad() {
  #: hinfo | a Gmsh .msh whose element refers to a missing node
  printf '$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n1\n1 0 0 0\n$EndNodes\n$Elements\n1\n1 4 0 1 2 3 4\n$EndElements\n' > t.msh
  unreadable t.msh
}
case_materials_negative_modulus() {
  #: htet | a materials JSON with a negative Young's modulus
  echo '{"default": {"E_Pa": -5000, "nu": 0.45, "density": 1000}}' > materials.json
  bad 2 "materials.json" tet -- "$BIN/htet" --skin "$S/skin/neutral.ply" --bones "$S/truth/bones/p00/full" \
    --rig "$S/truth/rig.json" --skeleton "$S/skeleton.json" --out tet --materials materials.json
}
case_materials_poisson_half() {
  #: htet | a materials JSON with Poisson's ratio 0.5 (incompressible: no finite volume term)
  echo '{"default": {"E_Pa": 5000, "nu": 0.5, "density": 1000}}' > materials.json
  bad 2 "materials.json" tet -- "$BIN/htet" --skin "$S/skin/neutral.ply" --bones "$S/truth/bones/p00/full" \
    --rig "$S/truth/rig.json" --skeleton "$S/skeleton.json" --out tet --materials materials.json
}

# ---- outputs and paths -----------------------------------------------------------------------

case_output_parent_is_a_file() {
  #: hseg | an output path inside a regular file
  echo "a file" > taken
  bad 2 "taken" taken/seg.nii.gz -- "$BIN/hseg" --mri "$S/mri/p00.nii.gz" --seeds "$S/seeds/p00.nii.gz" --out taken/seg.nii.gz
}
case_output_unwritable() {
  #: hseg | an output folder nobody can write (/proc; as root a read-only folder is still writable)
  bad 2 "/proc/mrihand" -- "$BIN/hseg" --mri "$S/mri/p00.nii.gz" --seeds "$S/seeds/p00.nii.gz" --out /proc/mrihand/seg.nii.gz
}
case_input_is_a_folder() {
  #: hseg | a folder given where a scan file belongs
  mkdir scan.nii.gz
  bad 2 "scan.nii.gz" seg.nii.gz -- "$BIN/hseg" --mri scan.nii.gz --seeds "$S/seeds/p00.nii.gz" --out seg.nii.gz
}
case_input_missing() {
  #: hseg | a scan that does not exist
  bad 2 "nowhere.nii.gz" seg.nii.gz -- "$BIN/hseg" --mri nowhere.nii.gz --seeds "$S/seeds/p00.nii.gz" --out seg.nii.gz
}
case_path_spaces_unicode_symlink() {
  #: hinfo | (accepted) a path with spaces and non-ASCII letters, through a symlink: read as any other
  mkdir -p "scans of Ærø" && ln -s "$S/mri/p00.nii.gz" "scans of Ærø/main scan ü.nii.gz"
  bad 0 "scans of Ærø/main scan ü.nii.gz" -- "$BIN/hinfo" "scans of Ærø/main scan ü.nii.gz"
}
case_subject_missing_pose() {
  #: hseg | subject mode for a pose whose scan is missing
  mkdir -p sub/mri sub/seeds && cp "$S/skeleton.json" sub/
  bad 2 "mri/p07.nii.gz" -- "$BIN/hseg" --subject sub --pose p07
}
case_full_disk() {
  #: hseg | a full disk (a tmpfs of one page; skipped where it cannot be mounted)
  mkdir -p small
  if ! mount -t tmpfs -o size=4k tmpfs small 2> /dev/null; then
    echo "SKIP: cannot mount a tmpfs here"
    exit 77
  fi
  trap 'umount small' EXIT
  local out rc
  out="$(timeout 300 "$BIN/hseg" --mri "$S/mri/p00.nii.gz" --seeds "$S/seeds/p00.nii.gz" --out small/seg.nii.gz 2>&1)"
  rc=$?
  echo "$out" | head -3
  [ "$rc" = 2 ] && grep -q "small/seg.nii.gz" <<< "$out" && [ ! -e small/seg.nii.gz ] && ! ls -a small | grep -q '^\.tmp-' ||
    { echo "FAIL: exit $rc; $(ls -a small | tr '\n' ' ')"; exit 1; }
}

if [ "$CASE" = --list ]; then
  declare -F | sed -n 's/^declare -f case_//p'
  exit 0
fi
declare -F "case_$CASE" > /dev/null || { echo "no case '$CASE'"; exit 1; }
"case_$CASE"
