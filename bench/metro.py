#!/usr/bin/env python3
"""Independent Metro-style error through MeshLab (pymeshlab's Hausdorff filter, which is Metro's
sampling): symmetric RMS relative to the bounding-box diagonal of A, and PSNR.

usage: metro.py A B [samples]     prints: rms_ab rms_ba rms_sym psnr
"""
import math
import sys

import pymeshlab


def rms_one_way(ms, src, dst, n):
    r = ms.get_hausdorff_distance(sampledmesh=src, targetmesh=dst, samplevert=False,
                                  sampleedge=False, sampleface=True, samplenum=n)
    return r["RMS"]


def main():
    a, b = sys.argv[1], sys.argv[2]
    n = int(sys.argv[3]) if len(sys.argv) > 3 else 500000
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(a)
    ms.load_new_mesh(b)
    diag = ms.mesh(0).bounding_box().diagonal()
    ab = rms_one_way(ms, 0, 1, n) / diag
    ba = rms_one_way(ms, 1, 0, n) / diag
    sym = max(ab, ba)
    print(f"{ab:.4e} {ba:.4e} {sym:.4e} {20 * math.log10(1 / sym):.2f}")


if __name__ == "__main__":
    main()
