//! `info::describe`: what `nimbus info` prints, from the directory only.

use crate::field_common;

use field_common::*;
use nimbus_runtime::field::{Field, FieldKind, Precision};
use nimbus_runtime::info::describe;
use nimbus_runtime::io::{self, f3d};

#[test]
fn describes_the_reference_sparse_file() {
    let file = io::open(reference("field3d/sparse_half.f3d")).unwrap();
    let info = describe(&file);
    assert_eq!(info.len(), 1);
    let f = &info[0];
    assert_eq!((f.name.as_str(), f.attribute.as_str()), ("sphere", "density"));
    assert_eq!((f.kind, f.precision, f.bit_depth, f.components), (FieldKind::Sparse, Precision::F16, 16, 1));
    assert_eq!(f.resolution, [64, 64, 64]);
    assert_eq!(f.block_order, Some(4));
    assert_eq!(f.active_voxels, 56 * 4096);
    assert_eq!((f.world_bounds_min, f.world_bounds_max), ([-1.0; 3], [1.0; 3]));
    assert_eq!(f.mapping.kind, "MatrixFieldMapping");
    assert_eq!(f.memory_bytes, None, "nothing loaded yet");
    file.load("density").unwrap();
    let f = &describe(&file)[0];
    let mem = f.memory_bytes.unwrap();
    // 56 blocks of 4096 halves plus small tables.
    assert!((56 * 4096 * 2..56 * 4096 * 2 + 8192).contains(&mem), "{mem}");
    let json = serde_json::to_value(describe(&file)).unwrap();
    assert_eq!(json[0]["kind"], "sparse");
    assert_eq!(json[0]["precision"], "f16");
    assert_eq!(json[0]["mapping"]["type"], "MatrixFieldMapping");
    assert_eq!(json[0]["data_window"]["max"], serde_json::json!([63, 63, 63]));
    assert_eq!(json[0]["metadata"]["field_type"], 1);
}

#[test]
fn world_bounds_cover_every_time_sample() {
    let maps = mappings();
    let f = Field::new("smoke", "density", maps[2].1.clone(), dense(Precision::F32, 1, 1));
    let bytes = f3d::encode(&[&f]).unwrap();
    let path = std::env::temp_dir().join(format!("nimbus_info_{}.f3d", std::process::id()));
    std::fs::write(&path, bytes).unwrap();
    let file = io::open(&path).unwrap();
    let info = &describe(&file)[0];
    assert_eq!(info.mapping.time_samples, vec![0.0, 0.5, 1.0]);
    for t in [0.0, 0.5, 1.0] {
        let (lo, hi) = f.world_bounds(t);
        for a in 0..3 {
            assert!(info.world_bounds_min[a] <= lo[a] && hi[a] <= info.world_bounds_max[a]);
        }
    }
    // The union is attained: some sample touches each face of the box.
    for a in 0..3 {
        let lo = [0.0, 0.5, 1.0].map(|t| f.world_bounds(t).0[a]);
        assert_eq!(info.world_bounds_min[a], lo.iter().cloned().fold(f64::INFINITY, f64::min));
    }
    std::fs::remove_file(&path).ok();
}
