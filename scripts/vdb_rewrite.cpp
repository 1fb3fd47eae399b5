// Reads a .vdb file with real OpenVDB, prints each grid's name, type, active
// voxel count, active bounds, map type and half flag, and writes the grids
// back out with OpenVDB's own writer (zip + active mask). Used to check the
// Nimbus writer against OpenVDB for every grid type, double grids included
// (pyopenvdb only knows float and vec3s grids): the ignored test
// `real_openvdb_reads_the_files` in runtime/tests/vdb_write.rs reads the
// rewritten file with Nimbus's reader and compares it voxel for voxel.
//
// Build (Debian: apt-get install libopenvdb-dev g++):
//   g++ -std=c++17 -O1 scripts/vdb_rewrite.cpp -lopenvdb -ltbb -o /tmp/vdb_rewrite
// Use: vdb_rewrite IN.vdb OUT.vdb
#include <openvdb/openvdb.h>

#include <exception>
#include <iostream>

int main(int argc, char** argv) {
    if (argc != 3) {
        std::cerr << "usage: vdb_rewrite IN.vdb OUT.vdb\n";
        return 2;
    }
    openvdb::initialize();
    try {
        openvdb::io::File in(argv[1]);
        in.open(/*delayLoad=*/false);
        openvdb::GridPtrVecPtr grids = in.getGrids();
        in.close();
        for (const auto& g : *grids) {
            std::cout << argv[1] << ": " << g->getName() << " " << g->type()
                      << " active=" << g->activeVoxelCount()
                      << " bbox=" << g->evalActiveVoxelBoundingBox()
                      << " map=" << g->transform().mapType()
                      << " half=" << g->saveFloatAsHalf() << "\n";
        }
        openvdb::io::File out(argv[2]);
        out.setCompression(openvdb::io::COMPRESS_ZIP | openvdb::io::COMPRESS_ACTIVE_MASK);
        out.write(*grids);
        out.close();
    } catch (const std::exception& e) {
        std::cerr << argv[1] << ": " << e.what() << "\n";
        return 1;
    }
    return 0;
}
