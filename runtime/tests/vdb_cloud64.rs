//! The real OpenVDB 10 file of the cloud64 reference scene (blosc codec)
//! must reproduce `density_64.raw` exactly at every voxel, with its README's
//! placement: voxel size 1/64, index (0,0,0) at world -0.4921875.

use nimbus_runtime::io::vdb::{CodecKind, GridTree, ValueType, VdbFile};
use std::path::Path;

const DIR: &str = "/work/shared/reference/cloud64";

fn raw() -> Vec<f32> {
    let b = std::fs::read(Path::new(DIR).join("density_64.raw")).expect("density_64.raw");
    assert_eq!(b.len(), 64 * 64 * 64 * 4);
    b.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect()
}

#[test]
fn cloud64_matches_raw_exactly() {
    let f = VdbFile::open(Path::new(DIR).join("density_64.vdb")).expect("open");
    assert_eq!(f.header.file_version, 224);
    assert_eq!(f.header.library_version, (10, 0));
    assert_eq!(f.grids.len(), 1);
    let info = &f.grids[0];
    assert_eq!(info.name, "density");
    assert_eq!(info.value_type, Some(ValueType::Float));
    assert_eq!(info.codec(), CodecKind::Blosc);
    assert!(!info.saved_as_half);
    let g = f.load("density").expect("load");
    let GridTree::Float(tree) = &g.tree else { panic!("not a float tree") };
    assert_eq!(tree.background, 0.0);
    let raw = raw();
    let mut nonzero = 0;
    for z in 0..64 {
        for y in 0..64 {
            for x in 0..64 {
                let want = raw[(z * 64 + y) * 64 + x];
                let (v, _) = tree.get([x as i32, y as i32, z as i32]);
                assert_eq!(v.to_bits(), want.to_bits(), "voxel ({x},{y},{z})");
                nonzero += (want != 0.0) as usize;
            }
        }
    }
    assert!(nonzero > 0);
    // Outside the 64^3 box the grid holds the background.
    for p in [[-1, 0, 0], [64, 5, 5], [0, 0, 64], [1000, -1000, 7]] {
        assert_eq!(tree.get(p).0, 0.0);
    }
    // The stored directory facts agree with the decoded tree.
    assert_eq!(info.stored_active_voxel_count(), Some(g.tree.active_voxel_count()));
    assert_eq!(info.stored_index_bounds(), g.tree.active_bounds());
    // Placement: index (0,0,0) at world -0.4921875 = -0.5 + 0.5/64, voxel size 1/64.
    let t = &info.transform;
    assert_eq!(t.index_to_world([0.0; 3]), [-0.4921875; 3]);
    assert_eq!(t.index_to_world([63.0, 0.0, 32.0]), [0.4921875, -0.4921875, 0.0078125]);
    let back = t.world_to_index([0.25, -0.125, 0.5]);
    for (b, w) in back.iter().zip([47.5, 23.5, 63.5]) {
        assert!((b - w).abs() < 1e-12, "{back:?}");
    }
}
