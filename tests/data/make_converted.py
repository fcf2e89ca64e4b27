#!/usr/bin/env python3
"""Makes the converted test files in this folder from the real ones (standard library only).

  teapot_npm_be.ply     teapot_npm.ply as binary big-endian PLY, with extra vertex properties
                        (float confidence, uchar red green blue) like horse.ply has
  teapot_npm_ascii.ply  teapot_npm.ply as ASCII PLY, face list named vertex_index, plus an extra
                        element with a list property before the faces
  eight_cgal.gltf       eight_cgal.off as glTF 2.0, buffer embedded as a data URI, uint16 indices
  eight_cgal_nodes.glb  eight_cgal.off as GLB: root node translation (1,2,3), child node scale 2
                        holding the mesh (uint32 indices) and a second primitive without indices
                        (the first 10 triangles unrolled)
Run from this folder: python3 make_converted.py
"""
import base64, json, struct


def read_le_ply(path):
    data = open(path, "rb").read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode().split("\n")
    nv = int(next(l for l in header if l.startswith("element vertex")).split()[2])
    nf = int(next(l for l in header if l.startswith("element face")).split()[2])
    pos, off = [], end
    for _ in range(nv):
        pos.append(struct.unpack_from("<3f", data, off))
        off += 12
    faces = []
    for _ in range(nf):
        n = data[off]
        faces.append(struct.unpack_from("<%di" % n, data, off + 1))
        off += 1 + 4 * n
    assert off == len(data)
    return pos, faces


def read_off(path):
    words = [l.split("#")[0].split() for l in open(path)]
    lines = [w for w in words if w]
    assert lines[0] == ["OFF"]
    nv, nf = int(lines[1][0]), int(lines[1][1])
    pos = [tuple(float(x) for x in l[:3]) for l in lines[2 : 2 + nv]]
    faces = [tuple(int(x) for x in l[1 : 1 + int(l[0])]) for l in lines[2 + nv : 2 + nv + nf]]
    assert all(len(f) == 3 for f in faces)
    return pos, faces


def f32(x):
    return struct.unpack("<f", struct.pack("<f", x))[0]


def teapot():
    pos, faces = read_le_ply("teapot_npm.ply")
    head = (
        "ply\nformat binary_big_endian 1.0\ncomment teapot_npm.ply converted to big-endian by make_converted.py\n"
        "element vertex %d\nproperty float x\nproperty float y\nproperty float z\n"
        "property float confidence\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n"
        "element face %d\nproperty list uchar int vertex_indices\nend_header\n" % (len(pos), len(faces))
    )
    out = bytearray(head.encode())
    for i, p in enumerate(pos):
        out += struct.pack(">4f3B", *p, 1.0, i % 256, 7, 200)
    for f in faces:
        out += struct.pack(">B%di" % len(f), len(f), *f)
    open("teapot_npm_be.ply", "wb").write(out)

    lines = [
        "ply", "format ascii 1.0", "comment teapot_npm.ply converted to ASCII by make_converted.py",
        "element vertex %d" % len(pos), "property float x", "property float y", "property float z",
        "element group 2", "property list uchar int members", "property int id",
        "element face %d" % len(faces), "property list uchar int vertex_index", "end_header",
    ]
    lines += ["%r %r %r" % p for p in pos]
    lines += ["3 0 1 2 10", "0 11"]
    lines += ["%d %s" % (len(f), " ".join(map(str, f))) for f in faces]
    open("teapot_npm_ascii.ply", "w").write("\n".join(lines) + "\n")


def pad4(b, fill=b"\0"):
    return b + fill * (-len(b) % 4)


def eight():
    pos, faces = read_off("eight_cgal.off")
    pos = [tuple(f32(c) for c in p) for p in pos]
    lo = [min(p[a] for p in pos) for a in range(3)]
    hi = [max(p[a] for p in pos) for a in range(3)]
    vbytes = b"".join(struct.pack("<3f", *p) for p in pos)
    flat = [i for f in faces for i in f]

    # .gltf: uint16 indices, one node, no transform, data URI.
    ibytes = pad4(struct.pack("<%dH" % len(flat), *flat))
    buf = vbytes + ibytes
    doc = {
        "asset": {"version": "2.0", "generator": "libsdv tests/data/make_converted.py"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": "eight"}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1, "mode": 4}]}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": len(pos), "type": "VEC3", "min": lo, "max": hi},
            {"bufferView": 1, "componentType": 5123, "count": len(flat), "type": "SCALAR"},
        ],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": len(vbytes), "target": 34962},
            {"buffer": 0, "byteOffset": len(vbytes), "byteLength": 2 * len(flat), "target": 34963},
        ],
        "buffers": [{"byteLength": len(buf),
                     "uri": "data:application/octet-stream;base64," + base64.b64encode(buf).decode()}],
    }
    open("eight_cgal.gltf", "w").write(json.dumps(doc, indent=1) + "\n")

    # .glb: node hierarchy, uint32 indices, plus a non-indexed primitive.
    ibytes = struct.pack("<%dI" % len(flat), *flat)
    soup = [pos[i] for f in faces[:10] for i in f]
    sbytes = b"".join(struct.pack("<3f", *p) for p in soup)
    buf = vbytes + ibytes + sbytes
    doc = {
        "asset": {"version": "2.0", "generator": "libsdv tests/data/make_converted.py"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"translation": [1.0, 2.0, 3.0], "children": [1]}, {"scale": [2.0, 2.0, 2.0], "mesh": 0}],
        "meshes": [{"primitives": [
            {"attributes": {"POSITION": 0}, "indices": 1},
            {"attributes": {"POSITION": 2}, "mode": 4},
        ]}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": len(pos), "type": "VEC3", "min": lo, "max": hi},
            {"bufferView": 1, "componentType": 5125, "count": len(flat), "type": "SCALAR"},
            {"bufferView": 2, "componentType": 5126, "count": len(soup), "type": "VEC3",
             "min": [min(p[a] for p in soup) for a in range(3)],
             "max": [max(p[a] for p in soup) for a in range(3)]},
        ],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": len(vbytes)},
            {"buffer": 0, "byteOffset": len(vbytes), "byteLength": len(ibytes)},
            {"buffer": 0, "byteOffset": len(vbytes) + len(ibytes), "byteLength": len(sbytes)},
        ],
        "buffers": [{"byteLength": len(buf)}],
    }
    js = pad4(json.dumps(doc).encode(), b" ")
    bin_ = pad4(buf)
    total = 12 + 8 + len(js) + 8 + len(bin_)
    glb = struct.pack("<4sII", b"glTF", 2, total)
    glb += struct.pack("<I4s", len(js), b"JSON") + js
    glb += struct.pack("<I4s", len(bin_), b"BIN\0") + bin_
    open("eight_cgal_nodes.glb", "wb").write(glb)


if __name__ == "__main__":
    teapot()
    eight()
