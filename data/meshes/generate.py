#!/usr/bin/env python3
"""Generates the meshes under data/meshes/ from their definitions (Python standard library only).

    python3 data/meshes/generate.py        # rewrites every mesh here, byte for byte the same

Each mesh is a closed, outward-oriented triangle surface written as binary STL (80-byte header,
u32 count, then per triangle a normal and three vertices as little-endian f32, and a u16 zero),
in millimetres.

pin.stl -- a cylindrical pin with a shoulder fillet, the test part of issue 11: a shaft of radius
    5 mm and 18 mm long with a flat end, a quarter-circle fillet of radius 2 mm into a shoulder of
    radius 10 mm and 5 mm thick. Its top face is z = 25 mm, its end z = 0: hung from the Table 1
    cover (H = 40 mm) with translate_m = [0, 0, 0.015]. A surface of revolution: 128 segments
    around, 10 752 triangles.
"""
import math
import struct
from pathlib import Path

HERE = Path(__file__).resolve().parent


def revolve(profile, segments):
    """Triangles of the closed surface swept by a profile of (r, z) points, from a point on the
    axis round to another on the axis, counter-clockwise seen from outside."""
    rings = []
    for r, z in profile:
        if r == 0.0:
            rings.append([(0.0, 0.0, z)])
        else:
            rings.append([(r * math.cos(2 * math.pi * k / segments), r * math.sin(2 * math.pi * k / segments), z) for k in range(segments)])
    tris = []
    for a, b in zip(rings, rings[1:]):
        for k in range(segments):
            k1 = (k + 1) % segments
            if len(a) == 1:
                tris.append((a[0], b[k1], b[k]))
            elif len(b) == 1:
                tris.append((a[k], a[k1], b[0]))
            else:
                tris.append((a[k], a[k1], b[k1]))
                tris.append((a[k], b[k1], b[k]))
    return tris


def write_stl(path, tris, header):
    out = bytearray(header.encode().ljust(80, b" ")[:80])
    out += struct.pack("<I", len(tris))
    for p, q, r in tris:
        u = [q[i] - p[i] for i in range(3)]
        v = [r[i] - p[i] for i in range(3)]
        n = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]
        length = math.sqrt(sum(x * x for x in n)) or 1.0
        out += struct.pack("<3f", *(x / length for x in n))
        for vertex in (p, q, r):
            out += struct.pack("<3f", *vertex)
        out += struct.pack("<H", 0)
    path.write_bytes(bytes(out))


def pin():
    shaft, length, fillet, shoulder, thick = 5.0, 18.0, 2.0, 10.0, 5.0
    # The profile from the end's centre up: the flat end (rings at r = 1..5 mm keep its
    # triangles well shaped), the shaft (1 mm rings), the fillet (12 steps of its quarter
    # circle, centre (r, z) = (7, 18)), the shoulder's underside, side and top.
    profile = [(0.0, 0.0)] + [(r, 0.0) for r in (1.0, 2.0, 3.0, 4.0)]
    profile += [(shaft, z) for z in [float(k) for k in range(0, int(length))]]
    cr, cz = shaft + fillet, length
    for k in range(13):
        a = math.pi * (1.0 - 0.5 * k / 12)  # from (5, 18) round to (7, 20)
        profile.append((cr + fillet * math.cos(a), cz + fillet * math.sin(a)))
    profile += [(8.5, length + fillet), (shoulder, length + fillet)]
    top = length + fillet + thick
    profile += [(shoulder, length + fillet + h) for h in (2.5, thick)]
    profile += [(r, top) for r in (7.5, 5.0, 2.5)] + [(0.0, top)]
    assert top == 25.0
    return revolve(profile, 128)


if __name__ == "__main__":
    tris = pin()
    write_stl(HERE / "pin.stl", tris, "sonopeen pin with shoulder fillet, mm (data/meshes/generate.py)")
    print(f"pin.stl: {len(tris)} triangles")
