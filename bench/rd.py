#!/usr/bin/env python3
"""Rate–distortion benchmark: bytes against PSNR for every prefix of one .sdv file per mesh,
beside the raw+deflate (paper) mode and the peers a user would pick instead:

- Draco alone at quantisation 6–14 (DracoPy),
- quadric simplification (pymeshlab) followed by Draco,
- SZ3 (pysz) on the distance volume clamped to ±2 cells, then marching cubes (scikit-image).

Every result is measured with the same Metro-style metric: `sdv compare` (symmetric RMS over
area-uniform samples, relative to the original's bounding-box diagonal; it agrees with MeshLab's
Metro filter within 0.1 dB, see bench/metro.py). Run through bench/rd.sh, which makes the Python
environment. Writes bench/results/rd.json and prints one table per mesh.
"""
import argparse
import json
import math
import os
import subprocess
import sys
import tempfile

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SDV = os.environ.get("SDV", os.path.join(ROOT, "target", "release", "sdv"))
SHARED = os.path.join(os.path.dirname(ROOT), "shared", "data", "meshes")

# mesh file, sdv resolution, SZ3 grid resolution
MESHES = {
    "horse": ("horse.ply", 256, 138),
    "fertility": ("fertility_libigl.off", 160, 96),
    "rocker-arm": ("rocker-arm.off", 160, 96),
    "kitten": ("kitten.obj", 160, 96),
    "footbones": ("footbones.ply", 192, 128),
}
BUDGETS_KB = [1, 2, 3, 4, 6, 8, 10, 12, 16, 20, 24, 32, 40, 50, 64, 80, 100, 128, 160, 200]


def sh(*args):
    return subprocess.run(args, check=True, capture_output=True, text=True).stdout


def psnr(original, decoded, samples):
    out = sh(SDV, "compare", original, decoded, "--json", "--samples", str(samples))
    v = json.loads(out)["psnr"]
    return float("inf") if v is None else v


def write_ply(path, verts, faces):
    verts = np.ascontiguousarray(verts, dtype="<f4")
    faces = np.ascontiguousarray(faces, dtype="<u4")
    head = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(verts)}\nproperty float x\nproperty float y\nproperty float z\n"
        f"element face {len(faces)}\nproperty list uchar uint vertex_indices\nend_header\n"
    )
    rec = np.empty(len(faces), dtype=[("n", "u1"), ("i", "<u4", (3,))])
    rec["n"] = 3
    rec["i"] = faces
    with open(path, "wb") as f:
        f.write(head.encode())
        f.write(verts.tobytes())
        f.write(rec.tobytes())


def load_mesh(path):
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(path)
    m = ms.current_mesh()
    return m.vertex_matrix().astype(np.float64), m.face_matrix().astype(np.int64)


def sdv_series(name, path, res, entropy, tmp, samples, weighting="surface"):
    out = os.path.join(tmp, f"{name}_{res}_{entropy}_{weighting}.sdv")
    sh(SDV, "encode", path, "-o", out, "--resolution", str(res), "--entropy", entropy,
       "--weighting", weighting)
    info = json.loads(sh(SDV, "info", out, "--json"))
    size = os.path.getsize(out)
    ends = [p["end"] for p in info["passes"]]
    points = []
    start = info["payload_offset"]  # a budget inside the headers is refused by decode
    budgets = sorted(set([e for e in ends if e > start] +
                         [b * 1000 for b in BUDGETS_KB if start < b * 1000 < size] + [size]))
    dec = os.path.join(tmp, "dec.ply")
    for b in budgets:
        log = sh(SDV, "decode", out, "-o", dec, "--bytes", str(b))
        if " 0 triangles" in log:
            continue
        points.append({"bytes": b, "psnr": psnr(path, dec, samples), "pass_end": b in ends})
    payload_ends = [e - info["payload_offset"] for e in ends]
    return {"size": size, "pass_ends": ends, "payload_ends": payload_ends, "points": points}


def draco_series(path, tmp, samples):
    import DracoPy

    v, f = load_mesh(path)
    pts = []
    dec = os.path.join(tmp, "draco.ply")
    for q in range(6, 15):
        buf = DracoPy.encode(v, f, quantization_bits=q, compression_level=10)
        m = DracoPy.decode(buf)
        write_ply(dec, np.asarray(m.points), np.asarray(m.faces).reshape(-1, 3))
        pts.append({"bytes": len(buf), "psnr": psnr(path, dec, samples), "q": q})
    return pts


def quadric_draco_series(path, tmp, samples):
    import DracoPy
    import pymeshlab

    v, f = load_mesh(path)
    pts = []
    dec = os.path.join(tmp, "qdraco.ply")
    for frac in [1 / 64, 1 / 32, 1 / 16, 1 / 8, 1 / 4, 1 / 2]:
        target = max(100, int(len(f) * frac))
        ms = pymeshlab.MeshSet()
        ms.add_mesh(pymeshlab.Mesh(v, f))
        ms.meshing_decimation_quadric_edge_collapse(targetfacenum=target, preservenormal=True,
                                                    qualitythr=0.5, optimalplacement=True)
        m = ms.current_mesh()
        sv, sf = m.vertex_matrix(), m.face_matrix()
        for q in (8, 9, 10, 11, 12, 14):
            buf = DracoPy.encode(sv, sf, quantization_bits=q, compression_level=10)
            d = DracoPy.decode(buf)
            write_ply(dec, np.asarray(d.points), np.asarray(d.faces).reshape(-1, 3))
            pts.append({"bytes": len(buf), "psnr": psnr(path, dec, samples),
                        "faces": int(target), "q": q})
    return pareto(pts)


def read_nrrd(path):
    with open(path, "rb") as fh:
        data = fh.read()
    head, body = data.split(b"\n\n", 1)
    fields = dict(l.split(": ", 1) for l in head.decode().splitlines()[1:] if ": " in l)
    nx, ny, nz = map(int, fields["sizes"].split())
    h = float(fields["space directions"].split(")")[0].strip("(").split(",")[0])
    origin = [float(x) for x in fields["space origin"].strip("()").split(",")]
    vol = np.frombuffer(body, dtype="<f4").reshape(nz, ny, nx)
    return vol, h, origin


def sz3_series(path, res, tmp, samples):
    from pysz import sz, szConfig, szErrorBoundMode
    from skimage.measure import marching_cubes

    nrrd = os.path.join(tmp, "field.nrrd")
    sh(SDV, "sdf", path, "-o", nrrd, "--resolution", str(res))
    vol, h, origin = read_nrrd(nrrd)
    clamped = np.clip(vol, -2 * h, 2 * h).astype(np.float32)
    pts = []
    dec = os.path.join(tmp, "sz3.ply")
    for k in [1, 2, 4, 8, 16, 32, 64]:
        cfg = szConfig()
        cfg.errorBoundMode = szErrorBoundMode.ABS
        cfg.absErrorBound = h / k
        comp, _ = sz.compress(clamped, cfg)
        back = sz.decompress(comp, np.float32, clamped.shape)
        if isinstance(back, tuple):
            back = back[0]
        if not (back.min() < 0 < back.max()):
            continue
        verts, faces, _, _ = marching_cubes(back, 0.0, spacing=(h, h, h))
        verts = verts[:, ::-1] + np.array(origin)
        write_ply(dec, verts, faces)
        pts.append({"bytes": int(len(comp)), "psnr": psnr(path, dec, samples), "bound_cells": 1 / k})
    return pts


def pareto(points):
    best = []
    for p in sorted(points, key=lambda p: p["bytes"]):
        if not best or p["psnr"] > best[-1]["psnr"]:
            best.append(p)
    return best


def at_budget(points, budget):
    """Best PSNR of a curve using at most `budget` bytes (every prefix of one file, or the best
    separate file that fits)."""
    ok = [p["psnr"] for p in points if p["bytes"] <= budget]
    return max(ok) if ok else float("nan")


def interp(points, b):
    """The upper envelope of `points`, linear in log-bytes between its points; nan outside."""
    env = pareto([p for p in points if math.isfinite(p["psnr"])])
    if not env or b < env[0]["bytes"]:
        return float("nan")
    if b >= env[-1]["bytes"]:
        return env[-1]["psnr"]  # no more bytes help: the curve stays flat
    for lo, hi in zip(env, env[1:]):
        if lo["bytes"] <= b <= hi["bytes"]:
            t = (math.log(b) - math.log(lo["bytes"])) / (math.log(hi["bytes"]) - math.log(lo["bytes"]))
            return lo["psnr"] + t * (hi["psnr"] - lo["psnr"])
    return float("nan")


def crossings(ours, peer):
    """Where the two upper envelopes (linear in log-bytes) cross, over the sizes both cover.

    `ours` is one curve or a tuple of curves (several resolutions: their best at each size).
    Returns (leader at the smallest common size, [(bytes, dB, leader above that size), ...]);
    leader is "sdv" or "peer". Sizes beyond a curve's last point hold its last value (a longer
    file cannot be worse).
    """
    curves = ours if isinstance(ours, tuple) else (ours,)
    ours = [p for c in curves for p in c]
    best = lambda b: max(interp(c, b) for c in curves)  # noqa: E731
    lo = max(min(p["bytes"] for p in ours), min(p["bytes"] for p in peer))
    hi = max(max(p["bytes"] for p in ours), max(p["bytes"] for p in peer))
    if lo >= hi:
        return None, []
    grid = sorted({p["bytes"] for p in ours + peer if lo <= p["bytes"] <= hi} | {lo, hi})
    fine = []
    for a, b in zip(grid, grid[1:]):  # a few points between: interpolation is in log-bytes
        fine += [math.exp(math.log(a) + k / 8 * (math.log(b) - math.log(a))) for k in range(8)]
    fine.append(grid[-1])
    diff = [(b, best(b) - interp(peer, b)) for b in fine]
    diff = [(b, d) for b, d in diff if math.isfinite(d)]
    if not diff:
        return None, []
    lead = lambda d: "sdv" if d >= 0 else "peer"  # noqa: E731
    first = lead(diff[0][1])
    out = []
    for (b0, d0), (b1, d1) in zip(diff, diff[1:]):
        if lead(d0) != lead(d1):
            t = d0 / (d0 - d1)
            b = math.exp(math.log(b0) + t * (math.log(b1) - math.log(b0)))
            out.append((b, interp(peer, b), lead(d1)))
    return first, out


def describe_crossings(ours, peer, name):
    first, cs = crossings(ours, peer)
    if first is None:
        return "no common sizes"
    who = lambda w: "sdv" if w == "sdv" else name  # noqa: E731
    if not cs:
        return f"{who(first)} ahead at every common size"
    parts = [f"{who(first)} ahead from the smallest common size"]
    top = max(p["bytes"] for p in peer)
    for b, db, w in cs:
        plateau = " (past the peer's largest file: against its plateau)" if b > top else ""
        parts.append(f"{who(w)} ahead above {b / 1000:.1f} KB ({db:.1f} dB){plateau}")
    return "; ".join(parts)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--meshes", default=",".join(MESHES))
    ap.add_argument("--samples", type=int, default=200000)
    ap.add_argument("--out", default=os.path.join(ROOT, "bench", "results", "rd.json"))
    ap.add_argument("--resolution", action="append", default=[], metavar="MESH=N[,N...]",
                    help="sdv resolution(s) for one mesh (default: the table above); with several,"
                         " one file per resolution, reported per resolution and as the envelope;"
                         " the first is the one the baselines use")
    ap.add_argument("--no-baselines", action="store_true",
                    help="skip the plain-order and raw+deflate sdv files")
    ap.add_argument("--no-peers", action="store_true",
                    help="only the sdv curves (needs numpy alone, no pymeshlab, DracoPy, pysz)")
    ap.add_argument("--plot", default=None, help="PNG of bytes against PSNR (default: beside --out)")
    args = ap.parse_args()
    override = {k: [int(x) for x in v.split(",")] for k, v in (a.split("=") for a in args.resolution)}
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.meshes.split(","):
            file, res, sz_res = MESHES[name]
            resolutions = override.get(name, [res])
            res = resolutions[0]
            path = os.path.join(SHARED, file)
            print(f"== {name} ({file}), sdv at --resolution {resolutions}", file=sys.stderr)
            by_res = {}
            for n in resolutions:
                by_res[n] = sdv_series(name, path, n, "arithmetic", tmp, args.samples)
            r = {"resolution": res, "sdv": by_res[res]}
            if len(resolutions) > 1:
                r["sdv_by_resolution"] = {str(n): by_res[n] for n in sorted(by_res)}
                r["sdv_envelope"] = pareto([dict(p, resolution=n) for n, s in by_res.items()
                                            for p in s["points"]])
            if not args.no_baselines:
                r["sdv_plain_order"] = sdv_series(name, path, res, "arithmetic", tmp, args.samples,
                                                  "none")
                r["raw_deflate"] = sdv_series(name, path, res, "raw", tmp, args.samples)
            if not args.no_peers:
                r["draco"] = draco_series(path, tmp, args.samples)
                r["quadric_draco"] = quadric_draco_series(path, tmp, args.samples)
                r["sz3"] = sz3_series(path, sz_res, tmp, args.samples)
            results[name] = r
            report(name, r)
            sys.stdout.flush()
            os.makedirs(os.path.dirname(args.out), exist_ok=True)
            with open(args.out, "w") as fh:  # after every mesh: a long run keeps what it did
                json.dump(results, fh, indent=1)
    print(f"wrote {args.out}", file=sys.stderr)
    png = args.plot or os.path.splitext(args.out)[0] + ".png"
    plot(results, png)
    print(f"wrote {png}", file=sys.stderr)


COLOURS = {"sdv": (200, 30, 30), "sdv_plain_order": (240, 150, 40), "raw_deflate": (120, 120, 120),
           "draco": (30, 90, 200), "quadric_draco": (30, 160, 60), "sz3": (150, 60, 180)}


def plot(results, png):
    """One panel per mesh: PSNR (dB) against bytes (log scale), every series (PIL only)."""
    from PIL import Image, ImageDraw

    W, H, M = 520, 380, 50
    img = Image.new("RGB", (W * len(results), H + 30), "white")
    dr = ImageDraw.Draw(img)
    for k, (name, r) in enumerate(results.items()):
        x0 = k * W
        series = {s: (r[s]["points"] if isinstance(r[s], dict) else r[s])
                  for s in COLOURS if s in r}
        colours = dict(COLOURS)
        for i, (n, sr) in enumerate(r.get("sdv_by_resolution", {}).items()):
            if int(n) != r["resolution"]:
                series[f"sdv {n}"] = sr["points"]
                colours[f"sdv {n}"] = [(250, 120, 150), (170, 60, 20), (255, 90, 210),
                                       (120, 20, 60)][i % 4]
        if "sdv_by_resolution" in r:
            series[f"sdv {r['resolution']}"] = series.pop("sdv")
            colours[f"sdv {r['resolution']}"] = COLOURS["sdv"]
        pts = [p for v in series.values() for p in v if math.isfinite(p["psnr"])]
        if not pts:
            continue
        bmin, bmax = math.log10(500), math.log10(max(p["bytes"] for p in pts) * 1.1)
        dmin = 40.0  # below that every curve is a blob; points under it are left out
        dmax = max(p["psnr"] for p in pts) + 1
        fx = lambda b: x0 + M + (math.log10(max(b, 500)) - bmin) / (bmax - bmin) * (W - 2 * M)  # noqa: E731
        fy = lambda d: H - M + 10 - (d - dmin) / (dmax - dmin) * (H - 2 * M)  # noqa: E731
        dr.rectangle([x0 + M, fy(dmax), x0 + W - M, fy(dmin)], outline="black")
        for e in range(3, 7):
            for m in (1, 2, 5):
                b = m * 10 ** e
                if bmin <= math.log10(b) <= bmax:
                    dr.line([fx(b), fy(dmin), fx(b), fy(dmin) + 4], fill="black")
                    dr.text((fx(b) - 12, fy(dmin) + 6), f"{b / 1000:g}K", fill="black")
        for d in range(int(dmin // 5 * 5 + 5), int(dmax) + 1, 5):
            dr.line([x0 + M - 4, fy(d), x0 + M, fy(d)], fill="black")
            dr.text((x0 + 8, fy(d) - 6), f"{d} dB", fill="black")
        res = ",".join(r.get("sdv_by_resolution", {str(r["resolution"]): 0}))
        dr.text((x0 + M, 8), f"{name} (sdv --resolution {res})", fill="black")
        for j, (s, v) in enumerate(series.items()):
            c = colours[s]
            line = [(fx(p["bytes"]), fy(p["psnr"])) for p in sorted(v, key=lambda p: p["bytes"])
                    if math.isfinite(p["psnr"]) and p["psnr"] >= dmin]
            if len(line) > 1:
                dr.line(line, fill=c, width=2)
            for x, y in line:
                dr.ellipse([x - 2, y - 2, x + 2, y + 2], fill=c)
            dr.text((x0 + M + 8, fy(dmax) + 6 + 12 * j), s, fill=c)
    img.save(png)


def takeover(ours, peer):
    """Size above which the peer stays ahead for good (inf when sdv leads at the largest size)."""
    first, cs = crossings(ours, peer)
    if first is None:
        return float("nan")
    last = cs[-1][2] if cs else first
    if last == "sdv":
        return float("inf")
    return cs[-1][0] if cs else 0.0


def report(name, r):
    ours = r["sdv"]["points"]
    by_res = r.get("sdv_by_resolution", {str(r["resolution"]): r["sdv"]})
    cols = [(f"sdv {n}", s["points"]) for n, s in by_res.items()]
    if "sdv_envelope" in r:
        cols.append(("sdv best of all", r["sdv_envelope"]))
    if "sdv_plain_order" in r:
        cols.append((f"plain order {r['resolution']}", r["sdv_plain_order"]["points"]))
        cols.append((f"raw+deflate {r['resolution']}", r["raw_deflate"]["points"]))
    sizes = ", ".join(f"{n}: {s['size']} B" for n, s in by_res.items())
    print(f"\n### {name} (sdv files by --resolution: {sizes})\n")
    print("| budget | " + " | ".join(f"{c} (dB)" for c, _ in cols) + " |")
    print("|---:|" + "---:|" * len(cols))
    for kb in [2, 4, 8, 10, 12, 16, 20, 32, 50, 64, 100]:
        b = kb * 1000
        print(f"| {kb} KB | " + " | ".join(f"{at_budget(v, b):.2f}" for _, v in cols) + " |")
    if "raw_deflate" in r:
        a, w = r["sdv"]["payload_ends"], r["raw_deflate"]["payload_ends"]
        ratios = [1 - x / y for x, y in zip(a, w) if y > 0]
        print("\n| pass | arithmetic (payload bytes) | raw+deflate | smaller by |")
        print("|---:|---:|---:|---:|")
        for k, (x, y) in enumerate(zip(a, w)):
            print(f"| {k} | {x} | {y} | {100 * (1 - x / y) if y else 0:.1f} % |")
        if ratios:
            print(f"\narithmetic vs raw+deflate at equal pass: {100 * min(ratios):.1f} % to "
                  f"{100 * max(ratios):.1f} % smaller")
    peers = {k: r[k] for k in ("draco", "quadric_draco", "sz3") if k in r}
    if "draco" in r and "quadric_draco" in r:  # what a mesh user would pick at each size
        peers["best_of_draco_and_quadric"] = pareto(r["draco"] + r["quadric_draco"])
    for peer, pts in peers.items():
        print(f"\n{peer}: " + ", ".join(f"{p['bytes'] / 1000:.1f} KB → {p['psnr']:.2f} dB"
                                        for p in pts))
        for n, s in by_res.items():
            print(f"  sdv {n} at the same sizes: " + ", ".join(
                f"{at_budget(s['points'], p['bytes']):.2f}" for p in pts))
        for n, s in by_res.items():
            print(f"  crossing, sdv {n}: {describe_crossings(s['points'], pts, peer)}")
        if len(by_res) > 1:
            score = {n: takeover(by_res[n]["points"], pts) for n in by_res}
            best = max(by_res, key=lambda n: score[n])
            if score[best] == float("inf"):
                print(f"  sdv ahead of {peer} at every size past the last crossing at: "
                      + ", ".join(n for n in by_res if score[n] == float("inf")))
            elif score[best] > 0:
                print(f"  best resolution against {peer} (sdv ahead up to the largest size): {best}")
            else:
                print(f"  best resolution against {peer}: none ({peer} ahead above the smallest "
                      "common size at every resolution)")
            print(f"  crossing, sdv best of all resolutions: "
                  f"{describe_crossings(tuple(v['points'] for v in by_res.values()), pts, peer)}")


if __name__ == "__main__":
    main()
