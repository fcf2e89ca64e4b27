#!/usr/bin/env python3
"""Isosurface rate-distortion: the .sdv prefixes of a field's isosurface against the field's own
marching-cubes isosurface (`sdv compare`), and Draco (DracoPy) on that same mesh.

usage: isosurface.py SDV_BINARY VOLUME ISO WORKDIR [samples]
prints a markdown table: bytes and PSNR per .sdv pass, then per Draco quantisation.
Needs pymeshlab and DracoPy (bench only; the test suite does not use Python).
"""
import json
import os
import subprocess
import sys
import time

import DracoPy
import numpy as np
import pymeshlab


def run(*args):
    return subprocess.run(args, check=True, capture_output=True, text=True).stdout


def psnr(sdv, a, b, samples):
    out = run(sdv, "compare", a, b, "--json", "--samples", str(samples))
    return json.loads(out)["psnr"]


def main():
    sdv, vol, iso, work = sys.argv[1:5]
    samples = int(sys.argv[5]) if len(sys.argv) > 5 else 200000
    os.makedirs(work, exist_ok=True)
    ref = os.path.join(work, "ref.ply")
    run(sdv, "isosurface", vol, "--iso", iso, "-o", ref)
    enc = os.path.join(work, "field.sdv")
    t = time.time()
    log = subprocess.run(["/usr/bin/time", "-f", "%e %M", sdv, "encode", vol, "--iso", iso,
                          "-o", enc], check=True, capture_output=True, text=True)
    wall, rss = log.stderr.strip().splitlines()[-1].split()
    print(f"encode: {wall} s wall, {int(rss) / 1024:.1f} MiB max RSS")
    print("\n".join("    " + l for l in log.stdout.splitlines()))
    info = json.loads(run(sdv, "info", enc, "--json"))
    print("\n| .sdv passes | bytes | PSNR (dB) |\n|---|---|---|")
    dec = os.path.join(work, "dec.ply")
    passes = info["passes"]
    for k in range(1, len(passes) + 1):
        run(sdv, "decode", enc, "-o", dec, "--passes", str(k))
        print(f"| {k} | {passes[k - 1]['end']} | {psnr(sdv, ref, dec, samples):.2f} |")
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(ref)
    m = ms.current_mesh()
    pts = m.vertex_matrix().astype(np.float32)
    faces = m.face_matrix().astype(np.uint32)
    print("\n| Draco quantisation bits | bytes | PSNR (dB) |\n|---|---|---|")
    for bits in (6, 7, 8, 9, 10, 11, 12, 14):
        blob = DracoPy.encode(pts, faces, quantization_bits=bits, compression_level=10)
        d = DracoPy.decode(blob)
        out = pymeshlab.MeshSet()
        out.add_mesh(pymeshlab.Mesh(np.asarray(d.points, dtype=np.float64),
                                    np.asarray(d.faces, dtype=np.int32)))
        path = os.path.join(work, f"draco{bits}.ply")
        out.save_current_mesh(path, binary=True, save_vertex_normal=False)
        print(f"| {bits} | {len(blob)} | {psnr(sdv, ref, path, samples):.2f} |")


if __name__ == "__main__":
    main()
