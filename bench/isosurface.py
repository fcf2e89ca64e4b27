#!/usr/bin/env python3
"""Isosurface rate-distortion: the .sdv prefixes of a field's isosurface against the field's own
marching-cubes isosurface (`sdv compare`), and Draco (DracoPy) on that same mesh.

usage: isosurface.py SDV_BINARY VOLUME ISO WORKDIR [samples] [--cuts START:STOP:STEP]
                     [-- ENCODE_ARGS...]
prints a markdown table: bytes, PSNR and components/genus per .sdv pass, then (with --cuts) per
byte cut `sdv decode --bytes N` for N in START, START + STEP, ... <= STOP, then per Draco
quantisation. ENCODE_ARGS go to `sdv encode` (e.g. `--cell 2`).
Needs pymeshlab and DracoPy (bench only; the test suite does not use Python).
"""
import json
import os
import subprocess
import sys

import DracoPy
import numpy as np
import pymeshlab


def run(*args):
    return subprocess.run(args, check=True, capture_output=True, text=True).stdout


def compare(sdv, a, b, samples):
    out = json.loads(run(sdv, "compare", a, b, "--json", "--samples", str(samples)))
    return out["psnr"], out["topology_a"], out["topology_b"]


def topo(t):
    g = "-" if t["genus"] is None else t["genus"]
    return f"{t['components']} / {g}"


def main():
    argv = sys.argv[1:]
    extra = []
    if "--" in argv:
        i = argv.index("--")
        argv, extra = argv[:i], argv[i + 1:]
    cuts = None
    if "--cuts" in argv:
        i = argv.index("--cuts")
        cuts = [int(x) for x in argv[i + 1].split(":")]
        argv = argv[:i] + argv[i + 2:]
    sdv, vol, iso, work = argv[:4]
    samples = int(argv[4]) if len(argv) > 4 else 200000
    os.makedirs(work, exist_ok=True)
    ref = os.path.join(work, "ref.ply")
    run(sdv, "isosurface", vol, "--iso", iso, "-o", ref)
    enc = os.path.join(work, "field.sdv")
    log = subprocess.run(["/usr/bin/time", "-f", "%e %M", sdv, "encode", vol, "--iso", iso,
                          "-o", enc, *extra], check=True, capture_output=True, text=True)
    wall, rss = log.stderr.strip().splitlines()[-1].split()
    print(f"encode {' '.join(extra)}: {wall} s wall, {int(rss) / 1024:.1f} MiB max RSS")
    print("\n".join("    " + l for l in log.stdout.splitlines()))
    info = json.loads(run(sdv, "info", enc, "--json"))
    dec = os.path.join(work, "dec.ply")
    passes = info["passes"]
    rows = []
    ref_topo = None
    for k in range(1, len(passes) + 1):
        run(sdv, "decode", enc, "-o", dec, "--passes", str(k))
        p, ta, tb = compare(sdv, ref, dec, samples)
        ref_topo = ta
        rows.append(f"| {k} | {passes[k - 1]['end']} | {p:.2f} | {topo(tb)} |")
    print(f"\nreference (marching cubes of the field): components / genus {topo(ref_topo)}")
    print("\n| .sdv passes | bytes | PSNR (dB) | components / genus |\n|---|---|---|---|")
    print("\n".join(rows))
    if cuts:
        start, stop, step = cuts
        print("\n| .sdv byte cut | PSNR (dB) | components / genus |\n|---|---|---|")
        for n in range(start, stop + 1, step):
            run(sdv, "decode", enc, "-o", dec, "--bytes", str(n))
            p, _, tb = compare(sdv, ref, dec, samples)
            print(f"| {n} | {p:.2f} | {topo(tb)} |")
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(ref)
    m = ms.current_mesh()
    pts = m.vertex_matrix().astype(np.float32)
    faces = m.face_matrix().astype(np.uint32)
    print("\n| Draco quantisation bits | bytes | PSNR (dB) | components / genus |\n|---|---|---|---|")
    for bits in range(6, 15):
        blob = DracoPy.encode(pts, faces, quantization_bits=bits, compression_level=10)
        d = DracoPy.decode(blob)
        out = pymeshlab.MeshSet()
        out.add_mesh(pymeshlab.Mesh(np.asarray(d.points, dtype=np.float64),
                                    np.asarray(d.faces, dtype=np.int32)))
        path = os.path.join(work, f"draco{bits}.ply")
        out.save_current_mesh(path, binary=True, save_vertex_normal=False)
        p, _, tb = compare(sdv, ref, path, samples)
        print(f"| {bits} | {len(blob)} | {p:.2f} | {topo(tb)} |")


if __name__ == "__main__":
    main()
