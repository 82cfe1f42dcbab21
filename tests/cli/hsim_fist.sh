# hsim against ground truth: the phantom fixture's scanned half fist (p02: MP II-V 45°, PIP 55°,
# DIP 30°, thumb CMC 15°, MP 20°) from rest on a coarse htet mesh, beside hskin (linear blend
# skinning with the same rig), both measured against the phantom's truth skin of that pose
# (hinfo --distance-to).
source "$(dirname "$0")/common.sh"
coarse_fixture_tets tet
{ head -n 1 "$S/truth/angles.csv"; grep -E '^p0[02],' "$S/truth/angles.csv"; } > poses.csv
IN=(--tet tet --rig "$R" --skeleton "$K" --anim poses.csv --embed "$S/skin/neutral.ply")
expect 0 "2 frames" -- "$BIN/hsim" "${IN[@]}" --out sim --no-vtu
expect 0 "2 frames" -- "$BIN/hskin" "${IN[@]}" --out lbs
for who in sim lbs; do
  expect 0 "" -- "$BIN/hinfo" "$who/p02.obj" --distance-to "$S/truth/skin/p02.obj" --no-self-intersections --json
  "$BIN/hinfo" "$who/p02.obj" --distance-to "$S/truth/skin/p02.obj" --no-self-intersections --json > "$who.json" 2> /dev/null
done
CHECKS=$((CHECKS + 1))
python3 - sim/frames.csv lbs/frames.csv sim.json lbs.json <<'PY' || fail "hsim against the truth skin out of bounds"
import csv, json, sys
sim = {r["name"]: r for r in csv.DictReader(open(sys.argv[1]))}["p02"]
lbs = {r["name"]: r for r in csv.DictReader(open(sys.argv[2]))}["p02"]
ds, dl = (json.load(open(p))["files"][0]["distance_to"] for p in sys.argv[3:5])
print(f"hsim:  {sim['status']}, {sim['newton_iterations']} Newton steps in {sim['continuation_steps']} continuation "
      f"steps, {float(sim['seconds']):.0f} s, min J {float(sim['min_J']):.3f}, bone penetration "
      f"{float(sim['max_penetration_mm']):.3f} mm, {sim['folded_through']} skin vertices folded through, "
      f"volume {float(sim['volume_change_percent']):+.2f} %; to the truth skin {ds['mean_mm']:.3f} / "
      f"{ds['p95_mm']:.3f} / {ds['max_mm']:.3f} mm (mean/95%/max)")
print(f"hskin: volume {float(lbs['volume_change_percent']):+.2f} %, bone penetration "
      f"{float(lbs['max_penetration_mm']):.3f} mm; to the truth skin {dl['mean_mm']:.3f} / {dl['p95_mm']:.3f} / "
      f"{dl['max_mm']:.3f} mm")
assert sim["status"] == "converged" and int(sim["inverted"]) == 0
# measured: hsim 1.210 mm mean and 2.85 mm 95th percentile from the truth skin, hskin 1.302 and
# 2.97 (the two differ near the joints; palm and back follow the bones either way); volume
# -2.78 % against -3.88 %; bone penetration 0.094 mm (0.150 with the contact penalty at 10 N/mm
# instead of 100), min J 0.156, 217 Newton steps in 14 continuation steps. The FEM must stay
# nearer the truth than skinning, by most of its margin.
assert ds["mean_mm"] <= 1.5 * 1.210 and ds["mean_mm"] < dl["mean_mm"] - 0.05
assert ds["p95_mm"] < dl["p95_mm"]
assert abs(float(sim["volume_change_percent"])) < abs(float(lbs["volume_change_percent"])) - 0.5
assert float(sim["max_penetration_mm"]) <= 0.14
assert float(sim["min_J"]) >= 0.1
PY
finish
