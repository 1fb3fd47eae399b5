#!/usr/bin/python3
"""Checks that real OpenVDB reads a .vdb file written by Nimbus.

Usage: check_vdb_write.py FILE.vdb EXPECT.json

EXPECT.json lists, per grid: its name, its active voxel count, probes
(index coordinate and expected value) and the world position of index
(1, 2, 3). Written by runtime/tests/vdb_write.rs's ignored test
`real_openvdb_reads_the_files`; needs Debian's python3-openvdb
(`apt-get install python3-openvdb`, run with /usr/bin/python3).
Exits non-zero and prints what differs on failure.
"""

import json
import math
import sys

import pyopenvdb as vdb


def close(a, b, tol):
    return all(abs(x - y) <= tol * max(1.0, abs(y)) for x, y in zip(a, b))


def main():
    path, expect_path = sys.argv[1], sys.argv[2]
    expect = json.load(open(expect_path))
    grids, file_meta = vdb.readAll(path)
    by_name = {}
    for g in grids:
        by_name.setdefault(g.name, g)
    bad = []
    for e in expect:
        g = by_name.get(e["name"])
        if g is None:
            bad.append(f"no grid {e['name']!r}; file has {[g.name for g in grids]}")
            continue
        if g.activeVoxelCount() != e["active"]:
            bad.append(f"{g.name}: {g.activeVoxelCount()} active voxels, expected {e['active']}")
        acc = g.getConstAccessor()
        for p in e["probes"]:
            v = acc.getValue(tuple(p["ijk"]))
            v = list(v) if isinstance(v, tuple) else [v]
            want = p["value"]
            # Exact: floats compare after the same f32/f16 rounding as written.
            if not all((math.isnan(a) and math.isnan(b)) or a == b for a, b in zip(v, want)):
                bad.append(f"{g.name}: value at {p['ijk']} is {v}, expected {want}")
        w = g.transform.indexToWorld((1, 2, 3))
        if not close(w, e["index_123_world"], 1e-9):
            bad.append(f"{g.name}: index (1,2,3) at world {w}, expected {e['index_123_world']}")
        print(
            f"{path}: {g.name} {g.valueTypeName} active={g.activeVoxelCount()} "
            f"bbox={g.evalActiveVoxelBoundingBox()} class={g.gridClass} "
            f"half={g.saveFloatAsHalf} meta_keys={sorted(g.metadata.keys())}"
        )
    if bad:
        print("\n".join(bad))
        sys.exit(1)


if __name__ == "__main__":
    main()
