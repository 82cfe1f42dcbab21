# hview on the command line: a scene of files with a camera file, frame sequences, a contact
# sheet, every stage of a subject built from the phantom fixture's truth files, and bad input
# (exit 2 naming the file, no picture left behind). Skipped (exit 77) without xvfb-run. The
# pixel-level checks (where the camera puts objects, legend colours) are in tests/view.
SELF="$(cd "$(dirname "$0")" && pwd)/$(basename "$0")"
source "$(dirname "$0")/common.sh"
S="${HAND_FIXTURE_SUBJECT:?the phantom fixture subject}"
if ! command -v xvfb-run > /dev/null; then
  echo "skipped: xvfb-run is not installed (scripts/setup.sh installs xvfb)"
  exit 77
fi
# One X server for the whole test (hview would start one per run otherwise).
if [ -z "${HVIEW_UNDER_XVFB:-}" ]; then
  HVIEW_UNDER_XVFB=1 exec xvfb-run -a -s "-screen 0 1280x1024x24 -noreset" bash "$SELF" "$BIN" "$WORK" "$SRC"
fi

# picture PNG WIDTH HEIGHT: exists, that size, not one flat colour or grey only.
picture() {
  CHECKS=$((CHECKS + 1))
  local info
  info="$(oiiotool -v --stats "$1" 2>&1)" || { fail "$1: not a readable picture"; return; }
  grep -qE ": +$2 x +$3, 3 channel" <<<"$info" || fail "$1: not $2 x $3: $(head -2 <<<"$info" | tail -1)"
  grep -q "Monochrome: No" <<<"$info" || fail "$1: blank (grey only)"
}

python3 - <<'PY'
# Two bones (boxes) and a skin around them; three frames of a box moving along x.
def box(path, lo, hi):
    v = [(hi[0] if c & 1 else lo[0], hi[1] if c & 2 else lo[1], hi[2] if c & 4 else lo[2]) for c in range(8)]
    f = [(0,2,1),(1,2,3),(4,5,6),(5,7,6),(0,1,4),(1,5,4),(2,6,3),(3,6,7),(0,4,2),(2,4,6),(1,3,5),(3,7,5)]
    with open(path, "w") as o:
        o.writelines(f"v {x} {y} {z}\n" for x, y, z in v)
        o.writelines(f"f {a+1} {b+1} {c+1}\n" for a, b, c in f)
import os
os.makedirs("bones", exist_ok=True)
box("bones/mc2.obj", (0, 0, 0), (10, 50, 10))
box("bones/prox2.obj", (0, 55, 0), (10, 85, 10))
box("skin.obj", (-8, -8, -8), (18, 93, 18))
for i in range(3):
    box(f"f{i:04d}.obj", (5 * i, 0, 0), (5 * i + 10, 20, 10))
open("camera.json", "w").write('{"position": [5, 40, 300], "focal_point": [5, 40, 5], "view_up": [0, 1, 0], "view_angle_deg": 30}')
open("bad.obj", "w").write("v 0 0 0\nv 1 0 0\nf 1 2 7\n")
PY

expect 0 "wrote" -- "$BIN/hview" bones skin.obj --out pics/scene.png --camera camera.json --size 800x600 --summary scene.json
picture pics/scene.png 800 600
valid_json scene.json
CHECKS=$((CHECKS + 1))
python3 - scene.json <<'PY' || fail "summary lacks the panel camera or the legend"
import json, sys
f = json.load(open(sys.argv[1]))["figures"]
assert [l["label"] for l in f["legend"]] == ["mc2", "prox2"], f["legend"]
assert f["panels"][0]["camera"]["position"] == [5, 40, 300]
PY
for v in palm back side radial ulnar; do
  expect 0 "wrote" -- "$BIN/hview" bones/mc2.obj bones/prox2.obj --camera "$v" --size 400x300 --out "pics/$v.png"
  picture "pics/$v.png" 400 300
done

# Frames: one picture per frame, named by the frame's number, one camera for all.
expect 0 "3 frames" -- "$BIN/hview" --frames 'f*.obj' --out-pattern 'frames/f%04d.png' --size 320x240
for i in 0 1 2; do picture "frames/f000$i.png" 320 240; done
expect 1 "out-pattern" -- "$BIN/hview" --frames 'f*.obj' --size 320x240
expect 2 "no file matches" -- "$BIN/hview" --frames 'nothing*.obj' --out-pattern 'x/f%04d.png'
absent x

# A contact sheet of pictures.
expect 0 "wrote" -- "$BIN/hview" --sheet pics/palm.png pics/back.png pics/side.png --out sheet.png --size 900x400
picture sheet.png 900 400

# Bad input: exit 2 naming the file, no picture and no staged temporary left.
expect 2 "missing.obj" -- "$BIN/hview" missing.obj --out pics/missing.png
absent pics/missing.png
expect 2 "bad.obj" -- "$BIN/hview" bad.obj --out pics/bad.png
absent pics/bad.png
echo '{"position": [0, 0, 1], "focal_point": [0, 0, 1], "view_up": [0, 1, 0]}' > same.json
expect 2 "same.json" -- "$BIN/hview" bones --camera same.json --out pics/cam.png
absent pics/cam.png
echo hi > notes.txt
expect 2 "notes.txt" -- "$BIN/hview" notes.txt --out pics/notes.png
absent pics/notes.png
# No display and no xvfb-run to start one (HAND_VIEW_XVFB: already tried): exit 1, nothing written.
expect 1 "xvfb" -- env -u DISPLAY HAND_VIEW_XVFB=1 "$BIN/hview" bones --out pics/nodisplay.png
absent pics/nodisplay.png
expect 1 "WIDTHxHEIGHT" -- "$BIN/hview" bones --out pics/size.png --size big
expect 1 "" -- "$BIN/hview" bones
expect 1 "" -- "$BIN/hview" --subject . --out pics

# Subject mode on the fixture's truth files laid out as the stages would write them.
J="$WORK/subject"
mkdir -p "$J/mri" "$J/seg" "$J/bones/p00" "$J/reg" "$J/rig"
cp "$S/skeleton.json" "$J/"
cp "$S/mri/p00.nii.gz" "$J/mri/"
cp "$S/truth/seg/p00-full.nii.gz" "$J/seg/p00-full.nii.gz"
cp "$S/truth/seg/p00-cancellous.nii.gz" "$J/seg/p00-cancellous.nii.gz"
cp -r "$S/truth/bones/p00/full" "$J/bones/p00/full"
for p in p00 p01 p02; do
  mkdir -p "$J/bones/$p"
  cp -r "$S/truth/bones/$p/cancellous" "$J/bones/$p/cancellous"
  cp -r "$S/truth/bones/$p/full" "$J/reg/$p"
done
cp "$S/truth/rig.json" "$J/rig/rig.json"
expect 0 "pictures in" -- "$BIN/hview" --subject "$J" --stage all --size 800x500 --summary all.json
for f in seg-p00 bones-p00-full bones-poses reg-poses rig; do picture "$J/pictures/$f.png" 800 500; done
picture "$J/pictures/contact-sheet.png" 1600 1000  # twice --size
CHECKS=$((CHECKS + 1))
python3 - all.json <<'PY' || fail "stage all: wrong pictures"
import json, os, sys
p = [os.path.basename(x) for x in json.load(open(sys.argv[1]))["figures"]["pictures"]]
assert p == ["seg-p00.png", "bones-p00-full.png", "bones-poses.png", "reg-poses.png", "rig.png", "contact-sheet.png"], p
PY
expect 0 "1 pictures" -- "$BIN/hview" --subject "$J" --stage reg --pose p01 --camera palm --size 400x300 --out "$WORK/one"
picture "$WORK/one/reg-p01.png" 400 300
# A stage whose input is missing names it and the tool that makes it.
expect 2 "htet" -- "$BIN/hview" --subject "$J" --stage tet --out "$WORK/tet"
absent "$WORK/tet/tet.png"
expect 2 "hsim" -- "$BIN/hview" --subject "$J" --stage sim --out "$WORK/sim"
expect 2 "p07" -- "$BIN/hview" --subject "$J" --stage reg --pose p07 --out "$WORK/p07"
absent "$WORK/p07/reg-p07.png"
# Frames named by frames.csv: skinned scanned poses (a poses CSV: the meshes are p00.obj, p02.obj).
mkdir -p "$J/skinning/scan" "$J/anim"
{ head -n 1 "$S/truth/angles.csv"; grep -E '^p0[02],' "$S/truth/angles.csv"; } > "$J/anim/scan.csv"
printf 'frame,name\n0,p00\n1,p02\n' > "$J/skinning/scan/frames.csv"
cp "$S/truth/skin/p00.obj" "$S/truth/skin/p02.obj" "$J/skinning/scan/"
expect 0 "3 pictures" -- "$BIN/hview" --subject "$J" --stage sim --anim scan --size 400x250 --out "$WORK/scan"
for f in skinning-scan/f0000 skinning-scan/f0001 sim-scan-skinning-strip; do picture "$WORK/scan/$f.png" 400 250; done
finish
