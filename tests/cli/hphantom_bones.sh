# hphantom --bones with bad input: each case exits 2 with a message naming the file and what
# is wrong, and writes no subject (nor a staged temporary). Fixtures are written here.
source "$(dirname "$0")/common.sh"
H="$BIN/hphantom"

python3 - <<'PY'
import json, os

def box(path, size):
    """A closed, outward-oriented box OBJ with edge lengths `size` (metres, as MyoHand)."""
    sx, sy, sz = size
    v = [(x * sx, y * sy, z * sz) for x in (0, 1) for y in (0, 1) for z in (0, 1)]
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    with open(path, "w") as f:
        for p in v:
            f.write("v %g %g %g\n" % p)
        for a, b, c, d in quads:
            f.write("f %d %d %d\nf %d %d %d\n" % (a + 1, b + 1, c + 1, a + 1, c + 1, d + 1))

I = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]

def placement(folder, bones, raw=None):
    os.makedirs(folder, exist_ok=True)
    text = raw if raw is not None else json.dumps({"bones": bones})
    open(os.path.join(folder, "placement.json"), "w").write(text)

os.makedirs("meshes", exist_ok=True)
box("meshes/bone.obj", (0.01, 0.03, 0.01))
box("meshes/flat.obj", (0.01, 0.03, 0.0))
entry = lambda f, m=I, s=1000.0: {"file": os.path.abspath("meshes/" + f), "scale_to_mm": s, "to_hand_frame": m}
placement("missing_file", {"3mc": entry("nosuch.stl")})
placement("unknown_bone", {"6mc": entry("bone.obj")})
placement("missing_bones", {"3mc": entry("bone.obj"), "capitate": entry("bone.obj")})
placement("duplicate", {"3mc": entry("bone.obj"), "mc3": entry("bone.obj")})
placement("nonfinite", {}, raw='{"bones": {"lunate": {"file": "%s", "scale_to_mm": 1000, '
          '"to_hand_frame": [[1, 0, 0, 1e999], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}}}'
          % os.path.abspath("meshes/bone.obj"))
placement("nan_entry", {"lunate": entry("bone.obj", [[1, 0, 0, "nan"], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])})
placement("scaled", {"lunate": entry("bone.obj", [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])})
placement("degenerate", {"lunate": entry("flat.obj")})
placement("bad_scale", {"lunate": entry("bone.obj", I, -1)})
placement("no_bones", {}, raw='{"meshes": {}}')
os.makedirs("no_placement", exist_ok=True)
PY

expect 2 "no_placement/placement.json: no such file" -- "$H" out --bones no_placement
expect 2 "nosuch.stl: no such mesh file" -- "$H" out --bones missing_file
expect 2 "bone '6mc' is not in the skeleton" -- "$H" out --bones unknown_bone
expect 2 "no mesh for bones: hamate" -- "$H" out --bones missing_bones
expect 2 "are both mc3" -- "$H" out --bones duplicate
expect 2 "nonfinite/placement.json: not valid JSON" -- "$H" out --bones nonfinite
expect 2 "to_hand_frame has a non-number at row 0" -- "$H" out --bones nan_entry
expect 2 "to_hand_frame must be rigid" -- "$H" out --bones scaled
expect 2 "flat.obj: degenerate mesh" -- "$H" out --bones degenerate
expect 2 "scale_to_mm must be a finite number > 0" -- "$H" out --bones bad_scale
expect 2 "placement.json: needs an object \"bones\"" -- "$H" out --bones no_bones
absent out
finish
