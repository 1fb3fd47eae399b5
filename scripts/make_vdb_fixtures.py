#!/usr/bin/python3
"""Generate the OpenVDB fixtures of runtime/tests/vdb_fixtures.rs.

Needs Debian's python3-openvdb (OpenVDB 10.0.1) and, for the zip / none
codecs (pyopenvdb always writes OpenVDB's default blosc), libopenvdb-dev and
g++ to build scripts/vdb_recompress.cc. Run with /usr/bin/python3:

    /usr/bin/python3 scripts/make_vdb_fixtures.py

Writes runtime/tests/data/vdb/<name>.vdb and <name>.json. The JSON holds what
OpenVDB itself reads back from each written file (pyopenvdb.readAll), so the
expected values include any half-float rounding: per grid its name, value
type, half flag, background, active voxel count, active bounds, leaf count,
transform type and index-to-world samples, every active voxel value at leaf
level, and probes (value, active) at random and tile coordinates.
"""

import json
import os
import random
import subprocess
import sys

import pyopenvdb as vdb

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT = os.path.join(ROOT, "runtime", "tests", "data", "vdb")
TOOL = "/tmp/vdb_recompress"

ZIP, MASK, BLOSC = 1, 2, 4


def build_tool():
    src = os.path.join(ROOT, "scripts", "vdb_recompress.cc")
    subprocess.check_call(
        ["g++", "-std=c++17", "-O1", src, "-o", TOOL, "-lopenvdb", "-ltbb", "-lImath"]
    )


def point(rng, spread, neg):
    # Points with x < 0 open a second root child (about 8 KB of masks each),
    # so only some fixtures use them, to keep the fixtures small.
    lo = -spread if neg else 0
    return (rng.randint(lo, spread), rng.randint(0, 2 * spread), rng.randint(0, 2 * spread))


def sparse_float(rng, name, bg=0.0, n=300, spread=14, neg=False):
    g = vdb.FloatGrid(background=bg)
    g.name = name
    acc = g.getAccessor()
    for _ in range(n):
        ijk = point(rng, spread, neg)
        v = round(rng.uniform(-2.0, 5.0), 4)
        if rng.random() < 0.8:
            acc.setValueOn(ijk, v)
        else:
            # Inactive voxels with their own values exercise the
            # one/two-inactive-value encodings.
            acc.setValueOff(ijk, rng.choice([bg, -bg, 7.25, v]))
    return g


def sparse_vec3(rng, name, bg=(0.0, 0.0, 0.0), n=200, spread=12, neg=False):
    g = vdb.Vec3SGrid(background=bg)
    g.name = name
    acc = g.getAccessor()
    for _ in range(n):
        ijk = point(rng, spread, neg)
        v = tuple(round(rng.uniform(-1.0, 1.0), 4) for _ in range(3))
        if rng.random() < 0.85:
            acc.setValueOn(ijk, v)
        else:
            acc.setValueOff(ijk, v)
    return g


def tiled(name, root_tile=True):
    """Root tile, Node5 tile, Node4 tile and voxels, non-zero background."""
    g = vdb.FloatGrid(background=1.5)
    g.name = name
    if root_tile:
        g.fill((4096, 0, 0), (8191, 4095, 4095), 2.0, True)  # a whole root tile
    g.fill((0, 0, 0), (127, 127, 127), 3.0, True)  # a Node5 tile (128^3)
    g.fill((128, 0, 0), (135, 7, 7), 4.0, True)  # a Node4 tile (8^3)
    g.fill((128, 8, 0), (135, 15, 7), -1.0, False)  # an inactive Node4 tile
    if root_tile:
        g.fill((-4096, -4096, -4096), (-1, -1, -1), 0.5, False)  # inactive root tile
    acc = g.getAccessor()
    acc.setValueOn((140, 3, 3), 9.0)
    acc.setValueOn((-5, -6, -7), -3.5)
    acc.setValueOff((141, 3, 3), 8.0)
    return g


def as_list(v):
    return list(v) if isinstance(v, tuple) else v


def describe(path, rng):
    grids, file_meta = vdb.readAll(path)
    out = {"file": os.path.basename(path), "grids": []}
    out["unsupported"] = [g.name for g in grids if g.valueTypeName not in ("float", "vec3s")]
    for g in grids:
        if g.valueTypeName not in ("float", "vec3s"):
            continue
        acc = g.getConstAccessor()
        voxels = []
        tiles = []
        for it in g.citerOnValues():
            if it.count == 1 and it.depth == 3:
                voxels.append([list(it.min), as_list(it.value)])
            else:
                tiles.append([list(it.min), list(it.max), as_list(it.value), it.depth])
        probes = []
        pts = [tuple(rng.randint(-30, 40) for _ in range(3)) for _ in range(100)]
        pts += [(5000, 7, 9), (0, 0, 0), (127, 127, 127), (130, 2, 2), (130, 10, 2),
                (-1, -1, -1), (-4096, -4096, -4096), (-4097, 0, 0), (140, 3, 3), (141, 3, 3)]
        for p in pts:
            v, active = acc.probeValue(p)
            probes.append([list(p), as_list(v), bool(active)])
        lo, hi = g.evalActiveVoxelBoundingBox()
        t = g.transform
        samples = []
        for p in [(0, 0, 0), (1, 2, 3), (-4.5, 7.25, 2.0), (10, -3, 20)]:
            samples.append([list(p), list(t.indexToWorld(p))])
        out["grids"].append({
            "name": g.name,
            "value_type": g.valueTypeName,
            "saved_as_half": bool(g.saveFloatAsHalf),
            "background": as_list(g.background),
            "active_voxel_count": g.activeVoxelCount(),
            "active_bounds": [list(lo), list(hi)] if g.activeVoxelCount() > 0 else None,
            "leaf_count": g.leafCount(),
            "map_type": t.typeName,
            "index_to_world": samples,
            "voxels": voxels,
            "tiles": tiles,
            "probes": probes,
        })
    return out


def write(name, grids, flags=None, rng=None):
    path = os.path.join(OUT, name + ".vdb")
    if flags is None:
        vdb.write(path, grids=grids)
    else:
        tmp = path + ".tmp.vdb"
        vdb.write(tmp, grids=grids)
        subprocess.check_call([TOOL, tmp, path, str(flags)])
        os.remove(tmp)
    desc = describe(path, rng)
    desc["compression"] = flags if flags is not None else BLOSC | MASK
    with open(os.path.join(OUT, name + ".json"), "w") as f:
        json.dump(desc, f, sort_keys=True, separators=(",", ":"))
        f.write("\n")


def main():
    os.makedirs(OUT, exist_ok=True)
    build_tool()
    rng = random.Random(20261214)

    base = sparse_float(rng, "density")
    base.transform = vdb.createLinearTransform(voxelSize=0.5)
    for name, flags in [("float_blosc", None), ("float_blosc_nomask", BLOSC),
                        ("float_zip", ZIP | MASK), ("float_zip_nomask", ZIP),
                        ("float_none", 0), ("float_none_mask", MASK)]:
        write(name, [base], flags, random.Random(1))

    half = sparse_float(rng, "density_half", bg=0.25, neg=True)
    half.saveFloatAsHalf = True
    half.transform = vdb.createLinearTransform(voxelSize=0.1)
    half.transform.translate((1.0, -2.0, 3.0))
    write("half_blosc", [half], None, random.Random(2))
    write("half_zip", [half], ZIP | MASK, random.Random(2))

    vec = sparse_vec3(rng, "velocity", bg=(0.1, 0.2, -0.3))
    vec.transform = vdb.createLinearTransform(
        [[0.0, 0.5, 0.0, 0.0], [-0.5, 0.0, 0.0, 0.0], [0.0, 0.0, 0.25, 0.0], [1.0, 2.0, 3.0, 1.0]])
    write("vec3_affine_blosc", [vec], None, random.Random(3))
    write("vec3_affine_none_mask", [vec], MASK, random.Random(3))

    t = tiled("tiles")
    t.transform = vdb.createLinearTransform(voxelSize=1.0)
    t.transform.scale((1.0, 2.0, 3.0))
    write("tiles_blosc", [t], None, random.Random(4))
    write("tiles_zip", [t], ZIP | MASK, random.Random(4))

    # Internal tiles only (no root tile), small enough to import as a field.
    it = tiled("internal_tiles", root_tile=False)
    it.transform = vdb.createLinearTransform(voxelSize=0.5)
    write("internal_tiles_zip", [it], ZIP | MASK, random.Random(8))

    fr = sparse_float(rng, "fog", n=150, spread=12, neg=True)
    fr.transform = vdb.createFrustumTransform((-20, -20, -20), (21, 21, 21), 0.5, 3.0, 0.1)
    write("frustum_blosc", [fr], None, random.Random(5))

    a = sparse_float(rng, "density", n=100, spread=10)
    a.transform = vdb.createLinearTransform(voxelSize=0.25)
    b = sparse_vec3(rng, "vel", n=80, spread=10)
    b.saveFloatAsHalf = True
    b.transform = vdb.createLinearTransform(voxelSize=0.25)
    c = sparse_float(rng, "temperature", bg=-1.0, n=80, spread=10)
    c.transform = vdb.createLinearTransform(voxelSize=2.0)
    c.transform.translate((-3.0, 0.5, 8.0))
    c["units"] = "kelvin"
    c["scale"] = 2.5
    write("multi_blosc", [a, b, c], None, random.Random(6))

    # A double grid: OpenVDB's converted copy of float_zip, whose JSON (values
    # widened exactly) it must match.
    for src, dst, flags in [("float_zip", "double_zip", ZIP | MASK)]:
        subprocess.check_call([TOOL, os.path.join(OUT, src + ".vdb"), os.path.join(OUT, dst + ".vdb"),
                               str(flags), "double"])

    # An instance (a shallow copy shares the tree; OpenVDB writes it as an
    # instance of the first) with its own ScaleTranslateMap, and a bool grid
    # (a type the reader lists but does not decode).
    p = sparse_float(rng, "parent", n=60, spread=8)
    p.transform = vdb.createLinearTransform(voxelSize=0.5)
    inst = p.copy()
    inst.name = "instance"
    inst.transform = vdb.createLinearTransform(voxelSize=1.0)
    inst.transform.scale((1.0, 2.0, 3.0))
    inst.transform.translate((4.0, 5.0, 6.0))
    mask = vdb.BoolGrid()
    mask.name = "mask"
    mask.getAccessor().setValueOn((1, 2, 3), True)
    write("instance_bool_blosc", [p, inst, mask], None, random.Random(7))

    total = sum(os.path.getsize(os.path.join(OUT, f)) for f in os.listdir(OUT))
    print(f"wrote {len(os.listdir(OUT))} files, {total} bytes", file=sys.stderr)


if __name__ == "__main__":
    main()
