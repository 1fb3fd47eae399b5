// Rewrites a .vdb file with the given OpenVDB compression flags
// (0 none, 1 zip, 2 active mask, 4 blosc; combinable). Used by
// make_vdb_fixtures.py, since pyopenvdb always writes OpenVDB's default.
// With a fourth argument "double", float grids become double grids
// (OpenVDB's value-converting tree copy), since pyopenvdb has no double grid
// type. (OpenVDB 10 cannot convert vec3s trees to vec3d this way.)
#include <openvdb/openvdb.h>
#include <cstdlib>
#include <iostream>
#include <string>

int main(int argc, char** argv) {
    if (argc != 4 && argc != 5) {
        std::cerr << "usage: vdb_recompress IN OUT FLAGS [double]\n";
        return 2;
    }
    openvdb::initialize();
    openvdb::io::File in(argv[1]);
    in.open(false);  // no delayed loading: read everything now
    openvdb::GridPtrVecPtr grids = in.getGrids();
    openvdb::MetaMap::Ptr meta = in.getMetadata();
    in.close();
    if (argc == 5 && std::string(argv[4]) == "double") {
        openvdb::GridPtrVecPtr out(new openvdb::GridPtrVec);
        for (auto& g : *grids) {
            openvdb::GridBase::Ptr d;
            if (auto f = openvdb::gridPtrCast<openvdb::FloatGrid>(g)) {
                d = openvdb::DoubleGrid::create(openvdb::DoubleTree::Ptr(new openvdb::DoubleTree(f->tree())));
            } else {
                d = g;
            }
            d->setName(g->getName());
            d->setTransform(g->transform().copy());
            out->push_back(d);
        }
        grids = out;
    }
    openvdb::io::File out(argv[2]);
    out.setCompression(static_cast<uint32_t>(std::atoi(argv[3])));
    out.write(*grids, *meta);
    out.close();
    return 0;
}
