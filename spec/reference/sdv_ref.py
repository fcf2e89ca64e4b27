#!/usr/bin/env python3
"""Reference decoder for .sdv version 1, written from spec/SDV.md alone (Python 3 + numpy).

Slow and small on purpose: its job is to show that the specification is complete.

    sdv_ref.py FILE                  decode every pass boundary, print the hashes
    sdv_ref.py FILE --prefix N       decode the first N payload bytes
    sdv_ref.py --manifest DIR        check every vector of DIR/manifest.json

The hash (spec section 14) is the SHA-256 of the decoded integer volume: the quantised
distance samples after the inverse transform (before multiplying by quant_step), as
little-endian int32, x fastest.
"""

import hashlib
import json
import math
import os
import struct
import sys
import zlib

import numpy as np

SIGNATURE = bytes([0x8D, 0x53, 0x44, 0x56, 0x0D, 0x0A, 0x1A, 0x0A])
MAX_CHUNK = 1 << 24


class SdvError(Exception):
    """A decoding error of class Invalid, NotSupported or TooLarge (spec section 11)."""

    def __init__(self, cls, msg):
        super().__init__(f"{cls}: {msg}")
        self.cls = cls


def invalid(msg):
    return SdvError("Invalid", msg)


# ---------------------------------------------------------------- section 12: layout


def layout(dims, steps):
    """Regions (axis, start, size) of subbands 0..S-1 then the low-pass block; and e_j."""
    e = list(dims)
    regions, extents = [], []
    for j in range(steps):
        a = j % 3
        if e[a] < 2:
            raise invalid(f"HEAD: {steps} steps are too many for dims {dims} (step {j})")
        extents.append(tuple(e))
        start, size = [0, 0, 0], list(e)
        start[a] = (e[a] + 1) // 2
        size[a] = e[a] // 2
        regions.append((a, tuple(start), tuple(size)))
        e[a] = (e[a] + 1) // 2
    regions.append((255, (0, 0, 0), tuple(e)))
    return regions, extents


# ---------------------------------------------------------------- sections 3-10: container


def parse(buf):
    """Parses and checks a file (or a prefix reaching the payload). Returns a dict."""
    buf = bytes(buf)
    if buf[:8] != SIGNATURE[: min(8, len(buf))] or len(buf) < 8:
        if len(buf) < 8 and buf == SIGNATURE[: len(buf)]:
            raise invalid("file is shorter than its header (ends inside the signature)")
        raise invalid("bad signature")
    pos = 8
    head = None
    band = None
    passes = None
    meta = None
    seen = []  # critical tags in order
    out = {}
    while True:
        if pos + 8 > len(buf):
            raise invalid(f"file is shorter than its header (ends at {len(buf)}, chunk at {pos})")
        (length,) = struct.unpack_from("<I", buf, pos)
        tag = buf[pos + 4 : pos + 8]
        if not all(0x41 <= b <= 0x5A or 0x61 <= b <= 0x7A for b in tag):
            raise invalid(f"chunk at {pos}: bad tag bytes {tag!r}")
        name = tag.decode("ascii")
        critical = tag[0] <= 0x5A
        dstart = pos + 8
        if pos == 8 and name != "HEAD":
            raise invalid(f"chunk {name} at 8: the first chunk must be HEAD")
        if critical and name not in ("HEAD", "BAND", "PASS", "DATA"):
            raise SdvError("NotSupported", f"unknown critical chunk {name} at {pos}")
        # order (4.3)
        if name == "HEAD":
            if seen or head is not None or pos != 8:
                raise invalid(f"HEAD at {pos} is not the first chunk or is duplicated")
        else:
            if head is None:
                raise invalid(f"chunk {name} at {pos} before HEAD")
            if name == "BAND" and seen != ["HEAD"]:
                raise invalid(f"BAND at {pos} out of order or duplicated")
            if name == "PASS" and seen != ["HEAD", "BAND"]:
                raise invalid(f"PASS at {pos} out of order or duplicated")
            if name == "DATA" and seen != ["HEAD", "BAND", "PASS"]:
                raise invalid(f"DATA at {pos} out of order")
        # lengths (4.1, 5-7), checked before reading the data
        # section 11.1: a duplicated meta is judged with the order, before its length
        if name == "meta" and meta is not None:
            raise invalid("meta: duplicated")
        if name == "HEAD":
            # only bytes inside the chunk's data are HEAD fields (11.1, step 5)
            if length >= 1 and dstart < len(buf) and buf[dstart] != 1:
                raise SdvError("NotSupported", f"HEAD: version_major {buf[dstart]}")
            if length < 64 or length > 4096:
                raise invalid(f"HEAD: length {length}")
            if length >= 2 and dstart + 1 < len(buf) and buf[dstart + 1] <= KNOWN_MINOR \
                    and length != 64:
                raise invalid(f"HEAD: length {length} in a 1.{buf[dstart + 1]} file")
        elif name == "BAND":
            want = head["steps"] + 1
            if length != want:
                raise invalid(f"BAND: length {length}, expected {want}")
        elif name == "PASS":
            if length % 4 != 0 or length > 8 * (head["top_plane"] + 1):
                raise invalid(f"PASS: length {length}")
        elif name != "DATA":
            if length > MAX_CHUNK:
                raise invalid(f"chunk {name} at {pos}: length {length} over 2^24")
        if name == "DATA":
            have = max(0, min(length, len(buf) - dstart))
            payload = buf[dstart : dstart + have]
            crc_end = dstart + length + 4
            truncated = len(buf) < crc_end
            for p in passes:
                if p[2] > length:
                    raise invalid(f"PASS: end {p[2]} beyond DATA length {length}")
            if not truncated:
                (crc,) = struct.unpack_from("<I", buf, dstart + length)
                if crc != zlib.crc32(tag + payload):
                    raise invalid("DATA: CRC mismatch")
                if len(buf) > crc_end:
                    raise invalid(f"{len(buf) - crc_end} bytes after DATA")
            out.update(
                head=head,
                band=band,
                passes=passes,
                meta=meta,
                payload=payload,
                total=length,
                truncated=truncated,
                payload_offset=dstart,
            )
            return out
        if dstart + length + 4 > len(buf):
            raise invalid(f"file is shorter than its header (ends inside chunk {name} at {pos})")
        data = buf[dstart : dstart + length]
        (crc,) = struct.unpack_from("<I", buf, dstart + length)
        if crc != zlib.crc32(tag + data):
            raise invalid(f"chunk {name} at {pos}: CRC mismatch")
        if name == "HEAD":
            head = parse_head(data)
            seen.append(name)
        elif name == "BAND":
            band = parse_band(data, head)
            seen.append(name)
        elif name == "PASS":
            passes = parse_pass(data, head)
            seen.append(name)
        elif name == "meta":
            try:
                meta = data.decode("utf-8")
            except UnicodeDecodeError:
                raise invalid("meta: not UTF-8") from None
        pos = dstart + length + 4


KNOWN_MINOR = 1  # section 10: this decoder knows versions 1.0 and 1.1


def parse_head(d):
    major, minor, flags = struct.unpack_from("<BBH", d, 0)
    if major != 1:
        raise SdvError("NotSupported", f"HEAD: version_major {major}")
    if len(d) != 64 and minor <= KNOWN_MINOR:
        raise invalid(f"HEAD: length {len(d)} in a 1.{minor} file")
    dims = struct.unpack_from("<3I", d, 4)
    origin = struct.unpack_from("<3d", d, 16)
    cell, quant = struct.unpack_from("<2d", d, 40)
    steps, entropy, top, sign, thr = struct.unpack_from("<5B", d, 56)
    # Section 5: byte 61 is reserved in 1.0 and the up axis from 1.1 on; 62-63 are reserved.
    up = d[61]
    reserved = d[61:64] if minor == 0 else d[62:64]
    # section 11.1, step 8: reserved bytes and up, then the fields in the order of the table
    if minor <= KNOWN_MINOR and any(reserved):
        raise invalid(f"HEAD: reserved bytes not zero in a 1.{minor} file")
    if minor == 0:
        up = 0
    elif up > 6:
        if minor <= KNOWN_MINOR:
            raise invalid(f"HEAD: up axis {up} is not defined")
        up = 0  # a value a newer minor may define: not recorded
    if flags & 0xFF:
        raise SdvError("NotSupported", f"HEAD: critical flags {flags & 0xFF:#x}")
    if min(dims) < 1:
        raise invalid(f"HEAD: dims {dims}")
    if dims[0] * dims[1] * dims[2] > 1 << 31:
        raise SdvError("TooLarge", f"HEAD: dims {dims} over 2^31 samples")
    if not all(np.isfinite(origin)):
        raise invalid("HEAD: origin not finite")
    if not (np.isfinite(cell) and cell > 0):
        raise invalid(f"HEAD: cell {cell}")
    if not (np.isfinite(quant) and quant > 0):
        raise invalid(f"HEAD: quant_step {quant}")
    if entropy not in (0, 1):
        raise SdvError("NotSupported", f"HEAD: entropy {entropy}")
    if top > 31:
        raise invalid(f"HEAD: top_plane {top}")
    regions, extents = layout(dims, steps)
    return dict(
        minor=minor, up=up, dims=dims, origin=origin, cell=cell, quant=quant, steps=steps,
        entropy=entropy, top_plane=top, sign_method=sign, threshold_mode=thr,
        regions=regions, extents=extents,
    )


def parse_band(d, head):
    """Section 6: one weight per subband, then the low-pass block (the regions are the
    layout's, section 12)."""
    weights = list(d)
    for j, w in enumerate(weights):
        if w > 31:
            raise invalid(f"BAND: entry {j} weight {w}")
    return weights


def parse_pass(d, head):
    """Section 7: entry i is the end of pass i (plane t - i // 2, kind i % 2)."""
    t = head["top_plane"]
    out = []
    prev = 0
    for i in range(len(d) // 4):
        (end,) = struct.unpack_from("<I", d, 4 * i)
        if end < prev:
            raise invalid(f"PASS: entry {i} end decreases")
        prev = end
        out.append((t - i // 2, i % 2, end))
    return out


# ---------------------------------------------------------------- section 13: payload


class Undetermined(Exception):
    pass


class RangeDecoder:
    """Section 13.9."""

    def __init__(self, payload, ends):
        self.buf = payload
        self.ends = ends  # the listed passes' ends (PASS)
        self.seg = 0
        self.pos = 0
        self.started = False
        self.p = [16384] * 4284
        self.t = [0] * 4284

    def end(self):
        """E: the current segment's end, infinite past the listed passes."""
        return self.ends[self.seg] if self.seg < len(self.ends) else float("inf")

    def next(self):
        e = self.end()
        if self.pos < e and self.pos < len(self.buf):
            b = self.buf[self.pos]
        else:
            b = 0
            if len(self.buf) < e:
                self.missing = min(self.missing + 1, 4)
        self.pos += 1
        return b

    def begin_pass(self, k):
        """Pass k starts: after a listed pass k - 1, at its end."""
        self.started = False
        self.seg = k
        if 0 < k <= len(self.ends):
            self.pos = self.ends[k - 1]

    def decode(self, ctx):
        if not self.started:
            self.started = True
            self.range = 0xFFFFFFFF
            self.missing = 0
            self.code = 0
            for _ in range(4):
                self.code = (self.code << 8) | self.next()
        p = self.p[ctx]
        bound = (self.range >> 15) * p
        u = 256**self.missing - 1
        if self.code + u < bound:
            b = 0
            self.range = bound
        elif self.code >= bound:
            b = 1
            self.code -= bound
            self.range -= bound
        else:
            raise Undetermined()
        t = self.t[ctx]
        s = min(1 + (t + 1).bit_length() - 1, 7)
        if b == 0:
            p += (32768 - p) >> s
        else:
            p -= p >> s
        self.p[ctx] = p
        self.t[ctx] = min(t + 1, 255)
        while self.range < 1 << 24:
            self.range <<= 8
            self.code = ((self.code << 8) | self.next()) & 0xFFFFFFFF
        return b


class RawDecoder:
    """Section 13.10: deflated raw bits."""

    def __init__(self, payload):
        # Inflate byte by byte, so that a corrupt stream still yields the bits inflated
        # before the byte where the error is found: the least section 13.10 asks (those
        # decisions are determined; the rest are not).
        z = zlib.decompressobj(-15)
        out = bytearray()
        for i in range(len(payload)):
            try:
                out += z.decompress(payload[i : i + 1])
            except zlib.error:
                break
            if z.eof:
                break
        self.bits = bytes(out)
        self.bit = 0

    def begin_pass(self, k):
        self.bit = (self.bit + 7) // 8 * 8

    def decode(self, ctx):
        byte = self.bit >> 3
        if byte >= len(self.bits):
            raise Undetermined()
        b = (self.bits[byte] >> (7 - (self.bit & 7))) & 1
        self.bit += 1
        return b


Q6 = (0, 1, 2, 3, 3, 4, 4, 5, 5, 5, 5, 5, 5)


class Payload:
    """The coefficient hierarchy of sections 12.3 and 13.2-13.8."""

    def __init__(self, head, weights):
        dims = head["dims"]
        nx, ny, nz = dims
        self.n = n = nx * ny * nz
        regions = head["regions"]
        S = head["steps"]
        self.S = S
        L = S  # band index of the low-pass block
        self.band = [0] * n
        self.w = [0] * n
        self.parent = [-1] * n
        self.children = [()] * n
        self.nbrs = [()] * n
        self.local = [None] * n
        lin = lambda x, y, z: x + nx * (y + ny * z)  # noqa: E731
        self.region_index = []
        for b, (_, st, sz) in enumerate(regions):
            idx = []
            for z in range(sz[2]):
                for y in range(sz[1]):
                    for x in range(sz[0]):
                        i = lin(st[0] + x, st[1] + y, st[2] + z)
                        idx.append(i)
                        self.band[i] = b
                        self.w[i] = weights[b]
                        self.local[i] = (x, y, z)
                        nb = []
                        p = (x, y, z)
                        for a in range(3):
                            for dlt in (-1, 1):
                                q = list(p)
                                q[a] += dlt
                                if 0 <= q[a] < sz[a]:
                                    nb.append(lin(st[0] + q[0], st[1] + q[1], st[2] + q[2]))
                        self.nbrs[i] = tuple(nb)
            self.region_index.append(idx)
        for j in range(3, S):
            _, st, m = regions[j]
            _, cst, k = regions[j - 3]
            for i in self.region_index[j]:
                p = self.local[i]
                rng = []
                for b in range(3):
                    end = k[b] if p[b] == m[b] - 1 else min(2 * p[b] + 2, k[b])
                    rng.append(range(2 * p[b], end))
                ch = []
                for z in rng[2]:
                    for y in rng[1]:
                        for x in rng[0]:
                            c = lin(cst[0] + x, cst[1] + y, cst[2] + z)
                            ch.append(c)
                            self.parent[c] = i
                self.children[i] = tuple(ch)
        self.L = L
        # distance prediction (13.6a): the 8 samples of V around each subband coefficient's
        # centre (V = the block after 3*lv steps; lv = 1 when S >= 3, else 0) and the squared
        # support radius per subband
        lv = 1 if S >= 3 else 0
        self.pred_level = lv
        ev = head["extents"][3] if S > 3 else regions[-1][2] if S == 3 else head["dims"]
        self.rad2 = []
        sub_i, taps = [], []
        for j in range(S):
            a = j % 3
            nb = [sum(1 for k in range(j) if k % 3 == b) for b in range(3)]
            hw = [(3 << nb[b]) - 1 if b == a else (1 << nb[b]) - 1 for b in range(3)]
            self.rad2.append(sum(h * h for h in hw))
            for i in self.region_index[j]:
                p = self.local[i]
                c = [((2 * p[b] + 1) if b == a else p[b]) << nb[b] for b in range(3)]
                ax = [(c[b] >> lv, min((c[b] + lv) >> lv, ev[b] - 1)) for b in range(3)]
                sub_i.append(i)
                taps.append([x + ev[0] * (y + ev[1] * z)
                             for z in ax[2] for y in ax[1] for x in ax[0]])
        self.pred_index = np.array(sub_i, dtype=np.int64)
        self.pred_taps = np.array(taps, dtype=np.int64).reshape(-1, 8)
        self.far = [0] * n
        # state (13.3)
        self.sig = [0] * n
        self.neg = [0] * n
        self.low = [0] * n
        self.M = [0] * n
        self.kids = [0] * n
        self.ksign = [0] * n
        self.splitA = [0] * n
        self.splitB = [0] * n
        lip = list(self.region_index[L])
        lis = []
        for j in range(S - 1, max(S - 4, -1), -1):
            lip += self.region_index[j]
            if j >= 3:
                lis += [(i, 0) for i in self.region_index[j]]
        self.lip, self.lis, self.lsp = lip, lis, []

    # -- context quantities (13.6)
    def age(self, k, n):
        return 0 if self.sig[k] == 0 else min(self.sig[k] - n, 3)

    def cl3(self, i):
        b = self.band[i]
        return 0 if b == self.L else (1 if b < 3 else 2)

    def qsum(self, i, n):
        q = 0
        for k in self.nbrs[i]:
            s = self.sig[k]
            if s:
                q += 2 if s > n + 1 else 1
        return Q6[q]

    def count_sig(self, i):
        return sum(1 for k in self.nbrs[i] if self.sig[k])

    def ctx_lip(self, i, n):
        b = self.band[i]
        par = self.parent[i]
        if b == self.L:
            cls = 0
        elif par < 0:
            cls = 1
        elif b < 3:
            cls = 2
        else:
            cls = 3
        pa = self.age(par, n) if par >= 0 else 0
        return (((cls * 4 + pa) * 3 + min(self.kids[i], 2)) * 6 + self.qsum(i, n)) * 4 + self.far[i]

    def ctx_sign(self, i):
        cp = sum(1 for k in self.nbrs[i] if self.sig[k] and not self.neg[k])
        cm = sum(1 for k in self.nbrs[i] if self.sig[k] and self.neg[k])
        par = self.parent[i]
        if par < 0 or self.sig[par] == 0:
            y = 0
        else:
            y = 2 if self.neg[par] else 1
        ks = self.ksign[i]
        z = 0 if ks == 0 else (1 if ks > 0 else 2)
        return 3960 + ((self.cl3(i) * 3 + y) * 9 + 3 * min(cp, 2) + min(cm, 2)) * 3 + z

    def ctx_set(self, i, typ, n):
        b = self.band[i]
        if typ == 0:
            u = 1 if b >= 6 else 0
            par = self.parent[i]
            v = 1 if par >= 0 and self.sig[par] else 0
            na = sum(self.splitA[k] for k in self.nbrs[i])
            c = self.count_sig(i)
            return 1920 + ((((u * 3 + min(self.age(i, n), 2)) * 4 + min(c, 3)) * 2 + v) * 5
                           + min(na, 4)) * 4 + self.far[i]
        u = 1 if b >= 9 else 0
        kd = self.kids[i]
        x = 0 if kd == 0 else (1 if kd <= 2 else 2)
        nb = sum(self.splitB[k] for k in self.nbrs[i])
        c = self.count_sig(i)
        return 2880 + ((((u * 3 + min(self.age(i, n), 2)) * 3 + min(c, 2)) * 3 + x) * 5
                       + min(nb, 4)) * 4 + self.far[i]

    def ctx_refine(self, i, n):
        cut = self.M[i] + (1 << n)
        a = b = 0
        for k in self.nbrs[i]:
            if self.sig[k]:
                if self.M[k] >= cut:
                    a += 1
                else:
                    b += 1
        r = min(self.sig[i] - n - 1, 3) - 1
        return 4203 + ((self.cl3(i) * 3 + r) * 3 + min(a, 2)) * 3 + min(b, 2)

    def mark(self, i, n, s):
        self.sig[i] = n + 1
        self.neg[i] = s
        self.low[i] = n
        self.M[i] = 1 << n
        par = self.parent[i]
        if par >= 0:
            self.kids[par] += 1
            self.ksign[par] += -1 if s else 1

    def predict(self, head, scale):
        """Section 13.6a: the prediction class P of every coefficient before a sorting pass."""
        if scale == 0:
            return
        v = inverse(self.coefficients(head["dims"]), head, level=self.pred_level, wrap=True)
        a = np.abs(v[self.pred_taps].sum(axis=1))  # 8 V(centre)
        r = np.array(self.rad2, dtype=object)[np.array(self.band)[self.pred_index]] * (64 * scale * scale)
        a2 = a.astype(object) ** 2
        far = np.zeros(self.n, dtype=np.int64)
        far[self.pred_index] = [0 if 4 * x <= y else 1 if x <= y else 2 if x <= 4 * y else 3
                                for x, y in zip(a2, r)]
        self.far = far.tolist()

    # -- passes (13.4)
    def sorting(self, dec, n):
        old = len(self.lsp)
        self.old = old
        newlip = []
        lip = self.lip
        try:
            for idx, i in enumerate(lip):
                if n >= self.w[i]:
                    s = dec.decode(self.ctx_lip(i, n))
                    if s:
                        sg = dec.decode(self.ctx_sign(i))
                        self.mark(i, n, sg)
                        self.lsp.append(i)
                        continue
                newlip.append(i)
        except Undetermined:
            raise
        self.lip = newlip
        lis = self.lis
        lis2 = []
        r = 0
        while r < len(lis):
            i, typ = lis[r]
            r += 1
            t = dec.decode(self.ctx_set(i, typ, n))
            if t == 0:
                lis2.append((i, typ))
            elif typ == 0:
                self.splitA[i] = 1
                found = 0
                ch = self.children[i]
                last = len(ch) - 1
                for ci, c in enumerate(ch):
                    if n >= self.w[c]:
                        f = 1 if self.band[c] >= 3 else 0
                        g = 3 if (found == 0 and ci == last) else min(found, 2)
                        ctx = 1152 + (((f * 4 + self.age(i, n)) * 4 + g) * 6
                                      + self.qsum(c, n)) * 4 + self.far[c]
                        s = dec.decode(ctx)
                        if s:
                            sg = dec.decode(self.ctx_sign(c))
                            self.mark(c, n, sg)
                            self.lsp.append(c)
                            found += 1
                            continue
                    self.lip.append(c)
                if self.band[i] >= 6:
                    lis.append((i, 1))
            else:
                self.splitB[i] = 1
                for c in self.children[i]:
                    lis.append((c, 0))
        self.lis = lis2

    def refinement(self, dec, n):
        for i in self.lsp[: self.old]:
            if n >= self.w[i]:
                r = dec.decode(self.ctx_refine(i, n))
                self.M[i] |= r << n
                self.low[i] = n

    def coefficients(self, dims):
        c = np.zeros(self.n, dtype=np.int64)
        for i in range(self.n):
            if self.sig[i]:
                k, w = self.low[i], self.w[i]
                v = self.M[i] >> w
                if k > w:
                    v += 1 << (k - w - 1)
                v = -v if self.neg[i] else v
                c[i] = max(-(1 << 31), min((1 << 31) - 1, v))
        return c


# ---------------------------------------------------------------- section 13.1: inverse lifting


def wrap32(x):
    """x modulo 2^32 as a signed 32-bit value."""
    return ((x + (1 << 31)) & 0xFFFFFFFF) - (1 << 31)


def inverse_line(c, wrap=False):
    """Inverse of the LeGall 5/3 lifting along the last axis of c (length n >= 2); with wrap,
    each output wraps to 32 bits (section 13.7)."""
    n = c.shape[-1]
    h = (n + 1) // 2
    s = c[..., :h]
    d = c[..., h:]
    nd = n // 2
    # s[i] = x[2i] + floor((d[i-1] + d[i] + 2) / 4), d[-1] = d[0], d[nd] = d[nd-1] if n odd
    dm1 = np.concatenate([d[..., :1], d[..., :-1]], axis=-1)  # d[i-1] for i < nd
    if n % 2:
        dext = np.concatenate([d, d[..., -1:]], axis=-1)  # d[i] for i < h
        dm1 = np.concatenate([dm1, d[..., -1:]], axis=-1)
    else:
        dext = d
    even = s - np.floor_divide(dm1 + dext + 2, 4)
    if wrap:
        even = wrap32(even)
    # d[i] = x[2i+1] - floor((x[2i] + x[2i+2]) / 2), x[n] = x[n-2]
    nxt = np.concatenate([even[..., 1:], even[..., -1:]], axis=-1)[..., :nd] if n % 2 == 0 else even[..., 1:]
    odd = d + np.floor_divide(even[..., :nd] + nxt, 2)
    if wrap:
        odd = wrap32(odd)
    x = np.empty_like(c)
    x[..., 0::2] = even
    x[..., 1::2] = odd
    return x


def inverse(coeffs, head, level=0, wrap=False):
    """Undoes the steps S-1 .. 3*level of section 12 on the coefficient volume (x fastest);
    for level > 0 returns the block e_{3*level} (section 12.2), x fastest."""
    nx, ny, nz = head["dims"]
    v = coeffs.reshape(nz, ny, nx).copy()  # v[z, y, x]
    stop = 3 * level
    for j in range(head["steps"] - 1, stop - 1, -1):
        a = j % 3
        e = head["extents"][j]
        blk = v[: e[2], : e[1], : e[0]]
        ax = 2 - a  # numpy axis of spec axis a
        moved = np.moveaxis(blk, ax, -1)
        v[: e[2], : e[1], : e[0]] = np.moveaxis(inverse_line(moved, wrap), -1, ax)
    if level:
        e = head["extents"][stop] if stop < head["steps"] else head["regions"][-1][2]
        v = v[: e[2], : e[1], : e[0]]
    return v.reshape(-1)


def volume_hash(vol):
    return hashlib.sha256(vol.astype("<i4").tobytes()).hexdigest()


# ---------------------------------------------------------------- decoding


def steps_per_cell(cell, quant):
    """Section 13.7: round(cell / quant_step), half away from zero, clamped to [0, 2^16]."""
    x = cell / quant
    if not math.isfinite(x) or x <= 0:
        return 0
    f = math.floor(x)
    r = f + (1 if x - f >= 0.5 else 0)
    return min(r, 1 << 16)


def decode(buf, max_passes=None, prefix=None, every_pass=False):
    """Decodes a file (section 13.11, to the first undetermined decision).

    With every_pass, returns the hashes after 0, 1, .. P passes (P the passes PASS lists;
    when the payload runs out inside pass k, the entries from k on are all the state at the
    first undetermined decision). Else one hash: every decision that the first `prefix`
    payload bytes (all present bytes when None) determine, in the whole sequence of section
    7 (also past the passes PASS lists), at most `max_passes` passes."""
    f = parse(buf)
    head, weights, passes = f["head"], f["band"], f["passes"]
    payload = f["payload"] if prefix is None else f["payload"][:prefix]
    ends = [end for _, _, end in passes]
    coder = RangeDecoder(payload, ends) if head["entropy"] == 0 else RawDecoder(payload)
    st = Payload(head, weights)
    scale = steps_per_cell(head["cell"], head["quant"])
    t = head["top_plane"]
    if every_pass:
        count = len(passes)
    else:
        count = 2 * (t + 1) if max_passes is None else min(max_passes, 2 * (t + 1))
    hashes = []

    def snapshot():
        hashes.append(volume_hash(inverse(st.coefficients(head["dims"]), head)))

    if every_pass:
        snapshot()
    done = 0
    try:
        for k in range(count):
            plane, kind = t - k // 2, k % 2
            coder.begin_pass(k)
            if kind == 0:
                st.sorting(coder, plane)
            else:
                if head["entropy"] == 0 and plane > 0:
                    st.predict(head, scale)  # V for the next plane's sorting pass
                st.refinement(coder, plane)
            done += 1
            if every_pass:
                snapshot()
    except Undetermined:
        if every_pass:
            snapshot()
            hashes += hashes[-1:] * (count + 1 - len(hashes))
    if not every_pass:
        snapshot()
    coeffs = st.coefficients(head["dims"])
    levels = [volume_hash(inverse(coeffs, head, l)) for l in range(1, head["steps"] // 3 + 1)]
    info = dict(version=f"1.{head['minor']}", up=head["up"],
                passes=len(passes), decoded=done, truncated=f["truncated"],
                have=len(f["payload"]), total=f["total"], payload_offset=f["payload_offset"],
                levels=levels)
    return info, hashes


def check_manifest(d):
    with open(os.path.join(d, "manifest.json")) as fh:
        man = json.load(fh)
    bad = 0
    for v in man["vectors"]:
        with open(os.path.join(d, v["file"]), "rb") as fh:
            buf = fh.read()
        try:
            if v["expect"] != "ok":
                try:
                    parse(buf)
                    info, hs = decode(buf)
                    print(f"FAIL {v['file']}: accepted, expected {v['expect']}")
                    bad += 1
                except SdvError as e:
                    if e.cls != v["expect"]:
                        print(f"FAIL {v['file']}: {e}, expected {v['expect']}")
                        bad += 1
                continue
            if "all_hash" in v:
                _, h = decode(buf)
                if h[0] != v["all_hash"]:
                    print(f"FAIL {v['file']}: maximal decoding differs")
                    bad += 1
                continue
            info, hs = decode(buf, every_pass=True)
            if "up" in v and (info["up"], info["version"]) != (v["up"], v["version"]):
                print(f"FAIL {v['file']}: version {info['version']} up {info['up']}, "
                      f"expected {v['version']} up {v['up']}")
                bad += 1
            if hs != v["pass_hashes"]:
                first = next((k for k, (a, b) in enumerate(zip(hs, v["pass_hashes"])) if a != b), None)
                print(f"FAIL {v['file']}: pass hashes differ (first at boundary {first}, "
                      f"{len(hs)} vs {len(v['pass_hashes'])})")
                bad += 1
                continue
            if "level_hashes" in v:
                info, _ = decode(buf)
                if info["levels"] != v["level_hashes"]:
                    print(f"FAIL {v['file']}: coarser levels differ")
                    bad += 1
            for pr in v.get("prefix_hashes", []):
                _, h = decode(buf, prefix=pr["bytes"])
                if h[0] != pr["sha256"]:
                    print(f"FAIL {v['file']}: prefix {pr['bytes']} hash differs")
                    bad += 1
        except SdvError as e:
            print(f"FAIL {v['file']}: {e}")
            bad += 1
    print(f"{len(man['vectors'])} vectors, {bad} failures")
    return bad


def main(argv):
    if len(argv) >= 2 and argv[0] == "--manifest":
        return 1 if check_manifest(argv[1]) else 0
    if not argv:
        print(__doc__)
        return 2
    with open(argv[0], "rb") as fh:
        buf = fh.read()
    try:
        if "--prefix" in argv:
            n = int(argv[argv.index("--prefix") + 1])
            info, hs = decode(buf, prefix=n)
        else:
            info, hs = decode(buf, every_pass=True)
    except SdvError as e:
        print(f"error {e.cls}: {e}")
        return 1
    print(json.dumps(info))
    for k, h in enumerate(hs):
        print(k, h)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
