// Rewrites a .vdb file with the given OpenVDB compression flags
// (0 none, 1 zip, 2 active mask, 4 blosc; combinable). Used by
// make_vdb_fixtures.py, since pyopenvdb always writes OpenVDB's default.
#include <openvdb/openvdb.h>
#include <cstdlib>
#include <iostream>

int main(int argc, char** argv) {
    if (argc != 4) {
        std::cerr << "usage: vdb_recompress IN OUT FLAGS\n";
        return 2;
    }
    openvdb::initialize();
    openvdb::io::File in(argv[1]);
    in.open(false);  // no delayed loading: read everything now
    openvdb::GridPtrVecPtr grids = in.getGrids();
    openvdb::MetaMap::Ptr meta = in.getMetadata();
    in.close();
    openvdb::io::File out(argv[2]);
    out.setCompression(static_cast<uint32_t>(std::atoi(argv[3])));
    out.write(*grids, *meta);
    out.close();
    return 0;
}
