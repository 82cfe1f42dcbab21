#!/usr/bin/env python3
"""Collect the chunks of one hsim animation into its output folder.

    sim_chunks.py CHUNK_DIR OUT_DIR ANIM.csv A-B [A-B ...]

`hsim --frames A:B --out CHUNK_DIR/A-B` writes each chunk's frames (NAME.obj, NAME.vtu,
bones/NAME/) and frames-A-B.csv (frames.csv when the chunk is the whole animation) into its
own folder, so that chunks run as independent batch tasks (scripts/pipeline.mk with CHUNK=N,
scripts/slurm/submit.sh) without sharing hsim's staging and checkpoint folders (both are named
after --out). This puts every chunk's files into OUT_DIR as one hsim run over the whole
animation leaves them: the frames, frames.csv (every chunk's rows in frame order) and hand.pvd
(every frame's .vtu at the animation's times). OUT_DIR is replaced as a whole, as hsim replaces
sim/NAME/, and CHUNK_DIR is removed. Bad input (a chunk missing or incomplete,
chunks that do not tile the frames) exits 2 naming it, and changes nothing.
"""
import csv
import decimal
import math
import os
import shutil
import sys


def die(path, message):
    print(f"sim_chunks: {path}: {message}", file=sys.stderr)
    sys.exit(2)


def data_rows(path):
    """The CSV's rows, blank and # lines skipped as hand's CSV reader does."""
    with open(path, newline="") as f:
        lines = [l for l in f if l.strip() and not l.startswith("#")]
    return list(csv.reader(lines))


def number(v):
    """The shortest text that reads back as v, as std::to_chars writes it (hand::io's numbers):
    its shortest digits in fixed or scientific notation, whichever is shorter (a tie: fixed)."""
    if v == 0:
        return "-0" if math.copysign(1, v) < 0 else "0"
    sign, digits, exp = decimal.Decimal(repr(v)).normalize().as_tuple()
    ds = "".join(map(str, digits))
    point = len(ds) + exp  # v = 0.ds * 10^point
    if exp >= 0:
        fixed = ds + "0" * exp
    elif point > 0:
        fixed = ds[:point] + "." + ds[point:]
    else:
        fixed = "0." + "0" * -point + ds
    e = point - 1
    sci = ds[0] + ("." + ds[1:] if len(ds) > 1 else "") + ("e-" if e < 0 else "e+") + f"{abs(e):02d}"
    return ("-" if sign else "") + (fixed if len(fixed) <= len(sci) else sci)


def animation_times(anim):
    rows = data_rows(anim)
    if not rows:
        die(anim, "no header")
    header = [h.strip() for h in rows[0]]
    if "time" not in header:
        return None
    k = header.index("time")
    return [float(r[k]) for r in rows[1:]]


def chunk_table(folder, first, end, whole):
    name = "frames.csv" if whole else f"frames-{first}-{end}.csv"
    path = os.path.join(folder, name)
    if not os.path.isfile(path):
        die(path, "missing: the chunk did not finish (run it again)")
    rows = data_rows(path)
    header, body = rows[0], rows[1:]
    frames = [int(r[header.index("frame")]) for r in body]
    if frames != list(range(first, end)):
        die(path, f"holds frames {frames}, expected {first} to {end - 1}")
    return name, header, body


def move_tree(src, dst):
    """Moves src's entries into dst, merging folders (bones/NAME/ of every chunk)."""
    os.makedirs(dst, exist_ok=True)
    for entry in os.listdir(src):
        s, d = os.path.join(src, entry), os.path.join(dst, entry)
        if os.path.isdir(s) and os.path.isdir(d):
            move_tree(s, d)
        else:
            os.replace(s, d)


def write_pvd(path, entries):
    with open(path, "w") as f:
        f.write('<?xml version="1.0"?>\n'
                '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n'
                "  <Collection>\n")
        for time, file in entries:
            f.write(f'    <DataSet timestep="{number(time)}" group="" part="0" file="{file}"/>\n')
        f.write("  </Collection>\n</VTKFile>\n")


def main(argv):
    if len(argv) < 5:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 1
    chunk_dir, out, anim, chunks = argv[1], argv[2].rstrip("/"), argv[3], argv[4:]
    ranges = [tuple(int(x) for x in c.split("-")) for c in chunks]
    n = len(data_rows(anim)) - 1
    if [a for a, _ in ranges] != [0] + [b for _, b in ranges[:-1]] or ranges[-1][1] != n:
        die(anim, f"chunks {' '.join(chunks)} do not tile its {n} frames")
    tables = [chunk_table(os.path.join(chunk_dir, c), a, b, (a, b) == (0, n))
              for c, (a, b) in zip(chunks, ranges)]

    # Stage beside OUT_DIR, then swap it in (a failure leaves the chunks where they were).
    stage, old = os.path.join(os.path.dirname(out) or ".", f".tmp-{os.getpid()}-collect"), out + ".old"
    shutil.rmtree(stage, ignore_errors=True)
    os.makedirs(stage)
    names = []
    for c, (_, header, body) in zip(chunks, tables):
        names += [r[header.index("name")] for r in body]
        move_tree(os.path.join(chunk_dir, c), stage)
    for name, _, _ in tables + [("hand.pvd", 0, 0)]:  # each chunk's own, replaced below
        if os.path.exists(os.path.join(stage, name)):
            os.remove(os.path.join(stage, name))
    with open(os.path.join(stage, "frames.csv"), "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(tables[0][1])
        for _, _, body in tables:
            w.writerows(body)
    times = animation_times(anim)
    vtu = [((times[i] if times else float(i)), f"{name}.vtu") for i, name in enumerate(names)
           if os.path.exists(os.path.join(stage, f"{name}.vtu"))]
    if vtu:
        write_pvd(os.path.join(stage, "hand.pvd"), vtu)
    shutil.rmtree(old, ignore_errors=True)
    if os.path.exists(out):
        os.replace(out, old)
    os.replace(stage, out)
    shutil.rmtree(old, ignore_errors=True)
    shutil.rmtree(chunk_dir, ignore_errors=True)
    try:  # sim-chunks/ itself, when this was its last animation
        os.rmdir(os.path.dirname(os.path.abspath(chunk_dir)))
    except OSError:
        pass
    print(f"sim_chunks: {len(chunks)} chunks, {len(names)} frames -> {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
