#!/usr/bin/env python3
"""Speed and memory benchmark of sdv against its peers (issue 6), all in one run.

(a) mesh -> distance volume: `sdv sdf` (its printed distance time) vs OpenVDB's
    FloatGrid.createLevelSetFromPolygons at the same voxel size (narrow band) vs libigl's exact
    signed_distance on the same grid points (a strided subset, extrapolated, when large);
(b) marching cubes on one 512^3 torus distance volume: sdv's extract_mesh vs scikit-image's
    measure.marching_cubes, extraction only (no file reading) on both sides;
(c) sdv lifting forward/inverse at 512^3, decode of a 30 KB prefix to a mesh, full encode;
(d) peak memory (max RSS) per grid sample of encode and decode.

Medians of --runs runs. OpenVDB runs under Debian's /usr/bin/python3 (python3-openvdb is built
against Debian's numpy), the rest in the venv bench/speed.sh makes. Run through bench/speed.sh.
"""

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def run(cmd):
    """Runs cmd; returns (wall s, stdout, stderr). Raises on failure."""
    t = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out, err = p.communicate()
    wall = time.perf_counter() - t
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({p.returncode}):\n{out}\n{err}")
    return wall, out, err


TIME = "/usr/bin/time"


def run_rusage(cmd):
    """Runs cmd with its own rusage (os.wait4): (wall s, cpu s, max RSS bytes, stdout, stderr).

    A forked child's max RSS starts at this Python process's (the kernel keeps the high-water
    mark across exec), so the peak comes from /usr/bin/time, whose own exec starts small."""
    timed = os.path.exists(TIME)
    if timed:
        cmd = [TIME, "-f", "SDV_MAXRSS_KB %M", *cmd]
    r_out, w_out = os.pipe()
    r_err, w_err = os.pipe()
    t = time.perf_counter()
    pid = os.fork()
    if pid == 0:
        os.dup2(w_out, 1)
        os.dup2(w_err, 2)
        os.close(r_out)
        os.close(r_err)
        try:
            os.execvp(cmd[0], cmd)
        finally:
            os._exit(127)
    os.close(w_out)
    os.close(w_err)
    with os.fdopen(r_out) as fo, os.fdopen(r_err) as fe:
        out = fo.read()
        err = fe.read()
    _, status, ru = os.wait4(pid, 0)
    wall = time.perf_counter() - t
    code = os.waitstatus_to_exitcode(status)
    rss = ru.ru_maxrss * 1024
    if timed:
        lines = err.splitlines()
        mark = [l for l in lines if l.startswith("SDV_MAXRSS_KB ")]
        if mark:
            rss = int(mark[-1].split()[1]) * 1024
        err = "\n".join(l for l in lines if not l.startswith("SDV_MAXRSS_KB ")
                        and not l.startswith("Command exited with non-zero status"))
    return wall, ru.ru_utime + ru.ru_stime, rss, out, err, code


def sdv_run(cmd):
    wall, cpu, rss, out, err, code = run_rusage(cmd)
    if code != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({code}):\n{out}\n{err}")
    return wall, cpu, rss, out


def median(v):
    s = sorted(v)
    return s[len(s) // 2] if s else None


def field(pattern, text, cast=float):
    m = re.search(pattern, text, re.M)
    if not m:
        raise RuntimeError(f"no match for {pattern!r} in:\n{text}")
    return cast(m.group(1))


def grid_line(text):
    m = re.search(r"^grid\s+(\d+) x (\d+) x (\d+)(?: samples)?, cell ([0-9.eE+-]+)", text, re.M)
    if not m:
        raise RuntimeError(f"no grid line in:\n{text}")
    return [int(m.group(i)) for i in (1, 2, 3)], float(m.group(4))


def read_nrrd(path, np):
    with open(path, "rb") as f:
        data = f.read()
    end = data.index(b"\n\n") + 2
    head = data[:end].decode()
    sizes = [int(v) for v in re.search(r"sizes: (\d+) (\d+) (\d+)", head).groups()]
    origin = [float(v) for v in re.search(r"space origin: \(([^,]+),([^,]+),([^)]+)\)", head).groups()]
    vol = np.frombuffer(data[end:], dtype="<f4")
    return sizes, origin, vol


PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
             "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4",
             "uint32": "u4", "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}


def read_mesh(path, np, igl):
    """(V float64 n x 3, F int64 m x 3). Binary PLY of triangles read here (libigl's reader
    refuses vertex properties of mixed types); anything else by igl.read_triangle_mesh."""
    if not path.lower().endswith(".ply"):
        V, F = igl.read_triangle_mesh(path)
        return np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64)
    with open(path, "rb") as f:
        data = f.read()
    end = data.index(b"end_header") + len(b"end_header")
    end = data.index(b"\n", end) + 1
    lines = data[:end].decode("ascii", "replace").splitlines()
    fmt = next(l.split()[1] for l in lines if l.startswith("format"))
    if fmt == "ascii":
        raise RuntimeError(f"{path}: ascii PLY is not read by this script")
    bo = ">" if fmt == "binary_big_endian" else "<"
    elements, cur = [], None
    for l in lines:
        w = l.split()
        if w and w[0] == "element":
            cur = [w[1], int(w[2]), []]
            elements.append(cur)
        elif w and w[0] == "property":
            cur[2].append(w[1:])
    off, V, F = end, None, None
    for name, count, props in elements:
        if name == "vertex":
            dt = np.dtype([(p[1], bo + PLY_TYPES[p[0]]) for p in props])
            a = np.frombuffer(data, dtype=dt, count=count, offset=off)
            V = np.stack([a["x"], a["y"], a["z"]], axis=1).astype(np.float64)
        elif name == "face":
            _, ct, it, _ = props[0]
            dt = np.dtype([("n", bo + PLY_TYPES[ct]), ("i", bo + PLY_TYPES[it], (3,))])
            a = np.frombuffer(data, dtype=dt, count=count, offset=off)
            if not np.all(a["n"] == 3):
                raise RuntimeError(f"{path}: only triangle faces are read by this script")
            F = a["i"].astype(np.int64)
        else:
            raise RuntimeError(f"{path}: element {name} is not read by this script")
        off += dt.itemsize * count
    return V, F


def openvdb_worker(args):
    """Runs under /usr/bin/python3: times createLevelSetFromPolygons, prints JSON."""
    import numpy as np
    import pyopenvdb as vdb

    mesh = np.load(args.openvdb_worker)
    points = np.ascontiguousarray(mesh["V"], dtype=np.float32)
    tris = np.ascontiguousarray(mesh["F"], dtype=np.int32)
    times, cpus, active = [], [], 0
    for _ in range(args.runs):
        xf = vdb.createLinearTransform(voxelSize=args.voxel)
        c = time.process_time()
        t = time.perf_counter()
        g = vdb.FloatGrid.createLevelSetFromPolygons(points, triangles=tris, transform=xf, halfWidth=3.0)
        times.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
        active = g.activeVoxelCount()
    print(json.dumps({
        "version": ".".join(str(v) for v in vdb.LIBRARY_VERSION),
        "times_s": times,
        "cpu_s": cpus,
        "active_voxels": int(active),
        "half_width": 3.0,
    }))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--sdv", default=os.path.join(ROOT, "target/release/sdv"))
    ap.add_argument("--stages", default=os.path.join(ROOT, "target/release/examples/speed_stages"))
    ap.add_argument("--mesh", default="/work/shared/data/meshes/horse.ply")
    ap.add_argument("--resolution", type=int, default=208)
    ap.add_argument("--memory-resolutions", default="208,256")
    ap.add_argument("--n", type=int, default=512, help="marching cubes / lifting grid size")
    ap.add_argument("--prefix", type=int, default=30000, help="decoded prefix, bytes")
    ap.add_argument("--igl-points", type=int, default=400000,
                    help="libigl runs on a strided subset of this many grid points (0: all)")
    ap.add_argument("--system-python", default="/usr/bin/python3")
    ap.add_argument("--out", default=os.path.join(ROOT, "bench/results/speed.json"))
    ap.add_argument("--openvdb-worker", help=argparse.SUPPRESS)
    ap.add_argument("--voxel", type=float, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.openvdb_worker:
        return openvdb_worker(args)

    import numpy as np
    import igl
    import skimage
    from skimage import measure
    from importlib.metadata import version

    runs = max(1, args.runs)
    tmp = tempfile.mkdtemp(prefix="sdv-speed-")
    res = {"machine": machine(), "runs": runs, "mesh": os.path.basename(args.mesh),
           "sdv_version": subprocess.run([args.sdv, "--version"], capture_output=True,
                                         text=True).stdout.strip(),
           "peers": {"openvdb": None, "libigl": version("libigl"),
                     "scikit-image": skimage.__version__, "numpy": np.__version__}}

    # (a) distance volume: sdv sdf.
    nrrd = os.path.join(tmp, "horse.nrrd")
    d_time, d_wall, d_cpu, d_rss = [], [], [], []
    for _ in range(runs):
        wall, cpu, rss, out = sdv_run([args.sdv, "sdf", args.mesh, "-r", str(args.resolution),
                                       "-o", nrrd])
        d_time.append(field(r"^distance\s+([0-9.]+) s", out))
        d_wall.append(wall)
        d_cpu.append(cpu)
        d_rss.append(rss)
    dims, h = grid_line(out)
    sign = field(r"^sign\s+(\S+)", out, str)
    samples = dims[0] * dims[1] * dims[2]
    res["distance"] = {"resolution": args.resolution, "dims": dims, "cell": h, "samples": samples,
                       "sign": sign,
                       "sdv_s": median(d_time), "sdv_runs_s": d_time,
                       "sdv_process_wall_s": median(d_wall), "sdv_process_cpu_s": median(d_cpu),
                       "sdv_max_rss_bytes": max(d_rss)}

    # OpenVDB at the same voxel size, under the system Python. Faces turned outward as sdv's
    # repair does (the horse's are inward), so that pseudonormal signs mean the same for all.
    V, F = read_mesh(args.mesh, np, igl)
    if np.einsum("ij,ij->i", V[F[:, 0]], np.cross(V[F[:, 1]], V[F[:, 2]])).sum() < 0:
        F = np.ascontiguousarray(F[:, ::-1])
    mesh_npz = os.path.join(tmp, "mesh.npz")
    np.savez(mesh_npz, V=V, F=F)
    wall, out, _ = run([args.system_python, os.path.abspath(__file__), "--openvdb-worker",
                        mesh_npz, "--voxel", repr(h), "--runs", str(runs)])
    vdb = json.loads(out)
    res["peers"]["openvdb"] = vdb["version"]
    res["distance"]["openvdb_s"] = median(vdb["times_s"])
    res["distance"]["openvdb_cpu_s"] = median(vdb["cpu_s"])
    res["distance"]["openvdb_runs_s"] = vdb["times_s"]
    res["distance"]["openvdb_active_voxels"] = vdb["active_voxels"]
    res["distance"]["openvdb_half_width"] = vdb["half_width"]

    # libigl's exact signed distance (pseudonormal sign) at sdv's grid points.
    _, origin, sdf_vals = read_nrrd(nrrd, np)
    if args.igl_points and args.igl_points < samples:
        stride = -(-samples // args.igl_points)
    else:
        stride = 1
    idx = np.arange(0, samples, stride, dtype=np.int64)
    i = idx % dims[0]
    j = (idx // dims[0]) % dims[1]
    k = idx // (dims[0] * dims[1])
    P = np.stack([origin[0] + h * i, origin[1] + h * j, origin[2] + h * k], axis=1)
    igl_t, S = [], None
    for _ in range(min(runs, 3)):
        t = time.perf_counter()
        S = igl.signed_distance(P, V, F, sign_type=igl.SIGNED_DISTANCE_TYPE_PSEUDONORMAL)[0]
        igl_t.append(time.perf_counter() - t)
    ours = sdf_vals[idx].astype(np.float64)
    diff = np.abs(S - ours) / h
    # Where the signs disagree, the generalised winding number (|w| > 1/2 inside) says who is
    # right; the distance error is taken where they agree.
    bad = np.sign(S) != np.sign(ours)
    inside = np.abs(igl.winding_number(V, F, P[bad])) > 0.5
    sdv_right = int(np.sum(inside == (ours[bad] < 0)))
    diff = diff[~bad] if np.any(~bad) else diff
    res["distance"].update({
        "libigl_points": int(len(idx)), "libigl_stride": int(stride),
        "libigl_subset_s": median(igl_t), "libigl_runs_s": igl_t,
        "libigl_s": median(igl_t) * samples / len(idx),
        "libigl_extrapolated": stride > 1,
        "sdv_vs_libigl_max_cells": float(diff.max()),
        "sdv_vs_libigl_mean_cells": float(diff.mean()),
        "sdv_vs_libigl_sign_disagreements": int(np.sum(bad)),
        "sign_disagreements_sdv_right": sdv_right,
    })
    del P, S, sdf_vals

    # (b) and (c): marching cubes and lifting at n^3 (sdv, in-process), same volume to skimage.
    raw = os.path.join(tmp, "torus.raw")
    wall, cpu, rss, out = sdv_run([args.stages, "--n", str(args.n), "--runs", str(runs), "--raw", raw])
    st = json.loads(out)["volume"]
    n = args.n
    vol = np.fromfile(raw, dtype="<f4").reshape(n, n, n)  # (z, y, x): x fastest
    os.remove(raw)
    sk_t, sk_cpu, sk_tris = [], [], 0
    for _ in range(runs):
        c = time.process_time()
        t = time.perf_counter()
        verts, faces, _, _ = measure.marching_cubes(vol, level=0.0)
        sk_t.append(time.perf_counter() - t)
        sk_cpu.append(time.process_time() - c)
        sk_tris = len(faces)
        del verts, faces
    del vol
    res["marching_cubes"] = {"n": n, "surface": "torus R 0.3 r 0.12 in the unit cube",
                             "sdv_s": st["marching_cubes"]["s"], "sdv_cpu_s": st["marching_cubes"]["cpu_s"],
                             "sdv_runs_s": st["marching_cubes"]["runs_s"],
                             "sdv_triangles": st["triangles"],
                             "skimage_s": median(sk_t), "skimage_cpu_s": median(sk_cpu),
                             "skimage_runs_s": sk_t, "skimage_triangles": sk_tris}
    res["lifting"] = {"n": n, "steps": st["steps"],
                      "forward_s": st["lifting_forward"]["s"], "forward_runs_s": st["lifting_forward"]["runs_s"],
                      "inverse_s": st["lifting_inverse"]["s"], "inverse_runs_s": st["lifting_inverse"]["runs_s"]}

    # (c) full encode, and decode of a prefix and of the whole file; (d) memory.
    mem_res = [int(v) for v in args.memory_resolutions.split(",") if v]
    res["encode"], res["decode"], res["memory"] = {}, {}, []
    for r in sorted(set(mem_res + [args.resolution])):
        timed = r == args.resolution
        reps = runs if timed else 1
        sdv_file = os.path.join(tmp, f"horse{r}.sdv")
        e = {"wall": [], "cpu": [], "rss": [], "distance": [], "wavelet": [], "coder": []}
        for _ in range(reps):
            wall, cpu, rss, out = sdv_run([args.sdv, "encode", args.mesh, "-r", str(r), "-o", sdv_file])
            e["wall"].append(wall)
            e["cpu"].append(cpu)
            e["rss"].append(rss)
            e["distance"].append(field(r"^distance\s+([0-9.]+) s", out))
            e["wavelet"].append(field(r"^wavelet\s+\d+ steps, ([0-9.]+) s", out))
            e["coder"].append(field(r"^coder\s+([0-9.]+) s", out))
        edims, _ = grid_line(out)
        esamples = edims[0] * edims[1] * edims[2]
        size = os.path.getsize(sdv_file)
        stages = [a + b + c for a, b, c in zip(e["distance"], e["wavelet"], e["coder"])]
        enc = {"dims": edims, "samples": esamples, "bytes": size,
               "process_wall_s": median(e["wall"]), "process_cpu_s": median(e["cpu"]),
               "stages_s": median(stages), "distance_s": median(e["distance"]),
               "wavelet_s": median(e["wavelet"]), "coder_s": median(e["coder"]),
               "max_rss_bytes": max(e["rss"]), "runs": reps}
        res["encode"][str(r)] = enc
        res["memory"].append({"what": f"encode r{r}", "samples": esamples, "max_rss_bytes": max(e["rss"]),
                              "bytes_per_sample": max(e["rss"]) / esamples})
        for label, extra in (("prefix", ["--bytes", str(args.prefix)]), ("full", [])):
            d = {"wall": [], "cpu": [], "rss": [], "t": []}
            for _ in range(reps):
                wall, cpu, rss, out = sdv_run([args.sdv, "decode", sdv_file, *extra, "-o",
                                               os.path.join(tmp, "decoded.ply")])
                d["wall"].append(wall)
                d["cpu"].append(cpu)
                d["rss"].append(rss)
                d["t"].append(field(r"^decoded .*, ([0-9.]+) s$", out))
            used = field(r"^decoded\s+(\d+) bytes", out, int)
            tris = field(r"(\d+) triangles", out, int)
            res["decode"][f"{label} r{r}"] = {
                "bytes_used": used, "triangles": tris, "samples": esamples,
                "decode_s": median(d["t"]), "process_wall_s": median(d["wall"]),
                "process_cpu_s": median(d["cpu"]), "max_rss_bytes": max(d["rss"]), "runs": reps}
            res["memory"].append({"what": f"decode {label} r{r}", "samples": esamples,
                                  "max_rss_bytes": max(d["rss"]),
                                  "bytes_per_sample": max(d["rss"]) / esamples})

    # A grid that cannot fit must be refused before any work.
    big = 4000
    wall, cpu, rss, out, err, code = run_rusage([args.sdv, "encode", args.mesh, "-r", str(big),
                                                 "-o", os.path.join(tmp, "big.sdv")])
    res["too_large"] = {"resolution": big, "exit_code": code, "message": err.strip(),
                        "wall_s": wall, "max_rss_bytes": rss}

    import contextlib
    import io
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        report(res, args)
    print(buf.getvalue(), end="")
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    md = os.path.splitext(args.out)[0] + ".md"
    with open(md, "w") as f:
        f.write("# Speed and memory (bench/speed.py)\n\n```\n" + buf.getvalue() + "```\n")
    with open(args.out, "w") as f:
        json.dump(res, f, indent=1)
        f.write("\n")
    print(f"wrote {args.out}")


def machine():
    cpu = platform.processor()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(l.split(":", 1)[1].strip() for l in f if l.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "load_average": os.getloadavg(),
            "python": platform.python_version(), "kernel": platform.release()}


def report(r, args):
    m = r["machine"]
    print(f"machine   {m['cpu']}, {m['cores']} cores, load {m['load_average'][0]:.1f}; "
          f"medians of {r['runs']} runs")
    print(f"versions  {r['sdv_version']}; OpenVDB {r['peers']['openvdb']}, libigl "
          f"{r['peers']['libigl']}, scikit-image {r['peers']['scikit-image']}")
    d = r["distance"]
    nx, ny, nz = d["dims"]
    rows = [
        (f"distance r{d['resolution']} ({nx}x{ny}x{nz}), sdv", d["sdv_s"], None),
        ("  OpenVDB level set (band 3 voxels)", d["openvdb_s"], d["openvdb_s"] / d["sdv_s"]),
        ("  libigl signed_distance" + (" (extrapolated)" if d["libigl_extrapolated"] else ""),
         d["libigl_s"], d["libigl_s"] / d["sdv_s"]),
    ]
    mc = r["marching_cubes"]
    rows += [(f"marching cubes {mc['n']}^3 torus, sdv", mc["sdv_s"], None),
             ("  scikit-image marching_cubes", mc["skimage_s"], mc["skimage_s"] / mc["sdv_s"])]
    lf = r["lifting"]
    rows += [(f"lifting forward {lf['n']}^3", lf["forward_s"], None),
             (f"lifting inverse {lf['n']}^3", lf["inverse_s"], None)]
    e = r["encode"][str(args.resolution)]
    pre = r["decode"][f"prefix r{args.resolution}"]
    full = r["decode"][f"full r{args.resolution}"]
    rows += [(f"decode {pre['bytes_used']} B prefix to mesh, r{args.resolution}", pre["decode_s"], None),
             (f"decode full {full['bytes_used']} B, r{args.resolution}", full["decode_s"], None),
             (f"encode r{args.resolution} (distance+wavelet+coder)", e["stages_s"], None),
             (f"encode r{args.resolution}, whole process", e["process_wall_s"], None)]
    print(f"{'stage':<52} {'median s':>9} {'peer/sdv':>9}")
    for name, t, ratio in rows:
        print(f"{name:<52} {t:>9.3f} {'' if ratio is None else f'{ratio:.2f}x':>9}")
    print(f"  (sdv vs libigl on {d['libigl_points']} points: max {d['sdv_vs_libigl_max_cells']:.3f} "
          f"cells, mean {d['sdv_vs_libigl_mean_cells']:.4f} where the signs agree; "
          f"{d['sdv_vs_libigl_sign_disagreements']} sign disagreements, the winding number sides with "
          f"sdv at {d.get('sign_disagreements_sdv_right', '?')}; triangles sdv {mc['sdv_triangles']}, scikit-image {mc['skimage_triangles']})")
    print(f"{'memory (max RSS)':<36} {'samples':>11} {'MiB':>8} {'B/sample':>9}")
    for m_ in r["memory"]:
        print(f"{m_['what']:<36} {m_['samples']:>11} {m_['max_rss_bytes'] / 2**20:>8.1f} "
              f"{m_['bytes_per_sample']:>9.1f}")
    t = r["too_large"]
    print(f"resolution {t['resolution']}: exit {t['exit_code']} after {t['wall_s']:.2f} s, "
          f"{t['max_rss_bytes'] / 2**20:.0f} MiB: {t['message']}")


if __name__ == "__main__":
    sys.exit(main())
